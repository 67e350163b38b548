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
pub fn run_heuristic(
    id: EnvId,
    episodes: usize,
    seed: u64,
    options: LunarOptions,
) -> anyhow::Result<HeuristicStats> {
    let continuous = match id {
        EnvId::LunarLander => false,
        EnvId::LunarLanderContinuous => true,
        other => anyhow::bail!(
            "the heuristic controller is for LunarLander-v3 and LunarLanderContinuous-v3, not {other}"
        ),
    };
    if episodes == 0 {
        anyhow::bail!("--episodes must be at least 1");
    }
    let mut env = LunarLanderVec::new(continuous, episodes, seed, options)?;
    let mut obs = env.reset().to_vec();
    let mut finished = vec![false; episodes];
    let (mut returns, mut lengths) = (Vec::new(), Vec::new());
    let (mut landed, mut crashed, mut truncated) = (0usize, 0usize, 0usize);
    let mut dact = vec![0u32; episodes];
    let mut cact = vec![0f32; 2 * episodes];
    while returns.len() < episodes {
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
        for (i, fin) in finished.iter_mut().enumerate() {
            if out.done(i) && !*fin {
                *fin = true;
                returns.push(out.episode_return[i] as f64);
                lengths.push(out.episode_length[i] as f64);
                if out.truncated[i] != 0 {
                    truncated += 1;
                } else if out.reward[i] == 100.0 {
                    landed += 1;
                } else {
                    crashed += 1;
                }
            }
        }
        obs.copy_from_slice(&out.obs);
    }
    let n = episodes as f64;
    let mean = returns.iter().sum::<f64>() / n;
    let var = if episodes > 1 {
        returns.iter().map(|r| (r - mean) * (r - mean)).sum::<f64>() / (n - 1.0)
    } else {
        0.0
    };
    Ok(HeuristicStats {
        env: id.as_str().to_string(),
        episodes,
        return_mean: mean,
        return_std: var.sqrt(),
        landed_fraction: landed as f64 / n,
        crashed_fraction: crashed as f64 / n,
        truncated_fraction: truncated as f64 / n,
        length_mean: lengths.iter().sum::<f64>() / n,
    })
}

pub fn run(args: HeuristicArgs) -> anyhow::Result<i32> {
    let id = EnvId::parse(&args.env)?;
    let options = LunarOptions {
        velocity_iterations: args.velocity_iterations,
        position_iterations: args.position_iterations,
        ..LunarOptions::default()
    };
    let s = run_heuristic(id, args.episodes, args.seed, options)?;
    if args.json {
        println!("{}", serde_json::to_string(&s)?);
    } else {
        println!(
            "{} heuristic, {} episodes (seed {}, {}/{} solver iterations)",
            s.env, s.episodes, args.seed, args.velocity_iterations, args.position_iterations
        );
        println!(
            "  return     {:.2} ± {:.2} (std)",
            s.return_mean, s.return_std
        );
        println!(
            "  landed     {:.1}%   crashed {:.1}%   truncated {:.1}%",
            100.0 * s.landed_fraction,
            100.0 * s.crashed_fraction,
            100.0 * s.truncated_fraction
        );
        println!("  length     {:.1} steps (mean)", s.length_mean);
    }
    Ok(0)
}
