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

mod config;
#[cfg(test)]
pub(crate) mod tests;

pub use config::{DdpgConfig, EVAL_AVERAGE_ACTOR};

use super::nets::{
    check_same_updates, forward_flat, load_network_state, polyak, save_network_state, slot_row,
    target_copy, with_slot_row, NetError, QNetwork,
};
use super::replay_buffer::Batch;
use super::slots::{
    discounted, huber_elements, minibatch_size, non_finite, only_slot, slot_results, step_slots,
    SlotResults, Stepped, UpdateError, UpdateStats,
};
use crate::agents::adam::{Adam, AdamParams};
use crate::backend::MlpShape;
use crate::config::ActingNetwork;
use crate::envs::ActionBox;
use crate::rng::{Philox, Purpose};
use crate::snapshot::{Reader, SnapshotError, Writer};
use candle_core::{Device, Tensor, D};

/// Sub-stream tags of the two networks' initialisations.
const ACTOR_INIT_TAG: u32 = 0xAC70_0000;
const CRITIC_INIT_TAG: u32 = 0xC217_0000;
const CRITIC2_INIT_TAG: u32 = 0xC217_0002;

/// Sub-stream tag of the target policy smoothing noise (one per learner, from its run's seed).
const TARGET_NOISE_TAG: u32 = 0x7A26_0000;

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

    fn polyak(&self, tau: f64) -> candle_core::Result<()> {
        polyak(&self.target, self.net.params.as_tensor(), tau)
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
    /// With `eval_polyak_tau`: the slow average of the online actor that evaluations score.
    eval_actor: Option<Tensor>,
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
        let eval_actor = match cfg.eval_polyak_tau {
            Some(_) => Some(target_copy(actor.params.as_tensor())?),
            None => None,
        };
        Ok(Self {
            eval_actor,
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

    /// The flat actor ++ critic that learner `slot`'s greedy evaluations score: the acting
    /// weights, or with `eval_polyak_tau` the slow average of the actor beside the acting critic.
    pub fn eval_weights(&self, slot: usize) -> candle_core::Result<Vec<f32>> {
        let mut w = self.acting_weights(slot)?;
        if let Some(avg) = self.eval_actor_weights(slot)? {
            w[..avg.len()].copy_from_slice(&avg);
        }
        Ok(w)
    }

    /// Learner `slot`'s evaluated average actor, flat (with `eval_polyak_tau`).
    pub fn eval_actor_weights(&self, slot: usize) -> candle_core::Result<Option<Vec<f32>>> {
        self.eval_actor
            .as_ref()
            .map(|t| slot_row(t, slot))
            .transpose()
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
        if let Some(avg) = self.eval_actor_weights(slot)? {
            w.put(&avg);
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
        let na = self.actor.net.shape.num_params();
        if let Some(avg) = &mut self.eval_actor {
            let mut row = vec![0f32; na];
            r.fill(&mut row, "the evaluated average actor")?;
            *avg = with_slot_row(avg, slot, &row)
                .map_err(|e| r.invalid(format!("the evaluated average actor: {e}")))?;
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
            if let (Some(avg), Some(tau_e)) = (&self.eval_actor, self.cfg.eval_polyak_tau) {
                polyak(avg, self.actor.net.params.as_tensor(), tau_e)?;
            }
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
