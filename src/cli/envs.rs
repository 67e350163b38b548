//! `vec-train envs`. (being written)

#[derive(clap::Args, Debug, Clone)]
pub struct EnvsArgs {}

pub fn run(_args: EnvsArgs) -> anyhow::Result<i32> {
    anyhow::bail!("not implemented yet")
}
