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
//! action and the others (docs/method.md §3, "Advantage learning"). With `quantiles` = K > 1
//! the network learns K quantiles of each action's return instead (QR-DQN, `quantiles.rs`).

mod config;
mod quantiles;
#[cfg(test)]
pub(crate) mod tests;

pub use config::{DqnConfig, MAX_QUANTILES};

use super::nets::{
    check_same_updates, forward_stacked, load_network_state, polyak, save_network_state, slot_row,
    target_copy, NetError, QNetwork,
};
use super::replay_buffer::Batch;
use super::slots::{
    discounted, huber_elements, minibatch_size, non_finite, only_slot, slot_results, step_slots,
    SlotResults, UpdateError, UpdateStats,
};
use crate::agents::adam::{Adam, AdamParams};
use crate::backend::MlpShape;
use crate::config::ActingNetwork;
use crate::rng::Philox;
use crate::snapshot::{Reader, SnapshotError, Writer};
use candle_core::{Device, Tensor, D};

/// The S minibatches of an update as the stacked tensors both losses read (`update_slots`):
/// observations feature-major `[S, d, n]`, actions `[S, 1, n]`, rewards and 1 − terminated
/// `[S, n]`.
struct Minibatches<'a> {
    batches: &'a [Batch],
    obs: Tensor,
    next_obs: Tensor,
    actions: Tensor,
    rewards: Tensor,
    not_term: Tensor,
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
    /// The learner's network: the acting shape, or with K quantiles K outputs per action.
    pub online: QNetwork,
    /// The network the backends act with and a checkpoint holds (`quantiles::fold`).
    acting_shape: MlpShape,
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
        let acting_shape = shape.clone();
        let online = QNetwork::stacked(quantiles::learner_shape(&shape, cfg.quantiles), rngs)?;
        let target = target_copy(online.params.as_tensor())?;
        // Plain Adam (Kingma & Ba 2015, no weight decay), as SB3/CleanRL use.
        let opt = Adam::new(
            &online.params,
            AdamParams::new(cfg.learning_rate, cfg.adam_eps, 0.0),
        )?;
        Ok(Self {
            cfg,
            online,
            acting_shape,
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

    /// The acting network's shape (what [`Self::acting_weights`] fills).
    pub fn shape(&self) -> &MlpShape {
        &self.acting_shape
    }

    /// The flat weights learner `slot` acts with and its greedy evaluation scores: the online
    /// network's or the Polyak-averaged target's (`acting_network`, docs/method.md §3).
    pub fn acting_weights(&self, slot: usize) -> candle_core::Result<Vec<f32>> {
        match self.cfg.acting_network {
            ActingNetwork::Online => self.online_weights(slot),
            ActingNetwork::Target => self.target_weights(slot),
        }
    }

    /// The online network as an acting network (`quantiles::fold`).
    pub fn online_weights(&self, slot: usize) -> candle_core::Result<Vec<f32>> {
        Ok(self.fold(self.online.to_flat(slot)?))
    }

    /// The target network as an acting network (`quantiles::fold`).
    pub fn target_weights(&self, slot: usize) -> candle_core::Result<Vec<f32>> {
        Ok(self.fold(slot_row(&self.target, slot)?))
    }

    fn fold(&self, flat: Vec<f32>) -> Vec<f32> {
        quantiles::fold(&self.online.shape, self.cfg.quantiles, flat)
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
        let actions: Vec<u32> = batches.iter().flat_map(|b| b.actions.clone()).collect();
        let m = Minibatches {
            batches,
            obs: Tensor::from_vec(features(|b| &b.obs), (s, d, n), &dev)?,
            next_obs: Tensor::from_vec(features(|b| &b.next_obs), (s, d, n), &dev)?,
            actions: Tensor::from_vec(actions, (s, 1, n), &dev)?,
            rewards: Tensor::from_vec(cat(|b| &b.rewards), (s, n), &dev)?,
            not_term: Tensor::from_vec(cat(|b| &b.terminated), (s, n), &dev)?.affine(-1.0, 1.0)?,
        };
        let (losses, q_sa) = if self.cfg.quantiles > 1 {
            self.quantile_losses(&m)?
        } else {
            self.expected_losses(&m)?
        };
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
                polyak(&self.target, self.online.params.as_tensor(), tau)?;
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

    /// Each slot's loss `[S]` and Q(s, a) `[S, n]` of the expected-value DQN: the Huber loss
    /// between Q_online(s, a) and the TD target (the module comment).
    fn expected_losses(&self, m: &Minibatches) -> candle_core::Result<(Tensor, Tensor)> {
        // Target side: no gradient (the target tensor is not a Var; the online forward on s'
        // for Double DQN is detached).
        let shape = &self.online.shape;
        let online = self.online.params.as_tensor();
        let q_next_t = forward_stacked(shape, &self.target, &m.next_obs)?;
        let next_v = if self.cfg.double_dqn {
            let q_next_online = forward_stacked(shape, online, &m.next_obs)?.detach();
            let a_star = q_next_online.argmax_keepdim(1)?;
            q_next_t.gather(&a_star, 1)?.squeeze(1)?
        } else {
            q_next_t.max(1)?
        };
        let mut y = (&m.rewards + discounted(m.batches, (&m.not_term * next_v)?, self.cfg.gamma)?)?;
        if self.cfg.advantage_alpha > 0.0 {
            // Advantage learning: y − α·(V_target(s) − Q_target(s, a)), V = max_b (docs/method.md
            // §3, "Advantage learning"). The gap is ≥ 0, so only non-greedy actions lose value.
            let q_t = forward_stacked(shape, &self.target, &m.obs)?;
            let gap = (q_t.max(1)? - q_t.gather(&m.actions, 1)?.squeeze(1)?)?;
            y = (y - gap.affine(self.cfg.advantage_alpha, 0.0)?)?;
        }
        let y = y.detach();

        let q = forward_stacked(shape, online, &m.obs)?;
        let q_sa = q.gather(&m.actions, 1)?.squeeze(1)?;
        // Each slot's loss is the mean over its own minibatch.
        let losses = huber_elements(&q_sa, &y, self.cfg.huber_delta)?.mean(D::Minus1)?;
        Ok((losses, q_sa))
    }

    /// Each slot's loss `[S]` and mean quantile at (s, a) `[S, n]` of QR-DQN (`quantiles.rs`):
    /// the K target samples y_j = r + γ·(1 − terminated)·z_j(s', a*) of the target network, a*
    /// the action of the largest mean (under the online network for Double DQN), against the
    /// online network's K quantiles at (s, a), with the quantile Huber loss at κ = `huber_delta`.
    fn quantile_losses(&self, m: &Minibatches) -> candle_core::Result<(Tensor, Tensor)> {
        let shape = &self.online.shape;
        let online = self.online.params.as_tensor();
        let (s, k) = (self.slots(), self.cfg.quantiles);
        let (a, n) = (self.acting_shape.output(), m.rewards.dim(1)?);
        let per_action = |z: Tensor| z.reshape((s, a, k, n));
        let z_next_t = per_action(forward_stacked(shape, &self.target, &m.next_obs)?)?;
        let a_star = if self.cfg.double_dqn {
            let z_next_online = per_action(forward_stacked(shape, online, &m.next_obs)?.detach())?;
            z_next_online.mean(2)?.argmax_keepdim(1)?
        } else {
            z_next_t.mean(2)?.argmax_keepdim(1)?
        };
        let z_next = quantiles::at_actions(&z_next_t, &a_star)?;
        let live = m.not_term.unsqueeze(1)?.broadcast_mul(&z_next)?;
        let y = m
            .rewards
            .unsqueeze(1)?
            .broadcast_add(&discounted(m.batches, live, self.cfg.gamma)?)?
            .detach();

        let z = per_action(forward_stacked(shape, online, &m.obs)?)?;
        let z_sa = quantiles::at_actions(&z, &m.actions)?;
        let losses = quantiles::quantile_huber_losses(&z_sa, &y, self.cfg.huber_delta)?;
        Ok((losses, z_sa.mean(1)?))
    }
}
