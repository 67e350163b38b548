//! Backends that run the fused act-and-step loop (design.md §Data flow): for each of N instances,
//! K steps: obs → MLP forward → strategy → env step → exploration update → auto-reset → transition
//! into a rollout buffer of K × N rows. The trainer holds a `Box<dyn Backend>` and does not know
//! which one it has.
//!
//! STATUS: the trait and shared types are fixed; `cpu` and `wgpu` implementations are issue 3.

use crate::envs::{EnvId, EnvOptions};
use crate::explore::StrategyConfig;

/// Which backend computes the rollouts.
#[derive(Clone, Copy, Debug, PartialEq, Eq, Default, serde::Serialize, serde::Deserialize)]
#[serde(rename_all = "kebab-case")]
pub enum BackendChoice {
    /// wgpu if an adapter exists, else CPU (with one line saying why).
    #[default]
    Auto,
    Wgpu,
    Cpu,
}

impl std::str::FromStr for BackendChoice {
    type Err = String;
    fn from_str(s: &str) -> Result<Self, Self::Err> {
        match s {
            "auto" => Ok(Self::Auto),
            "wgpu" => Ok(Self::Wgpu),
            "cpu" => Ok(Self::Cpu),
            o => Err(format!(
                "unknown backend `{o}` (expected auto, wgpu or cpu)"
            )),
        }
    }
}

/// Layer sizes of the acting MLP, e.g. `[6, 64, 64, 3]`: ReLU on hidden layers, linear output.
///
/// Flat weight layout (shared by candle's parameters, the Rust forward and `shaders/mlp.wgsl`):
/// for each layer l in order, W_l as `[out][in]` row-major (candle `Linear`'s weight layout),
/// then b_l `[out]`.
#[derive(Clone, Debug, PartialEq, Eq, serde::Serialize, serde::Deserialize)]
pub struct MlpShape {
    pub sizes: Vec<usize>,
}

impl MlpShape {
    pub fn new(sizes: Vec<usize>) -> Self {
        Self { sizes }
    }
    pub fn input(&self) -> usize {
        self.sizes[0]
    }
    pub fn output(&self) -> usize {
        *self.sizes.last().expect("MlpShape has at least two sizes")
    }
    pub fn num_layers(&self) -> usize {
        self.sizes.len() - 1
    }
    /// Total f32 count of the flat weight vector.
    pub fn num_params(&self) -> usize {
        self.sizes.windows(2).map(|w| w[0] * w[1] + w[1]).sum()
    }
    /// (weight offset, bias offset) of layer `l` in the flat vector.
    pub fn offsets(&self, l: usize) -> (usize, usize) {
        let before: usize = self.sizes[..=l]
            .windows(2)
            .take(l)
            .map(|w| w[0] * w[1] + w[1])
            .sum();
        (before, before + self.sizes[l] * self.sizes[l + 1])
    }
}

/// How actions are chosen inside the fused loop.
#[derive(Clone, Debug, PartialEq)]
pub enum Policy {
    /// Uniform random actions (env-only benchmark, random baseline).
    Random,
    /// The acting MLP's Q-values fed to the exploration strategy.
    Mlp {
        shape: MlpShape,
        strategy: StrategyConfig,
    },
}

/// Everything a backend needs to build its instances.
#[derive(Clone, Debug)]
pub struct BackendConfig {
    pub env: EnvId,
    pub env_options: EnvOptions,
    pub num_envs: usize,
    pub seed: u64,
    pub policy: Policy,
    /// Discount used for the TD error that VDBE adapts to.
    pub gamma: f32,
}

/// K × N transitions from one `collect` call; row r = t·N + i (step t of instance i).
#[derive(Clone, Debug, Default)]
pub struct Rollout {
    pub k: usize,
    pub n: usize,
    pub obs_dim: usize,
    /// `[K·N × obs_dim]` the observation the action was chosen from.
    pub obs: Vec<f32>,
    /// `[K·N]` discrete action.
    pub actions: Vec<u32>,
    pub rewards: Vec<f32>,
    /// `[K·N × obs_dim]` the observation the step produced (before auto-reset): bootstrap target.
    pub next_obs: Vec<f32>,
    pub terminated: Vec<u32>,
    pub truncated: Vec<u32>,
    /// Return and length of the episode that ended at this row (valid where done).
    pub episode_return: Vec<f32>,
    pub episode_length: Vec<u32>,
    /// ε in force when the action was chosen.
    pub epsilon: Vec<f32>,
}

impl Rollout {
    pub fn rows(&self) -> usize {
        self.k * self.n
    }
    pub fn done(&self, row: usize) -> bool {
        self.terminated[row] != 0 || self.truncated[row] != 0
    }
}

/// The fused act-and-step engine, on the CPU or in WGSL compute shaders.
pub trait Backend {
    /// `"cpu"` or `"wgpu"`.
    fn name(&self) -> &'static str;
    /// The device it runs on, e.g. "llvmpipe (LLVM 15.0.7, 256 bits) (Vulkan, Cpu)".
    fn adapter(&self) -> String;
    fn env_id(&self) -> EnvId;
    fn num_envs(&self) -> usize;
    /// Upload new acting weights (flat layout of [`MlpShape`]).
    fn set_weights(&mut self, flat: &[f32]) -> anyhow::Result<()>;
    /// Run K steps on every instance and return the transitions (one readback on the GPU).
    fn collect(&mut self, k: usize) -> anyhow::Result<&Rollout>;
    /// Mean ε and mean Δr over instances now.
    fn exploration_stats(&mut self) -> anyhow::Result<(f32, f32)>;
}
