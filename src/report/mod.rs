//! Reports over runs: the paper's statistics (`stats`) and tables built from run folders (`runs`).

pub mod runs;
pub mod stats;
