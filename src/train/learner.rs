//! The learner interface of the training loop (docs/design.md §D): the loop collects, inserts,
//! runs U updates and pushes the acting weights without knowing whether DQN or DDPG learns.

use crate::agents::ddpg::{DdpgLearner, EVAL_AVERAGE_ACTOR};
use crate::agents::dqn::DqnLearner;
use crate::agents::replay_buffer::{Batch, ReplayBuffer};
use crate::agents::slots::{SlotResults, UpdateError, UpdateStats};
use crate::agents::Algorithm;
use crate::backend::{ActorCritic, Policy};
use crate::config::TrainConfig;
use crate::eval::save_checkpoint;
use crate::rng::Philox;
use crate::snapshot::{Reader, SnapshotError, Writer};
use std::path::Path;

/// What the loop asks of a learner. A learner holds one run's networks, or S runs' side by side
/// (`sweep --batch-seeds`, docs/design.md §M): its *slots*, each learning as it would alone.
pub trait Learner: Send {
    fn algorithm(&self) -> Algorithm;
    /// Runs learning side by side: 1, or S under `--batch-seeds`.
    fn slots(&self) -> usize;
    /// One gradient update of every slot, slot s on `batches[s]`; a slot whose loss is not
    /// finite gets `NonFinite` (a single learner's update is then not applied).
    fn update(&mut self, batches: &[Batch]) -> Result<SlotResults, candle_core::Error>;
    /// The U updates of an iteration: `u` times, every live slot's minibatch from its own
    /// buffer (slot s samples `replays[s]` into `batches[s]`), then one [`Learner::update`]
    /// ([`updates_in_turn`]). [`Split`] runs each part's on its own thread.
    fn run_updates(
        &mut self,
        replays: &mut [ReplayBuffer],
        batches: &mut [Batch],
        u: usize,
        live: &[bool],
    ) -> Result<SlotOutcomes, candle_core::Error> {
        updates_in_turn(self, replays, batches, u, live)
    }
    /// Gradient updates applied so far.
    fn updates(&self) -> u64;
    /// Minibatch size of an update.
    fn batch_size(&self) -> usize;
    /// Move the learning-rate schedule to run progress `frac` ∈ [0, 1].
    fn set_progress(&mut self, frac: f64);
    /// The flat weights slot `slot` acts with (`Policy::num_params` long).
    fn acting_weights(&self, slot: usize) -> candle_core::Result<Vec<f32>>;
    /// The flat weights slot `slot`'s greedy evaluations score: the acting ones unless the
    /// learner keeps a separate average for them (DDPG's `eval_polyak_tau`).
    fn eval_weights(&self, slot: usize) -> candle_core::Result<Vec<f32>> {
        self.acting_weights(slot)
    }
    /// Write slot `slot`'s online and target networks to `path` (atomically).
    fn save_checkpoint(&self, slot: usize, path: &Path) -> anyhow::Result<()>;
    /// Slot `slot`'s networks, targets, optimiser moments and counters, exactly (`--resume`),
    /// as the same run alone would write them.
    fn save_state(&self, slot: usize, w: &mut Writer) -> candle_core::Result<()>;
    /// Restore a run's state file into slot `slot` (the slots of a batch in order, all saved
    /// at the same update).
    fn load_state(&mut self, slot: usize, r: &mut Reader<'_>) -> Result<(), SnapshotError>;
}

/// Per slot, what its U updates gave: the mean stats (None when U = 0), or its first failure.
pub type SlotOutcomes = Vec<Result<Option<UpdateStats>, UpdateError>>;

/// Run U updates of every live slot, each on a fresh minibatch of its own replay buffer. Per
/// slot: the mean stats, or its first failure. A slot that has ended keeps its last minibatch
/// (or takes the first live slot's, to match its size): the stacked learner computes its row,
/// and nothing reads it. Once no slot is live, no more updates are applied.
pub fn updates_in_turn<L: Learner + ?Sized>(
    learner: &mut L,
    replays: &mut [ReplayBuffer],
    batches: &mut [Batch],
    u: usize,
    live: &[bool],
) -> Result<SlotOutcomes, candle_core::Error> {
    let n = replays.len();
    let mut sums = vec![UpdateStats::default(); n];
    let mut failed: Vec<Option<UpdateError>> = (0..n).map(|_| None).collect();
    let mut alive = live.to_vec();
    for _ in 0..u {
        let Some(first) = alive.iter().position(|&a| a) else {
            break;
        };
        for i in 0..n {
            if alive[i] {
                replays[i].sample(learner.batch_size(), &mut batches[i]);
            }
        }
        for i in 0..n {
            if !alive[i] && batches[i].size != batches[first].size {
                batches[i] = batches[first].clone();
            }
        }
        for (i, r) in learner.update(batches)?.into_iter().enumerate() {
            if !alive[i] {
                continue;
            }
            match r {
                Ok(s) => {
                    sums[i].loss += s.loss;
                    sums[i].grad_norm += s.grad_norm;
                    sums[i].q_mean += s.q_mean;
                }
                Err(e) => {
                    failed[i] = Some(e);
                    alive[i] = false;
                }
            }
        }
    }
    Ok(failed
        .into_iter()
        .zip(sums)
        .map(|(f, sum)| match f {
            Some(e) => Err(e),
            None => Ok((u > 0).then(|| UpdateStats {
                loss: sum.loss / u as f32,
                grad_norm: sum.grad_norm / u as f32,
                q_mean: sum.q_mean / u as f32,
            })),
        })
        .collect())
}

impl Learner for DqnLearner {
    fn save_state(&self, slot: usize, w: &mut Writer) -> candle_core::Result<()> {
        DqnLearner::save_state(self, w, slot)
    }
    fn load_state(&mut self, slot: usize, r: &mut Reader<'_>) -> Result<(), SnapshotError> {
        DqnLearner::load_state(self, r, slot)
    }
    fn algorithm(&self) -> Algorithm {
        Algorithm::Dqn
    }
    fn slots(&self) -> usize {
        DqnLearner::slots(self)
    }
    fn update(&mut self, batches: &[Batch]) -> Result<SlotResults, candle_core::Error> {
        self.update_slots(batches)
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
    fn acting_weights(&self, slot: usize) -> candle_core::Result<Vec<f32>> {
        DqnLearner::acting_weights(self, slot)
    }
    fn save_checkpoint(&self, slot: usize, path: &Path) -> anyhow::Result<()> {
        let shape = self.shape();
        save_checkpoint(
            path,
            &[
                ("q", shape, &self.online_weights(slot)?),
                ("target", shape, &self.target_weights(slot)?),
            ],
        )
    }
}

impl Learner for DdpgLearner {
    fn save_state(&self, slot: usize, w: &mut Writer) -> candle_core::Result<()> {
        DdpgLearner::save_state(self, w, slot)
    }
    fn load_state(&mut self, slot: usize, r: &mut Reader<'_>) -> Result<(), SnapshotError> {
        DdpgLearner::load_state(self, r, slot)
    }
    fn algorithm(&self) -> Algorithm {
        Algorithm::Ddpg
    }
    fn slots(&self) -> usize {
        DdpgLearner::slots(self)
    }
    fn update(&mut self, batches: &[Batch]) -> Result<SlotResults, candle_core::Error> {
        self.update_slots(batches)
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
    fn acting_weights(&self, slot: usize) -> candle_core::Result<Vec<f32>> {
        DdpgLearner::acting_weights(self, slot)
    }
    fn eval_weights(&self, slot: usize) -> candle_core::Result<Vec<f32>> {
        DdpgLearner::eval_weights(self, slot)
    }
    fn save_checkpoint(&self, slot: usize, path: &Path) -> anyhow::Result<()> {
        let (a, c) = (self.actor_shape(), self.critic_shape());
        let online = self.online_weights(slot)?;
        let target = self.target_weights(slot)?;
        let na = a.num_params();
        let average = self.eval_actor_weights(slot)?;
        let mut entries = vec![
            ("actor", a, &online[..na]),
            ("critic", c, &online[na..]),
            ("actor_target", a, &target[..na]),
            ("critic_target", c, &target[na..]),
        ];
        if let Some(avg) = &average {
            entries.push((EVAL_AVERAGE_ACTOR, a, avg));
        }
        save_checkpoint(path, &entries)
    }
}

/// A learner of many slots split into parts that update on their own threads at once
/// (`--batch-seeds` on a machine with more than one core): part p holds slots
/// `first[p]..first[p + 1]` as one stacked learner. No part reads another's rows, so every slot
/// still learns as it would alone; the parts only share the wall clock.
struct Split {
    parts: Vec<Box<dyn Learner>>,
    /// First slot of each part, then the slot count.
    first: Vec<usize>,
}

impl Split {
    /// The index of the part holding `slot`.
    fn part_of(&self, slot: usize) -> candle_core::Result<usize> {
        let p = self.first.partition_point(|&f| f <= slot).saturating_sub(1);
        if p < self.parts.len() && slot < self.first[self.parts.len()] {
            Ok(p)
        } else {
            Err(candle_core::Error::Msg(format!(
                "slot {slot} of a learner of {} slots",
                self.first[self.parts.len()]
            )))
        }
    }

    /// The part holding `slot`, and the slot's index inside it.
    fn part(&self, slot: usize) -> candle_core::Result<(&dyn Learner, usize)> {
        let p = self.part_of(slot)?;
        Ok((self.parts[p].as_ref(), slot - self.first[p]))
    }

    /// An error unless `n` (of `what`) is one per slot.
    fn check_slots(&self, n: usize, what: &str) -> candle_core::Result<()> {
        if n == self.slots() {
            return Ok(());
        }
        Err(candle_core::Error::Msg(format!(
            "{n} {what} for {} slots",
            self.slots()
        )))
    }
}

/// `xs` cut at the parts' first slots (`Split::first`): part p's slots `first[p]..first[p + 1]`.
fn split_at_firsts<'a, T>(mut xs: &'a mut [T], first: &[usize]) -> Vec<&'a mut [T]> {
    first
        .windows(2)
        .map(|r| {
            let (head, rest) = std::mem::take(&mut xs).split_at_mut(r[1] - r[0]);
            xs = rest;
            head
        })
        .collect()
}

fn live_chunks<'a>(live: &'a [bool], first: &[usize]) -> Vec<&'a [bool]> {
    first.windows(2).map(|r| &live[r[0]..r[1]]).collect()
}

/// The parts' per-slot results in slot order, or the first part's error.
fn concat<T>(outs: Vec<Result<Vec<T>, candle_core::Error>>) -> Result<Vec<T>, candle_core::Error> {
    let mut all = Vec::new();
    for o in outs {
        all.extend(o?);
    }
    Ok(all)
}

impl Learner for Split {
    fn algorithm(&self) -> Algorithm {
        self.parts[0].algorithm()
    }
    fn slots(&self) -> usize {
        self.first[self.parts.len()]
    }
    fn update(&mut self, batches: &[Batch]) -> Result<SlotResults, candle_core::Error> {
        self.check_slots(batches.len(), "minibatches")?;
        let mut work: Vec<_> = self.parts.iter_mut().zip(self.first.windows(2)).collect();
        let outs = crate::parallel::map_chunked(&mut work, |(l, r)| l.update(&batches[r[0]..r[1]]));
        concat(outs)
    }
    /// Each part samples its own slots' buffers and updates them U times on its own thread:
    /// one thread per part per iteration, not per update, and the buffers' random reads split
    /// over the cores as well.
    fn run_updates(
        &mut self,
        replays: &mut [ReplayBuffer],
        batches: &mut [Batch],
        u: usize,
        live: &[bool],
    ) -> Result<SlotOutcomes, candle_core::Error> {
        self.check_slots(replays.len(), "replay buffers")?;
        self.check_slots(batches.len(), "minibatches")?;
        self.check_slots(live.len(), "live flags")?;
        let mut work: Vec<_> = self
            .parts
            .iter_mut()
            .zip(split_at_firsts(replays, &self.first))
            .zip(split_at_firsts(batches, &self.first))
            .zip(live_chunks(live, &self.first))
            .collect();
        let outs =
            crate::parallel::map_chunked(&mut work, |(((l, r), b), a)| l.run_updates(r, b, u, a));
        concat(outs)
    }
    /// A part whose slots have all failed stops counting; the live slots' parts agree.
    fn updates(&self) -> u64 {
        self.parts.iter().map(|l| l.updates()).max().unwrap_or(0)
    }
    fn batch_size(&self) -> usize {
        self.parts[0].batch_size()
    }
    fn set_progress(&mut self, frac: f64) {
        for l in &mut self.parts {
            l.set_progress(frac);
        }
    }
    fn acting_weights(&self, slot: usize) -> candle_core::Result<Vec<f32>> {
        let (l, i) = self.part(slot)?;
        l.acting_weights(i)
    }
    fn eval_weights(&self, slot: usize) -> candle_core::Result<Vec<f32>> {
        let (l, i) = self.part(slot)?;
        l.eval_weights(i)
    }
    fn save_checkpoint(&self, slot: usize, path: &Path) -> anyhow::Result<()> {
        let (l, i) = self.part(slot)?;
        l.save_checkpoint(i, path)
    }
    fn save_state(&self, slot: usize, w: &mut Writer) -> candle_core::Result<()> {
        let (l, i) = self.part(slot)?;
        l.save_state(i, w)
    }
    fn load_state(&mut self, slot: usize, r: &mut Reader<'_>) -> Result<(), SnapshotError> {
        let p = self.part_of(slot).map_err(|e| r.invalid(e.to_string()))?;
        let first = self.first[p];
        self.parts[p].load_state(slot - first, r)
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

/// A fresh learner for a validated config with one slot per entry of `rngs` (slot s's networks
/// initialised from `rngs[s]`; more than one slot under `sweep --batch-seeds`).
pub fn build_learner(cfg: &TrainConfig, rngs: &[Philox]) -> anyhow::Result<Box<dyn Learner>> {
    let env = cfg.env_id();
    match (cfg.algorithm(), policy_of(cfg)?) {
        (Algorithm::Dqn, Policy::Mlp { shape, .. }) => split_per_core(rngs, |chunk| {
            Ok(DqnLearner::stacked(cfg.dqn(), shape.clone(), chunk)?)
        }),
        (Algorithm::Ddpg, Policy::ActorCritic(_)) => {
            let b = env
                .action_space()
                .as_box()
                .ok_or_else(|| anyhow::anyhow!("{env} has discrete actions"))?;
            split_per_core(rngs, |chunk| {
                Ok(DdpgLearner::stacked(cfg.ddpg(), env.obs_dim(), b, chunk)?)
            })
        }
        (a, _) => anyhow::bail!("algorithm {a} does not fit {env}"),
    }
}

/// One stacked learner per core (at most one per slot), each updating on its own thread
/// ([`Split`]); one core or one slot: a single stacked learner.
fn split_per_core<L: Learner + 'static>(
    rngs: &[Philox],
    stacked: impl Fn(&[Philox]) -> anyhow::Result<L>,
) -> anyhow::Result<Box<dyn Learner>> {
    let parts = crate::parallel::max_threads().min(rngs.len()).max(1);
    if parts == 1 {
        return Ok(Box::new(stacked(rngs)?));
    }
    let per = rngs.len().div_ceil(parts);
    let mut split = Split {
        parts: Vec::new(),
        first: Vec::new(),
    };
    for (p, chunk) in rngs.chunks(per).enumerate() {
        split.first.push(p * per);
        split.parts.push(Box::new(stacked(chunk)?));
    }
    split.first.push(rngs.len());
    Ok(Box::new(split))
}

#[cfg(test)]
mod tests {
    use super::*;
    use crate::agents::ddpg::DdpgConfig;
    use crate::agents::dqn::DqnConfig;
    use crate::agents::slots::UpdateError;
    use crate::backend::MlpShape;

    /// Minibatch `k` of four transitions with two observations, both a discrete action (DQN
    /// reads it) and a continuous one (DDPG reads that); the first reward is `reward`.
    fn minibatch(k: u64, reward: f32) -> Batch {
        let u = |i: u64| ((i * 7919 + k * 104_729) % 1000) as f32 / 500.0 - 1.0;
        Batch {
            size: 4,
            obs: (0..8).map(u).collect(),
            actions: vec![0, 1, 2, k as u32 % 3],
            actions_f32: (16..20).map(u).collect(),
            rewards: vec![reward, -1.0, 0.5, -0.25],
            next_obs: (8..16).map(u).collect(),
            terminated: vec![0.0, 0.0, 1.0, 0.0],
            discounts: Vec::new(),
        }
    }

    fn state_of(l: &dyn Learner, slot: usize) -> Vec<u8> {
        let mut w = Writer::default();
        l.save_state(slot, &mut w).unwrap();
        w.buf
    }

    /// Learners stacked (`--batch-seeds`, docs/design.md §M) learn exactly as each alone: the same
    /// stats and acting weights bit for bit, the same resume state (networks, targets, Adam
    /// moments) byte for byte; a non-finite loss in one slot fails that slot only, and every slot
    /// failing applies nothing.
    fn check_stacked_is_alone(mut stacked: Box<dyn Learner>, mut alone: Vec<Box<dyn Learner>>) {
        let s = alone.len();
        assert_eq!(stacked.slots(), s);
        for step in 0..20u64 {
            let batches: Vec<Batch> = (0..s as u64)
                .map(|i| minibatch(step * 3 + i, -1.0))
                .collect();
            let got = stacked.update(&batches).unwrap();
            for (i, l) in alone.iter_mut().enumerate() {
                let want = l.update(&batches[i..=i]).unwrap().remove(0).unwrap();
                let g = got[i].as_ref().unwrap();
                assert_eq!(
                    (g.loss, g.grad_norm, g.q_mean),
                    (want.loss, want.grad_norm, want.q_mean)
                );
            }
        }
        for (i, l) in alone.iter().enumerate() {
            assert_eq!(
                stacked.acting_weights(i).unwrap(),
                l.acting_weights(0).unwrap()
            );
            assert_eq!(state_of(stacked.as_ref(), i), state_of(l.as_ref(), 0));
        }
        assert_ne!(
            stacked.acting_weights(0).unwrap(),
            stacked.acting_weights(1).unwrap(),
            "the slots are not copies"
        );
        // Slot 1's minibatch has a NaN reward: slot 1 fails, the others step as alone.
        let batches: Vec<Batch> = (0..s as u64)
            .map(|i| minibatch(100 + i, if i == 1 { f32::NAN } else { -1.0 }))
            .collect();
        let got = stacked.update(&batches).unwrap();
        assert!(matches!(
            got[1],
            Err(UpdateError::NonFinite { step: 21, .. })
        ));
        for i in (0..s).filter(|&i| i != 1) {
            alone[i].update(&batches[i..=i]).unwrap().remove(0).unwrap();
            assert!(got[i].is_ok());
            assert_eq!(
                state_of(stacked.as_ref(), i),
                state_of(alone[i].as_ref(), 0)
            );
        }
        assert_eq!(stacked.updates(), 21);
        // Every slot failing applies nothing.
        let before = state_of(stacked.as_ref(), 0);
        let nan: Vec<Batch> = (0..s as u64).map(|i| minibatch(i, f32::NAN)).collect();
        assert!(stacked.update(&nan).unwrap().iter().all(|r| r.is_err()));
        assert_eq!(state_of(stacked.as_ref(), 0), before);
        assert_eq!(stacked.updates(), 21);
        assert!(
            stacked.update(&batches[..s - 1]).is_err(),
            "one minibatch per slot"
        );
    }

    /// Three RNGs from `seed` and a maker of stacked DQN learners (Double DQN, Polyak) of a
    /// small net with `c`'s other settings.
    fn small_dqn(seed: u64, c: DqnConfig) -> (Vec<Philox>, impl Fn(&[Philox]) -> Box<dyn Learner>) {
        let shape = MlpShape::new(vec![2, 8, 8, 3]);
        let c = DqnConfig {
            hidden: vec![8, 8],
            polyak_tau: Some(0.1),
            double_dqn: true,
            ..c
        };
        let rngs: Vec<Philox> = (0..3).map(|s| Philox::new(seed + s)).collect();
        let mk = move |r: &[Philox]| -> Box<dyn Learner> {
            Box::new(DqnLearner::stacked(c.clone(), shape.clone(), r).unwrap())
        };
        (rngs, mk)
    }

    #[test]
    fn stacked_dqn_learners_are_each_learner_alone_and_fail_alone() {
        let c = DqnConfig {
            max_grad_norm: 0.5,
            ..crate::agents::dqn::tests::cfg()
        };
        let (rngs, mk) = small_dqn(40, c);
        check_stacked_is_alone(mk(&rngs), rngs.chunks(1).map(&mk).collect());
    }

    /// A learner split into parts on their own threads ([`Split`]) runs an iteration's U updates
    /// as one stack of all its slots does them in turn: every slot samples its own buffer, and
    /// the live slots end with the same stats and states. Slot 1 is not live; its part still
    /// updates slot 0.
    #[test]
    fn a_split_learner_runs_its_updates_as_one_stack_does_in_turn() {
        use crate::agents::replay_buffer::tests::rollout;
        let c = DqnConfig {
            batch_size: 4,
            ..crate::agents::dqn::tests::cfg()
        };
        let (rngs, mk) = small_dqn(70, c);
        let mut split = Split {
            parts: vec![mk(&rngs[..2]), mk(&rngs[2..])],
            first: vec![0, 2, 3],
        };
        let mut whole = mk(&rngs);
        let buffers = || -> Vec<ReplayBuffer> {
            (0..3u64)
                .map(|i| {
                    let mut b = ReplayBuffer::new(32, 2, 0, Philox::new(80 + i));
                    b.insert(&rollout(2, 5, i as f32 * 0.1));
                    b
                })
                .collect()
        };
        let (mut split_buffers, mut whole_buffers) = (buffers(), buffers());
        let (mut split_batches, mut whole_batches) =
            (vec![Batch::default(); 3], vec![Batch::default(); 3]);
        let live = [true, false, true];
        for _ in 0..3 {
            let got = split
                .run_updates(&mut split_buffers, &mut split_batches, 4, &live)
                .unwrap();
            let want = whole
                .run_updates(&mut whole_buffers, &mut whole_batches, 4, &live)
                .unwrap();
            for i in [0, 2] {
                let (g, w) = (
                    got[i].as_ref().unwrap().unwrap(),
                    want[i].as_ref().unwrap().unwrap(),
                );
                assert_eq!(
                    (g.loss, g.grad_norm, g.q_mean),
                    (w.loss, w.grad_norm, w.q_mean)
                );
            }
        }
        for i in [0, 2] {
            assert_eq!(state_of(&split, i), state_of(whole.as_ref(), i));
        }
        assert_eq!(split.updates(), 12);
        assert!(split
            .run_updates(&mut split_buffers[..2], &mut split_batches, 1, &live)
            .is_err());
    }

    #[test]
    fn stacked_ddpg_learners_are_each_learner_alone_and_fail_alone() {
        let c = DdpgConfig {
            max_grad_norm: 0.5,
            critic_huber_delta: 1.0,
            ..crate::agents::ddpg::tests::cfg()
        };
        let bounds = crate::agents::ddpg::tests::BOX1;
        let rngs: Vec<Philox> = (0..3).map(|s| Philox::new(60 + s)).collect();
        let mk = |r: &[Philox]| -> Box<dyn Learner> {
            Box::new(DdpgLearner::stacked(c.clone(), 2, bounds, r).unwrap())
        };
        check_stacked_is_alone(mk(&rngs), rngs.chunks(1).map(mk).collect());
    }
}
