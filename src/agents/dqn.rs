//! The DQN learner on candle (method.md §3; Mnih et al. 2015, with van Hasselt et al. 2016's
//! Double-DQN target as an option): online Q-network, target network (hard copy every
//! `target_update` updates, or Polyak averaging), Adam, Huber loss, gradient-norm clipping.
//!
//! TD target (one step):  y = r + γ · (1 − terminated) · Q_target(s', a*),
//!   a* = argmax_a Q_target(s', a)            (DQN)
//!   a* = argmax_a Q_online(s', a)            (Double DQN)
//! Termination does not bootstrap; truncation does, from the kept final observation `s'`.
//! With `n_step` > 1 the replay rows hold R = Σ_{k<m} γ^k r_{t+k} and γ^m, which replaces γ
//! (`n_step.rs`). With `advantage_alpha` = α > 0 the target is advantage learning's (Bellemare et
//! al. 2016): y − α·(max_b Q_target(s, b) − Q_target(s, a)), which widens the gap between the best
//! action and the others (docs/method.md §3, "Advantage learning").

use super::nets::{
    check_same_updates, forward_stacked, load_network_state, polyak, save_network_state, slot_row,
    target_copy, NetError, QNetwork,
};
use super::replay_buffer::Batch;
use super::slots::{
    discounted, huber_elements, minibatch_size, non_finite, only_slot, slot_results, step_slots,
    SlotResults,
};
use crate::agents::adam::{Adam, AdamParams};
use crate::backend::MlpShape;
use crate::config::{is_default, is_one, LoopParams, LrSchedule, Updates};
use crate::rng::Philox;
use crate::snapshot::{Reader, SnapshotError, Writer};
use candle_core::{Device, Tensor, D};
use serde::{Deserialize, Serialize};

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
    /// Which network acts in the envs and is evaluated greedily: `online` (classic DQN) or
    /// `target`, the Polyak average of the online weights (docs/method.md §3, "Acting network").
    pub acting_network: ActingNetwork,
    /// Adam ε (PyTorch default 1e-8).
    pub adam_eps: f64,
}

/// The network whose argmax acts and is evaluated (docs/method.md §3, "Acting network").
#[derive(Clone, Copy, Debug, Default, PartialEq, Eq, Serialize, Deserialize)]
#[serde(rename_all = "lowercase")]
pub enum ActingNetwork {
    #[default]
    Online,
    /// The Polyak-averaged target: the minibatch noise of single updates averaged out, so near-tied
    /// actions do not flip the greedy policy from one update to the next.
    Target,
}

impl ActingNetwork {
    /// The checkpoint entry holding these weights (`eval.rs: save_checkpoint`).
    pub fn checkpoint_prefix(self) -> &'static str {
        match self {
            ActingNetwork::Online => "q",
            ActingNetwork::Target => "target",
        }
    }

    /// DDPG's checkpoint entries of the actor and the critic these are.
    pub fn actor_critic_prefixes(self) -> (&'static str, &'static str) {
        match self {
            ActingNetwork::Online => ("actor", "critic"),
            ActingNetwork::Target => ("actor_target", "critic_target"),
        }
    }

    /// Whether this is the default (left out of a written `[ddpg]` table, so configs and resume
    /// states written before DDPG had the choice read the same).
    pub fn is_online(&self) -> bool {
        *self == ActingNetwork::Online
    }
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
            acting_network: ActingNetwork::Online,
            adam_eps: 1e-8,
        }
    }
}

impl DqnConfig {
    /// Range checks; the message names the field (as `dqn.<field>`) and the allowed range.
    pub fn validate(&self) -> Result<(), String> {
        self.loop_params().validate("dqn")?;
        if !(self.learning_rate > 0.0 && self.learning_rate.is_finite()) {
            return Err(format!(
                "dqn.learning_rate = {} must be a finite number > 0",
                self.learning_rate
            ));
        }
        if let Some(end) = self.learning_rate_end {
            if !(end > 0.0 && end.is_finite()) {
                return Err(format!(
                    "dqn.learning_rate_end = {end} must be a finite number > 0"
                ));
            }
        }
        if self.hidden.is_empty() || self.hidden.contains(&0) {
            return Err(format!(
                "dqn.hidden = {:?} must list at least one layer width, each ≥ 1",
                self.hidden
            ));
        }
        if self.target_update == 0 {
            return Err("dqn.target_update = 0 must be ≥ 1".into());
        }
        if let Some(t) = self.polyak_tau {
            if !(t > 0.0 && t <= 1.0) {
                return Err(format!("dqn.polyak_tau = {t} is outside (0, 1]"));
            }
        }
        if self.acting_network == ActingNetwork::Target && self.polyak_tau.is_none() {
            return Err(
                "dqn.acting_network = \"target\" needs dqn.polyak_tau: a target copied every \
                 target_update updates is only a stale copy of the online network, not an average"
                    .into(),
            );
        }
        if !(self.huber_delta > 0.0 && self.huber_delta.is_finite()) {
            return Err(format!(
                "dqn.huber_delta = {} must be a finite number > 0",
                self.huber_delta
            ));
        }
        if !(self.max_grad_norm >= 0.0 && self.max_grad_norm.is_finite()) {
            return Err(format!(
                "dqn.max_grad_norm = {} must be ≥ 0 (0 disables clipping)",
                self.max_grad_norm
            ));
        }
        if !(self.adam_eps > 0.0 && self.adam_eps.is_finite()) {
            return Err(format!("dqn.adam_eps = {} must be > 0", self.adam_eps));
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

    /// The Q-network shape for an env with `obs_dim` inputs and `n_actions` outputs.
    pub fn shape(&self, obs_dim: usize, n_actions: usize) -> MlpShape {
        let mut sizes = vec![obs_dim];
        sizes.extend_from_slice(&self.hidden);
        sizes.push(n_actions);
        MlpShape::new(sizes)
    }
}

/// What one gradient update measured.
#[derive(Clone, Copy, Debug, Default)]
pub struct UpdateStats {
    pub loss: f32,
    /// Global gradient L2 norm before clipping.
    pub grad_norm: f32,
    pub q_mean: f32,
}

/// Why an update could not be applied.
#[derive(Debug, thiserror::Error)]
pub enum UpdateError {
    /// The loss (or gradient norm) is NaN or infinite: the update was NOT applied.
    #[error("the loss is {value} at gradient update {step}; stopped before applying it")]
    NonFinite { step: u64, value: f32 },
    #[error(transparent)]
    Candle(#[from] candle_core::Error),
}

/// The DQN learner: online network + target parameters + Adam, for S runs at once.
///
/// The parameters of S independent learners (`sweep --batch-seeds`, docs/design.md §M; S = 1 for
/// a run on its own) are stacked as rows of one `[S, P]` variable: each layer is one batched
/// matmul for all S, while each row's loss (the mean over its own minibatch), gradient, norm clip,
/// Adam moments and target are its own — row s learns exactly as it would alone, since no
/// operation mixes rows.
pub struct DqnLearner {
    pub cfg: DqnConfig,
    pub online: QNetwork,
    /// Target parameters: a plain tensor (no gradient tracking), same stacked flat layout.
    target: Tensor,
    opt: Adam,
    updates: u64,
}

impl DqnLearner {
    /// One learner, its network initialised from `rng`.
    pub fn new(cfg: DqnConfig, shape: MlpShape, rng: &Philox) -> Result<Self, NetError> {
        Self::stacked(cfg, shape, std::slice::from_ref(rng))
    }

    /// `rngs.len()` learners side by side, learner s initialised from `rngs[s]`.
    pub fn stacked(cfg: DqnConfig, shape: MlpShape, rngs: &[Philox]) -> Result<Self, NetError> {
        if rngs.is_empty() {
            return Err(NetError::Candle(candle_core::Error::Msg(
                "a stacked learner needs at least one network".into(),
            )));
        }
        let online = QNetwork::stacked(shape, rngs)?;
        let target = target_copy(online.params.as_tensor())?;
        // Plain Adam (Kingma & Ba 2015, no weight decay), as SB3/CleanRL use.
        let opt = Adam::new(
            &online.params,
            AdamParams::new(cfg.learning_rate, cfg.adam_eps, 0.0),
        )?;
        Ok(Self {
            cfg,
            online,
            target,
            opt,
            updates: 0,
        })
    }

    /// Learners side by side (1 unless `--batch-seeds`).
    pub fn slots(&self) -> usize {
        self.online.slots()
    }

    /// The learning rate at run progress `frac` ∈ [0, 1] (the schedule to `learning_rate_end`,
    /// if one is set).
    pub fn learning_rate_at(&self, frac: f64) -> f64 {
        let c = &self.cfg;
        c.learning_rate_schedule
            .at(c.learning_rate, c.learning_rate_end, frac)
    }

    /// Set Adam's step size (the schedule calls this once per collect).
    pub fn set_learning_rate(&mut self, lr: f64) {
        self.opt.set_learning_rate(lr);
    }

    /// Gradient updates applied so far.
    pub fn updates(&self) -> u64 {
        self.updates
    }

    pub fn shape(&self) -> &MlpShape {
        &self.online.shape
    }

    /// The flat weights learner `slot` acts with and its greedy evaluation scores: the online
    /// network's or the Polyak-averaged target's (`acting_network`, docs/method.md §3).
    pub fn acting_weights(&self, slot: usize) -> candle_core::Result<Vec<f32>> {
        match self.cfg.acting_network {
            ActingNetwork::Online => self.online_weights(slot),
            ActingNetwork::Target => self.target_weights(slot),
        }
    }

    pub fn online_weights(&self, slot: usize) -> candle_core::Result<Vec<f32>> {
        self.online.to_flat(slot)
    }

    pub fn target_weights(&self, slot: usize) -> candle_core::Result<Vec<f32>> {
        slot_row(&self.target, slot)
    }

    /// Learner `slot`'s online and target parameters, Adam's state and the update count
    /// (`--resume`): what the same learner alone would write.
    pub fn save_state(&self, w: &mut Writer, slot: usize) -> candle_core::Result<()> {
        w.section("dqn learner");
        w.put(&self.updates);
        save_network_state(w, &self.online, &self.target, &self.opt, slot)
    }

    /// Restore what `save_state` wrote (a run alone, or one slot) into slot `slot` of a learner
    /// of the same shape; the slots of a stack are restored in order, from runs at one update.
    pub fn load_state(&mut self, r: &mut Reader<'_>, slot: usize) -> Result<(), SnapshotError> {
        r.section("dqn learner")?;
        let updates: u64 = r.get()?;
        check_same_updates(r, slot, updates, self.updates)?;
        load_network_state(
            r,
            &self.online,
            &mut self.target,
            &mut self.opt,
            slot,
            "the Q-network",
        )?;
        self.updates = updates;
        Ok(())
    }

    /// One gradient step of a single learner on `b`. A non-finite loss or gradient norm is
    /// reported and the step is not applied, so the parameters stay the last good ones.
    pub fn update(&mut self, b: &Batch) -> Result<UpdateStats, UpdateError> {
        only_slot(self.update_slots(std::slice::from_ref(b)))
    }

    /// One gradient step of every learner, learner s on `batches[s]` (all of one size). Each
    /// slot gets its stats, or `NonFinite` when its loss or gradient norm is not finite. When
    /// every slot fails nothing is applied (a single learner keeps its last good parameters);
    /// otherwise the good slots step and a failed slot's row is no longer meaningful — its run
    /// has ended with the failure.
    pub fn update_slots(&mut self, batches: &[Batch]) -> Result<SlotResults, candle_core::Error> {
        let dev = Device::Cpu;
        let shape = self.online.shape.clone();
        let (s, d) = (self.slots(), shape.input());
        let n = minibatch_size(batches, s)?;
        // The stacked forward is feature-major (`nets::forward_stacked`): observations go in as
        // `[S, d, n]`, Q-values come out as `[S, actions, n]`.
        let features = |f: fn(&Batch) -> &[f32]| -> Vec<f32> {
            let mut out = Vec::with_capacity(s * d * n);
            for b in batches {
                let x = f(b);
                for j in 0..d {
                    out.extend((0..n).map(|i| x[i * d + j]));
                }
            }
            out
        };
        let cat = |f: fn(&Batch) -> &[f32]| -> Vec<f32> {
            batches.iter().flat_map(|b| f(b).iter().copied()).collect()
        };
        let obs = Tensor::from_vec(features(|b| &b.obs), (s, d, n), &dev)?;
        let next_obs = Tensor::from_vec(features(|b| &b.next_obs), (s, d, n), &dev)?;
        let actions: Vec<u32> = batches.iter().flat_map(|b| b.actions.clone()).collect();
        let actions = Tensor::from_vec(actions, (s, 1, n), &dev)?;
        let rewards = Tensor::from_vec(cat(|b| &b.rewards), (s, n), &dev)?;
        let not_term = Tensor::from_vec(cat(|b| &b.terminated), (s, n), &dev)?.affine(-1.0, 1.0)?;

        // Target side: no gradient (the target tensor is not a Var; the online forward on s'
        // for Double DQN is detached).
        let online = self.online.params.as_tensor();
        let q_next_t = forward_stacked(&shape, &self.target, &next_obs)?;
        let next_v = if self.cfg.double_dqn {
            let q_next_online = forward_stacked(&shape, online, &next_obs)?.detach();
            let a_star = q_next_online.argmax_keepdim(1)?;
            q_next_t.gather(&a_star, 1)?.squeeze(1)?
        } else {
            q_next_t.max(1)?
        };
        let mut y = (rewards + discounted(batches, (not_term * next_v)?, self.cfg.gamma)?)?;
        if self.cfg.advantage_alpha > 0.0 {
            // Advantage learning: y − α·(V_target(s) − Q_target(s, a)), V = max_b (docs/method.md
            // §3, "Advantage learning"). The gap is ≥ 0, so only non-greedy actions lose value.
            let q_t = forward_stacked(&shape, &self.target, &obs)?;
            let gap = (q_t.max(1)? - q_t.gather(&actions, 1)?.squeeze(1)?)?;
            y = (y - gap.affine(self.cfg.advantage_alpha, 0.0)?)?;
        }
        let y = y.detach();

        let q = forward_stacked(&shape, online, &obs)?;
        let q_sa = q.gather(&actions, 1)?.squeeze(1)?;
        // Each slot's loss is the mean over its own minibatch.
        let losses = huber_elements(&q_sa, &y, self.cfg.huber_delta)?.mean(D::Minus1)?;
        let step = self.updates + 1;
        let mut bad = vec![None; s];
        let Some(stepped) = step_slots(
            &self.online.params,
            &mut self.opt,
            &losses,
            &mut bad,
            self.cfg.max_grad_norm,
        )?
        else {
            return Ok(non_finite(&bad, step));
        };
        self.updates = step;

        match self.cfg.polyak_tau {
            Some(tau) => {
                self.target = polyak(&self.target, self.online.params.as_tensor(), tau)?;
            }
            None => {
                if self.updates.is_multiple_of(self.cfg.target_update as u64) {
                    self.target = target_copy(self.online.params.as_tensor())?;
                }
            }
        }
        let q_mean = q_sa.mean(D::Minus1)?.to_vec1::<f32>()?;
        Ok(slot_results(&bad, step, |i| UpdateStats {
            loss: stepped.losses[i],
            grad_norm: stepped.norms[i],
            q_mean: q_mean[i],
        }))
    }
}

#[cfg(test)]
pub(crate) mod tests {
    use super::*;

    fn batch(obs: Vec<f32>, next: Vec<f32>, a: Vec<u32>, r: Vec<f32>, t: Vec<f32>) -> Batch {
        Batch {
            size: a.len(),
            obs,
            actions: a,
            actions_f32: Vec::new(),
            rewards: r,
            next_obs: next,
            terminated: t,
            discounts: Vec::new(),
        }
    }

    /// Two transitions of a 2-dimensional env, the second terminating.
    fn two_rows() -> Batch {
        batch(
            vec![0.1, 0.2, 0.3, 0.4],
            vec![0.2, 0.1, 0.0, 0.3],
            vec![0, 1],
            vec![-1.0, -1.0],
            vec![0.0, 1.0],
        )
    }

    /// A small learner's config the unit tests share.
    pub(crate) fn cfg() -> DqnConfig {
        DqnConfig {
            hidden: vec![8],
            learning_rate: 1e-2,
            gamma: 0.9,
            max_grad_norm: 0.0,
            ..DqnConfig::default()
        }
    }

    /// Train a learner of config `c` (hard target copies every 20 updates) on a one-state MDP,
    /// s' = s: four rows of actions 0, 1, 0, 1 with `rewards`, the termination flag `term` and
    /// the n-step `discounts` (empty: γ); the Q-values it ends with.
    fn one_state_q(c: DqnConfig, rewards: [f32; 4], term: f32, discounts: Vec<f32>) -> Vec<f32> {
        let c = DqnConfig {
            target_update: 20,
            ..c
        };
        let mut l = DqnLearner::new(c, MlpShape::new(vec![2, 8, 2]), &Philox::new(1)).unwrap();
        let s = vec![0.5f32, -0.5];
        let mut b = batch(
            s.repeat(4),
            s.repeat(4),
            vec![0, 1, 0, 1],
            rewards.to_vec(),
            vec![term; 4],
        );
        b.discounts = discounts;
        for _ in 0..4000 {
            l.update(&b).unwrap();
        }
        l.online
            .forward(&Tensor::from_slice(&s, (1, 2), &Device::Cpu).unwrap())
            .unwrap()
            .to_vec2::<f32>()
            .unwrap()
            .remove(0)
    }

    /// A one-state MDP: s' = s, reward 1, never terminating → Q* = 1/(1 − γ) = 10 for every
    /// action (γ = 0.9). With termination flagged on every row the target is r alone → Q* = 1.
    /// With an n-step discount of 0.5 on every row (the replay buffer's γ^m) the bootstrap takes
    /// it instead of γ → Q* = 1/(1 − 0.5) = 2.
    #[test]
    fn q_converges_to_the_bellman_fixed_point_and_termination_cuts_the_bootstrap() {
        for (term, discounts, want) in [
            (0.0f32, vec![], 10.0f32),
            (1.0, vec![], 1.0),
            (0.0, vec![0.5; 4], 2.0),
        ] {
            let q = one_state_q(cfg(), [1.0; 4], term, discounts);
            for a in 0..2 {
                assert!((q[a] - want).abs() < 0.3, "term={term}: Q={q:?}");
            }
        }
    }

    /// Advantage learning's fixed point in the one-state MDP where action 0 pays 1 and action 1
    /// pays 0, γ = 0.9: the best action keeps the Bellman value V = 1/(1 − γ) = 10, and the
    /// other's gap to it widens from (r₀ − r₁) = 1 to (r₀ − r₁)/(1 − α) — Q₁ = 9 with α = 0 and
    /// 8 with α = 0.5 (docs/method.md §3).
    #[test]
    fn advantage_learning_widens_the_action_gap_and_keeps_the_best_value() {
        for (alpha, want) in [(0.0, [10.0f32, 9.0]), (0.5, [10.0, 8.0])] {
            let c = DqnConfig {
                advantage_alpha: alpha,
                ..cfg()
            };
            let q = one_state_q(c, [1.0, 0.0, 1.0, 0.0], 0.0, vec![]);
            for a in 0..2 {
                assert!(
                    (q[a] - want[a]).abs() < 0.3,
                    "alpha={alpha}: Q={q:?}, want {want:?}"
                );
            }
        }
    }

    #[test]
    fn hard_target_update_copies_every_n_steps_and_polyak_blends() {
        let b = two_rows();
        let mut c = cfg();
        c.target_update = 3;
        let mut l = DqnLearner::new(c, MlpShape::new(vec![2, 8, 2]), &Philox::new(2)).unwrap();
        let t0 = l.target_weights(0).unwrap();
        l.update(&b).unwrap();
        l.update(&b).unwrap();
        assert_eq!(l.target_weights(0).unwrap(), t0, "no copy before step 3");
        l.update(&b).unwrap();
        assert_eq!(l.target_weights(0).unwrap(), l.acting_weights(0).unwrap());

        let mut c = cfg();
        c.polyak_tau = Some(0.25);
        let mut l = DqnLearner::new(c, MlpShape::new(vec![2, 8, 2]), &Philox::new(2)).unwrap();
        let t0 = l.target_weights(0).unwrap();
        l.update(&b).unwrap();
        let on = l.acting_weights(0).unwrap();
        for ((t, t0), o) in l.target_weights(0).unwrap().iter().zip(&t0).zip(&on) {
            assert!((t - (0.25 * o + 0.75 * t0)).abs() < 1e-6);
        }
        // The target records no gradient graph: otherwise every Polyak step would keep the
        // previous target alive (memory growing with the updates).
        l.update(&b).unwrap();
        assert!(!l.target.track_op());

        // Acting with the target: the pushed weights are the Polyak average, not the online net.
        let mut c = cfg();
        c.polyak_tau = Some(0.25);
        c.acting_network = ActingNetwork::Target;
        let mut l = DqnLearner::new(c, MlpShape::new(vec![2, 8, 2]), &Philox::new(2)).unwrap();
        l.update(&b).unwrap();
        assert_eq!(l.acting_weights(0).unwrap(), l.target_weights(0).unwrap());
        assert_ne!(l.acting_weights(0).unwrap(), l.online_weights(0).unwrap());
    }

    /// The states of two learners alone, loaded into the slots of a stack: the stack then holds
    /// and keeps learning exactly their networks (a batch resumed, docs/design.md §S).
    #[test]
    fn states_saved_alone_load_into_the_slots_of_a_stack() {
        let b = two_rows();
        let mut c = cfg();
        c.polyak_tau = Some(0.25);
        let shape = MlpShape::new(vec![2, 8, 2]);
        let mut alone: Vec<DqnLearner> = [5, 6]
            .map(|s| DqnLearner::new(c.clone(), shape.clone(), &Philox::new(s)).unwrap())
            .into();
        let mut states = Vec::new();
        for l in &mut alone {
            for _ in 0..3 {
                l.update(&b).unwrap();
            }
            let mut w = Writer::default();
            l.save_state(&mut w, 0).unwrap();
            states.push(w.buf);
        }
        let mut stack = DqnLearner::stacked(c, shape, &[Philox::new(7), Philox::new(8)]).unwrap();
        for (slot, st) in states.iter().enumerate() {
            stack.load_state(&mut Reader::new(st), slot).unwrap();
        }
        let both = [b.clone(), b.clone()];
        for round in 0..2 {
            for (slot, l) in alone.iter().enumerate() {
                assert_eq!(
                    stack.online_weights(slot).unwrap(),
                    l.online_weights(0).unwrap()
                );
                assert_eq!(
                    stack.target_weights(slot).unwrap(),
                    l.target_weights(0).unwrap()
                );
                let (mut a, mut s) = (Writer::default(), Writer::default());
                l.save_state(&mut a, 0).unwrap();
                stack.save_state(&mut s, slot).unwrap();
                assert_eq!(
                    a.buf, s.buf,
                    "slot {slot}, round {round}: the state, Adam's too"
                );
            }
            stack.update_slots(&both).unwrap();
            for l in &mut alone {
                l.update(&b).unwrap();
            }
        }
        // A state of another update count does not join the batch.
        alone[0].update(&b).unwrap();
        let mut w = Writer::default();
        alone[0].save_state(&mut w, 0).unwrap();
        let e = stack.load_state(&mut Reader::new(&w.buf), 1).unwrap_err();
        assert!(e.to_string().contains("gradient update"), "{e}");
    }

    #[test]
    fn non_finite_loss_is_reported_with_the_step_and_not_applied() {
        let mut l = DqnLearner::new(cfg(), MlpShape::new(vec![2, 8, 2]), &Philox::new(4)).unwrap();
        let good = batch(
            vec![0.1; 4],
            vec![0.1; 4],
            vec![0, 1],
            vec![-1.0; 2],
            vec![0.0; 2],
        );
        l.update(&good).unwrap();
        let before = l.acting_weights(0).unwrap();
        let bad = batch(
            vec![0.1; 4],
            vec![0.1; 4],
            vec![0, 1],
            vec![f32::NAN; 2],
            vec![0.0; 2],
        );
        match l.update(&bad) {
            Err(UpdateError::NonFinite { step, .. }) => assert_eq!(step, 2),
            other => panic!("expected NonFinite, got {other:?}"),
        }
        assert_eq!(l.acting_weights(0).unwrap(), before);
        assert_eq!(l.updates(), 1);
    }

    #[test]
    fn learning_rate_schedule_is_linear_from_start_to_end() {
        let c = DqnConfig {
            learning_rate: 1e-3,
            learning_rate_end: Some(1e-4),
            ..DqnConfig::default()
        };
        let l = DqnLearner::new(c, MlpShape::new(vec![2, 4, 2]), &Philox::new(0)).unwrap();
        assert_eq!(l.learning_rate_at(0.0), 1e-3);
        assert!((l.learning_rate_at(0.5) - 5.5e-4).abs() < 1e-12);
        assert_eq!(l.learning_rate_at(2.0), 1e-4);
        let flat = DqnLearner::new(
            DqnConfig::default(),
            MlpShape::new(vec![2, 4, 2]),
            &Philox::new(0),
        )
        .unwrap();
        assert_eq!(
            flat.learning_rate_at(0.7),
            DqnConfig::default().learning_rate
        );
    }

    #[test]
    fn validation_names_field_and_range() {
        let c = DqnConfig {
            gamma: 1.5,
            ..DqnConfig::default()
        };
        assert!(c
            .validate()
            .unwrap_err()
            .contains("dqn.gamma = 1.5 is outside [0, 1]"));
        let c = DqnConfig {
            buffer_size: 10,
            ..DqnConfig::default()
        };
        assert!(c.validate().unwrap_err().contains("dqn.buffer_size"));
        let c = DqnConfig {
            replay_ratio: Some(1.0),
            ..DqnConfig::default()
        };
        assert!(c.validate().unwrap_err().contains("exclusive"));
        let c = DqnConfig {
            acting_network: ActingNetwork::Target,
            ..DqnConfig::default()
        };
        assert!(c
            .validate()
            .unwrap_err()
            .contains("dqn.acting_network = \"target\" needs dqn.polyak_tau"));
        for alpha in [-0.1, 1.0, f64::NAN] {
            let c = DqnConfig {
                advantage_alpha: alpha,
                ..DqnConfig::default()
            };
            let e = c.validate().unwrap_err();
            assert!(
                e.contains("dqn.advantage_alpha") && e.contains("[0, 1)"),
                "{e}"
            );
        }
    }
}
