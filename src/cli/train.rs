//! `vec-train train` (and the bare `vec-train [FLAGS]`): DQN or DDPG (the config's `algorithm`)
//! with the chosen exploration strategy on N instances; flags override the config.

use crate::backend::BackendChoice;
use crate::config::{default_config_path, Overrides, TrainConfig};
use crate::train::{train, Progress, RunOptions};
use std::path::PathBuf;

#[derive(clap::Args, Debug, Clone, Default)]
pub struct TrainArgs {
    /// TOML config (default: configs/default.toml, RB-DQN on Acrobot-v1; configs/lunar-rb-ddpg.toml
    /// trains RB-DDPG on LunarLanderContinuous-v3).
    #[arg(long)]
    pub config: Option<PathBuf>,
    /// Number of parallel environment instances (overrides the config).
    #[arg(long)]
    pub envs: Option<usize>,
    /// Run seed (overrides the config).
    #[arg(long)]
    pub seed: Option<u64>,
    /// Env steps of all instances together (overrides the config).
    #[arg(long)]
    pub total_steps: Option<u64>,
    /// epsilon-greedy | softmax | rbe-softmax | vdbe-softmax (DQN only) (the paper's parameters
    /// unless the config already names this strategy).
    #[arg(long)]
    pub strategy: Option<String>,
    /// auto | wgpu | cpu.
    #[arg(long)]
    pub backend: Option<BackendChoice>,
    /// Parent folder of the run folder (default: runs).
    #[arg(long)]
    pub out: Option<PathBuf>,
    /// Run folder name (default: <strategy>-<env>-s<seed>-<UTC time>).
    #[arg(long)]
    pub name: Option<String>,
    /// Overwrite an existing run folder.
    #[arg(long)]
    pub force: bool,
    /// Log lines instead of a progress bar even on a terminal.
    #[arg(long)]
    pub log: bool,
    /// Only the final line.
    #[arg(long, conflicts_with = "log")]
    pub quiet: bool,
    /// Continue the run in this folder from its last checkpoint (or where a signal stopped it),
    /// with the config it was started with (docs/design.md §S).
    #[arg(long, value_name = "RUN_DIR",
          conflicts_with_all = ["config", "envs", "seed", "total_steps", "strategy", "backend", "out", "name", "force"])]
    pub resume: Option<PathBuf>,
}

/// Load, override and validate the config (nothing is written on error).
pub fn resolve(args: &TrainArgs) -> anyhow::Result<(TrainConfig, String)> {
    let path = args.config.clone().unwrap_or_else(default_config_path);
    let p = path.display().to_string();
    let mut cfg = TrainConfig::load_user(&path)?;
    cfg.apply(
        &Overrides {
            envs: args.envs,
            seed: args.seed,
            total_steps: args.total_steps,
            strategy: args.strategy.clone(),
            backend: args.backend,
        },
        &p,
    )?;
    cfg.validate(&p)?;
    Ok((cfg, p))
}

pub fn run(args: TrainArgs) -> anyhow::Result<i32> {
    let progress = if args.quiet {
        Progress::Quiet
    } else if args.log {
        Progress::Log
    } else {
        Progress::Auto
    };
    let s = if let Some(dir) = &args.resume {
        let cfg = crate::train::resumable_config(dir)?;
        crate::train::set_learner_threads(cfg.learner_threads);
        install_signal_handlers()?;
        crate::train::resume(dir, &cfg, progress)?
    } else {
        let (cfg, path) = resolve(&args)?;
        crate::train::set_learner_threads(cfg.learner_threads);
        let opts = RunOptions {
            out: args.out.clone().unwrap_or_else(|| PathBuf::from("runs")),
            name: args.name.clone(),
            force: args.force,
            progress,
            config_path: path,
        };
        install_signal_handlers()?;
        train(&cfg, &opts)?
    };
    let fmt = |v: Option<f64>| v.map_or("–".to_string(), |x| format!("{x:.1}"));
    crate::say!(
        "done: {} {}, {} env steps, {} updates, {:.1} s; final eval {} ± {}, best {}, first ≥ {} at {} s / {} steps → {}",
        s.algorithm,
        s.env,
        s.env_steps,
        s.gradient_updates,
        s.wall_seconds,
        fmt(s.final_eval_mean),
        fmt(s.final_eval_std),
        fmt(s.best_eval_mean),
        s.solved_threshold,
        fmt(s.first_solved_wall_seconds),
        s.first_solved_env_steps.map_or("–".into(), |x| x.to_string()),
        s.run_dir
    );
    Ok(0)
}

/// SIGINT / SIGTERM stop a run cleanly (`train::interrupt`); installed after the thread count is
/// set, before training starts.
pub fn install_signal_handlers() -> anyhow::Result<()> {
    crate::train::interrupt::install()
        .map_err(|e| anyhow::anyhow!("cannot install the SIGINT/SIGTERM handlers: {e}"))
}
