//! `vec-train heuristic --env ID --episodes N [--seed S] [--json]`: Gymnasium's LunarLander
//! heuristic controller (envs.md §B.12) on the batched env, one episode per instance.

use crate::envs::lunar_lander::{heuristic, LunarLanderVec, LunarOptions};
use crate::envs::{Actions, EnvId, VecEnv};

#[derive(clap::Args, Debug, Clone)]
pub struct HeuristicArgs {
    /// LunarLander-v3 or LunarLanderContinuous-v3.
    #[arg(long)]
    pub env: String,
    /// Episodes to run (one per instance, all in parallel).
    #[arg(long, default_value_t = 1000)]
    pub episodes: usize,
    /// Run seed (Philox key).
    #[arg(long, default_value_t = 0)]
    pub seed: u64,
    /// Velocity iterations of the solver (Gymnasium: 180).
    #[arg(long, default_value_t = 180)]
    pub velocity_iterations: u32,
    /// Position iterations of the solver (Gymnasium: 60).
    #[arg(long, default_value_t = 60)]
    pub position_iterations: u32,
    /// cpu (the default), or wgpu: the WGSL lander (shaders/lunar_lander/) with the heuristic
    /// in the kernel.
    #[arg(long, default_value = "cpu")]
    pub backend: String,
    /// Print one JSON object instead of text.
    #[arg(long)]
    pub json: bool,
}

/// Statistics of a batch of heuristic episodes.
#[derive(Debug, Clone, serde::Serialize)]
pub struct HeuristicStats {
    pub env: String,
    pub episodes: usize,
    pub return_mean: f64,
    pub return_std: f64,
    pub landed_fraction: f64,
    pub crashed_fraction: f64,
    pub truncated_fraction: f64,
    pub length_mean: f64,
}

/// Run `episodes` heuristic episodes (the first episode of each of `episodes` instances).
/// The first episode of every instance, as the steps report them.
struct Tally {
    finished: Vec<bool>,
    returns: Vec<f64>,
    lengths: Vec<f64>,
    landed: usize,
    crashed: usize,
    truncated: usize,
}

impl Tally {
    fn new(episodes: usize) -> Self {
        Tally {
            finished: vec![false; episodes],
            returns: Vec::new(),
            lengths: Vec::new(),
            landed: 0,
            crashed: 0,
            truncated: 0,
        }
    }

    fn complete(&self) -> bool {
        self.returns.len() == self.finished.len()
    }

    /// Instance i's step: done flags, and the episode's return and length where done. A
    /// terminal reward of +100 is a landing (§B.10).
    fn add(
        &mut self,
        i: usize,
        terminated: bool,
        truncated: bool,
        reward: f32,
        ret: f32,
        len: u32,
    ) {
        if !(terminated || truncated) || self.finished[i] {
            return;
        }
        self.finished[i] = true;
        self.returns.push(ret as f64);
        self.lengths.push(len as f64);
        if truncated {
            self.truncated += 1;
        } else if reward == 100.0 {
            self.landed += 1;
        } else {
            self.crashed += 1;
        }
    }

    fn stats(&self, id: EnvId) -> HeuristicStats {
        let episodes = self.finished.len();
        let n = episodes as f64;
        let mean = self.returns.iter().sum::<f64>() / n;
        let var = if episodes > 1 {
            self.returns
                .iter()
                .map(|r| (r - mean) * (r - mean))
                .sum::<f64>()
                / (n - 1.0)
        } else {
            0.0
        };
        HeuristicStats {
            env: id.as_str().to_string(),
            episodes,
            return_mean: mean,
            return_std: var.sqrt(),
            landed_fraction: self.landed as f64 / n,
            crashed_fraction: self.crashed as f64 / n,
            truncated_fraction: self.truncated as f64 / n,
            length_mean: self.lengths.iter().sum::<f64>() / n,
        }
    }
}

fn is_continuous(id: EnvId) -> anyhow::Result<bool> {
    match id {
        EnvId::LunarLander => Ok(false),
        EnvId::LunarLanderContinuous => Ok(true),
        other => anyhow::bail!(
            "the heuristic controller is for LunarLander-v3 and LunarLanderContinuous-v3, not {other}"
        ),
    }
}

/// At least one episode, and no more instances than fit in memory (one per episode).
fn check_episodes(id: EnvId, episodes: usize) -> anyhow::Result<()> {
    if episodes == 0 {
        anyhow::bail!("--episodes must be at least 1");
    }
    let need = id.instances_bytes(episodes as u64);
    crate::memory::ensure_fits(need, || {
        (
            format!("{episodes} heuristic episodes (one {id} instance each, all at once)"),
            "lower --episodes".into(),
        )
    })
}

pub fn run_heuristic(
    id: EnvId,
    episodes: usize,
    seed: u64,
    options: LunarOptions,
) -> anyhow::Result<HeuristicStats> {
    let continuous = is_continuous(id)?;
    check_episodes(id, episodes)?;
    let mut env = LunarLanderVec::new(continuous, episodes, seed, options)?;
    let mut obs = env.reset().to_vec();
    let mut tally = Tally::new(episodes);
    let mut dact = vec![0u32; episodes];
    let mut cact = vec![0f32; 2 * episodes];
    while !tally.complete() {
        let out = if continuous {
            for i in 0..episodes {
                let a = heuristic::continuous(&obs[i * 8..i * 8 + 8]);
                cact[2 * i..2 * i + 2].copy_from_slice(&a);
            }
            env.step(Actions::Continuous(&cact))?
        } else {
            for i in 0..episodes {
                dact[i] = heuristic::discrete(&obs[i * 8..i * 8 + 8]);
            }
            env.step(Actions::Discrete(&dact))?
        };
        for i in 0..episodes {
            tally.add(
                i,
                out.terminated[i] != 0,
                out.truncated[i] != 0,
                out.reward[i],
                out.episode_return[i],
                out.episode_length[i],
            );
        }
        obs.copy_from_slice(&out.obs);
    }
    Ok(tally.stats(id))
}

/// The same on the WGSL lander: the heuristic runs in the kernel, the host reads rollouts.
pub fn run_heuristic_wgpu(
    id: EnvId,
    episodes: usize,
    seed: u64,
    options: LunarOptions,
) -> anyhow::Result<HeuristicStats> {
    use crate::backend::wgpu::device::GpuContext;
    use crate::backend::wgpu::lunar::{LunarActions, WgpuLunar};
    use crate::backend::{Backend, BackendConfig, Policy};
    is_continuous(id)?;
    check_episodes(id, episodes)?;
    let ctx = GpuContext::shared().map_err(|e| anyhow::anyhow!("--backend wgpu: {e}"))?;
    eprintln!("backend: wgpu, adapter {}", ctx.describe());
    let config = BackendConfig {
        env: id,
        env_options: crate::envs::EnvOptions {
            lunar: options,
            ..crate::envs::EnvOptions::default()
        },
        num_envs: episodes,
        seed,
        policy: Policy::Random,
        gamma: 0.99,
    };
    let mut gpu = WgpuLunar::new(ctx, &config, LunarActions::Heuristic)?;
    let mut tally = Tally::new(episodes);
    while !tally.complete() {
        let r = gpu.collect(100)?;
        for row in 0..r.rows() {
            tally.add(
                row % episodes,
                r.terminated[row] != 0,
                r.truncated[row] != 0,
                r.rewards[row],
                r.episode_return[row],
                r.episode_length[row],
            );
        }
    }
    Ok(tally.stats(id))
}

pub fn run(args: HeuristicArgs) -> anyhow::Result<i32> {
    let id = EnvId::parse(&args.env)?;
    let options = LunarOptions {
        velocity_iterations: args.velocity_iterations,
        position_iterations: args.position_iterations,
        ..LunarOptions::default()
    };
    let s = match args.backend.as_str() {
        "cpu" => run_heuristic(id, args.episodes, args.seed, options)?,
        "wgpu" => run_heuristic_wgpu(id, args.episodes, args.seed, options)?,
        other => anyhow::bail!("unknown --backend `{other}` for heuristic (expected cpu or wgpu)"),
    };
    if args.json {
        crate::say!("{}", serde_json::to_string(&s)?);
    } else {
        crate::say!(
            "{} heuristic, {} episodes (seed {}, {}/{} solver iterations)",
            s.env,
            s.episodes,
            args.seed,
            args.velocity_iterations,
            args.position_iterations
        );
        crate::say!(
            "  return     {:.2} ± {:.2} (std)",
            s.return_mean,
            s.return_std
        );
        crate::say!(
            "  landed     {:.1}%   crashed {:.1}%   truncated {:.1}%",
            100.0 * s.landed_fraction,
            100.0 * s.crashed_fraction,
            100.0 * s.truncated_fraction
        );
        crate::say!("  length     {:.1} steps (mean)", s.length_mean);
    }
    Ok(0)
}
