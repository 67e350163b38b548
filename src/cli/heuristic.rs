//! `vec-train heuristic`. PLACEHOLDER: issue 4 replaces this file.

#[derive(clap::Args, Debug, Clone)]
pub struct HeuristicArgs {
    /// LunarLander-v3 or LunarLanderContinuous-v3.
    #[arg(long)]
    pub env: String,
}

pub fn run(_args: HeuristicArgs) -> anyhow::Result<i32> {
    anyhow::bail!("the heuristic is not implemented yet")
}
