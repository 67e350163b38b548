//! Environment ids, their spaces and limits, and construction of batched instances.

use super::{acrobot, lunar_lander, ActionSpace, EnvError, Precision, VecEnv};

/// The environments vec-train implements (Gymnasium ids).
#[derive(Clone, Copy, Debug, PartialEq, Eq, Hash)]
pub enum EnvId {
    Acrobot,
    LunarLander,
    LunarLanderContinuous,
}

impl EnvId {
    pub const ALL: [EnvId; 3] = [
        EnvId::Acrobot,
        EnvId::LunarLander,
        EnvId::LunarLanderContinuous,
    ];

    pub fn as_str(&self) -> &'static str {
        match self {
            EnvId::Acrobot => "Acrobot-v1",
            EnvId::LunarLander => "LunarLander-v3",
            EnvId::LunarLanderContinuous => "LunarLanderContinuous-v3",
        }
    }

    /// Parse a Gymnasium id; the error lists the known ones.
    pub fn parse(id: &str) -> Result<EnvId, EnvError> {
        Self::ALL
            .into_iter()
            .find(|e| e.as_str() == id)
            .ok_or_else(|| EnvError::UnknownEnv {
                id: id.to_string(),
                known: Self::known_list(),
            })
    }

    pub fn known_list() -> String {
        Self::ALL
            .iter()
            .map(|e| e.as_str())
            .collect::<Vec<_>>()
            .join(", ")
    }

    /// Bytes `n` CPU instances of this env hold at least (what `memory::ensure_fits` is given
    /// for a batch of them).
    pub fn instances_bytes(&self, n: u64) -> u64 {
        let one = match self {
            EnvId::Acrobot => acrobot::AcrobotVec::instance_bytes(),
            EnvId::LunarLander | EnvId::LunarLanderContinuous => {
                lunar_lander::LunarLanderVec::instance_bytes()
            }
        };
        n.saturating_mul(one as u64)
    }

    pub fn obs_dim(&self) -> usize {
        match self {
            EnvId::Acrobot => 6,
            EnvId::LunarLander | EnvId::LunarLanderContinuous => 8,
        }
    }

    pub fn action_space(&self) -> ActionSpace {
        match self {
            EnvId::Acrobot => ActionSpace::Discrete(3),
            EnvId::LunarLander => ActionSpace::Discrete(4),
            EnvId::LunarLanderContinuous => ActionSpace::Box {
                dim: 2,
                low: -1.0,
                high: 1.0,
            },
        }
    }

    /// Gymnasium's TimeLimit (envs.md §A.4, §B.1).
    pub fn max_episode_steps(&self) -> u32 {
        match self {
            EnvId::Acrobot => 500,
            EnvId::LunarLander | EnvId::LunarLanderContinuous => 1000,
        }
    }

    /// Whether this env computes in `p`: Acrobot-v1 in f32 or f64, the landers in f32 only
    /// (Box2D's arithmetic). The message names the env and what to do.
    pub fn check_precision(&self, p: Precision) -> Result<(), String> {
        if p == Precision::F64 && *self != EnvId::Acrobot {
            return Err(format!(
                "{self} computes in f32 only (as Box2D does); f64 is Acrobot-v1's choice"
            ));
        }
        Ok(())
    }

    /// Gymnasium's `reward_threshold` ("solved").
    pub fn reward_threshold(&self) -> f64 {
        match self {
            EnvId::Acrobot => -100.0,
            EnvId::LunarLander | EnvId::LunarLanderContinuous => 200.0,
        }
    }

    /// Observation space bounds as Gymnasium declares them (low, high).
    pub fn obs_bounds(&self) -> (Vec<f32>, Vec<f32>) {
        use std::f32::consts::PI;
        match self {
            EnvId::Acrobot => {
                let high = vec![1.0, 1.0, 1.0, 1.0, 4.0 * PI, 9.0 * PI];
                (high.iter().map(|h| -h).collect(), high)
            }
            EnvId::LunarLander | EnvId::LunarLanderContinuous => (
                vec![-2.5, -2.5, -10.0, -10.0, -2.0 * PI, -10.0, -0.0, -0.0],
                vec![2.5, 2.5, 10.0, 10.0, 2.0 * PI, 10.0, 1.0, 1.0],
            ),
        }
    }
}

impl std::fmt::Display for EnvId {
    fn fmt(&self, f: &mut std::fmt::Formatter<'_>) -> std::fmt::Result {
        f.write_str(self.as_str())
    }
}

/// Options that change an environment's behaviour (each a config field).
#[derive(Clone, Debug, PartialEq)]
pub struct EnvOptions {
    pub precision: Precision,
    pub acrobot_reward: acrobot::RewardKind,
    pub lunar: lunar_lander::LunarOptions,
    /// TimeLimit: truncate an episode after this many steps (Gymnasium's `max_episode_steps`);
    /// `None` keeps the env's registered limit (Acrobot-v1 500, LunarLander-v3 1000).
    pub max_episode_steps: Option<u32>,
}

impl EnvOptions {
    /// Reject options no env can run with; every backend checks them (`backend::check_runs`),
    /// so the lander's solver settings are refused on the WGSL lander as on the CPU one.
    pub fn validate(&self) -> Result<(), EnvError> {
        if self.max_episode_steps == Some(0) {
            return Err(EnvError::Invalid(
                "max_episode_steps = 0: an episode needs at least one step".into(),
            ));
        }
        self.lunar.validate().map_err(EnvError::Invalid)
    }

    /// The time limit of `id` under these options.
    pub fn time_limit(&self, id: EnvId) -> u32 {
        self.max_episode_steps.unwrap_or(match id {
            EnvId::Acrobot => acrobot::MAX_EPISODE_STEPS,
            EnvId::LunarLander | EnvId::LunarLanderContinuous => self.lunar.max_episode_steps,
        })
    }
}

impl Default for EnvOptions {
    fn default() -> Self {
        Self {
            precision: Precision::F32,
            acrobot_reward: acrobot::RewardKind::Gymnasium,
            lunar: lunar_lander::LunarOptions::default(),
            max_episode_steps: None,
        }
    }
}

/// Build `num_envs` instances of `id` on the CPU, keyed by `seed`.
pub fn make_cpu_env(
    id: EnvId,
    num_envs: usize,
    seed: u64,
    options: &EnvOptions,
) -> Result<Box<dyn VecEnv>, EnvError> {
    Ok(match id {
        EnvId::Acrobot => Box::new(make_cpu_acrobot(num_envs, seed, options)?),
        EnvId::LunarLander | EnvId::LunarLanderContinuous => {
            Box::new(make_cpu_lander(id, num_envs, seed, options)?)
        }
    })
}

/// [`make_cpu_env`]'s Acrobot-v1 as its own type (for its state: `render`, the Python package).
pub fn make_cpu_acrobot(
    num_envs: usize,
    seed: u64,
    options: &EnvOptions,
) -> Result<acrobot::AcrobotVec, EnvError> {
    check_build(num_envs, options)?;
    Ok(
        acrobot::AcrobotVec::new(num_envs, seed, options.precision, options.acrobot_reward)
            .with_time_limit(options.time_limit(EnvId::Acrobot)),
    )
}

/// [`make_cpu_env`]'s lander `id` as its own type (for its world: `render`); the time limit of
/// `options` is the episode's.
pub fn make_cpu_lander(
    id: EnvId,
    num_envs: usize,
    seed: u64,
    options: &EnvOptions,
) -> Result<lunar_lander::LunarLanderVec, EnvError> {
    check_build(num_envs, options)?;
    if id == EnvId::Acrobot {
        return Err(EnvError::Invalid(format!("{id} is not a lander")));
    }
    let lunar = lunar_lander::LunarOptions {
        max_episode_steps: options.time_limit(id),
        ..options.lunar.clone()
    };
    lunar_lander::LunarLanderVec::new(id == EnvId::LunarLanderContinuous, num_envs, seed, lunar)
}

fn check_build(num_envs: usize, options: &EnvOptions) -> Result<(), EnvError> {
    if num_envs == 0 {
        return Err(EnvError::ZeroEnvs(0));
    }
    options.validate()
}
