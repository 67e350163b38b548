//! Reports over runs: the paper's statistics (`stats`).

pub mod stats;
