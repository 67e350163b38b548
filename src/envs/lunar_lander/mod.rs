//! LunarLander-v3 and LunarLanderContinuous-v3 without Box2D (envs.md §B, §C).
//! PLACEHOLDER: being written (issue 4). Replace this whole file.

use super::{Actions, EnvError, EnvId, StepBatch, VecEnv};

/// Env options (solver iterations, wind). Gymnasium-faithful defaults.
#[derive(Clone, Debug, PartialEq)]
pub struct LunarOptions {
    pub velocity_iterations: u32,
    pub position_iterations: u32,
    pub enable_wind: bool,
    pub wind_power: f32,
    pub turbulence_power: f32,
}

impl Default for LunarOptions {
    fn default() -> Self {
        Self {
            velocity_iterations: 180,
            position_iterations: 60,
            enable_wind: false,
            wind_power: 15.0,
            turbulence_power: 1.5,
        }
    }
}

pub struct LunarLanderVec {
    continuous: bool,
    out: StepBatch,
}

impl LunarLanderVec {
    pub fn new(
        continuous: bool,
        _n: usize,
        _seed: u64,
        _options: LunarOptions,
    ) -> Result<Self, EnvError> {
        let _ = continuous;
        Err(EnvError::Invalid(
            "LunarLander is not implemented yet".into(),
        ))
    }
}

impl VecEnv for LunarLanderVec {
    fn id(&self) -> EnvId {
        if self.continuous {
            EnvId::LunarLanderContinuous
        } else {
            EnvId::LunarLander
        }
    }
    fn num_envs(&self) -> usize {
        0
    }
    fn reset(&mut self) -> &[f32] {
        &self.out.obs
    }
    fn obs(&self) -> &[f32] {
        &self.out.obs
    }
    fn step(&mut self, _actions: Actions<'_>) -> Result<&StepBatch, EnvError> {
        Ok(&self.out)
    }
}

/// PLACEHOLDER replay (issue 4 replaces this module).
pub mod replay {
    use super::LunarOptions;
    pub fn replay_episode(
        _continuous: bool,
        _index: usize,
        _episode: &serde_json::Value,
        _options: &LunarOptions,
    ) -> Result<crate::trace::EpisodeReport, String> {
        Err("LunarLander replay is not implemented yet".into())
    }
}
