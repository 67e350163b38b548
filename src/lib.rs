//! vec-train: batched RL environments (Acrobot-v1, LunarLander-v3), exploration strategies
//! (ε-greedy, Softmax, RBE-Softmax, VDBE-Softmax) and learners (DQN, DDPG), with a WGSL compute
//! backend and a plain-Rust CPU backend that compute the same things.

pub mod agents;
pub mod backend;
pub mod cli;
pub mod config;
pub mod envs;
pub mod eval;
pub mod explore;
pub mod math;
pub mod memory;
pub mod parallel;
pub mod render;
pub mod replay;
pub mod report;
pub mod rng;
pub mod snapshot;
pub mod stdout;
pub mod trace;
pub mod train;
