//! Exploration strategies, batched over N instances (method.md §1).
//!
//! Given Q-values `[N × |A|]` and two uniforms per instance (ξ for the ε test, u for the sample),
//! [`Explorer::select`] returns actions; [`Explorer::update`] then feeds each instance's reward
//! (RBE, Eqs. 3–7) or TD error (VDBE) into its own ε. `shaders/explore.wgsl` implements the same
//! steps in the same order.

pub mod continuous;
pub mod rbe;
pub mod sampling;
pub mod vdbe;

pub use rbe::{Granularity, RbeParams, RbeState};
pub use sampling::{argmax, softmax_sample, uniform_action};
pub use vdbe::VdbeParams;

use serde::{Deserialize, Serialize};

/// A strategy and its parameters, as in the config (`strategy = "…"`).
#[derive(Clone, Debug, PartialEq, Serialize, Deserialize)]
#[serde(tag = "strategy", rename_all = "kebab-case", deny_unknown_fields)]
pub enum StrategyConfig {
    /// Eq. 1. With `decay_steps > 0`, ε goes linearly from `epsilon_start` to `epsilon_end` over
    /// that many env steps (all instances together); otherwise ε = `epsilon` fixed.
    EpsilonGreedy {
        #[serde(default = "defaults::epsilon")]
        epsilon: f32,
        #[serde(default = "defaults::one")]
        epsilon_start: f32,
        #[serde(default = "defaults::epsilon_end")]
        epsilon_end: f32,
        #[serde(default)]
        decay_steps: u64,
    },
    /// Eq. 2, Boltzmann sampling at temperature `tau`.
    Softmax {
        #[serde(default = "defaults::tau")]
        tau: f32,
    },
    /// Eq. 8 with ε(r) from Eqs. 3–7.
    RbeSoftmax(RbeParams),
    /// Tokic & Palm's VDBE-Softmax with one ε per instance.
    VdbeSoftmax(VdbeParams),
    /// argmax Q (evaluation).
    Greedy,
}

pub(crate) mod defaults {
    pub fn epsilon() -> f32 {
        0.1
    }
    pub fn one() -> f32 {
        1.0
    }
    pub fn epsilon_end() -> f32 {
        0.05
    }
    pub fn tau() -> f32 {
        5.0
    }
    pub fn tau_mt() -> f32 {
        2.0
    }
    pub fn theta() -> f32 {
        0.1
    }
    pub fn sigma() -> f32 {
        1.0
    }
}

impl StrategyConfig {
    pub fn name(&self) -> &'static str {
        match self {
            StrategyConfig::EpsilonGreedy { .. } => "epsilon-greedy",
            StrategyConfig::Softmax { .. } => "softmax",
            StrategyConfig::RbeSoftmax(_) => "rbe-softmax",
            StrategyConfig::VdbeSoftmax(_) => "vdbe-softmax",
            StrategyConfig::Greedy => "greedy",
        }
    }

    /// The paper's parameters for a strategy name (method.md §1, §4).
    pub fn paper_default(name: &str) -> Result<Self, String> {
        Ok(match name {
            "epsilon-greedy" => StrategyConfig::EpsilonGreedy {
                epsilon: 0.1,
                epsilon_start: 1.0,
                epsilon_end: 0.05,
                decay_steps: 0,
            },
            "softmax" => StrategyConfig::Softmax { tau: 5.0 },
            "rbe-softmax" => StrategyConfig::RbeSoftmax(RbeParams::default()),
            "vdbe-softmax" => StrategyConfig::VdbeSoftmax(VdbeParams::default()),
            "greedy" => StrategyConfig::Greedy,
            o => {
                return Err(format!(
                "unknown strategy `{o}`; known: epsilon-greedy, softmax, rbe-softmax, vdbe-softmax (and greedy, which evaluates and does not train)"
            ))
            }
        })
    }

    /// Check parameter ranges; the message names the field and the allowed range.
    pub fn validate(&self) -> Result<(), String> {
        let unit = |name: &str, v: f32| {
            if (0.0..=1.0).contains(&v) {
                Ok(())
            } else {
                Err(format!("{name} = {v} is outside [0, 1]"))
            }
        };
        match self {
            StrategyConfig::EpsilonGreedy {
                epsilon,
                epsilon_start,
                epsilon_end,
                ..
            } => {
                unit("epsilon", *epsilon)?;
                unit("epsilon_start", *epsilon_start)?;
                unit("epsilon_end", *epsilon_end)
            }
            StrategyConfig::Softmax { tau } => sampling::check_tau(*tau),
            StrategyConfig::RbeSoftmax(p) => p.validate(),
            StrategyConfig::VdbeSoftmax(p) => p.validate(),
            StrategyConfig::Greedy => Ok(()),
        }
    }

    /// Temperature of the Softmax part, if any.
    pub fn tau(&self) -> Option<f32> {
        match self {
            StrategyConfig::Softmax { tau } => Some(*tau),
            StrategyConfig::RbeSoftmax(p) => Some(p.tau),
            StrategyConfig::VdbeSoftmax(p) => Some(p.tau),
            _ => None,
        }
    }
}

/// Per-instance exploration state for N instances, structure of arrays.
#[derive(Clone, Debug)]
pub struct Explorer {
    pub config: StrategyConfig,
    pub n_actions: usize,
    /// ε in force per instance (for ε-greedy the schedule's value, for Softmax 1).
    pub epsilon: Vec<f32>,
    /// RBE traces r_MT, r_LT per instance (zeros for other strategies).
    pub rbe: RbeState,
}

impl Explorer {
    pub fn new(config: StrategyConfig, n: usize, n_actions: usize) -> Self {
        let eps0 = match &config {
            StrategyConfig::EpsilonGreedy {
                epsilon,
                epsilon_start,
                decay_steps,
                ..
            } => {
                if *decay_steps > 0 {
                    *epsilon_start
                } else {
                    *epsilon
                }
            }
            StrategyConfig::Softmax { .. } => 1.0,
            StrategyConfig::RbeSoftmax(p) => p.epsilon_init,
            StrategyConfig::VdbeSoftmax(p) => p.epsilon_init,
            StrategyConfig::Greedy => 0.0,
        };
        Self {
            config,
            n_actions,
            epsilon: vec![eps0; n],
            rbe: RbeState::new(n),
        }
    }

    pub fn num_envs(&self) -> usize {
        self.epsilon.len()
    }

    /// The per-instance state (ε, r_MT, r_LT), appended in instance order to `out`.
    pub fn append_state(&self, out: &mut [Vec<f32>; 3]) {
        out[0].extend_from_slice(&self.epsilon);
        out[1].extend_from_slice(&self.rbe.r_mt);
        out[2].extend_from_slice(&self.rbe.r_lt);
    }

    /// Take this explorer's instances' state from `src` starting at instance `first`.
    pub fn restore_state(&mut self, src: &[Vec<f32>; 3], first: usize) {
        let n = self.num_envs();
        self.epsilon.copy_from_slice(&src[0][first..first + n]);
        self.rbe.r_mt.copy_from_slice(&src[1][first..first + n]);
        self.rbe.r_lt.copy_from_slice(&src[2][first..first + n]);
    }

    /// Choose one action for instance `i` from its Q-values, with uniforms `xi` (ε test) and `u`
    /// (the Softmax / uniform draw). Eq. 1, Eq. 2 and Eq. 8.
    #[inline]
    pub fn select_one(&self, i: usize, q: &[f32], xi: f32, u: f32) -> u32 {
        match &self.config {
            StrategyConfig::Greedy => argmax(q),
            StrategyConfig::EpsilonGreedy { .. } => {
                if xi < self.epsilon[i] {
                    uniform_action(u, q.len())
                } else {
                    argmax(q)
                }
            }
            StrategyConfig::Softmax { tau } => softmax_sample(q, 1.0 / tau, u),
            StrategyConfig::RbeSoftmax(RbeParams { tau, .. })
            | StrategyConfig::VdbeSoftmax(VdbeParams { tau, .. }) => {
                if xi < self.epsilon[i] {
                    softmax_sample(q, 1.0 / tau, u)
                } else {
                    argmax(q)
                }
            }
        }
    }

    /// Batched selection: `q` is `[N × |A|]`, `xi` and `u` are `[N]`.
    pub fn select(&self, q: &[f32], xi: &[f32], u: &[f32], actions: &mut [u32]) {
        let a = self.n_actions;
        for (i, act) in actions.iter_mut().enumerate() {
            *act = self.select_one(i, &q[i * a..(i + 1) * a], xi[i], u[i]);
        }
    }

    /// Update instance `i` after its env step: `reward` r(t), whether the episode ended, that
    /// episode's return (for `granularity = "episode"`), the TD error (VDBE), and the number of
    /// env steps taken by all instances so far (for the ε-greedy schedule).
    #[inline]
    pub fn update_one(
        &mut self,
        i: usize,
        reward: f32,
        done: bool,
        episode_return: f32,
        td_error: f32,
        total_steps: u64,
    ) {
        match &self.config {
            StrategyConfig::EpsilonGreedy {
                epsilon_start,
                epsilon_end,
                decay_steps,
                ..
            } => {
                if *decay_steps > 0 {
                    self.epsilon[i] =
                        epsilon_schedule(*epsilon_start, *epsilon_end, *decay_steps, total_steps);
                }
            }
            StrategyConfig::RbeSoftmax(p) => {
                let p = *p;
                rbe::update(
                    &p,
                    &mut self.rbe,
                    &mut self.epsilon,
                    i,
                    reward,
                    done,
                    episode_return,
                )
            }
            StrategyConfig::VdbeSoftmax(p) => {
                let p = *p;
                vdbe::update(&p, self.n_actions, &mut self.epsilon[i], td_error)
            }
            StrategyConfig::Softmax { .. } | StrategyConfig::Greedy => {}
        }
    }

    /// Mean ε over instances (a logged diagnostic).
    pub fn mean_epsilon(&self) -> f32 {
        mean(&self.epsilon)
    }

    /// Mean Δr = |r_LT − r_MT| over instances (Eq. 5, a logged diagnostic).
    pub fn mean_delta_r(&self) -> f32 {
        let n = self.rbe.r_mt.len().max(1) as f32;
        self.rbe
            .r_mt
            .iter()
            .zip(&self.rbe.r_lt)
            .map(|(m, l)| (l - m).abs())
            .sum::<f32>()
            / n
    }
}

/// The linear ε-greedy schedule (Eq. 1 with decay) after `total_steps` env steps of all
/// instances: `start` to `end` over `decay_steps`, then `end`.
pub fn epsilon_schedule(start: f32, end: f32, decay_steps: u64, total_steps: u64) -> f32 {
    let frac = (total_steps as f64 / decay_steps as f64).min(1.0) as f32;
    start + (end - start) * frac
}

fn mean(x: &[f32]) -> f32 {
    if x.is_empty() {
        0.0
    } else {
        x.iter().sum::<f32>() / x.len() as f32
    }
}
