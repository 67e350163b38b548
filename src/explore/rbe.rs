//! RBE: per-instance ε adapted from a mid-term and a long-term reward trace (paper Eqs. 3–7).

use serde::{Deserialize, Serialize};

/// What feeds the traces: each step's reward (the paper's "instant reward at time t") or each
/// finished episode's return (method.md §1 [choice]).
#[derive(Clone, Copy, Debug, PartialEq, Eq, Default, Serialize, Deserialize)]
#[serde(rename_all = "kebab-case")]
pub enum Granularity {
    #[default]
    Step,
    Episode,
}

/// RBE-Softmax parameters (paper: τ_MT = τ_LT = 2, τ = 5; θ and ε_0 are [choice]s).
#[derive(Clone, Copy, Debug, PartialEq, Serialize, Deserialize)]
#[serde(deny_unknown_fields)]
pub struct RbeParams {
    /// Boltzmann temperature of Eq. 2 and Eq. 6.
    #[serde(default = "super::defaults::tau")]
    pub tau: f32,
    #[serde(default = "super::defaults::tau_mt")]
    pub tau_mt: f32,
    #[serde(default = "super::defaults::tau_mt")]
    pub tau_lt: f32,
    /// Weight of the new k in Eq. 7, θ ∈ [0, 1).
    #[serde(default = "super::defaults::theta")]
    pub theta: f32,
    #[serde(default = "super::defaults::one")]
    pub epsilon_init: f32,
    #[serde(default)]
    pub reset_on_episode_end: bool,
    #[serde(default)]
    pub granularity: Granularity,
}

impl Default for RbeParams {
    fn default() -> Self {
        Self {
            tau: 5.0,
            tau_mt: 2.0,
            tau_lt: 2.0,
            theta: 0.1,
            epsilon_init: 1.0,
            reset_on_episode_end: false,
            granularity: Granularity::Step,
        }
    }
}

impl RbeParams {
    pub fn validate(&self) -> Result<(), String> {
        super::sampling::check_tau(self.tau)?;
        // Eqs. 3–4 divide the previous trace by τ_MT / τ_LT every step: below 1 that multiplies
        // it, so a trace grows geometrically to infinity within a run and ε becomes NaN.
        for (name, v) in [("tau_mt", self.tau_mt), ("tau_lt", self.tau_lt)] {
            if !(v >= 1.0 && v.is_finite()) {
                return Err(format!(
                    "{name} = {v} must be ≥ 1 (Eqs. 3–4 divide the trace by it every step; \
                     below 1 the trace grows without bound)"
                ));
            }
        }
        if !(0.0..1.0).contains(&self.theta) {
            return Err(format!("theta = {} is outside [0, 1)", self.theta));
        }
        if !(0.0..=1.0).contains(&self.epsilon_init) {
            return Err(format!(
                "epsilon_init = {} is outside [0, 1]",
                self.epsilon_init
            ));
        }
        Ok(())
    }
}

/// The traces of N instances (ε lives beside them in [`super::Explorer`]).
#[derive(Clone, Debug)]
pub struct RbeState {
    pub r_mt: Vec<f32>,
    pub r_lt: Vec<f32>,
}

impl RbeState {
    pub fn new(n: usize) -> Self {
        Self {
            r_mt: vec![0.0; n],
            r_lt: vec![0.0; n],
        }
    }
}

/// Eq. 6 in its overflow-free form: |e^{a/τ} − e^{b/τ}| / (e^{a/τ} + e^{b/τ}) = |tanh((a − b)/(2τ))|.
#[inline]
pub fn k_value(r_mt: f32, r_lt: f32, tau: f32) -> f32 {
    ((r_mt - r_lt) * (0.5 / tau)).tanh().abs()
}

/// One RBE update of one instance's (r_MT, r_LT, ε) from its signal `r` (Eqs. 3, 4, 6, 7).
/// Divisions by τ_MT, τ_LT are multiplications by 1/τ so the shader (whose `/` is not correctly
/// rounded) gets the same bits.
#[inline]
pub fn step(p: &RbeParams, r_mt: &mut f32, r_lt: &mut f32, eps: &mut f32, r: f32) {
    *r_mt = *r_mt * (1.0 / p.tau_mt) + r; // (3)
    *r_lt = *r_lt * (1.0 / p.tau_lt) + *r_mt; // (4)
    let k = k_value(*r_mt, *r_lt, p.tau); // (6)
    *eps = p.theta * k + (1.0 - p.theta) * *eps; // (7)
}

/// Update instance `i` after an env step, honouring granularity and reset_on_episode_end.
#[inline]
pub fn update(
    p: &RbeParams,
    s: &mut RbeState,
    eps: &mut [f32],
    i: usize,
    reward: f32,
    done: bool,
    episode_return: f32,
) {
    match p.granularity {
        Granularity::Step => step(p, &mut s.r_mt[i], &mut s.r_lt[i], &mut eps[i], reward),
        Granularity::Episode => {
            if done {
                step(
                    p,
                    &mut s.r_mt[i],
                    &mut s.r_lt[i],
                    &mut eps[i],
                    episode_return,
                )
            }
        }
    }
    if done && p.reset_on_episode_end {
        s.r_mt[i] = 0.0;
        s.r_lt[i] = 0.0;
        eps[i] = p.epsilon_init;
    }
}
