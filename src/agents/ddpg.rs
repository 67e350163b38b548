//! The DDPG learner on candle (Lillicrap et al. 2016; docs/method.md §3): a deterministic actor
//! μ(s) with a tanh output scaled to the action box, a critic Q(s, a), target copies of both
//! moved by Polyak averaging, one Adam per network with its own learning rate, optional
//! gradient-norm clipping.
//!
//! Critic target (one step):  y = r + γ · (1 − terminated) · Q'(s', μ'(s'))
//! Critic loss:               mean (Q(s, a) − y)²  (or Huber with `critic_huber_delta` > 0)
//! Actor loss:                −mean Q(s, μ(s))   (the critic's parameters held fixed)
//! With `twin_critics` a second critic Q₂ learns on the same target, which bootstraps from
//! min(Q'₁, Q'₂)(s', μ'(s')) (Fujimoto et al. 2018's clipped double Q); Q₁ alone trains the
//! actor and is the critic the backends take.
//! With `target_noise` σ > 0 the target's action is smoothed (Fujimoto et al.'s target policy
//! smoothing): μ'(s') + clip(σ·h·n, −c·h, c·h), n ~ N(0, 1) per action dimension, h the box's
//! half-width and c `target_noise_clip`, then clipped to the box. With `policy_delay` d > 1 the
//! actor steps and the targets move after every d-th critic step only.
//! Termination does not bootstrap; truncation does, from the kept final observation `s'`.
//! With `n_step` > 1 the replay rows hold R = Σ_{k<m} γ^k r_{t+k} and γ^m, which replaces γ
//! (`n_step.rs`).
//!
//! Both networks keep their parameters in one flat `Var` in the [`MlpShape`] layout, as the
//! Q-network does (`nets.rs`): the acting weights the backends take are the actor's flat vector
//! followed by the critic's (the critic scores the Softmax candidates, docs/method.md §2).

use super::dqn::{ActingNetwork, UpdateError, UpdateStats};
use super::nets::{
    check_same_updates, forward_flat, load_network_state, polyak, save_network_state, slot_row,
    target_copy, NetError, QNetwork,
};
use super::replay_buffer::Batch;
use super::slots::{
    discounted, huber_elements, minibatch_size, non_finite, only_slot, slot_results, step_slots,
    SlotResults, Stepped,
};
use crate::agents::adam::{Adam, AdamParams};
use crate::backend::MlpShape;
use crate::config::{is_default, is_one, LoopParams, LrSchedule, Updates};
use crate::envs::ActionBox;
use crate::rng::{Philox, Purpose};
use crate::snapshot::{Reader, SnapshotError, Writer};
use candle_core::{Device, Tensor, D};
use serde::{Deserialize, Serialize};

/// Sub-stream tags of the two networks' initialisations.
const ACTOR_INIT_TAG: u32 = 0xAC70_0000;
const CRITIC_INIT_TAG: u32 = 0xC217_0000;
const CRITIC2_INIT_TAG: u32 = 0xC217_0002;

fn default_target_noise_clip() -> f32 {
    0.5
}

fn is_default_target_noise_clip(x: &f32) -> bool {
    *x == default_target_noise_clip()
}

/// Sub-stream tag of the target policy smoothing noise (one per learner, from its run's seed).
const TARGET_NOISE_TAG: u32 = 0x7A26_0000;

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
            if !(v > 0.0 && v.is_finite()) {
                return Err(format!("ddpg.{name} = {v} must be a finite number > 0"));
            }
        }
        for (name, h) in [
            ("actor_hidden", &self.actor_hidden),
            ("critic_hidden", &self.critic_hidden),
        ] {
            if h.is_empty() || h.contains(&0) {
                return Err(format!(
                    "ddpg.{name} = {h:?} must list at least one layer width, each ≥ 1"
                ));
            }
        }
        if !(self.polyak_tau > 0.0 && self.polyak_tau <= 1.0) {
            return Err(format!(
                "ddpg.polyak_tau = {} is outside (0, 1]",
                self.polyak_tau
            ));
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
        if !(self.critic_huber_delta >= 0.0 && self.critic_huber_delta.is_finite()) {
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

    /// The actor's shape: obs → hidden → action_dim.
    pub fn actor_shape(&self, obs_dim: usize, action_dim: usize) -> MlpShape {
        let mut sizes = vec![obs_dim];
        sizes.extend_from_slice(&self.actor_hidden);
        sizes.push(action_dim);
        MlpShape::new(sizes)
    }

    /// The critic's shape: (obs ++ action) → hidden → 1.
    pub fn critic_shape(&self, obs_dim: usize, action_dim: usize) -> MlpShape {
        let mut sizes = vec![obs_dim + action_dim];
        sizes.extend_from_slice(&self.critic_hidden);
        sizes.push(1);
        MlpShape::new(sizes)
    }
}

/// μ(s) of the actor whose flat parameters are `params`: the scaled tanh of the MLP's output.
/// Flat `[P]` with `obs` `[B, obs]`, or S stacked actors `[S, P]` with `obs` `[S, B, obs]`
/// (`nets::forward_flat`).
pub fn actor_forward(
    shape: &MlpShape,
    bounds: ActionBox,
    params: &Tensor,
    obs: &Tensor,
) -> candle_core::Result<Tensor> {
    let (mul, add) = bounds.tanh_scale();
    forward_flat(shape, params, obs)?
        .tanh()?
        .affine(mul as f64, add as f64)
}

/// Q(s, a) `[B]` of the critic whose flat parameters are `params` (`[S, B]` for S stacked
/// critics, as [`actor_forward`]).
pub fn critic_forward(
    shape: &MlpShape,
    params: &Tensor,
    obs: &Tensor,
    actions: &Tensor,
) -> candle_core::Result<Tensor> {
    let last = obs.rank() - 1;
    let x = Tensor::cat(&[obs, actions], last)?;
    forward_flat(shape, params, &x)?.squeeze(last)
}

/// One network (S stacked: one per slot) with its optimiser.
struct Trained {
    net: QNetwork,
    target: Tensor,
    opt: Adam,
}

impl Trained {
    fn new(net: QNetwork, lr: f64, eps: f64, weight_decay: f64) -> candle_core::Result<Self> {
        let target = target_copy(net.params.as_tensor())?;
        // Adam (Kingma & Ba 2015) with decoupled weight decay (0 = plain Adam).
        let opt = Adam::new(&net.params, AdamParams::new(lr, eps, weight_decay))?;
        Ok(Self { net, target, opt })
    }

    /// [`step_slots`] of this network.
    fn step(
        &mut self,
        losses: &Tensor,
        bad: &mut [Option<f32>],
        max_norm: f64,
    ) -> candle_core::Result<Option<Stepped>> {
        step_slots(&self.net.params, &mut self.opt, losses, bad, max_norm)
    }

    fn save_state(&self, w: &mut Writer, slot: usize) -> candle_core::Result<()> {
        save_network_state(w, &self.net, &self.target, &self.opt, slot)
    }

    fn load_state(
        &mut self,
        r: &mut Reader<'_>,
        slot: usize,
        what: &str,
    ) -> Result<(), SnapshotError> {
        load_network_state(r, &self.net, &mut self.target, &mut self.opt, slot, what)
    }

    fn polyak(&mut self, tau: f64) -> candle_core::Result<()> {
        self.target = polyak(&self.target, self.net.params.as_tensor(), tau)?;
        Ok(())
    }
}

/// The DDPG learner: actor, critic, their targets and optimisers, for S runs at once.
///
/// As the DQN learner, the networks of S independent learners (`sweep --batch-seeds`,
/// docs/design.md §M; S = 1 for a run on its own) are the rows of one `[S, P]` variable per
/// network: each layer is one batched matmul for all S, while each row's losses (means over its
/// own minibatch), gradient clips, Adam moments and targets are its own.
pub struct DdpgLearner {
    pub cfg: DdpgConfig,
    pub bounds: ActionBox,
    actor: Trained,
    critic: Trained,
    /// Q₂ with `twin_critics`: trained beside Q₁, read only by the target (clipped double Q).
    critic2: Option<Trained>,
    /// Slot s's stream of target policy smoothing noise (`target_noise`).
    target_noise_rngs: Vec<Philox>,
    updates: u64,
}

impl DdpgLearner {
    /// Fresh networks for an env with `obs_dim` observations and the action box `bounds`,
    /// initialised from sub-streams of `rng` (PyTorch's `nn.Linear` default, `nets::init_flat`).
    pub fn new(
        cfg: DdpgConfig,
        obs_dim: usize,
        bounds: ActionBox,
        rng: &Philox,
    ) -> Result<Self, NetError> {
        Self::stacked(cfg, obs_dim, bounds, std::slice::from_ref(rng))
    }

    /// `rngs.len()` learners side by side, learner s initialised from `rngs[s]` as
    /// [`DdpgLearner::new`] would.
    pub fn stacked(
        cfg: DdpgConfig,
        obs_dim: usize,
        bounds: ActionBox,
        rngs: &[Philox],
    ) -> Result<Self, NetError> {
        if rngs.is_empty() {
            return Err(NetError::Candle(candle_core::Error::Msg(
                "a stacked learner needs at least one network".into(),
            )));
        }
        let derive = |tag: u32| -> Vec<Philox> { rngs.iter().map(|r| r.derive(tag)).collect() };
        let actor = QNetwork::stacked(
            cfg.actor_shape(obs_dim, bounds.dim),
            &derive(ACTOR_INIT_TAG),
        )?;
        let new_critic = |tag: u32| -> Result<Trained, NetError> {
            let net = QNetwork::stacked(cfg.critic_shape(obs_dim, bounds.dim), &derive(tag))?;
            Ok(Trained::new(
                net,
                cfg.critic_learning_rate,
                cfg.adam_eps,
                cfg.critic_weight_decay,
            )?)
        };
        let critic = new_critic(CRITIC_INIT_TAG)?;
        let critic2 = if cfg.twin_critics {
            Some(new_critic(CRITIC2_INIT_TAG)?)
        } else {
            None
        };
        Ok(Self {
            actor: Trained::new(actor, cfg.actor_learning_rate, cfg.adam_eps, 0.0)?,
            critic,
            critic2,
            target_noise_rngs: derive(TARGET_NOISE_TAG),
            cfg,
            bounds,
            updates: 0,
        })
    }

    /// Learners side by side (1 unless `--batch-seeds`).
    pub fn slots(&self) -> usize {
        self.actor.net.slots()
    }

    pub fn actor_shape(&self) -> &MlpShape {
        &self.actor.net.shape
    }
    pub fn critic_shape(&self) -> &MlpShape {
        &self.critic.net.shape
    }

    /// Gradient updates applied so far (one critic and one actor step each).
    pub fn updates(&self) -> u64 {
        self.updates
    }

    /// The flat actor ++ critic learner `slot` acts with and its greedy evaluation scores: the
    /// online networks or their Polyak averages (`acting_network`, docs/method.md §3).
    pub fn acting_weights(&self, slot: usize) -> candle_core::Result<Vec<f32>> {
        match self.cfg.acting_network {
            ActingNetwork::Online => self.online_weights(slot),
            ActingNetwork::Target => self.target_weights(slot),
        }
    }

    /// Learner `slot`'s online actor ++ online critic, flat.
    pub fn online_weights(&self, slot: usize) -> candle_core::Result<Vec<f32>> {
        let mut w = self.actor.net.to_flat(slot)?;
        w.extend(self.critic.net.to_flat(slot)?);
        Ok(w)
    }

    /// Learner `slot`'s target actor ++ target critic, flat.
    pub fn target_weights(&self, slot: usize) -> candle_core::Result<Vec<f32>> {
        let mut w = slot_row(&self.actor.target, slot)?;
        w.extend(slot_row(&self.critic.target, slot)?);
        Ok(w)
    }

    /// Learner `slot`'s networks with their targets and optimisers, and the update count
    /// (`--resume`): what the same learner alone would write.
    pub fn save_state(&self, w: &mut Writer, slot: usize) -> candle_core::Result<()> {
        w.section("ddpg learner");
        w.put(&self.updates);
        self.actor.save_state(w, slot)?;
        for c in std::iter::once(&self.critic).chain(&self.critic2) {
            c.save_state(w, slot)?;
        }
        Ok(())
    }

    /// Restore what `save_state` wrote (a run alone, or one slot) into slot `slot` of a learner
    /// of the same shapes; the slots of a stack are restored in order, from runs at one update.
    pub fn load_state(&mut self, r: &mut Reader<'_>, slot: usize) -> Result<(), SnapshotError> {
        r.section("ddpg learner")?;
        let updates: u64 = r.get()?;
        check_same_updates(r, slot, updates, self.updates)?;
        self.actor.load_state(r, slot, "the actor")?;
        for (c, what) in self.critics_mut().zip(["the critic", "the second critic"]) {
            c.load_state(r, slot, what)?;
        }
        self.updates = updates;
        Ok(())
    }

    /// Replace online and target parameters (checkpoint restore) of a learner of one slot,
    /// each actor ++ critic.
    pub fn load(&mut self, online: &[f32], target: &[f32]) -> Result<(), NetError> {
        let na = self.actor.net.shape.num_params();
        let want = na + self.critic.net.shape.num_params();
        if self.slots() != 1 {
            return Err(NetError::Candle(candle_core::Error::Msg(format!(
                "a checkpoint restores one learner, not a stack of {}",
                self.slots()
            ))));
        }
        for v in [online, target] {
            if v.len() != want {
                return Err(NetError::ParamCount {
                    sizes: self.actor.net.shape.sizes.clone(),
                    expected: want,
                    got: v.len(),
                });
            }
        }
        self.actor.net.load_flat(&online[..na])?;
        self.critic.net.load_flat(&online[na..])?;
        self.actor.target = Tensor::from_slice(&target[..na], (1, na), &Device::Cpu)?;
        self.critic.target =
            Tensor::from_slice(&target[na..], (1, target.len() - na), &Device::Cpu)?;
        Ok(())
    }

    /// The (actor, critic) learning rates at run progress `frac` ∈ [0, 1]: the schedule from the
    /// configured rate to its `_end` value where one is set.
    pub fn learning_rates_at(&self, frac: f64) -> (f64, f64) {
        let c = &self.cfg;
        let at = |lr0: f64, end: Option<f64>| c.learning_rate_schedule.at(lr0, end, frac);
        (
            at(c.actor_learning_rate, c.actor_learning_rate_end),
            at(c.critic_learning_rate, c.critic_learning_rate_end),
        )
    }

    /// Set both optimisers' step sizes (the schedule calls this once per collect).
    pub fn set_learning_rates(&mut self, (actor, critic): (f64, f64)) {
        self.actor.opt.set_learning_rate(actor);
        for c in self.critics_mut() {
            c.opt.set_learning_rate(critic);
        }
    }

    /// Q₁, then Q₂ with twin critics: what every critic gets alike (learning rate, Polyak move,
    /// state).
    fn critics_mut(&mut self) -> impl Iterator<Item = &mut Trained> {
        std::iter::once(&mut self.critic).chain(self.critic2.as_mut())
    }

    /// The target networks' value of `next_obs` (`[S, B, obs]` → `[S, B]`) at update `step`:
    /// Q'(s', μ'(s')), or with twin critics min(Q'₁, Q'₂)(s', μ'(s')), the clipped double Q of
    /// Fujimoto et al. 2018 (docs/method.md §3, "Twin critics"); with `target_noise` the action
    /// is μ'(s') smoothed ([`DdpgLearner::target_noise`]) and clipped to the box.
    fn bootstrap(&self, next_obs: &Tensor, step: u64) -> candle_core::Result<Tensor> {
        let cshape = &self.critic.net.shape;
        let mut a_next = actor_forward(
            &self.actor.net.shape,
            self.bounds,
            &self.actor.target,
            next_obs,
        )?;
        if self.cfg.target_noise > 0.0 {
            let noise = self.target_noise(next_obs.dim(1)?, step)?;
            a_next = (a_next + noise)?.clamp(self.bounds.low, self.bounds.high)?;
        }
        let q1 = critic_forward(cshape, &self.critic.target, next_obs, &a_next)?;
        match &self.critic2 {
            Some(c2) => q1.minimum(&critic_forward(cshape, &c2.target, next_obs, &a_next)?),
            None => Ok(q1),
        }
    }

    /// The smoothing noise `[S, n, action_dim]` of update `step`: clip(σ·h·n, −c·h, c·h) with
    /// n ~ N(0, 1) normal j = dimension of (batch row, update, TargetNoise) in slot s's own
    /// stream (as `Philox::normals4` numbers them), so a learner in a stack draws what it would
    /// alone and a resumed run what the uninterrupted one did. The update's counter word is its
    /// number mod 2³².
    fn target_noise(&self, n: usize, step: u64) -> candle_core::Result<Tensor> {
        let ad = self.bounds.dim;
        let half = (self.bounds.high - self.bounds.low) / 2.0;
        let (sigma, clip) = (
            self.cfg.target_noise * half,
            self.cfg.target_noise_clip * half,
        );
        let mut v = Vec::with_capacity(self.target_noise_rngs.len() * n * ad);
        for rng in &self.target_noise_rngs {
            for row in 0..n as u32 {
                // One Philox call gives the normals of four dimensions.
                for block in 0..ad.div_ceil(4) {
                    let z = rng.normals4(row, step as u32, Purpose::TargetNoise, block as u32);
                    let dims = (ad - 4 * block).min(4);
                    v.extend(z[..dims].iter().map(|x| (sigma * x).clamp(-clip, clip)));
                }
            }
        }
        Tensor::from_vec(v, (self.target_noise_rngs.len(), n, ad), &Device::Cpu)
    }

    /// One update of a single learner on `b` (see [`DdpgLearner::update_slots`]).
    pub fn update(&mut self, b: &Batch) -> Result<UpdateStats, UpdateError> {
        only_slot(self.update_slots(std::slice::from_ref(b)))
    }

    /// One critic step, then one actor step, then both Polyak moves, of every learner, learner
    /// s on `batches[s]` (all of one size). A slot whose loss or gradient is not finite gets
    /// `NonFinite`; when every slot fails at a step, that step is not applied (nor what follows
    /// it: a single learner keeps its last good networks and its run stops with the checkpoint
    /// of its last evaluation); otherwise the good slots step and a failed slot's rows are no
    /// longer meaningful — its run has ended with the failure.
    pub fn update_slots(&mut self, batches: &[Batch]) -> Result<SlotResults, candle_core::Error> {
        let dev = Device::Cpu;
        let s = self.slots();
        let n = minibatch_size(batches, s)?;
        let (ashape, cshape) = (self.actor.net.shape.clone(), self.critic.net.shape.clone());
        let (d, ad) = (ashape.input(), self.bounds.dim);
        // Batch-major stacks (`nets::forward_flat`): slot s's rows are slice s.
        let cat = |f: fn(&Batch) -> &[f32]| -> Vec<f32> {
            batches.iter().flat_map(|b| f(b).iter().copied()).collect()
        };
        let obs = Tensor::from_vec(cat(|b| &b.obs), (s, n, d), &dev)?;
        let next_obs = Tensor::from_vec(cat(|b| &b.next_obs), (s, n, d), &dev)?;
        let actions = Tensor::from_vec(cat(|b| &b.actions_f32), (s, n, ad), &dev)?;
        let rewards = Tensor::from_vec(cat(|b| &b.rewards), (s, n), &dev)?;
        let not_term = Tensor::from_vec(cat(|b| &b.terminated), (s, n), &dev)?.affine(-1.0, 1.0)?;
        let step = self.updates + 1;
        let mut bad: Vec<Option<f32>> = vec![None; s];

        // Critic: regress Q(s, a) on the target networks' one-step value (no gradient there).
        let q_next = self.bootstrap(&next_obs, step)?;
        let y = (rewards + discounted(batches, (not_term * q_next)?, self.cfg.gamma)?)?.detach();
        let huber_delta = self.cfg.critic_huber_delta;
        let critic_losses = |net: &Trained| -> candle_core::Result<(Tensor, Tensor)> {
            let q = critic_forward(&cshape, net.net.params.as_tensor(), &obs, &actions)?;
            let losses = if huber_delta > 0.0 {
                huber_elements(&q, &y, huber_delta)?
            } else {
                (&q - &y)?.sqr()?
            }
            .mean(D::Minus1)?;
            Ok((q, losses))
        };
        let (q, losses) = critic_losses(&self.critic)?;
        let Some(critic) = self
            .critic
            .step(&losses, &mut bad, self.cfg.max_grad_norm)?
        else {
            return Ok(non_finite(&bad, step));
        };
        if let Some(c2) = &mut self.critic2 {
            let (_, losses2) = critic_losses(c2)?;
            if c2
                .step(&losses2, &mut bad, self.cfg.max_grad_norm)?
                .is_none()
            {
                return Ok(non_finite(&bad, step));
            }
        }

        // Delayed policy updates: the actor and the targets wait for `policy_delay` critic steps.
        if step.is_multiple_of(self.cfg.policy_delay as u64) {
            // Actor: ascend Q(s, μ(s)) with the (just updated) critic held fixed.
            let mu = actor_forward(
                &ashape,
                self.bounds,
                self.actor.net.params.as_tensor(),
                &obs,
            )?;
            let critic_fixed = self.critic.net.params.as_tensor().detach();
            let actor_losses = critic_forward(&cshape, &critic_fixed, &obs, &mu)?
                .mean(D::Minus1)?
                .neg()?;
            if self
                .actor
                .step(&actor_losses, &mut bad, self.cfg.max_grad_norm)?
                .is_none()
            {
                return Ok(non_finite(&bad, step));
            }

            let tau = self.cfg.polyak_tau;
            for c in self.critics_mut() {
                c.polyak(tau)?;
            }
            self.actor.polyak(tau)?;
        }
        self.updates = step;
        let q_mean = q.mean(D::Minus1)?.to_vec1::<f32>()?;
        Ok(slot_results(&bad, step, |i| UpdateStats {
            loss: critic.losses[i],
            grad_norm: critic.norms[i],
            q_mean: q_mean[i],
        }))
    }
}

#[cfg(test)]
pub(crate) mod tests {
    use super::*;

    pub(crate) const BOX1: ActionBox = ActionBox {
        dim: 1,
        low: -1.0,
        high: 1.0,
    };

    /// A small learner's config the unit tests share.
    pub(crate) fn cfg() -> DdpgConfig {
        DdpgConfig {
            actor_hidden: vec![16],
            critic_hidden: vec![32],
            actor_learning_rate: 3e-3,
            critic_learning_rate: 3e-3,
            gamma: 0.9,
            polyak_tau: 0.05,
            batch_size: 8,
            buffer_size: 8,
            max_grad_norm: 0.0,
            ..DdpgConfig::default()
        }
    }

    fn batch(obs: Vec<f32>, next: Vec<f32>, a: Vec<f32>, r: Vec<f32>, t: Vec<f32>) -> Batch {
        Batch {
            size: r.len(),
            obs,
            actions: Vec::new(),
            actions_f32: a,
            rewards: r,
            next_obs: next,
            terminated: t,
            discounts: Vec::new(),
        }
    }

    /// Two transitions of a 2-dimensional env with one action, the second terminating.
    fn two_rows() -> Batch {
        batch(
            vec![0.1, 0.2, 0.3, 0.4],
            vec![0.2, 0.1, 0.0, 0.3],
            vec![0.5, -0.5],
            vec![-1.0, 2.0],
            vec![0.0, 1.0],
        )
    }

    fn q_of(l: &DdpgLearner, s: &[f32], a: &[f32]) -> Vec<f32> {
        let dev = Device::Cpu;
        let n = a.len();
        let obs = Tensor::from_slice(s, (n, s.len() / n), &dev).unwrap();
        let act = Tensor::from_slice(a, (n, 1), &dev).unwrap();
        let critic = Tensor::new(l.critic.net.to_flat(0).unwrap(), &dev).unwrap();
        critic_forward(l.critic_shape(), &critic, &obs, &act)
            .unwrap()
            .to_vec1::<f32>()
            .unwrap()
    }

    fn mu_of(l: &DdpgLearner, s: &[f32]) -> Vec<f32> {
        let obs = Tensor::from_slice(s, (1, s.len()), &Device::Cpu).unwrap();
        let actor = Tensor::new(l.actor.net.to_flat(0).unwrap(), &Device::Cpu).unwrap();
        actor_forward(l.actor_shape(), l.bounds, &actor, &obs)
            .unwrap()
            .flatten_all()
            .unwrap()
            .to_vec1::<f32>()
            .unwrap()
    }

    /// A one-state MDP, reward 1 on every action, s' = s: the critic's fixed point is
    /// Q = 1/(1 − γ) = 10 without termination and Q = r = 1 when every row terminates; with an
    /// n-step discount of 0.5 on every row it is 1/(1 − 0.5) = 2.
    #[test]
    fn critic_converges_to_the_bellman_value_and_termination_cuts_the_bootstrap() {
        for (term, discounts, want) in [
            (0.0f32, vec![], 10.0f32),
            (1.0, vec![], 1.0),
            (0.0, vec![0.5; 8], 2.0),
        ] {
            let mut l = DdpgLearner::new(cfg(), 2, BOX1, &Philox::new(3)).unwrap();
            let s = [0.3f32, -0.6];
            let a: Vec<f32> = (0..8).map(|k| -0.9 + 0.25 * k as f32).collect();
            let mut b = batch(
                s.repeat(8),
                s.repeat(8),
                a.clone(),
                vec![1.0; 8],
                vec![term; 8],
            );
            b.discounts = discounts;
            for _ in 0..3000 {
                l.update(&b).unwrap();
            }
            for q in q_of(&l, &s.repeat(8), &a) {
                assert!((q - want).abs() < 0.5, "term={term}: Q = {q}, want {want}");
            }
        }
    }

    /// A bandit with r = −(a − 0.4)², every step terminal: the actor climbs the learned critic
    /// to μ(s) ≈ 0.4 (inside the box, away from the tanh's flat ends).
    #[test]
    fn actor_ascends_the_critic_to_the_best_action() {
        let mut l = DdpgLearner::new(cfg(), 2, BOX1, &Philox::new(5)).unwrap();
        let s = [0.5f32, 0.1];
        let a: Vec<f32> = (0..8).map(|k| -0.95 + 0.27 * k as f32).collect();
        let r: Vec<f32> = a.iter().map(|x| -(x - 0.4) * (x - 0.4)).collect();
        let b = batch(s.repeat(8), s.repeat(8), a, r, vec![1.0; 8]);
        for _ in 0..4000 {
            l.update(&b).unwrap();
        }
        let mu = mu_of(&l, &s)[0];
        assert!((mu - 0.4).abs() < 0.1, "μ(s) = {mu}");
    }

    /// The states of two learners alone, loaded into the slots of a stack: the stack's state of
    /// each slot is then theirs, bit for bit, also after further updates (a batch resumed,
    /// docs/design.md §S).
    #[test]
    fn states_saved_alone_load_into_the_slots_of_a_stack() {
        let b = two_rows();
        let state = |l: &DdpgLearner, slot: usize| {
            let mut w = Writer::default();
            l.save_state(&mut w, slot).unwrap();
            w.buf
        };
        let mut alone: Vec<DdpgLearner> = [11, 12]
            .map(|s| DdpgLearner::new(cfg(), 2, BOX1, &Philox::new(s)).unwrap())
            .into();
        for l in &mut alone {
            for _ in 0..3 {
                l.update(&b).unwrap();
            }
        }
        let rngs = [Philox::new(13), Philox::new(14)];
        let mut stack = DdpgLearner::stacked(cfg(), 2, BOX1, &rngs).unwrap();
        for (slot, l) in alone.iter().enumerate() {
            stack
                .load_state(&mut Reader::new(&state(l, 0)), slot)
                .unwrap();
        }
        for round in 0..2 {
            for (slot, l) in alone.iter().enumerate() {
                assert_eq!(
                    state(&stack, slot),
                    state(l, 0),
                    "slot {slot}, round {round}"
                );
            }
            stack.update_slots(&[b.clone(), b.clone()]).unwrap();
            for l in &mut alone {
                l.update(&b).unwrap();
            }
        }
    }

    /// Twin critics: the bootstrap is the smaller of the two target critics' values row by row
    /// (so below Q'₁ where Q'₂ is lower), Q₂ is initialised apart from Q₁ and trained, its state
    /// is saved and restored, and the acting weights are still actor ++ Q₁.
    #[test]
    fn twin_critics_bootstrap_from_the_smaller_target_value() {
        let twin = DdpgConfig {
            twin_critics: true,
            ..cfg()
        };
        let mut l = DdpgLearner::new(twin.clone(), 2, BOX1, &Philox::new(5)).unwrap();
        let single = DdpgLearner::new(cfg(), 2, BOX1, &Philox::new(5)).unwrap();
        assert_eq!(
            l.online_weights(0).unwrap(),
            single.online_weights(0).unwrap()
        );
        let dev = Device::Cpu;
        let s: Vec<f32> = (0..32).map(|k| (k as f32 * 0.37).sin()).collect();
        let next = Tensor::from_slice(&s, (1, 16, 2), &dev).unwrap();
        let row = |t: Tensor| t.flatten_all().unwrap().to_vec1::<f32>().unwrap();
        let q1 = row(single.bootstrap(&next, 1).unwrap());
        let c2 = l.critic2.as_ref().unwrap();
        let a_next = actor_forward(l.actor_shape(), l.bounds, &l.actor.target, &next).unwrap();
        let q2 = row(critic_forward(l.critic_shape(), &c2.target, &next, &a_next).unwrap());
        let both = row(l.bootstrap(&next, 1).unwrap());
        for ((b, x), y) in both.iter().zip(&q1).zip(&q2) {
            assert_eq!(*b, x.min(*y));
        }
        assert!(
            q1.iter().zip(&q2).any(|(x, y)| y < x),
            "Q'₂ below Q'₁ somewhere"
        );

        let c2_before = l.critic2.as_ref().unwrap().net.to_flat(0).unwrap();
        l.update(&two_rows()).unwrap();
        let c2 = l.critic2.as_ref().unwrap();
        assert_ne!(c2.net.to_flat(0).unwrap(), c2_before, "Q₂ is trained");
        let na = l.actor_shape().num_params();
        let acting = l.acting_weights(0).unwrap();
        assert_eq!(acting[na..], l.critic.net.to_flat(0).unwrap()[..]);

        let mut w = Writer::default();
        l.save_state(&mut w, 0).unwrap();
        let mut m = DdpgLearner::new(twin, 2, BOX1, &Philox::new(6)).unwrap();
        m.load_state(&mut Reader::new(&w.buf), 0).unwrap();
        assert_eq!(
            row(m.bootstrap(&next, 1).unwrap()),
            row(l.bootstrap(&next, 1).unwrap())
        );
        // A single-critic learner refuses a twin state rather than reading part of it.
        let mut one = DdpgLearner::new(cfg(), 2, BOX1, &Philox::new(6)).unwrap();
        let mut r = Reader::new(&w.buf);
        assert!(one.load_state(&mut r, 0).is_err() || r.finish().is_err());
    }

    /// Target policy smoothing: the noise of one update is N(0, σ·h) clipped to ±c·h (h the box's
    /// half-width), its own per update and per slot (a stacked slot draws what it would alone),
    /// and it moves the bootstrap, while σ = 0 leaves the target unsmoothed.
    #[test]
    fn target_policy_smoothing_draws_clipped_noise_per_update_and_slot() {
        let wide = ActionBox {
            dim: 2,
            low: -2.0,
            high: 2.0,
        };
        let smooth = DdpgConfig {
            target_noise: 0.2,
            target_noise_clip: 0.5,
            ..cfg()
        };
        let l = DdpgLearner::new(smooth.clone(), 2, wide, &Philox::new(14)).unwrap();
        let flat = |t: Tensor| t.flatten_all().unwrap().to_vec1::<f32>().unwrap();
        let n = 4000;
        let z = flat(l.target_noise(n, 7).unwrap());
        assert_eq!(z.len(), n * 2);
        assert!(z.iter().all(|x| x.abs() <= 1.0), "clipped to ±c·h = ±1");
        let clipped = z.iter().filter(|x| x.abs() == 1.0).count();
        // P(|N(0, 0.4)| > 1) = P(|N(0, 1)| > 2.5) ≈ 1.2 %.
        assert!(
            (40..=160).contains(&clipped),
            "{clipped} of {} clipped",
            z.len()
        );
        let inner: Vec<f64> = z
            .iter()
            .filter(|x| x.abs() < 1.0)
            .map(|&x| x as f64)
            .collect();
        let mean = inner.iter().sum::<f64>() / inner.len() as f64;
        let sd =
            (inner.iter().map(|x| (x - mean).powi(2)).sum::<f64>() / inner.len() as f64).sqrt();
        assert!(
            mean.abs() < 0.03 && (0.36..0.41).contains(&sd),
            "mean {mean}, sd {sd}"
        );
        assert_eq!(
            flat(l.target_noise(n, 7).unwrap()),
            z,
            "one update, one draw"
        );
        assert_ne!(
            flat(l.target_noise(n, 8).unwrap()),
            z,
            "a new draw per update"
        );

        let stack =
            DdpgLearner::stacked(smooth, 2, wide, &[Philox::new(13), Philox::new(14)]).unwrap();
        let both = flat(stack.target_noise(n, 7).unwrap());
        assert_eq!(
            both[n * 2..],
            z[..],
            "slot 1 draws what its learner alone does"
        );
        assert_ne!(both[..n * 2], z[..]);

        let plain = DdpgLearner::new(cfg(), 2, wide, &Philox::new(14)).unwrap();
        let s: Vec<f32> = (0..32).map(|k| (k as f32 * 0.37).sin()).collect();
        let next = Tensor::from_slice(&s, (1, 16, 2), &Device::Cpu).unwrap();
        let (q_smooth, q_plain) = (
            flat(l.bootstrap(&next, 1).unwrap()),
            flat(plain.bootstrap(&next, 1).unwrap()),
        );
        assert_eq!(
            l.online_weights(0).unwrap(),
            plain.online_weights(0).unwrap()
        );
        assert!(q_smooth.iter().zip(&q_plain).all(|(a, b)| a != b));
    }

    /// Delayed policy updates: with d = 2 the first update steps the critic only (actor and every
    /// target stay), the second steps the actor and moves the targets.
    #[test]
    fn a_policy_delay_steps_the_actor_and_targets_every_dth_update() {
        let delayed = DdpgConfig {
            policy_delay: 2,
            ..cfg()
        };
        let mut l = DdpgLearner::new(delayed, 2, BOX1, &Philox::new(4)).unwrap();
        let (online0, target0) = (l.online_weights(0).unwrap(), l.target_weights(0).unwrap());
        let na = l.actor_shape().num_params();
        l.update(&two_rows()).unwrap();
        let (online1, target1) = (l.online_weights(0).unwrap(), l.target_weights(0).unwrap());
        assert_eq!(online1[..na], online0[..na], "the actor waits");
        assert_ne!(online1[na..], online0[na..], "the critic steps");
        assert_eq!(target1, target0, "the targets wait");
        assert_eq!(l.updates(), 1);
        l.update(&two_rows()).unwrap();
        let (online2, target2) = (l.online_weights(0).unwrap(), l.target_weights(0).unwrap());
        assert_ne!(online2[..na], online1[..na], "the actor steps");
        assert_ne!(target2[..na], target1[..na]);
        assert_ne!(target2[na..], target1[na..]);
        assert_eq!(l.updates(), 2);

        let mut every = DdpgLearner::new(cfg(), 2, BOX1, &Philox::new(4)).unwrap();
        every.update(&two_rows()).unwrap();
        assert_ne!(every.online_weights(0).unwrap()[..na], online0[..na]);
    }

    #[test]
    fn targets_follow_by_polyak_and_acting_weights_are_actor_then_critic() {
        let mut l = DdpgLearner::new(cfg(), 2, BOX1, &Philox::new(7)).unwrap();
        let na = l.actor_shape().num_params();
        let nc = l.critic_shape().num_params();
        let w0 = l.online_weights(0).unwrap();
        assert_eq!(w0.len(), na + nc);
        assert_eq!(l.target_weights(0).unwrap(), w0, "targets start as copies");
        let b = two_rows();
        l.update(&b).unwrap();
        let (on, tg) = (l.online_weights(0).unwrap(), l.target_weights(0).unwrap());
        assert_ne!(on, w0, "both networks moved");
        for ((t, t0), o) in tg.iter().zip(&w0).zip(&on) {
            assert!((t - (0.05 * o + 0.95 * t0)).abs() < 1e-6);
        }
        // Targets record no gradient graph (a chain through every Polyak step would hold all
        // earlier targets in memory).
        l.update(&b).unwrap();
        assert!(!l.actor.target.track_op() && !l.critic.target.track_op());
        // load() restores both exactly.
        let mut m = DdpgLearner::new(cfg(), 2, BOX1, &Philox::new(8)).unwrap();
        m.load(&on, &tg).unwrap();
        assert_eq!(m.online_weights(0).unwrap(), on);
        assert_eq!(m.target_weights(0).unwrap(), tg);
        assert!(m.load(&on[1..], &tg).is_err());
        // acting_network = "target": the Polyak averages act, the online networks learn.
        let c = DdpgConfig {
            acting_network: ActingNetwork::Target,
            ..cfg()
        };
        let mut l = DdpgLearner::new(c, 2, BOX1, &Philox::new(7)).unwrap();
        l.update(&b).unwrap();
        assert_eq!(l.acting_weights(0).unwrap(), tg);
        assert_eq!(l.online_weights(0).unwrap(), on);
    }

    #[test]
    fn a_non_finite_loss_is_reported_and_not_applied() {
        let mut l = DdpgLearner::new(cfg(), 2, BOX1, &Philox::new(9)).unwrap();
        let good = batch(
            vec![0.1; 4],
            vec![0.1; 4],
            vec![0.0; 2],
            vec![1.0; 2],
            vec![0.0; 2],
        );
        l.update(&good).unwrap();
        let before = (l.online_weights(0).unwrap(), l.target_weights(0).unwrap());
        let bad = batch(
            vec![0.1; 4],
            vec![0.1; 4],
            vec![0.0; 2],
            vec![f32::NAN; 2],
            vec![0.0; 2],
        );
        match l.update(&bad) {
            Err(UpdateError::NonFinite { step, .. }) => assert_eq!(step, 2),
            other => panic!("expected NonFinite, got {other:?}"),
        }
        assert_eq!(
            (l.online_weights(0).unwrap(), l.target_weights(0).unwrap()),
            before
        );
        assert_eq!(l.updates(), 1);
    }

    #[test]
    fn the_tanh_output_is_scaled_to_the_box() {
        let b = ActionBox {
            dim: 1,
            low: -2.0,
            high: 6.0,
        };
        let l = DdpgLearner::new(cfg(), 2, b, &Philox::new(1)).unwrap();
        let (mul, add) = b.tanh_scale();
        assert_eq!((mul, add), (4.0, 2.0));
        let mu = mu_of(&l, &[100.0, -100.0])[0];
        assert!((-2.0..=6.0).contains(&mu), "{mu}");
    }

    #[test]
    fn validation_names_field_and_range() {
        let bad = |c: DdpgConfig| c.validate().unwrap_err();
        assert!(bad(DdpgConfig {
            gamma: 1.5,
            ..DdpgConfig::default()
        })
        .contains("ddpg.gamma = 1.5 is outside [0, 1]"));
        assert!(bad(DdpgConfig {
            polyak_tau: 0.0,
            ..DdpgConfig::default()
        })
        .contains("ddpg.polyak_tau"));
        assert!(bad(DdpgConfig {
            candidates: 0,
            ..DdpgConfig::default()
        })
        .contains("ddpg.candidates = 0"));
        assert!(bad(DdpgConfig {
            updates_per_collect: Some(4),
            replay_ratio: Some(1.0),
            ..DdpgConfig::default()
        })
        .contains("exclusive"));
        assert!(bad(DdpgConfig {
            actor_hidden: vec![],
            ..DdpgConfig::default()
        })
        .contains("ddpg.actor_hidden"));
        assert!(bad(DdpgConfig {
            critic_learning_rate_end: Some(-1.0),
            ..DdpgConfig::default()
        })
        .contains("ddpg.critic_learning_rate_end = -1"));
        for (c, want) in [
            (
                DdpgConfig {
                    target_noise: -0.1,
                    ..DdpgConfig::default()
                },
                "ddpg.target_noise = -0.1",
            ),
            (
                DdpgConfig {
                    target_noise_clip: 0.0,
                    ..DdpgConfig::default()
                },
                "ddpg.target_noise_clip = 0",
            ),
            (
                DdpgConfig {
                    policy_delay: 0,
                    ..DdpgConfig::default()
                },
                "ddpg.policy_delay = 0",
            ),
        ] {
            assert!(bad(c).contains(want), "{want}");
        }
        DdpgConfig::default().validate().unwrap();
        let l = DdpgLearner::new(
            DdpgConfig {
                actor_learning_rate: 1e-3,
                actor_learning_rate_end: Some(1e-4),
                critic_learning_rate: 2e-3,
                ..cfg()
            },
            2,
            BOX1,
            &Philox::new(0),
        )
        .unwrap();
        let (a, c) = l.learning_rates_at(0.5);
        assert!((a - 5.5e-4).abs() < 1e-12 && c == 2e-3, "{a} {c}");
        assert_eq!(l.learning_rates_at(3.0).0, 1e-4);
        // Neither updates_per_collect nor replay_ratio: replay_ratio 1.
        let c = DdpgConfig {
            replay_ratio: None,
            ..DdpgConfig::default()
        };
        assert_eq!(c.loop_params().updates_for(2560), 10);
    }
}
