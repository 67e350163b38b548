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
//! Outputs (`runs/<name>/`, docs/design.md §O) are written by [`run_dir`]; progress by
//! [`progress`].

pub mod interrupt;
pub mod learner;
pub mod progress;
pub mod resume;
pub mod run_dir;

pub use learner::{build_learner, policy_of, Learner};
pub use progress::Progress;
pub use run_dir::{prepare_run_dir, write_atomic, Interrupted, RunDirError, RunFailure, Summary};

use crate::agents::dqn::{UpdateError, UpdateStats};
use crate::agents::replay_buffer::{Batch, ReplayBuffer};
use crate::backend::{Backend, BackendChoice, BackendConfig};
use crate::config::TrainConfig;
use crate::eval::Evaluator;
use crate::rng::Philox;
use progress::Reporter;
use run_dir::{MetricRow, Record};
use std::path::PathBuf;
use std::time::Instant;

/// Sub-stream tags of the run seed (`Philox::derive`).
const INIT_TAG: u32 = 0x1A17_0000;
const REPLAY_TAG: u32 = 0x4E91_0000;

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

/// Build the backend the config asks for (`backend::select`): `auto` takes wgpu when an adapter
/// exists and falls back to the fused CPU backend with one line saying why. Returns the backend
/// and that start-up line.
pub fn make_backend(
    cfg: &BackendConfig,
    choice: BackendChoice,
) -> anyhow::Result<(Box<dyn Backend>, String)> {
    crate::backend::select::create_quiet(cfg, choice)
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

/// Run U updates, each on a fresh minibatch; returns the mean loss, or the first failure.
fn run_updates(
    learner: &mut dyn Learner,
    replay: &mut ReplayBuffer,
    batch: &mut Batch,
    u: usize,
) -> Result<Option<UpdateStats>, UpdateError> {
    let mut sum = UpdateStats::default();
    for _ in 0..u {
        replay.sample(learner.batch_size(), batch);
        let s = learner.update(batch)?;
        sum.loss += s.loss;
        sum.grad_norm += s.grad_norm;
        sum.q_mean += s.q_mean;
    }
    Ok((u > 0).then(|| UpdateStats {
        loss: sum.loss / u as f32,
        grad_norm: sum.grad_norm / u as f32,
        q_mean: sum.q_mean / u as f32,
    }))
}

/// Train with a validated config; writes `runs/<name>/`. A non-finite loss ends the run with
/// [`RunFailure`] after saving the metrics (the checkpoint stays the last good one); a signal
/// ends it with [`Interrupted`] after saving everything `--resume` needs.
pub fn train(cfg: &TrainConfig, opts: &RunOptions) -> anyhow::Result<Summary> {
    cfg.validate(&opts.config_path)?;
    let name = opts.name.clone().unwrap_or_else(|| default_run_name(cfg));
    let dir = opts.out.join(&name);
    if dir.exists() && !opts.force {
        return Err(RunDirError::Exists(dir.display().to_string()).into());
    }
    run(cfg, &dir, opts.progress, Start::Fresh { force: opts.force })
}

/// The config of the run in `dir`, if it can be resumed: the folder exists, the run did not
/// complete, and it has a `resume.bin` (bad input otherwise).
pub fn resumable_config(dir: &std::path::Path) -> anyhow::Result<TrainConfig> {
    let d = dir.display();
    if !dir.is_dir() {
        anyhow::bail!("cannot resume {d}: no such run folder");
    }
    if let Ok(text) = std::fs::read_to_string(dir.join("summary.json")) {
        if let Ok(s) = serde_json::from_str::<Summary>(&text) {
            if s.status == "completed" {
                anyhow::bail!(
                    "cannot resume {d}: the run completed ({} env steps)",
                    s.env_steps
                );
            }
        }
    }
    let path = dir.join("config.toml");
    let cfg = TrainConfig::load(&path)?;
    cfg.validate(&path.display().to_string())?;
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
    run(cfg, dir, progress, Start::Resume)
}

/// How [`run`] begins.
enum Start {
    Fresh { force: bool },
    Resume,
}

fn run(
    cfg: &TrainConfig,
    dir: &std::path::Path,
    progress: Progress,
    start_how: Start,
) -> anyhow::Result<Summary> {
    let start = Instant::now();
    let env = cfg.env_id();
    let lp = cfg.loop_params();
    let policy = policy_of(cfg)?;
    let bcfg = BackendConfig {
        env,
        env_options: cfg.env_options(),
        num_envs: cfg.num_envs,
        seed: cfg.seed,
        policy: policy.clone(),
        gamma: lp.gamma,
    };
    // The backend first: a missing adapter is bad input and must leave nothing behind. A resume
    // state comes from the CPU backend (the only one that saves it), so `auto` resumes there.
    let choice = match (&start_how, cfg.backend) {
        (Start::Resume, BackendChoice::Auto) => BackendChoice::Cpu,
        (_, c) => c,
    };
    let (mut backend, line) = make_backend(&bcfg, choice)?;
    let root = Philox::new(cfg.seed);
    let mut learner = build_learner(cfg, &root.derive(INIT_TAG))?;
    let action_dim = env.action_space().as_box().map_or(0, |b| b.dim);
    let mut replay = ReplayBuffer::new(
        lp.buffer_size,
        env.obs_dim(),
        action_dim,
        root.derive(REPLAY_TAG),
    );
    let config_text = cfg.to_toml()?;
    let mut rec = Record::new(dir.to_path_buf());
    let mut st = resume::LoopState {
        last_eval: f64::NAN,
        last_loss: f64::NAN,
        ..Default::default()
    };
    let resumed = matches!(start_how, Start::Resume);
    match start_how {
        Start::Fresh { force } => {
            prepare_run_dir(dir, force)?;
            write_atomic(&dir.join("config.toml"), config_text.as_bytes())?;
        }
        Start::Resume => resume::load(
            dir,
            resume::Parts {
                config: &config_text,
                state: &mut st,
                record: &mut rec,
                learner: learner.as_mut(),
                replay: &mut replay,
                backend: backend.as_mut(),
            },
        )?,
    }
    let resumable = backend.can_save_state();
    if progress != Progress::Quiet {
        println!(
            "vec-train: {} + {} on {}, {line}, {} instances, seed {}, run folder {}{}",
            learner.algorithm(),
            cfg.strategy.name(),
            env,
            cfg.num_envs,
            cfg.seed,
            dir.display(),
            if resumed {
                format!(", resumed at env step {}", st.env_steps)
            } else if !resumable {
                " (not resumable: only the CPU backend saves its state)".into()
            } else {
                String::new()
            }
        );
    }
    backend.set_weights(&learner.acting_weights()?)?;
    let mut batch = Batch::default();
    let evaluator = Evaluator::new(env, cfg.env_options(), cfg.eval_episodes, cfg.seed);

    let k = lp.rollout_steps;
    let rows = k * cfg.num_envs;
    let u_per = cfg.updates_for(rows);
    // A metrics row every `metric_every` iterations (about 1000 rows a run) and at every
    // evaluation: counted in iterations, not seconds, so the same run writes the same rows.
    let metric_every = (cfg.total_steps.div_ceil(rows as u64) / 1000).max(1);
    let threshold = env.reward_threshold();
    let mut reporter = Reporter::new(progress, cfg.total_steps);
    let mut failure: Option<String> = None;
    let mut interrupted: Option<i32> = None;
    // Wall time of the last resume state written (the first evaluation always writes one).
    let mut last_state: Option<f64> = None;
    let wall_before = st.wall;
    let wall_now = || wall_before + start.elapsed().as_secs_f64();

    let do_eval = |learner: &dyn Learner,
                   rec: &mut Record,
                   st: &mut resume::LoopState|
     -> anyhow::Result<()> {
        let w = learner.acting_weights()?;
        let e = evaluator.evaluate(&policy, &w, rec.results.len() as u32)?;
        let wall = wall_now();
        let mean = e.mean;
        if st.first_solved.is_none() && mean >= threshold {
            st.first_solved = Some((st.env_steps, wall));
        }
        st.best = Some(st.best.map_or(mean, |b: f64| b.max(mean)));
        st.last_eval = mean;
        rec.eval(st.env_steps, wall, learner.updates(), e);
        Ok(())
    };
    // The checkpoint always holds parameters that passed a finite loss: the last good ones.
    // The resume state (`with_state`) is written beside it, for the same moment of the run.
    let save = |learner: &mut dyn Learner,
                rec: &mut Record,
                st: &mut resume::LoopState,
                replay: &mut ReplayBuffer,
                backend: &mut dyn Backend,
                with_state: bool|
     -> anyhow::Result<()> {
        learner.save_checkpoint(&rec.dir.join("checkpoint.safetensors"))?;
        rec.flush()?;
        if with_state && backend.can_save_state() {
            st.wall = wall_now();
            let dir = rec.dir.clone();
            resume::save(
                &dir,
                resume::Parts {
                    config: &config_text,
                    state: st,
                    record: rec,
                    learner,
                    replay,
                    backend,
                },
            )?;
        }
        Ok(())
    };

    while st.env_steps < cfg.total_steps {
        // Updates decided last iteration run now, beside this collect (or after it, unpipelined).
        let u = st.pending_updates;
        learner.set_progress(st.env_steps as f64 / cfg.total_steps as f64);
        let (collected, upd) = if cfg.pipeline && u > 0 {
            let learner_ref: &mut dyn Learner = learner.as_mut();
            let (replay_ref, batch_ref) = (&mut replay, &mut batch);
            std::thread::scope(|s| {
                let h = s.spawn(move || run_updates(learner_ref, replay_ref, batch_ref, u));
                let c = backend.collect(k);
                let upd = h.join().unwrap_or_else(|_| {
                    Err(UpdateError::Candle(candle_core::Error::Msg(
                        "the learner thread panicked".into(),
                    )))
                });
                (c, upd)
            })
        } else {
            let upd = run_updates(learner.as_mut(), &mut replay, &mut batch, u);
            (backend.collect(k), upd)
        };
        match upd {
            Ok(Some(s)) => st.last_loss = s.loss as f64,
            Ok(None) => {}
            Err(UpdateError::NonFinite { step, value }) => {
                failure = Some(format!(
                    "the loss became {value} at gradient update {step} (env step {}); \
                     training stopped, the metrics and the last good checkpoint are kept",
                    st.env_steps
                ));
                break;
            }
            Err(e) => return Err(e.into()),
        }
        let r = collected?;
        replay.insert(r);
        st.env_steps += rows as u64;
        st.steps_since_eval += rows as u64;
        for row in 0..r.rows() {
            if r.done(row) {
                st.episodes += 1;
                st.eps_since_eval += 1;
                st.recent.push(r.episode_return[row]);
            }
        }
        st.pending_updates = if replay.len() >= lp.learning_starts {
            u_per
        } else {
            0
        };
        if u > 0 {
            // Finite losses can still leave weights the backends refuse (e.g. an overflow to
            // infinity): a failed run, not bad input.
            if let Err(e) = backend.set_weights(&learner.acting_weights()?) {
                failure = Some(format!(
                    "the weights after gradient update {} cannot act: {e:#}; training stopped, \
                     the metrics and the last good checkpoint are kept",
                    learner.updates()
                ));
                break;
            }
        }

        let due = (cfg.eval_every_episodes > 0 && st.eps_since_eval >= cfg.eval_every_episodes)
            || (cfg.eval_every_steps > 0 && st.steps_since_eval >= cfg.eval_every_steps);
        let evaluated = due && learner.updates() > 0;
        if evaluated {
            do_eval(learner.as_ref(), &mut rec, &mut st)?;
            st.eps_since_eval = 0;
            st.steps_since_eval = 0;
        }
        let wall = wall_now();
        let sps = st.env_steps as f64 / wall.max(1e-9);
        let (mean_eps, mean_dr) = backend.exploration_stats()?;
        let iteration = st.env_steps / rows as u64;
        if evaluated || iteration.is_multiple_of(metric_every) {
            rec.metric(&MetricRow {
                env_steps: st.env_steps,
                episodes: st.episodes,
                wall,
                steps_per_s: sps,
                updates: learner.updates(),
                train_return: st.recent.mean(),
                eval_return: st.last_eval,
                mean_eps,
                mean_dr,
                loss: st.last_loss,
            });
        }
        interrupted = interrupt::requested();
        if evaluated || interrupted.is_some() {
            let with_state = interrupted.is_some()
                || last_state.is_none_or(|t| wall_now() - t >= resume::STATE_EVERY_S);
            save(
                learner.as_mut(),
                &mut rec,
                &mut st,
                &mut replay,
                backend.as_mut(),
                with_state,
            )?;
            if with_state {
                last_state = Some(wall_now());
            }
        }
        let status = format!(
            "ep {} eval {} ε {mean_eps:.3} upd {}",
            st.episodes,
            if st.last_eval.is_finite() {
                format!("{:.1}", st.last_eval)
            } else {
                "–".into()
            },
            learner.updates()
        );
        reporter.update(
            st.env_steps.min(cfg.total_steps),
            sps,
            wall,
            &status,
            evaluated,
        );
        if interrupted.is_some() {
            break;
        }
    }
    reporter.finish();

    // The final evaluation scores the parameters training ended with (unless the last
    // iteration just evaluated them, or training failed or was interrupted).
    let last_eval_steps = rec.results.last().map(|(s, _, _)| *s);
    let finished = failure.is_none() && interrupted.is_none();
    if finished && last_eval_steps != Some(st.env_steps) && learner.updates() > 0 {
        do_eval(learner.as_ref(), &mut rec, &mut st)?;
        learner.save_checkpoint(&rec.dir.join("checkpoint.safetensors"))?;
    }
    let wall = wall_now();
    rec.flush()?;
    if finished {
        // A completed run has nothing to resume; the state file would only take disk space.
        let _ = std::fs::remove_file(dir.join(resume::STATE_FILE));
    }
    let last = rec.results.last().map(|(_, _, e)| e);
    let summary = Summary {
        status: match (&failure, interrupted) {
            (Some(f), _) => format!("failed: {f}"),
            (None, Some(_)) => "interrupted".into(),
            (None, None) => "completed".into(),
        },
        algorithm: learner.algorithm().to_string(),
        env: env.to_string(),
        strategy: cfg.strategy.name().into(),
        seed: cfg.seed,
        num_envs: cfg.num_envs,
        env_steps: st.env_steps,
        gradient_updates: learner.updates(),
        episodes: st.episodes,
        wall_seconds: wall,
        evaluations: rec.results.len(),
        eval_cadence: eval_cadence(cfg),
        final_eval_mean: last.map(|e| e.mean),
        final_eval_std: last.map(|e| e.std),
        best_eval_mean: st.best,
        converged_eval_mean: rec.converged(cfg.converged_evals),
        solved_threshold: threshold,
        first_solved_env_steps: st.first_solved.map(|(s, _)| s),
        first_solved_wall_seconds: st.first_solved.map(|(_, w)| w),
        backend: backend.name().into(),
        adapter: backend.adapter(),
        run_dir: dir.display().to_string(),
    };
    write_atomic(
        &dir.join("summary.json"),
        serde_json::to_string_pretty(&summary)?.as_bytes(),
    )?;
    if let Some(f) = failure {
        return Err(RunFailure(format!("{f} (run folder {})", dir.display())).into());
    }
    if let Some(signal) = interrupted {
        return Err(Interrupted {
            signal,
            env_steps: st.env_steps,
            dir: dir.display().to_string(),
            continue_with: resumable.then(|| format!("vec-train --resume {}", dir.display())),
        }
        .into());
    }
    Ok(summary)
}

fn eval_cadence(cfg: &TrainConfig) -> String {
    let mut parts = Vec::new();
    if cfg.eval_every_episodes > 0 {
        parts.push(format!(
            "every {} completed training episodes",
            cfg.eval_every_episodes
        ));
    }
    if cfg.eval_every_steps > 0 {
        parts.push(format!("every {} env steps", cfg.eval_every_steps));
    }
    if parts.is_empty() {
        parts.push("at the end only".into());
    }
    format!(
        "{} greedy episodes {}",
        cfg.eval_episodes,
        parts.join(" or ")
    )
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
}
