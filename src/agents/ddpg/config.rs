//! The DDPG learner's hyper-parameters: the `[ddpg]` table of a config, its defaults and range
//! checks, and the network shapes they give.

use crate::backend::MlpShape;
use crate::config::{
    check_positive_f32, check_schedule_has_end, is_default, is_one, ActingNetwork, LoopParams,
    LrSchedule, Updates,
};
use serde::{Deserialize, Serialize};

/// The checkpoint entry of the evaluated average actor (`eval_polyak_tau`).
pub const EVAL_AVERAGE_ACTOR: &str = "actor_average";

fn default_target_noise_clip() -> f32 {
    0.5
}

fn is_default_target_noise_clip(x: &f32) -> bool {
    *x == default_target_noise_clip()
}

/// Learner and loop hyper-parameters (the `[ddpg]` table of a config). Every key may be omitted;
/// the defaults are the ones measured to learn LunarLanderContinuous-v3 fastest in wall time on
/// the development machine (BENCHMARKS.md, "Learning: DDPG").
#[derive(Clone, Debug, PartialEq, Serialize, Deserialize)]
#[serde(deny_unknown_fields, default)]
pub struct DdpgConfig {
    /// Hidden layer widths of the actor μ(s) (ReLU; tanh output). The original paper: [400, 300].
    pub actor_hidden: Vec<usize>,
    /// Hidden layer widths of the critic Q(s, a) (ReLU; linear output). The paper: [400, 300].
    pub critic_hidden: Vec<usize>,
    pub actor_learning_rate: f64,
    pub critic_learning_rate: f64,
    /// If set, the actor's learning rate falls linearly to this over the run's `total_steps`
    /// (a steadier final policy; as DQN's `learning_rate_end`).
    #[serde(skip_serializing_if = "Option::is_none")]
    pub actor_learning_rate_end: Option<f64>,
    /// The same for the critic.
    #[serde(skip_serializing_if = "Option::is_none")]
    pub critic_learning_rate_end: Option<f64>,
    /// The shape of both falls: `linear` (the default) or `cosine`.
    #[serde(skip_serializing_if = "LrSchedule::is_linear")]
    pub learning_rate_schedule: LrSchedule,
    /// Discount γ ∈ [0, 1].
    pub gamma: f32,
    /// n of the n-step returns (docs/method.md §3, "n-step returns"): the target sums n rewards
    /// and bootstraps with γ^n; 1 (the default) is the one-step target.
    #[serde(skip_serializing_if = "is_one")]
    pub n_step: usize,
    /// Polyak rate: target ← τ·online + (1 − τ)·target after every update, τ ∈ (0, 1].
    pub polyak_tau: f64,
    /// If set, the greedy evaluations score a slow average of the online actor, moved by this
    /// Polyak rate after every actor step, instead of the acting actor (docs/method.md §3,
    /// "Evaluated average"). Acting, learning and the run's data are unchanged by it.
    #[serde(default, skip_serializing_if = "Option::is_none")]
    pub eval_polyak_tau: Option<f64>,
    pub batch_size: usize,
    pub buffer_size: usize,
    /// Transitions collected (all instances together) before the first gradient update.
    pub learning_starts: usize,
    /// K: env steps per instance per `collect` call.
    pub rollout_steps: usize,
    /// U: gradient updates (critic and actor each) after each collect. Exclusive with
    /// `replay_ratio`; with neither, `replay_ratio` = 1.
    #[serde(default, skip_serializing_if = "Option::is_none")]
    pub updates_per_collect: Option<usize>,
    /// Sampled transitions per collected transition; U = round(ratio · K · N / batch), ≥ 1.
    #[serde(default, skip_serializing_if = "Option::is_none")]
    pub replay_ratio: Option<f64>,
    /// Clip each network's global gradient L2 norm to this. 0 disables clipping.
    pub max_grad_norm: f64,
    /// σ of Gaussian noise added to every acting action (then clipped to the box), on top of the
    /// strategy. 0 = off, as for the paper's three variants (docs/method.md §2).
    pub action_noise: f32,
    /// Size of the Softmax candidate set C(s) (μ(s) and `candidates − 1` perturbations).
    pub candidates: usize,
    /// σ_c of the candidates' Gaussian perturbation of μ(s).
    pub candidate_sigma: f32,
    /// Adam ε.
    pub adam_eps: f64,
    /// Decoupled weight decay of the critic's Adam (AdamW; the original DDPG regularised the
    /// critic with L2 weight decay). 0 = plain Adam.
    pub critic_weight_decay: f64,
    /// δ of a Huber critic loss (quadratic within ±δ of the target, linear beyond: one large TD
    /// error moves the critic no more than δ allows). 0 = the squared error of the original DDPG.
    pub critic_huber_delta: f64,
    /// Which actor (and critic, scoring the Softmax candidates) acts in the envs and is
    /// evaluated: `online` (the original DDPG) or `target`, the Polyak averages
    /// (docs/method.md §3, "Acting network").
    #[serde(skip_serializing_if = "ActingNetwork::is_online")]
    pub acting_network: ActingNetwork,
    /// A second critic and the clipped double-Q target min(Q'₁, Q'₂) (docs/method.md §3,
    /// "Twin critics"); false (the default) is the original DDPG's single critic.
    #[serde(skip_serializing_if = "is_default")]
    pub twin_critics: bool,
    /// σ of the target policy smoothing noise, in units of the action box's half-width
    /// (docs/method.md §3, "Target policy smoothing and delayed actor updates"); 0 (the default)
    /// is the original DDPG's unsmoothed target, TD3 uses 0.2.
    #[serde(skip_serializing_if = "is_default")]
    pub target_noise: f32,
    /// c: the smoothing noise is clipped to ±c half-widths before it is added (TD3: 0.5).
    #[serde(skip_serializing_if = "is_default_target_noise_clip")]
    pub target_noise_clip: f32,
    /// d: the actor steps and every target moves once per d critic steps (TD3's delayed policy
    /// updates: 2); 1 (the default) is the original DDPG.
    #[serde(skip_serializing_if = "is_one")]
    pub policy_delay: usize,
}

impl Default for DdpgConfig {
    /// The `[ddpg]` table of `configs/lunar-rb-ddpg.toml` (64-64 networks learned
    /// LunarLanderContinuous-v3 fastest in wall time of the sizes measured, BENCHMARKS.md) but for
    /// the learning-rate decay, which is off unless an `_end` rate is set: a default end would
    /// silently turn a user's own learning rate into a schedule.
    fn default() -> Self {
        Self {
            actor_hidden: vec![64, 64],
            critic_hidden: vec![64, 64],
            actor_learning_rate: 3e-4,
            critic_learning_rate: 3e-4,
            actor_learning_rate_end: None,
            critic_learning_rate_end: None,
            learning_rate_schedule: LrSchedule::Linear,
            gamma: 0.99,
            n_step: 1,
            polyak_tau: 0.005,
            eval_polyak_tau: None,
            batch_size: 256,
            buffer_size: 1_000_000,
            learning_starts: 20_000,
            rollout_steps: 4,
            updates_per_collect: None,
            replay_ratio: Some(2.0),
            max_grad_norm: 10.0,
            action_noise: 0.0,
            candidates: 16,
            candidate_sigma: 0.3,
            adam_eps: 1e-8,
            critic_weight_decay: 0.0,
            critic_huber_delta: 0.0,
            acting_network: ActingNetwork::Online,
            twin_critics: false,
            target_noise: 0.0,
            target_noise_clip: default_target_noise_clip(),
            policy_delay: 1,
        }
    }
}

impl DdpgConfig {
    /// Range checks; the message names the field (as `ddpg.<field>`) and the allowed range.
    pub fn validate(&self) -> Result<(), String> {
        self.loop_params().validate("ddpg")?;
        for (name, v) in [
            ("actor_learning_rate", Some(self.actor_learning_rate)),
            ("critic_learning_rate", Some(self.critic_learning_rate)),
            ("actor_learning_rate_end", self.actor_learning_rate_end),
            ("critic_learning_rate_end", self.critic_learning_rate_end),
            ("adam_eps", Some(self.adam_eps)),
        ] {
            let Some(v) = v else { continue };
            check_positive_f32(&format!("ddpg.{name}"), v)?;
        }
        check_schedule_has_end(
            "ddpg",
            self.learning_rate_schedule,
            self.actor_learning_rate_end.is_some() || self.critic_learning_rate_end.is_some(),
        )?;
        for (name, h) in [
            ("actor_hidden", &self.actor_hidden),
            ("critic_hidden", &self.critic_hidden),
        ] {
            crate::backend::MlpShape::check_hidden(&format!("ddpg.{name} ="), h)?;
        }
        if !(self.polyak_tau > 0.0 && self.polyak_tau <= 1.0) {
            return Err(format!(
                "ddpg.polyak_tau = {} is outside (0, 1]",
                self.polyak_tau
            ));
        }
        // The averages move in f32: a rate that rounds to 0 there never moves them.
        check_positive_f32("ddpg.polyak_tau", self.polyak_tau)?;
        if let Some(t) = self.eval_polyak_tau {
            if !(t > 0.0 && t <= 1.0) {
                return Err(format!("ddpg.eval_polyak_tau = {t} is outside (0, 1]"));
            }
            check_positive_f32("ddpg.eval_polyak_tau", t)?;
        }
        if !(self.max_grad_norm >= 0.0 && self.max_grad_norm.is_finite()) {
            return Err(format!(
                "ddpg.max_grad_norm = {} must be ≥ 0 (0 disables clipping)",
                self.max_grad_norm
            ));
        }
        if !(self.action_noise >= 0.0 && self.action_noise.is_finite()) {
            return Err(format!(
                "ddpg.action_noise = {} must be ≥ 0 (0 = off)",
                self.action_noise
            ));
        }
        if !(1..=256).contains(&self.candidates) {
            return Err(format!(
                "ddpg.candidates = {} is outside 1..=256",
                self.candidates
            ));
        }
        if !(self.critic_huber_delta >= 0.0 && (self.critic_huber_delta as f32).is_finite()) {
            return Err(format!(
                "ddpg.critic_huber_delta = {} must be ≥ 0 (0 = squared error)",
                self.critic_huber_delta
            ));
        }
        if !(self.critic_weight_decay >= 0.0 && self.critic_weight_decay.is_finite()) {
            return Err(format!(
                "ddpg.critic_weight_decay = {} must be ≥ 0",
                self.critic_weight_decay
            ));
        }
        if !(self.target_noise >= 0.0 && self.target_noise.is_finite()) {
            return Err(format!(
                "ddpg.target_noise = {} must be ≥ 0 (0 = off)",
                self.target_noise
            ));
        }
        if !(self.target_noise_clip > 0.0 && self.target_noise_clip.is_finite()) {
            return Err(format!(
                "ddpg.target_noise_clip = {} must be a finite number > 0",
                self.target_noise_clip
            ));
        }
        if self.target_noise == 0.0 && self.target_noise_clip != default_target_noise_clip() {
            return Err(format!(
                "ddpg.target_noise_clip = {} clips the target smoothing noise, which is off \
                 (ddpg.target_noise = 0); set target_noise > 0, or leave target_noise_clip out",
                self.target_noise_clip
            ));
        }
        if self.policy_delay == 0 {
            return Err("ddpg.policy_delay = 0 must be ≥ 1 (1 = every update)".into());
        }
        if !(self.candidate_sigma >= 0.0 && self.candidate_sigma.is_finite()) {
            return Err(format!(
                "ddpg.candidate_sigma = {} must be ≥ 0",
                self.candidate_sigma
            ));
        }
        Ok(())
    }

    /// The keys the training loop shares with `[dqn]`; with neither `updates_per_collect` nor
    /// `replay_ratio`, a replay ratio of 1.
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
            default_updates: Updates::Ratio(1.0),
        }
    }

    /// The checkpoint entries of the actor and the critic that this run's greedy evaluations
    /// scored: the acting pair, or with `eval_polyak_tau` the average actor beside the acting
    /// critic (`DdpgLearner::eval_weights`).
    pub fn eval_checkpoint_prefixes(&self) -> (&'static str, &'static str) {
        let (actor, critic) = self.acting_network.actor_critic_prefixes();
        match self.eval_polyak_tau {
            Some(_) => (EVAL_AVERAGE_ACTOR, critic),
            None => (actor, critic),
        }
    }

    /// The actor's shape: obs → hidden → action_dim.
    pub fn actor_shape(&self, obs_dim: usize, action_dim: usize) -> MlpShape {
        MlpShape::with_hidden(obs_dim, &self.actor_hidden, action_dim)
    }

    /// The critic's shape: (obs ++ action) → hidden → 1.
    pub fn critic_shape(&self, obs_dim: usize, action_dim: usize) -> MlpShape {
        MlpShape::with_hidden(obs_dim + action_dim, &self.critic_hidden, 1)
    }
}
