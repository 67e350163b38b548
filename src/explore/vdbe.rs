//! VDBE-Softmax (Tokic & Palm 2011), the predecessor the paper compares itself with: ε adapted
//! from the TD error, one ε per environment instance (method.md §1 [choice]).

use serde::{Deserialize, Serialize};

#[derive(Clone, Copy, Debug, PartialEq, Serialize, Deserialize)]
#[serde(deny_unknown_fields)]
pub struct VdbeParams {
    #[serde(default = "super::defaults::tau")]
    pub tau: f32,
    /// Inverse sensitivity σ of f (Tokic: σ = 1 here).
    #[serde(default = "super::defaults::sigma")]
    pub sigma: f32,
    /// Step size α in |α·δ| ([choice] 1: the value difference is the TD error itself).
    #[serde(default = "super::defaults::one")]
    pub alpha: f32,
    #[serde(default = "super::defaults::one")]
    pub epsilon_init: f32,
}

impl Default for VdbeParams {
    fn default() -> Self {
        Self {
            tau: 5.0,
            sigma: 1.0,
            alpha: 1.0,
            epsilon_init: 1.0,
        }
    }
}

impl VdbeParams {
    pub fn validate(&self) -> Result<(), String> {
        super::sampling::check_tau(self.tau)?;
        for (name, v) in [("sigma", self.sigma), ("alpha", self.alpha)] {
            if !(v > 0.0 && v.is_finite()) {
                return Err(format!("{name} = {v} must be > 0"));
            }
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

/// f = (1 − e^{−x}) / (1 + e^{−x}) with x = |α·δ|/σ, which is tanh(x/2);
/// ε ← ξ_v·f + (1 − ξ_v)·ε with ξ_v = 1/|A|.
#[inline]
pub fn update(p: &VdbeParams, n_actions: usize, eps: &mut f32, td_error: f32) {
    let x = (p.alpha * td_error).abs() / p.sigma;
    let f = (0.5 * x).tanh();
    let xi_v = 1.0 / n_actions as f32;
    *eps = xi_v * f + (1.0 - xi_v) * *eps;
}
