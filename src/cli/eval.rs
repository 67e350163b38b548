//! `vec-train eval`. PLACEHOLDER: issue 5 replaces this file.

#[derive(clap::Args, Debug, Clone)]
pub struct EvalArgs {
    /// Checkpoint to score.
    #[arg(long)]
    pub checkpoint: std::path::PathBuf,
}

pub fn run(_args: EvalArgs) -> anyhow::Result<i32> {
    anyhow::bail!("eval is not implemented yet")
}
