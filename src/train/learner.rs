//! The learner interface of the training loop (docs/design.md §D): the loop collects, inserts,
//! runs U updates and pushes the acting weights without knowing whether DQN or DDPG learns.

use crate::agents::ddpg::DdpgLearner;
use crate::agents::dqn::{DqnLearner, UpdateError, UpdateStats};
use crate::agents::replay_buffer::Batch;
use crate::agents::Algorithm;
use crate::backend::{ActorCritic, Policy};
use crate::config::TrainConfig;
use crate::eval::save_checkpoint;
use crate::rng::Philox;
use crate::snapshot::{Reader, SnapshotError, Writer};
use std::path::Path;

/// What the loop asks of a learner.
pub trait Learner: Send {
    fn algorithm(&self) -> Algorithm;
    /// One gradient update on `b`; a non-finite loss is an error and is not applied.
    fn update(&mut self, b: &Batch) -> Result<UpdateStats, UpdateError>;
    /// Gradient updates applied so far.
    fn updates(&self) -> u64;
    /// Minibatch size of an update.
    fn batch_size(&self) -> usize;
    /// Move the learning-rate schedule to run progress `frac` ∈ [0, 1].
    fn set_progress(&mut self, frac: f64);
    /// The flat weights the backends act with (`Policy::num_params` long).
    fn acting_weights(&self) -> candle_core::Result<Vec<f32>>;
    /// Write the online and target networks to `path` (atomically).
    fn save_checkpoint(&self, path: &Path) -> anyhow::Result<()>;
    /// Networks, targets, optimiser moments and counters, exactly (`--resume`).
    fn save_state(&self, w: &mut Writer) -> candle_core::Result<()>;
    fn load_state(&mut self, r: &mut Reader<'_>) -> Result<(), SnapshotError>;
}

impl Learner for DqnLearner {
    fn save_state(&self, w: &mut Writer) -> candle_core::Result<()> {
        DqnLearner::save_state(self, w)
    }
    fn load_state(&mut self, r: &mut Reader<'_>) -> Result<(), SnapshotError> {
        DqnLearner::load_state(self, r)
    }
    fn algorithm(&self) -> Algorithm {
        Algorithm::Dqn
    }
    fn update(&mut self, b: &Batch) -> Result<UpdateStats, UpdateError> {
        DqnLearner::update(self, b)
    }
    fn updates(&self) -> u64 {
        DqnLearner::updates(self)
    }
    fn batch_size(&self) -> usize {
        self.cfg.batch_size
    }
    fn set_progress(&mut self, frac: f64) {
        let lr = self.learning_rate_at(frac);
        self.set_learning_rate(lr);
    }
    fn acting_weights(&self) -> candle_core::Result<Vec<f32>> {
        DqnLearner::acting_weights(self)
    }
    fn save_checkpoint(&self, path: &Path) -> anyhow::Result<()> {
        let shape = self.shape();
        save_checkpoint(
            path,
            &[
                ("q", shape, &self.online_weights()?),
                ("target", shape, &self.target_weights()?),
            ],
        )
    }
}

impl Learner for DdpgLearner {
    fn save_state(&self, w: &mut Writer) -> candle_core::Result<()> {
        DdpgLearner::save_state(self, w)
    }
    fn load_state(&mut self, r: &mut Reader<'_>) -> Result<(), SnapshotError> {
        DdpgLearner::load_state(self, r)
    }
    fn algorithm(&self) -> Algorithm {
        Algorithm::Ddpg
    }
    fn update(&mut self, b: &Batch) -> Result<UpdateStats, UpdateError> {
        DdpgLearner::update(self, b)
    }
    fn updates(&self) -> u64 {
        DdpgLearner::updates(self)
    }
    fn batch_size(&self) -> usize {
        self.cfg.batch_size
    }
    fn set_progress(&mut self, frac: f64) {
        let lrs = self.learning_rates_at(frac);
        self.set_learning_rates(lrs);
    }
    fn acting_weights(&self) -> candle_core::Result<Vec<f32>> {
        DdpgLearner::acting_weights(self)
    }
    fn save_checkpoint(&self, path: &Path) -> anyhow::Result<()> {
        let (a, c) = (self.actor_shape(), self.critic_shape());
        let online = self.acting_weights()?;
        let target = self.target_weights()?;
        let na = a.num_params();
        save_checkpoint(
            path,
            &[
                ("actor", a, &online[..na]),
                ("critic", c, &online[na..]),
                ("actor_target", a, &target[..na]),
                ("critic_target", c, &target[na..]),
            ],
        )
    }
}

/// The acting policy a config trains (its networks' shapes and its exploration strategy).
pub fn policy_of(cfg: &TrainConfig) -> anyhow::Result<Policy> {
    let env = cfg.env_id();
    Ok(match cfg.algorithm() {
        Algorithm::Dqn => {
            let Some(na) = discrete_actions(env) else {
                anyhow::bail!("{env} has continuous actions; DQN needs a discrete env");
            };
            Policy::Mlp {
                shape: cfg.dqn().shape(env.obs_dim(), na),
                strategy: cfg.strategy.clone(),
            }
        }
        Algorithm::Ddpg => {
            let Some(b) = env.action_space().as_box() else {
                anyhow::bail!("{env} has discrete actions; DDPG needs a continuous env");
            };
            let d = cfg.ddpg();
            Policy::ActorCritic(ActorCritic {
                actor: d.actor_shape(env.obs_dim(), b.dim),
                critic: d.critic_shape(env.obs_dim(), b.dim),
                strategy: cfg.strategy.clone(),
                candidates: d.candidates,
                candidate_sigma: d.candidate_sigma,
                action_noise: d.action_noise,
            })
        }
    })
}

fn discrete_actions(env: crate::envs::EnvId) -> Option<usize> {
    match env.action_space() {
        crate::envs::ActionSpace::Discrete(n) => Some(n),
        _ => None,
    }
}

/// A fresh learner for a validated config, its networks initialised from `rng`.
pub fn build_learner(cfg: &TrainConfig, rng: &Philox) -> anyhow::Result<Box<dyn Learner>> {
    let env = cfg.env_id();
    Ok(match (cfg.algorithm(), policy_of(cfg)?) {
        (Algorithm::Dqn, Policy::Mlp { shape, .. }) => {
            Box::new(DqnLearner::new(cfg.dqn(), shape, rng)?)
        }
        (Algorithm::Ddpg, Policy::ActorCritic(_)) => {
            let b = env
                .action_space()
                .as_box()
                .ok_or_else(|| anyhow::anyhow!("{env} has discrete actions"))?;
            Box::new(DdpgLearner::new(cfg.ddpg(), env.obs_dim(), b, rng)?)
        }
        (a, _) => anyhow::bail!("algorithm {a} does not fit {env}"),
    })
}
