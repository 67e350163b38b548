//! LunarLander-v3 and LunarLanderContinuous-v3 without Box2D (envs.md §B, §C; issue 4).
//!
//! - [`physics`]: a Box2D-2.3-faithful solver for this one scene, fixed-size state per world, the
//!   iterative solve in f32 lanes over several worlds in lock step;
//! - [`lander`]: one episode's env logic (engines, dispersion, observation, reward, termination);
//! - [`env`]: the batched [`LunarLanderVec`] (Philox draws, auto-reset, TimeLimit 1000);
//! - [`heuristic`]: Gymnasium's heuristic controller (§B.12).
//!
//! Replays of recorded Gymnasium traces are `crate::replay::lunar`.

pub mod consts;
pub mod env;
pub mod heuristic;
pub mod lander;
pub mod physics;

pub use env::LunarLanderVec;

/// Env options (solver iterations, wind). `Default` is Gymnasium-faithful: 6·30 velocity and
/// 2·30 position iterations (§B.5 step 6), wind off with powers 15 / 1.5 (§B.1).
#[derive(Clone, Debug, PartialEq)]
pub struct LunarOptions {
    pub velocity_iterations: u32,
    pub position_iterations: u32,
    pub enable_wind: bool,
    pub wind_power: f32,
    pub turbulence_power: f32,
    /// TimeLimit: an episode is truncated after this many steps (Gymnasium registers 1000).
    pub max_episode_steps: u32,
}

impl Default for LunarOptions {
    fn default() -> Self {
        Self {
            velocity_iterations: 180,
            position_iterations: 60,
            enable_wind: false,
            wind_power: 15.0,
            turbulence_power: 1.5,
            max_episode_steps: consts::MAX_EPISODE_STEPS,
        }
    }
}

/// The most solver iterations of either kind a step may ask for (`LunarOptions::validate`).
pub const MAX_ITERATIONS: u32 = 10_000;

impl LunarOptions {
    /// Reject settings the solver cannot run with.
    pub fn validate(&self) -> Result<(), String> {
        if self.max_episode_steps == 0 {
            return Err("max_episode_steps must be at least 1".into());
        }
        // Box2D's solver loops: 0 position iterations is a valid (uncorrected) solver, 0
        // velocity iterations is none; past MAX_ITERATIONS a step would take minutes.
        if !(1..=MAX_ITERATIONS).contains(&self.velocity_iterations) {
            return Err(format!(
                "lunar velocity_iterations = {} is outside 1..={MAX_ITERATIONS}",
                self.velocity_iterations
            ));
        }
        if self.position_iterations > MAX_ITERATIONS {
            return Err(format!(
                "lunar position_iterations = {} is outside 0..={MAX_ITERATIONS}",
                self.position_iterations
            ));
        }
        if !self.wind_power.is_finite() || !self.turbulence_power.is_finite() {
            return Err("lunar wind_power and turbulence_power must be finite".into());
        }
        Ok(())
    }
}
