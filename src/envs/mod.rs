//! Batched environments in structure-of-arrays form.
//!
//! Every quantity is one flat buffer, instance-major (`obs[i * obs_dim + j]`), so that the WGSL
//! backend holds exactly the same buffers. `step` auto-resets finished instances in the same
//! step (design.md §Data flow): `obs` is the new episode's first observation and `final_obs` keeps
//! the finished episode's last one for bootstrapping.

pub mod acrobot;
pub mod lunar_lander;
pub mod registry;

pub use registry::{EnvId, EnvOptions};

/// The action space of one instance.
#[derive(Clone, Copy, Debug, PartialEq)]
pub enum ActionSpace {
    /// `n` actions, 0..n.
    Discrete(usize),
    /// A box [low, high]^dim.
    Box { dim: usize, low: f32, high: f32 },
}

/// A continuous action space's box [low, high]^dim.
#[derive(Clone, Copy, Debug, PartialEq)]
pub struct ActionBox {
    pub dim: usize,
    pub low: f32,
    pub high: f32,
}

impl ActionBox {
    /// `x` clipped into [low, high].
    #[inline]
    pub fn clip(&self, x: f32) -> f32 {
        x.clamp(self.low, self.high)
    }
    /// The affine map of tanh's [−1, 1] onto [low, high]: a = mul · tanh(z) + add.
    pub fn tanh_scale(&self) -> (f32, f32) {
        let half = (self.high - self.low) / 2.0;
        (half, self.low + half)
    }
}

impl ActionSpace {
    /// The box of a continuous space, `None` for a discrete one.
    pub fn as_box(&self) -> Option<ActionBox> {
        match *self {
            ActionSpace::Discrete(_) => None,
            ActionSpace::Box { dim, low, high } => Some(ActionBox { dim, low, high }),
        }
    }

    /// Number of action values per instance (1 for discrete).
    pub fn width(&self) -> usize {
        match self {
            ActionSpace::Discrete(_) => 1,
            ActionSpace::Box { dim, .. } => *dim,
        }
    }

    pub fn describe(&self) -> String {
        match self {
            ActionSpace::Discrete(n) => format!("Discrete({n})"),
            ActionSpace::Box { dim, low, high } => format!("Box({low}, {high}, ({dim},), float32)"),
        }
    }
}

/// One batch of actions, one entry (discrete) or `dim` entries (continuous) per instance.
#[derive(Clone, Copy, Debug)]
pub enum Actions<'a> {
    Discrete(&'a [u32]),
    Continuous(&'a [f32]),
}

/// Floating-point precision of a CPU environment.
#[derive(Clone, Copy, Debug, PartialEq, Eq, Default)]
pub enum Precision {
    /// Gymnasium's own arithmetic (Acrobot), for parity.
    F64,
    /// The shader's arithmetic.
    #[default]
    F32,
}

impl std::str::FromStr for Precision {
    type Err = String;
    fn from_str(s: &str) -> Result<Self, Self::Err> {
        match s {
            "f64" => Ok(Precision::F64),
            "f32" => Ok(Precision::F32),
            other => Err(format!("unknown precision `{other}` (expected f64 or f32)")),
        }
    }
}

/// Errors a batched environment reports instead of panicking.
#[derive(Debug, thiserror::Error, PartialEq)]
pub enum EnvError {
    #[error("unknown environment id `{id}`; known ids: {known}")]
    UnknownEnv { id: String, known: String },
    #[error("--envs must be at least 1 (got {0})")]
    ZeroEnvs(usize),
    #[error("{env} expects {expected} actions, got {got}")]
    ActionCount {
        env: &'static str,
        expected: usize,
        got: usize,
    },
    #[error("{env}: action {action} of instance {instance} is outside 0..{n}")]
    ActionOutOfRange {
        env: &'static str,
        instance: usize,
        action: u32,
        n: usize,
    },
    #[error("{env}: action of instance {instance} is NaN")]
    NanAction { env: &'static str, instance: usize },
    #[error("{env} takes {expected} actions, not {got}")]
    ActionKind {
        env: &'static str,
        expected: &'static str,
        got: &'static str,
    },
    #[error("{0}")]
    Invalid(String),
}

/// The result of one batched step, structure of arrays, instance-major.
#[derive(Clone, Debug, Default)]
pub struct StepBatch {
    /// Observation after the step; for finished instances, the first obs of the new episode.
    pub obs: Vec<f32>,
    pub reward: Vec<f32>,
    /// 1 where the episode terminated (no bootstrap), else 0.
    pub terminated: Vec<u32>,
    /// 1 where the time limit cut the episode (bootstrap from `final_obs`), else 0.
    pub truncated: Vec<u32>,
    /// The observation the step produced, before any auto-reset (equals `obs` where not done).
    pub final_obs: Vec<f32>,
    /// Return and length of the episode that ended at this step (valid where done).
    pub episode_return: Vec<f32>,
    pub episode_length: Vec<u32>,
}

impl StepBatch {
    pub fn new(n: usize, obs_dim: usize) -> Self {
        Self {
            obs: vec![0.0; n * obs_dim],
            reward: vec![0.0; n],
            terminated: vec![0; n],
            truncated: vec![0; n],
            final_obs: vec![0.0; n * obs_dim],
            episode_return: vec![0.0; n],
            episode_length: vec![0; n],
        }
    }

    pub fn done(&self, i: usize) -> bool {
        self.terminated[i] != 0 || self.truncated[i] != 0
    }
}

/// N instances of one environment stepped together.
pub trait VecEnv: Send {
    fn id(&self) -> EnvId;
    fn num_envs(&self) -> usize;
    fn obs_dim(&self) -> usize {
        self.id().obs_dim()
    }
    fn action_space(&self) -> ActionSpace {
        self.id().action_space()
    }
    /// Reset every instance (draws from the run's generator) and return the observations.
    fn reset(&mut self) -> &[f32];
    /// The current observations (`N × obs_dim`).
    fn obs(&self) -> &[f32];
    /// Step every instance once, auto-resetting finished ones.
    fn step(&mut self, actions: Actions<'_>) -> Result<&StepBatch, EnvError>;
    /// Write every instance's state and RNG position: all [`VecEnv::load_state`] needs to
    /// continue exactly (`vec-train --resume`, docs/design.md §S).
    fn save_state(&self, w: &mut crate::snapshot::Writer);
    /// Restore what `save_state` wrote, into an env built with the same id, size and options.
    fn load_state(
        &mut self,
        r: &mut crate::snapshot::Reader<'_>,
    ) -> Result<(), crate::snapshot::SnapshotError>;
}

/// Check a discrete action batch: right count, every action in 0..n.
pub fn check_discrete<'a>(
    env: &'static str,
    actions: Actions<'a>,
    num_envs: usize,
    n: usize,
) -> Result<&'a [u32], EnvError> {
    let a = match actions {
        Actions::Discrete(a) => a,
        Actions::Continuous(_) => {
            return Err(EnvError::ActionKind {
                env,
                expected: "discrete",
                got: "continuous",
            })
        }
    };
    if a.len() != num_envs {
        return Err(EnvError::ActionCount {
            env,
            expected: num_envs,
            got: a.len(),
        });
    }
    if let Some((instance, &action)) = a.iter().enumerate().find(|(_, &x)| x as usize >= n) {
        return Err(EnvError::ActionOutOfRange {
            env,
            instance,
            action,
            n,
        });
    }
    Ok(a)
}

/// Check a continuous action batch: right count, no NaN (clipping is the env's job).
pub fn check_continuous<'a>(
    env: &'static str,
    actions: Actions<'a>,
    num_envs: usize,
    dim: usize,
) -> Result<&'a [f32], EnvError> {
    let a = match actions {
        Actions::Continuous(a) => a,
        Actions::Discrete(_) => {
            return Err(EnvError::ActionKind {
                env,
                expected: "continuous",
                got: "discrete",
            })
        }
    };
    if a.len() != num_envs * dim {
        return Err(EnvError::ActionCount {
            env,
            expected: num_envs * dim,
            got: a.len(),
        });
    }
    if let Some(k) = a.iter().position(|x| x.is_nan()) {
        return Err(EnvError::NanAction {
            env,
            instance: k / dim,
        });
    }
    Ok(a)
}
