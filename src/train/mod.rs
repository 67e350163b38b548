//! The training loop of docs/design.md §D, for every algorithm:
//!
//! ```text
//! loop: collect K steps from N instances (acting weights w) → insert the K·N transitions
//!       → U gradient updates (once the buffer holds `learning_starts`) → push w' to the backend
//! ```
//! The learner is DQN or DDPG behind [`learner::Learner`]. With `pipeline = true` (default) the
//! U updates of iteration i run on a second thread while the backend collects rollout i+1 with
//! the weights of iteration i−1: the two halves use the machine's two cores at once, and the
//! acting weights are one iteration old (as in any actor–learner split). Evaluation (greedy, own
//! instances, `eval.rs`) runs every `eval_every_episodes` completed training episodes and/or
//! `eval_every_steps` env steps.
//!
//! The loop itself, for a run alone or a batch of seeds, is [`group`]. Outputs (`runs/<name>/`,
//! docs/design.md §O) are written by [`run_dir`]; progress by [`progress`].

mod group;
pub mod interrupt;
pub mod learner;
pub mod progress;
pub mod resume;
pub mod run_dir;

pub use learner::{build_learner, policy_of, Learner};
pub use progress::Progress;
pub use run_dir::{prepare_run_dir, write_atomic, Interrupted, RunDirError, RunFailure, Summary};

use crate::agents::replay_buffer::ReplayBuffer;
use crate::backend::Policy;
use crate::config::TrainConfig;
use group::{run_group, Start};
use std::path::PathBuf;

/// Where and how a run writes.
#[derive(Clone, Debug)]
pub struct RunOptions {
    /// `runs/` by default; the run goes to `<out>/<name>/`.
    pub out: PathBuf,
    pub name: Option<String>,
    pub force: bool,
    pub progress: Progress,
    /// Where the config came from (named in messages).
    pub config_path: String,
}

/// Set the thread count of candle's CPU matmuls (they read `RAYON_NUM_THREADS` per call). On a
/// 2-core machine one learner thread leaves the other core to the env collection, and for a
/// 6→64→64→3 MLP two threads were no faster (brief, "This machine"). Call before any thread
/// starts; a user's own RAYON_NUM_THREADS wins.
pub fn set_learner_threads(n: usize) {
    if std::env::var_os("RAYON_NUM_THREADS").is_none() {
        // SAFETY-free in edition 2021; called from the CLI before any other thread exists.
        std::env::set_var("RAYON_NUM_THREADS", n.to_string());
    }
}

/// Default run name: `<strategy>-<env>-s<seed>-<UTC yyyymmddThhmmss>`.
pub fn default_run_name(cfg: &TrainConfig) -> String {
    let secs = std::time::SystemTime::now()
        .duration_since(std::time::UNIX_EPOCH)
        .map(|d| d.as_secs())
        .unwrap_or(0);
    let (days, rem) = (secs / 86_400, secs % 86_400);
    let (y, m, d) = civil_from_days(days as i64);
    format!(
        "{}-{}-s{}-{y:04}{m:02}{d:02}T{:02}{:02}{:02}",
        cfg.strategy.name(),
        cfg.env.to_lowercase(),
        cfg.seed,
        rem / 3600,
        rem / 60 % 60,
        rem % 60
    )
}

/// `name`, or where `out` already holds a folder of that name (two runs started within the same
/// second), the first of `name-2`, `name-3`, … that it does not.
fn unused_name(out: &std::path::Path, name: String) -> String {
    if !out.join(&name).exists() {
        return name;
    }
    (2..)
        .map(|i| format!("{name}-{i}"))
        .find(|n| !out.join(n).exists())
        .unwrap_or(name)
}

/// Days since 1970-01-01 → (year, month, day) (H. Hinnant's `civil_from_days`).
fn civil_from_days(z: i64) -> (i64, u32, u32) {
    let z = z + 719_468;
    let era = z.div_euclid(146_097);
    let doe = z.rem_euclid(146_097);
    let yoe = (doe - doe / 1460 + doe / 36_524 - doe / 146_096) / 365;
    let doy = doe - (365 * yoe + yoe / 4 - yoe / 100);
    let mp = (5 * doy + 2) / 153;
    let d = (doy - (153 * mp + 2) / 5 + 1) as u32;
    let m = if mp < 10 { mp + 3 } else { mp - 9 } as u32;
    (yoe + era * 400 + (m <= 2) as i64, m, d)
}

/// Train with a validated config; writes `runs/<name>/`. A non-finite loss ends the run with
/// [`RunFailure`] after saving the metrics (the checkpoint stays the last good one); a signal
/// ends it with [`Interrupted`] after saving everything `--resume` needs.
pub fn train(cfg: &TrainConfig, opts: &RunOptions) -> anyhow::Result<Summary> {
    cfg.validate(&opts.config_path)?;
    let name = match &opts.name {
        Some(n) => n.clone(),
        None => unused_name(&opts.out, default_run_name(cfg)),
    };
    // One component, so the run lands in --out and nowhere else (`--name ../x` would not).
    let mut parts = std::path::Path::new(&name).components();
    // No control characters either: a newline in a folder name breaks every line-based tool
    // that lists runs (plan.tsv among them).
    if !matches!(
        (parts.next(), parts.next()),
        (Some(std::path::Component::Normal(_)), None)
    ) || name.chars().any(char::is_control)
    {
        return Err(RunDirError::BadName(name.escape_debug().to_string()).into());
    }
    let dir = opts.out.join(&name);
    if dir.exists() && !opts.force {
        return Err(RunDirError::Exists(dir.display().to_string()).into());
    }
    let runs = vec![(cfg.clone(), dir)];
    check_memory(&runs)?;
    one(run_group(
        runs,
        opts.progress,
        Start::Fresh { force: opts.force },
    )?)
}

/// Train runs of one config that differ only in their seeds side by side (`sweep
/// --batch-seeds`, docs/design.md §M): one learner holds their networks stacked, each run has
/// its own backend, replay buffer and folder (overwritten: the caller decides what to keep), and
/// every run's outputs are what it would write alone. Bad input (configs that differ in more
/// than the seed, an algorithm that does not batch) is the outer error, before anything is
/// written; then one result per run.
pub fn train_batch(
    runs: Vec<(TrainConfig, PathBuf)>,
    config_path: &str,
    progress: Progress,
) -> anyhow::Result<Vec<anyhow::Result<Summary>>> {
    check_batch(&runs, config_path)?;
    run_group(runs, progress, Start::Fresh { force: true })
}

/// Continue interrupted runs of a batch together from their `resume.bin` states (`sweep
/// --batch-seeds` rerun, docs/design.md §S): `runs` are the configs [`resumable_config`] read,
/// with their folders, and their states must be of one iteration, as an interrupted batch leaves
/// them. Each run continues exactly as it would alone.
pub fn resume_batch(
    runs: Vec<(TrainConfig, PathBuf)>,
    progress: Progress,
) -> anyhow::Result<Vec<anyhow::Result<Summary>>> {
    let Some((_, dir)) = runs.first() else {
        anyhow::bail!("--batch-seeds: no runs to resume");
    };
    check_batch(&runs, &dir.join("config.toml").display().to_string())?;
    run_group(runs, progress, Start::Resume)
}

/// What a batch must be: runs of one config that differ only in the seed, whose S replay buffers
/// fit in memory (refused before anything is written, rather than have the kernel kill the
/// process mid-sweep).
fn check_batch(runs: &[(TrainConfig, PathBuf)], config_path: &str) -> anyhow::Result<()> {
    let Some((first, _)) = runs.first() else {
        anyhow::bail!("--batch-seeds: no runs to train");
    };
    let unseeded = |c: &TrainConfig| -> anyhow::Result<String> {
        let mut c = c.clone();
        c.seed = 0;
        c.to_toml()
    };
    let want = unseeded(first)?;
    for (cfg, dir) in runs {
        cfg.validate(config_path)?;
        anyhow::ensure!(
            unseeded(cfg)? == want,
            "--batch-seeds trains runs of one config that differ only in the seed; {} differs \
             in more",
            dir.display()
        );
    }
    check_memory(runs)
}

/// Refuse runs that cannot fit in the memory available, before anything is written (rather than
/// have an allocation abort the process or the kernel kill it mid-run). What is counted is a
/// lower bound of what a run allocates: its replay buffer, its instances and their rollouts'
/// observations, its networks with their targets and Adam moments, and the activations of one
/// minibatch forward; the message names the largest part and its key. (The instances are
/// counted as the CPU backend holds them; on a GPU they live in device memory, of about the
/// same size.)
pub fn check_memory(runs: &[(TrainConfig, PathBuf)]) -> anyhow::Result<()> {
    let Some((first, _)) = runs.first() else {
        return Ok(());
    };
    let (env, lp) = (first.env_id(), first.loop_params());
    let table = first.algorithm().name();
    let action_dim = env.action_space().as_box().map_or(0, |b| b.dim);
    let f32s = |n: u64| n.saturating_mul(4);
    let rows = first.replay_capacity();
    let policy = policy_of(first)?;
    let params = policy.num_params() as u64;
    let sizes: Vec<usize> = match policy {
        Policy::Mlp { shape, .. } => shape.sizes,
        Policy::ActorCritic(ac) => [ac.actor.sizes, ac.critic.sizes].concat(),
        Policy::Random => Vec::new(),
    };
    let width_sum = sizes.iter().sum::<usize>() as u64;
    let n = first.num_envs as u64;
    let parts = [
        (
            format!("the replay buffer of {rows} transitions ({table}.buffer_size)"),
            ReplayBuffer::bytes_for(rows, env.obs_dim(), action_dim),
        ),
        (
            format!(
                "{n} instances and their rollouts of {} steps (num_envs, {table}.rollout_steps)",
                lp.rollout_steps
            ),
            env.instances_bytes(n).saturating_add(f32s(
                n.saturating_mul(lp.rollout_steps as u64 * env.obs_dim() as u64),
            )),
        ),
        (
            format!("networks of {params} parameters ({table} hidden sizes)"),
            f32s(params.saturating_mul(4)),
        ),
        (
            format!("a minibatch of {} rows ({table}.batch_size)", lp.batch_size),
            f32s((lp.batch_size as u64).saturating_mul(width_sum)),
        ),
    ];
    let slots = runs.len() as u64;
    let need = parts
        .iter()
        .fold(0u64, |a, (_, b)| a.saturating_add(*b))
        .saturating_mul(slots);
    let (largest, bytes) = parts
        .iter()
        .max_by_key(|(_, b)| *b)
        .map(|(w, b)| (w.as_str(), *b))
        .unwrap_or(("", 0));
    crate::memory::ensure_fits(need, || {
        let gb = bytes.saturating_mul(slots) as f64 / 1e9;
        if slots > 1 {
            (
                format!("--batch-seeds {slots}"),
                format!(
                    "the largest part is {largest}, {gb:.1} GB for the {slots}: lower it, or \
                     --batch-seeds"
                ),
            )
        } else {
            (
                "the run".to_string(),
                format!("the largest part is {largest}, {gb:.1} GB: lower it"),
            )
        }
    })
}

/// The config of the run in `dir`, if it can be resumed: the folder exists, the run did not
/// complete, and it has a `resume.bin` (bad input otherwise).
pub fn resumable_config(dir: &std::path::Path) -> anyhow::Result<TrainConfig> {
    let d = dir.display();
    if !dir.is_dir() {
        anyhow::bail!("cannot resume {d}: no such run folder");
    }
    if let Some(s) = run_dir::read_summary(dir).filter(|s| s.status == "completed") {
        anyhow::bail!(
            "cannot resume {d}: the run completed ({} env steps)",
            s.env_steps
        );
    }
    let path = dir.join("config.toml");
    let cfg = TrainConfig::load(&path)?;
    cfg.validate(&path.display().to_string())?;
    // A run still training there may not have written its first state yet: that it is in use
    // is the reason to give, not the missing state.
    if dir.join(run_dir::LOCK_FILE).is_file() {
        drop(run_dir::lock_run_dir(dir)?);
    }
    if !dir.join(resume::STATE_FILE).is_file() {
        anyhow::bail!(
            "cannot resume {d}: it has no {} (the run stopped before its first evaluation, or \
             its backend cannot save state)",
            resume::STATE_FILE
        );
    }
    Ok(cfg)
}

/// Continue the run in `dir` from its `resume.bin` (docs/design.md §S) with `cfg`, the config
/// [`resumable_config`] read from it, exactly where its last state left it.
pub fn resume(
    dir: &std::path::Path,
    cfg: &TrainConfig,
    progress: Progress,
) -> anyhow::Result<Summary> {
    one(run_group(
        vec![(cfg.clone(), dir.to_path_buf())],
        progress,
        Start::Resume,
    )?)
}

/// The result of a group of one run.
fn one(mut results: Vec<anyhow::Result<Summary>>) -> anyhow::Result<Summary> {
    results
        .pop()
        .unwrap_or_else(|| Err(anyhow::anyhow!("the run produced no result")))
}

#[cfg(test)]
mod tests {
    use super::*;

    #[test]
    fn civil_dates() {
        assert_eq!(civil_from_days(0), (1970, 1, 1));
        assert_eq!(civil_from_days(20_800), (2026, 12, 13));
        assert_eq!(civil_from_days(11_016), (2000, 2, 29));
    }

    /// Two runs started within one second get two folders, not a refusal of the second.
    #[test]
    fn a_default_name_taken_gets_a_number() {
        let out = std::env::temp_dir().join(format!("vt-unused-{}", std::process::id()));
        let _ = std::fs::remove_dir_all(&out);
        assert_eq!(unused_name(&out, "r".into()), "r");
        std::fs::create_dir_all(out.join("r")).unwrap();
        assert_eq!(unused_name(&out, "r".into()), "r-2");
        std::fs::create_dir_all(out.join("r-2")).unwrap();
        assert_eq!(unused_name(&out, "r".into()), "r-3");
        std::fs::remove_dir_all(&out).unwrap();
    }
}
