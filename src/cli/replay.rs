//! `vec-train replay`. (being written)

#[derive(clap::Args, Debug, Clone)]
pub struct ReplayArgs {}

pub fn run(_args: ReplayArgs) -> anyhow::Result<i32> {
    anyhow::bail!("not implemented yet")
}
