//! `vec-train train` (and the bare `vec-train [FLAGS]`). PLACEHOLDER: issue 5 replaces this file.

#[derive(clap::Args, Debug, Clone, Default)]
pub struct TrainArgs {
    /// Number of parallel environment instances (overrides the config).
    #[arg(long)]
    pub envs: Option<usize>,
}

pub fn run(_args: TrainArgs) -> anyhow::Result<i32> {
    anyhow::bail!("training is not implemented yet")
}
