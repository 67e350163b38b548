//! `vec-train envs`: the environment ids, their spaces and limits, and the backends available.

use crate::envs::EnvId;

#[derive(clap::Args, Debug, Clone)]
pub struct EnvsArgs {
    /// Print one JSON object.
    #[arg(long)]
    pub json: bool,
}

pub fn run(args: EnvsArgs) -> anyhow::Result<i32> {
    let backends = crate::backend::available_backends();
    if args.json {
        let envs: Vec<_> = EnvId::ALL
            .iter()
            .map(|e| {
                let (low, high) = e.obs_bounds();
                serde_json::json!({
                    "id": e.as_str(),
                    "observation_space": {"shape": [e.obs_dim()], "low": low, "high": high},
                    "action_space": e.action_space().describe(),
                    "max_episode_steps": e.max_episode_steps(),
                    "reward_threshold": e.reward_threshold(),
                })
            })
            .collect();
        let b: Vec<_> = backends
            .iter()
            .map(|(name, status)| serde_json::json!({"backend": name, "status": status}))
            .collect();
        crate::say!(
            "{}",
            serde_json::to_string_pretty(&serde_json::json!({"envs": envs, "backends": b}))?
        );
        return Ok(0);
    }
    crate::say!(
        "{:<26} {:<26} {:<34} {:>9} {:>9}",
        "id",
        "observation",
        "action",
        "max steps",
        "solved ≥"
    );
    for e in EnvId::ALL {
        crate::say!(
            "{:<26} {:<26} {:<34} {:>9} {:>9}",
            e.as_str(),
            format!("Box(float32, ({},))", e.obs_dim()),
            e.action_space().describe(),
            e.max_episode_steps(),
            e.reward_threshold()
        );
    }
    crate::say!();
    crate::say!("backends on this machine:");
    for (name, status) in backends {
        crate::say!("  {name:<5} {status}");
    }
    Ok(0)
}
