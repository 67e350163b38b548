//! `vec-train eval --checkpoint PATH [--episodes 100] [--json]`: score a saved policy greedily
//! on fresh instances. The network shape and env come from the run's `config.toml` beside the
//! checkpoint, or from `--config`.

use crate::backend::Policy;
use crate::config::TrainConfig;
use crate::eval::{load_checkpoint, Evaluator};
use crate::train::policy_of;
use crate::train::run_dir::CHECKPOINT_FILE;
use std::path::PathBuf;

#[derive(clap::Args, Debug, Clone)]
pub struct EvalArgs {
    /// Checkpoint to score: a run folder (`runs/<name>`) or its `checkpoint.safetensors`.
    #[arg(long)]
    pub checkpoint: PathBuf,
    /// Config describing the env and network (default: config.toml beside the checkpoint).
    #[arg(long)]
    pub config: Option<PathBuf>,
    /// Greedy episodes to play.
    #[arg(long, default_value_t = 100)]
    pub episodes: usize,
    /// Seed of the evaluation instances (default: the config's seed).
    #[arg(long)]
    pub seed: Option<u64>,
    /// Print the result as JSON.
    #[arg(long)]
    pub json: bool,
}

/// The checkpoint file a `--checkpoint` names: the file itself, or a run folder's
/// `checkpoint.safetensors` (a run folder is what `train` prints and what a user has at hand).
fn resolve_checkpoint(path: &std::path::Path) -> anyhow::Result<PathBuf> {
    if path.is_dir() {
        let file = path.join(CHECKPOINT_FILE);
        if !file.is_file() {
            // A run that failed before its first checkpoint says why in its summary.
            let status = crate::train::run_dir::read_summary(path)
                .map(|s| s.status)
                .filter(|s| s != "completed");
            match status {
                Some(s) => anyhow::bail!(
                    "`{}` has no {CHECKPOINT_FILE}: the run stopped before its first one \
                     (summary.json: {s})",
                    path.display()
                ),
                None => anyhow::bail!(
                    "`{}` is a folder with no {CHECKPOINT_FILE} in it (a run writes \
                     `runs/<name>/{CHECKPOINT_FILE}`; pass the run folder or that file)",
                    path.display()
                ),
            }
        }
        return Ok(file);
    }
    anyhow::ensure!(
        path.is_file(),
        "checkpoint `{}` does not exist (a run writes `runs/<name>/{CHECKPOINT_FILE}`; pass the \
         run folder or that file)",
        path.display()
    );
    Ok(path.to_path_buf())
}

/// The config of a checkpoint (`config` or the `config.toml` beside it), its policy and the
/// flat weights the backends take (DQN's `q` or `target`; DDPG's `actor` ++ `critic` or their
/// targets, as `acting_network` says, with `eval_polyak_tau` the average actor: what the run's
/// own evaluations scored).
pub fn load_policy(
    checkpoint: &std::path::Path,
    config: Option<&std::path::Path>,
) -> anyhow::Result<(TrainConfig, Policy, Vec<f32>)> {
    let resolved = resolve_checkpoint(checkpoint)?;
    let checkpoint = resolved.as_path();
    let cfg_path = match config {
        Some(p) => p.to_path_buf(),
        None => {
            let p = checkpoint
                .parent()
                .map(|d| d.join("config.toml"))
                .unwrap_or_else(|| PathBuf::from("config.toml"));
            anyhow::ensure!(
                p.exists(),
                "no config.toml beside `{}`; pass --config with the run's config",
                checkpoint.display()
            );
            p
        }
    };
    let cfg = TrainConfig::load(&cfg_path)?;
    cfg.validate(&cfg_path.display().to_string())?;
    let policy = policy_of(&cfg)?;
    let weights = match &policy {
        Policy::Mlp { shape, .. } => load_checkpoint(
            checkpoint,
            shape,
            cfg.dqn().acting_network.checkpoint_prefix(),
        )?,
        Policy::ActorCritic(ac) => {
            let (actor, critic) = cfg.ddpg().eval_checkpoint_prefixes();
            let mut w = load_checkpoint(checkpoint, &ac.actor, actor)?;
            w.extend(load_checkpoint(checkpoint, &ac.critic, critic)?);
            w
        }
        Policy::Random => anyhow::bail!("a config without networks has no checkpoint to score"),
    };
    Ok((cfg, policy, weights))
}

pub fn run(args: EvalArgs) -> anyhow::Result<i32> {
    anyhow::ensure!(
        (1..=crate::eval::MAX_EVAL_EPISODES).contains(&args.episodes),
        "--episodes {} is outside 1..={} (they are played at once, one instance each)",
        args.episodes,
        crate::eval::MAX_EVAL_EPISODES
    );
    let (cfg, policy, weights) = load_policy(&args.checkpoint, args.config.as_deref())?;
    let env = cfg.env_id();
    let need = env.instances_bytes(args.episodes as u64);
    crate::memory::ensure_fits(need, || {
        (
            format!(
                "{} greedy episodes (one {env} instance each)",
                args.episodes
            ),
            "lower --episodes".into(),
        )
    })?;
    let seed = args.seed.unwrap_or(cfg.seed);
    let ev = Evaluator::new(env, cfg.env_options(), args.episodes, seed);
    // Round u32::MAX: a stream no training-time evaluation (rounds 0, 1, …) uses.
    let r = ev.evaluate(&policy, &weights, u32::MAX)?;
    if args.json {
        let v = serde_json::json!({
            "checkpoint": args.checkpoint.display().to_string(),
            "env": env.as_str(),
            "algorithm": cfg.algorithm().name(),
            "episodes": r.episodes,
            "seed": seed,
            "mean": r.mean,
            "std": r.std,
            "min": r.min,
            "max": r.max,
            "mean_length": r.mean_length,
            "solved_threshold": env.reward_threshold(),
            "returns": r.returns,
        });
        crate::say!("{}", serde_json::to_string_pretty(&v)?);
    } else {
        crate::say!(
            "{}: {} greedy episodes on {env}: mean {:.2} ± {:.2} (min {:.2}, max {:.2}, mean length {:.1})",
            args.checkpoint.display(),
            r.episodes,
            r.mean,
            r.std,
            r.min,
            r.max,
            r.mean_length
        );
    }
    Ok(0)
}
