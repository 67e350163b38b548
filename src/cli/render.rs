//! `vec-train render`: a GIF of a few episodes of a checkpoint's greedy policy, or of
//! `--policy random|heuristic`, drawn as Gymnasium draws the env (`crate::render`).

use crate::backend::Policy;
use crate::envs::{EnvId, EnvOptions};
use crate::render::{render_gif, Actor, RenderOptions};
use std::path::PathBuf;

#[derive(clap::Args, Debug, Clone)]
pub struct RenderArgs {
    /// A checkpoint whose greedy policy plays: a run folder (`runs/<name>`) or its
    /// `checkpoint.safetensors`; its env and network come from the `config.toml` beside it, or
    /// `--config`.
    #[arg(long, conflicts_with = "policy")]
    pub checkpoint: Option<PathBuf>,
    /// Config of the checkpoint's run (default: config.toml beside the checkpoint).
    #[arg(long, requires = "checkpoint")]
    pub config: Option<PathBuf>,
    /// Without a checkpoint: `random` (uniform random actions) or `heuristic` (Gymnasium's
    /// lander controller; landers only).
    #[arg(long)]
    pub policy: Option<String>,
    /// Env id (required with --policy; with --checkpoint it must be the run's env if given).
    #[arg(long)]
    pub env: Option<String>,
    /// Episodes to play.
    #[arg(long, default_value_t = 1)]
    pub episodes: usize,
    /// Seed of the env (and of the random policy).
    #[arg(long, default_value_t = 0)]
    pub seed: u64,
    /// Draw every K-th step (the GIF's frame delay grows with it, so it still plays in real time).
    #[arg(long, default_value_t = 2)]
    pub every: usize,
    /// Stop each episode after this many steps (default: the env's time limit).
    #[arg(long)]
    pub max_steps: Option<u32>,
    /// The GIF to write (default: render-<env>.gif). An existing file is kept unless --force.
    #[arg(long)]
    pub out: Option<PathBuf>,
    /// Overwrite an existing output file.
    #[arg(long)]
    pub force: bool,
}

pub fn run(args: RenderArgs) -> anyhow::Result<i32> {
    // clap drops `requires` when --policy, which conflicts with --checkpoint, is given.
    anyhow::ensure!(
        args.config.is_none() || args.checkpoint.is_some(),
        "--config is the config of a --checkpoint's run; --policy {} takes none",
        args.policy.as_deref().unwrap_or("")
    );
    let asked_env = args.env.as_deref().map(EnvId::parse).transpose()?;
    let (env, env_options, policy, weights) = match (&args.checkpoint, &args.policy) {
        (Some(ck), _) => {
            let (cfg, policy, weights) = crate::cli::eval::load_policy(ck, args.config.as_deref())?;
            let env = cfg.env_id();
            if let Some(a) = asked_env {
                anyhow::ensure!(
                    a == env,
                    "checkpoint `{}` holds a policy for {env}; it cannot render {a}",
                    ck.display()
                );
            }
            (env, cfg.env_options(), policy, weights)
        }
        (None, Some(p)) => {
            let env = asked_env.ok_or_else(|| {
                anyhow::anyhow!("--policy {p} needs --env (e.g. --env Acrobot-v1)")
            })?;
            match p.as_str() {
                "random" | "heuristic" => {}
                other => anyhow::bail!(
                    "unknown --policy `{other}` (expected random or heuristic; or pass --checkpoint)"
                ),
            }
            if p == "heuristic" {
                anyhow::ensure!(
                    env != EnvId::Acrobot,
                    "--policy heuristic is Gymnasium's lander controller; {env} has none"
                );
            }
            (env, EnvOptions::default(), Policy::Random, Vec::new())
        }
        (None, None) => {
            anyhow::bail!(
                "render needs --checkpoint RUN (a run folder) or --policy random|heuristic"
            )
        }
    };
    let out = args
        .out
        .clone()
        .unwrap_or_else(|| PathBuf::from(format!("render-{}.gif", env.as_str())));
    // What is written is a GIF, under the name given, into a folder that exists.
    anyhow::ensure!(
        !out.is_dir(),
        "--out `{}` is a folder; name the GIF to write (e.g. `{}`)",
        out.display(),
        out.join(format!("render-{}.gif", env.as_str())).display()
    );
    anyhow::ensure!(
        out.extension()
            .is_some_and(|e| e.eq_ignore_ascii_case("gif")),
        "--out `{}`: render writes a GIF, so the file must end in .gif",
        out.display()
    );
    if let Some(parent) = out.parent().filter(|p| !p.as_os_str().is_empty()) {
        anyhow::ensure!(
            parent.is_dir(),
            "--out `{}`: folder `{}` does not exist",
            out.display(),
            parent.display()
        );
    }
    anyhow::ensure!(
        args.force || !out.exists(),
        "`{}` exists; pass --force to overwrite it, or --out another file",
        out.display()
    );
    anyhow::ensure!(
        args.max_steps != Some(0),
        "--max-steps must be at least 1 (got 0)"
    );
    let limit = env_options.time_limit(env);
    if let Some(m) = args.max_steps.filter(|&m| m > limit) {
        anyhow::bail!(
            "--max-steps {m} is past {env}'s time limit of {limit} steps, where every episode \
             ends; give at most {limit}"
        );
    }
    let mut actor = if args.policy.as_deref() == Some("heuristic") {
        Actor::Heuristic
    } else {
        Actor::from_policy(env, &policy, &weights, args.seed)?
    };
    let opts = RenderOptions {
        env,
        env_options,
        episodes: args.episodes,
        seed: args.seed,
        every: args.every,
        max_steps: args.max_steps,
    };
    // Drawn into a temporary file and renamed, so a failure or a signal leaves no half-written
    // GIF.
    super::train::install_signal_handlers()?;
    let tmp = out.with_extension("gif.tmp");
    // A second signal exits at once (`interrupt`), and removes the temporary GIF as it goes.
    crate::train::interrupt::remove_on_forced_exit(&tmp);
    let summary = match render_gif(&tmp, &opts, &mut actor) {
        Ok(s) => s,
        Err(e) => {
            let _ = std::fs::remove_file(&tmp);
            crate::train::interrupt::keep_on_forced_exit();
            return Err(e);
        }
    };
    let renamed = std::fs::rename(&tmp, &out);
    crate::train::interrupt::keep_on_forced_exit();
    renamed.map_err(|e| anyhow::anyhow!("cannot write `{}`: {e}", out.display()))?;
    let returns: Vec<String> = summary.returns.iter().map(|r| format!("{r:.1}")).collect();
    crate::say!(
        "wrote {} ({} frames): {} episode(s) of {env}, returns [{}], lengths {:?}",
        out.display(),
        summary.frames,
        summary.returns.len(),
        returns.join(", "),
        summary.lengths
    );
    Ok(0)
}
