//! Paths the integration tests share, relative to the crate so `cargo test` works from any
//! working directory and from a fresh clone.
#![allow(dead_code)]

use std::path::PathBuf;

/// A file of the crate, e.g. `crate_file("configs/default.toml")`.
pub fn crate_file(rel: &str) -> PathBuf {
    PathBuf::from(env!("CARGO_MANIFEST_DIR")).join(rel)
}

/// The reference data recorded from Gymnasium by `scripts/record-reference.py`
/// (`tests/data/README.md`), e.g. `reference("traces/acrobot-v1.json")`.
pub fn reference(rel: &str) -> PathBuf {
    crate_file("tests/data").join(rel)
}

/// The crate's config `configs/<name>`.
pub fn config(name: &str) -> PathBuf {
    crate_file("configs").join(name)
}
