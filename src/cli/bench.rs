//! `vec-train bench`. (being written)

#[derive(clap::Args, Debug, Clone)]
pub struct BenchArgs {}

pub fn run(_args: BenchArgs) -> anyhow::Result<i32> {
    anyhow::bail!("not implemented yet")
}
