//! The DQN learner's hyper-parameters: the `[dqn]` table of a config, its defaults and range
//! checks, and the Q-network's shape.

use crate::backend::MlpShape;
use crate::config::{
    check_positive_f32, check_schedule_has_end, is_default, is_one, ActingNetwork, LoopParams,
    LrSchedule, Updates,
};
use serde::{Deserialize, Serialize};

/// The most quantiles `dqn.quantiles` takes (the loss compares every pair, K² per transition).
pub const MAX_QUANTILES: usize = 256;

/// Learner and loop hyper-parameters (the `[dqn]` table of a config). A key left out takes its
/// value from [`DqnConfig::default`].
#[derive(Clone, Debug, PartialEq, Serialize, Deserialize)]
#[serde(deny_unknown_fields, default)]
pub struct DqnConfig {
    /// Hidden layer widths of the Q-network MLP (ReLU).
    pub hidden: Vec<usize>,
    pub learning_rate: f64,
    /// If set, the learning rate falls linearly from `learning_rate` to this over the run's
    /// `total_steps` (steadier final greedy policy).
    #[serde(skip_serializing_if = "Option::is_none")]
    pub learning_rate_end: Option<f64>,
    /// The shape of that fall: `linear` (the default) or `cosine`.
    #[serde(skip_serializing_if = "LrSchedule::is_linear")]
    pub learning_rate_schedule: LrSchedule,
    /// Discount γ ∈ [0, 1].
    pub gamma: f32,
    /// n of the n-step returns (docs/method.md §3, "n-step returns"): the target sums n rewards
    /// and bootstraps with γ^n; 1 (the default) is the one-step target.
    #[serde(skip_serializing_if = "is_one")]
    pub n_step: usize,
    pub batch_size: usize,
    pub buffer_size: usize,
    /// Transitions collected (all instances together) before the first gradient update.
    pub learning_starts: usize,
    /// K: env steps per instance per `collect` call.
    pub rollout_steps: usize,
    /// U: gradient updates after each collect. Exclusive with `replay_ratio`; with neither, U = 1.
    #[serde(default, skip_serializing_if = "Option::is_none")]
    pub updates_per_collect: Option<usize>,
    /// Sampled transitions per collected transition; U = round(ratio · K · N / batch), ≥ 1.
    #[serde(default, skip_serializing_if = "Option::is_none")]
    pub replay_ratio: Option<f64>,
    /// Hard target update every this many gradient updates (ignored with `polyak_tau`).
    pub target_update: usize,
    /// Polyak rate: target ← τ·online + (1 − τ)·target after every update, τ ∈ (0, 1].
    #[serde(skip_serializing_if = "Option::is_none")]
    pub polyak_tau: Option<f64>,
    /// Huber loss threshold δ (SB3's smooth-L1: δ = 1).
    pub huber_delta: f64,
    /// Clip the global gradient L2 norm to this (SB3 DQN: 10). 0 disables clipping.
    pub max_grad_norm: f64,
    pub double_dqn: bool,
    /// α of advantage learning (docs/method.md §3, "Advantage learning"), in [0, 1): the target
    /// loses α times the action's advantage gap under the target network. 0 (the default) is the
    /// plain TD target.
    #[serde(skip_serializing_if = "is_default")]
    pub advantage_alpha: f64,
    /// Quantiles of the return the network estimates per action (QR-DQN, Dabney et al. 2018;
    /// docs/method.md §3, "Quantile regression"): K > 1 learns K quantiles of each action's
    /// return with the quantile Huber loss, and acts on their mean. 1 (the default) is the
    /// expected-value DQN of the paper.
    #[serde(skip_serializing_if = "is_one")]
    pub quantiles: usize,
    /// Which network acts in the envs and is evaluated greedily: `online` (classic DQN) or
    /// `target`, the Polyak average of the online weights (docs/method.md §3, "Acting network").
    pub acting_network: ActingNetwork,
    /// Adam ε (PyTorch default 1e-8).
    pub adam_eps: f64,
}

impl Default for DqnConfig {
    /// CleanRL/SB3-zoo style values for Acrobot-v1 (method.md §3); `configs/default.toml`
    /// holds the tuned ones for 4096 instances.
    fn default() -> Self {
        Self {
            hidden: vec![64, 64],
            learning_rate: 6.3e-4,
            learning_rate_end: None,
            learning_rate_schedule: LrSchedule::Linear,
            gamma: 0.99,
            n_step: 1,
            batch_size: 128,
            buffer_size: 50_000,
            learning_starts: 1_000,
            rollout_steps: 1,
            updates_per_collect: Some(1),
            replay_ratio: None,
            target_update: 250,
            polyak_tau: None,
            huber_delta: 1.0,
            max_grad_norm: 10.0,
            double_dqn: false,
            advantage_alpha: 0.0,
            quantiles: 1,
            acting_network: ActingNetwork::Online,
            adam_eps: 1e-8,
        }
    }
}

impl DqnConfig {
    /// Range checks; the message names the field (as `dqn.<field>`) and the allowed range.
    pub fn validate(&self) -> Result<(), String> {
        self.loop_params().validate("dqn")?;
        check_positive_f32("dqn.learning_rate", self.learning_rate)?;
        if let Some(end) = self.learning_rate_end {
            check_positive_f32("dqn.learning_rate_end", end)?;
        }
        check_schedule_has_end(
            "dqn",
            self.learning_rate_schedule,
            self.learning_rate_end.is_some(),
        )?;
        crate::backend::MlpShape::check_hidden("dqn.hidden =", &self.hidden)?;
        if self.target_update == 0 {
            return Err("dqn.target_update = 0 must be ≥ 1".into());
        }
        if let Some(t) = self.polyak_tau {
            if !(t > 0.0 && t <= 1.0) {
                return Err(format!("dqn.polyak_tau = {t} is outside (0, 1]"));
            }
            // The average moves in f32: a rate that rounds to 0 there never moves it.
            check_positive_f32("dqn.polyak_tau", t)?;
            // A key at its default sets nothing (a run folder's config.toml writes it); another
            // value meant hard copies the run would not make.
            if self.target_update != Self::default().target_update {
                return Err(format!(
                    "dqn.target_update = {} is the period of hard target copies, which \
                     dqn.polyak_tau = {t} replaces; leave one of the two out",
                    self.target_update
                ));
            }
        }
        if self.acting_network == ActingNetwork::Target && self.polyak_tau.is_none() {
            return Err(
                "dqn.acting_network = \"target\" needs dqn.polyak_tau: a target copied every \
                 target_update updates is only a stale copy of the online network, not an average"
                    .into(),
            );
        }
        check_positive_f32("dqn.huber_delta", self.huber_delta)?;
        if !(self.max_grad_norm >= 0.0 && self.max_grad_norm.is_finite()) {
            return Err(format!(
                "dqn.max_grad_norm = {} must be ≥ 0 (0 disables clipping)",
                self.max_grad_norm
            ));
        }
        check_positive_f32("dqn.adam_eps", self.adam_eps)?;
        if !(1..=MAX_QUANTILES).contains(&self.quantiles) {
            return Err(format!(
                "dqn.quantiles = {} is outside 1..={MAX_QUANTILES} (1 = the expected-value DQN)",
                self.quantiles
            ));
        }
        if self.quantiles > 1 && self.advantage_alpha > 0.0 {
            return Err(format!(
                "dqn.advantage_alpha = {} and dqn.quantiles = {} cannot be combined: advantage \
                 learning shifts expected values, not quantiles; set one of them",
                self.advantage_alpha, self.quantiles
            ));
        }
        if !(self.advantage_alpha >= 0.0 && self.advantage_alpha < 1.0) {
            return Err(format!(
                "dqn.advantage_alpha = {} is outside [0, 1) (0 = the plain TD target)",
                self.advantage_alpha
            ));
        }
        Ok(())
    }

    /// The keys the training loop shares with `[ddpg]`; with neither `updates_per_collect` nor
    /// `replay_ratio`, one update per collect.
    pub fn loop_params(&self) -> LoopParams {
        LoopParams {
            rollout_steps: self.rollout_steps,
            buffer_size: self.buffer_size,
            learning_starts: self.learning_starts,
            batch_size: self.batch_size,
            gamma: self.gamma,
            n_step: self.n_step,
            updates_per_collect: self.updates_per_collect,
            replay_ratio: self.replay_ratio,
            default_updates: Updates::PerCollect(1),
        }
    }

    /// The acting Q-network's shape for an env with `obs_dim` inputs and `n_actions` outputs
    /// (with `quantiles` > 1 the learner's own network has `n_actions · quantiles` outputs and
    /// is folded to this one, `DqnLearner::acting_weights`).
    pub fn shape(&self, obs_dim: usize, n_actions: usize) -> MlpShape {
        MlpShape::with_hidden(obs_dim, &self.hidden, n_actions)
    }
}
