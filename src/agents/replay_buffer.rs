//! The host replay buffer (issue 5 §2): a ring of structure-of-arrays buffers, filled in bulk
//! from a K × N [`Rollout`] with slice copies (no per-transition allocation), sampled uniformly
//! with the run's Philox generator. With n-step returns (`n_step` > 1) the rollouts pass through
//! per-instance queues first ([`NStep`]) and each row also keeps its bootstrap discount γ^m.

use super::n_step::{NStep, Ready};
use crate::backend::Rollout;
use crate::memory::{huge_zeroed, keep_for_reuse};
use crate::rng::{Philox, Purpose};
use crate::snapshot::{Reader, SnapshotError, Writer};

/// A sampled minibatch, SoA, reused across updates (no allocation after the first).
#[derive(Clone, Debug, Default)]
pub struct Batch {
    pub size: usize,
    pub obs: Vec<f32>,
    /// Discrete actions `[size]` (empty for a continuous buffer).
    pub actions: Vec<u32>,
    /// Continuous actions `[size × action_dim]` (empty for a discrete buffer).
    pub actions_f32: Vec<f32>,
    pub rewards: Vec<f32>,
    pub next_obs: Vec<f32>,
    /// 1.0 where the episode terminated: no bootstrap. Truncation is 0 here, so it bootstraps
    /// from `next_obs`, the kept final observation (design.md §Data flow, method.md §3).
    pub terminated: Vec<f32>,
    /// γ^m, the discount of each row's bootstrap, with n-step returns (docs/method.md §3,
    /// "n-step returns"); empty with one-step returns, whose discount is the learner's γ.
    pub discounts: Vec<f32>,
}

/// Ring buffer of transitions.
#[derive(Clone, Debug)]
pub struct ReplayBuffer {
    capacity: usize,
    obs_dim: usize,
    /// 0 for discrete actions, else the width of a continuous action.
    action_dim: usize,
    len: usize,
    /// Next row to write.
    head: usize,
    obs: Vec<f32>,
    next_obs: Vec<f32>,
    actions: Vec<u32>,
    actions_f32: Vec<f32>,
    rewards: Vec<f32>,
    terminated: Vec<f32>,
    /// γ^m per row (empty with one-step returns).
    discounts: Vec<f32>,
    /// The queues of steps waiting for their n rewards (None with one-step returns).
    n_step: Option<NStep>,
    rng: Philox,
    /// Sampling draws so far: the Philox step counter.
    draws: u64,
}

/// The arrays go back to the process's keep (`memory::keep_for_reuse`): a sweep's next run of
/// the same config takes them instead of touching fresh memory.
impl Drop for ReplayBuffer {
    fn drop(&mut self) {
        for v in [
            &mut self.obs,
            &mut self.next_obs,
            &mut self.actions_f32,
            &mut self.rewards,
            &mut self.terminated,
            &mut self.discounts,
        ] {
            keep_for_reuse(std::mem::take(v));
        }
        keep_for_reuse(std::mem::take(&mut self.actions));
    }
}

impl ReplayBuffer {
    /// A ring of `capacity` transitions; `action_dim` = 0 stores discrete actions, d > 0
    /// continuous ones of width d (`Rollout::action_dim`).
    pub fn new(capacity: usize, obs_dim: usize, action_dim: usize, rng: Philox) -> Self {
        let discrete = action_dim == 0;
        Self {
            capacity,
            obs_dim,
            action_dim,
            len: 0,
            head: 0,
            obs: huge_zeroed(capacity * obs_dim),
            next_obs: huge_zeroed(capacity * obs_dim),
            actions: huge_zeroed(if discrete { capacity } else { 0 }),
            actions_f32: huge_zeroed(capacity * action_dim),
            rewards: huge_zeroed(capacity),
            terminated: huge_zeroed(capacity),
            discounts: Vec::new(),
            n_step: None,
            rng,
            draws: 0,
        }
    }

    /// The same buffer storing n-step transitions of a rollout of `envs` instances (n ≥ 2; with
    /// n = 1 the buffer is unchanged).
    pub fn with_n_step(mut self, n: usize, gamma: f32, envs: usize) -> Self {
        if n > 1 {
            self.discounts = huge_zeroed(self.capacity);
            self.n_step = Some(NStep::new(n, gamma, envs, self.obs_dim, self.action_dim));
        }
        self
    }

    /// Bytes a buffer of `capacity` rows of these widths holds (what [`ReplayBuffer::new`]
    /// allocates).
    pub fn bytes_for(capacity: usize, obs_dim: usize, action_dim: usize, n_step: usize) -> u64 {
        let per_row = 2 * obs_dim + action_dim.max(1) + 2 + (n_step > 1) as usize;
        (capacity as u64).saturating_mul(per_row as u64 * 4)
    }

    pub fn len(&self) -> usize {
        self.len
    }

    /// Bytes of the filled rows (what [`ReplayBuffer::save_state`] writes, but for a few
    /// counters).
    pub fn filled_bytes(&self) -> u64 {
        Self::bytes_for(
            self.len,
            self.obs_dim,
            self.action_dim,
            if self.n_step.is_some() { 2 } else { 1 },
        )
    }
    pub fn is_empty(&self) -> bool {
        self.len == 0
    }
    pub fn capacity(&self) -> usize {
        self.capacity
    }

    /// The stored rows, the ring position and the sampling counter (`vec-train --resume`,
    /// docs/design.md §S). Only the `len` filled rows are written.
    pub fn save_state(&self, w: &mut Writer) {
        w.section("replay buffer");
        w.put(&self.len);
        w.put(&self.head);
        w.put(&self.draws);
        let (d, a) = (self.obs_dim, self.action_dim);
        let l = self.len;
        w.put_slice(&self.obs[..l * d]);
        w.put_slice(&self.next_obs[..l * d]);
        if a == 0 {
            w.put_slice(&self.actions[..l]);
        } else {
            w.put_slice(&self.actions_f32[..l * a]);
        }
        w.put_slice(&self.rewards[..l]);
        w.put_slice(&self.terminated[..l]);
        if let Some(q) = &self.n_step {
            w.put_slice(&self.discounts[..l]);
            q.save_state(w);
        }
    }

    /// Restore what `save_state` wrote into a buffer of the same capacity and widths.
    pub fn load_state(&mut self, r: &mut Reader<'_>) -> Result<(), SnapshotError> {
        r.section("replay buffer")?;
        let len: usize = r.get()?;
        let head: usize = r.get()?;
        let draws: u64 = r.get()?;
        // A full ring may have its head anywhere; a filling one writes at its end.
        if len > self.capacity
            || head >= self.capacity.max(1)
            || (len < self.capacity && head != len)
        {
            return Err(r.invalid(format!(
                "replay buffer of {len} rows with head {head} for a capacity of {}",
                self.capacity
            )));
        }
        let (d, a) = (self.obs_dim, self.action_dim);
        r.fill(&mut self.obs[..len * d], "the replayed observations")?;
        r.fill(
            &mut self.next_obs[..len * d],
            "the replayed next observations",
        )?;
        if a == 0 {
            r.fill(&mut self.actions[..len], "the replayed actions")?;
        } else {
            r.fill(&mut self.actions_f32[..len * a], "the replayed actions")?;
        }
        r.fill(&mut self.rewards[..len], "the replayed rewards")?;
        r.fill(
            &mut self.terminated[..len],
            "the replayed termination flags",
        )?;
        if let Some(q) = &mut self.n_step {
            r.fill(&mut self.discounts[..len], "the replayed discounts")?;
            q.load_state(r)?;
        }
        (self.len, self.head, self.draws) = (len, head, draws);
        Ok(())
    }

    /// Append every row of `r` (row t·N + i), overwriting the oldest rows once full. When the
    /// rollout alone exceeds the capacity, only its newest `capacity` rows are kept. With n-step
    /// returns the rows go through the queues and what they release is appended instead.
    pub fn insert(&mut self, r: &Rollout) {
        assert_eq!(
            r.action_dim, self.action_dim,
            "rollout and replay buffer disagree on the action width"
        );
        if let Some(mut q) = self.n_step.take() {
            q.fold(r, |x| self.push_ready(x));
            self.n_step = Some(q);
            return;
        }
        let rows = r.rows();
        let skip = rows.saturating_sub(self.capacity);
        let mut src = skip;
        while src < rows {
            let n = (rows - src).min(self.capacity - self.head);
            self.copy_rows(r, src, self.head, n);
            src += n;
            self.head = (self.head + n) % self.capacity;
            self.len = (self.len + n).min(self.capacity);
        }
    }

    /// Append one n-step transition.
    fn push_ready(&mut self, x: Ready<'_>) {
        let (d, a, h) = (self.obs_dim, self.action_dim, self.head);
        self.obs[h * d..(h + 1) * d].copy_from_slice(x.obs);
        self.next_obs[h * d..(h + 1) * d].copy_from_slice(x.next_obs);
        if a == 0 {
            self.actions[h] = x.action;
        } else {
            self.actions_f32[h * a..(h + 1) * a].copy_from_slice(x.action_f32);
        }
        self.rewards[h] = x.reward;
        self.terminated[h] = x.terminated as u32 as f32;
        self.discounts[h] = x.discount;
        self.head = (h + 1) % self.capacity;
        self.len = (self.len + 1).min(self.capacity);
    }

    fn copy_rows(&mut self, r: &Rollout, src: usize, dst: usize, n: usize) {
        let d = self.obs_dim;
        self.obs[dst * d..(dst + n) * d].copy_from_slice(&r.obs[src * d..(src + n) * d]);
        self.next_obs[dst * d..(dst + n) * d].copy_from_slice(&r.next_obs[src * d..(src + n) * d]);
        if self.action_dim == 0 {
            self.actions[dst..dst + n].copy_from_slice(&r.actions[src..src + n]);
        } else {
            let a = self.action_dim;
            self.actions_f32[dst * a..(dst + n) * a]
                .copy_from_slice(&r.actions_f32[src * a..(src + n) * a]);
        }
        self.rewards[dst..dst + n].copy_from_slice(&r.rewards[src..src + n]);
        for (t, &v) in self.terminated[dst..dst + n]
            .iter_mut()
            .zip(&r.terminated[src..src + n])
        {
            *t = (v != 0) as u32 as f32;
        }
    }

    /// Fill `b` with `size` rows drawn uniformly with replacement. Each Philox call gives four
    /// indices: counter = (draw low word, draw high word, Replay, 0) on the buffer's own key.
    pub fn sample(&mut self, size: usize, b: &mut Batch) {
        assert!(self.len > 0, "sample from an empty replay buffer");
        let (d, ad) = (self.obs_dim, self.action_dim);
        b.size = size;
        b.obs.resize(size * d, 0.0);
        b.next_obs.resize(size * d, 0.0);
        b.actions.resize(if ad == 0 { size } else { 0 }, 0);
        b.actions_f32.resize(size * ad, 0.0);
        b.rewards.resize(size, 0.0);
        b.terminated.resize(size, 0.0);
        let discounted = self.n_step.is_some();
        b.discounts.resize(if discounted { size } else { 0 }, 0.0);
        let len = self.len as u64;
        let mut picks = Vec::with_capacity(size);
        for block in 0..size.div_ceil(4) {
            let c = self.draws;
            self.draws += 1;
            let u = self
                .rng
                .u32x4(c as u32, (c >> 32) as u32, Purpose::Replay, 0);
            // Lemire's multiply-shift: uniform in 0..len (bias < len / 2^32).
            let n = (size - block * 4).min(4);
            picks.extend(u[..n].iter().map(|&x| ((x as u64 * len) >> 32) as usize));
        }
        // The rows lie anywhere in arrays of gigabytes, so each copy below waits on memory; the
        // loads of a row a few ahead are requested first, so that the waits overlap.
        const AHEAD: usize = 8;
        for &idx in picks.iter().take(AHEAD) {
            self.prefetch_row(idx);
        }
        for (k, &idx) in picks.iter().enumerate() {
            if let Some(&next) = picks.get(k + AHEAD) {
                self.prefetch_row(next);
            }
            b.obs[k * d..(k + 1) * d].copy_from_slice(&self.obs[idx * d..(idx + 1) * d]);
            b.next_obs[k * d..(k + 1) * d].copy_from_slice(&self.next_obs[idx * d..(idx + 1) * d]);
            if ad == 0 {
                b.actions[k] = self.actions[idx];
            } else {
                b.actions_f32[k * ad..(k + 1) * ad]
                    .copy_from_slice(&self.actions_f32[idx * ad..(idx + 1) * ad]);
            }
            b.rewards[k] = self.rewards[idx];
            b.terminated[k] = self.terminated[idx];
            if discounted {
                b.discounts[k] = self.discounts[idx];
            }
        }
    }

    /// Ask the cache for row `idx` of every array that `sample` copies from (a hint: it
    /// changes no value, and does nothing off x86-64).
    #[inline(always)]
    fn prefetch_row(&self, idx: usize) {
        #[cfg(target_arch = "x86_64")]
        {
            use std::arch::x86_64::{_mm_prefetch, _MM_HINT_T0};
            let (d, ad) = (self.obs_dim, self.action_dim);
            let at = |v: &[f32], i: usize| v.get(i).map(|x| x as *const f32 as *const i8);
            // An array this buffer does not use is empty: its `get` is None.
            let rows = [
                at(&self.obs, idx * d),
                at(&self.next_obs, idx * d),
                at(&self.actions_f32, idx * ad),
                at(&self.rewards, idx),
                at(&self.terminated, idx),
                at(&self.discounts, idx),
                self.actions.get(idx).map(|x| x as *const u32 as *const i8),
            ];
            for p in rows.into_iter().flatten() {
                // SAFETY: a prefetch reads nothing into the program and cannot fault; the
                // pointer is an element of the array besides.
                unsafe { _mm_prefetch::<_MM_HINT_T0>(p) };
            }
        }
        #[cfg(not(target_arch = "x86_64"))]
        let _ = idx;
    }
}

#[cfg(test)]
pub(crate) mod tests {
    use super::*;

    /// A rollout whose row r carries the value `base + r` everywhere.
    pub(crate) fn rollout(k: usize, n: usize, base: f32) -> Rollout {
        let rows = k * n;
        let d = 2;
        Rollout {
            k,
            n,
            obs_dim: d,
            action_dim: 0,
            actions_f32: Vec::new(),
            obs: (0..rows * d).map(|x| base + (x / d) as f32).collect(),
            next_obs: (0..rows * d).map(|x| base + (x / d) as f32 + 0.5).collect(),
            actions: (0..rows).map(|r| r as u32 % 3).collect(),
            rewards: (0..rows).map(|r| base + r as f32).collect(),
            terminated: (0..rows).map(|r| (r % 2) as u32).collect(),
            truncated: vec![0; rows],
            episode_return: vec![0.0; rows],
            episode_length: vec![0; rows],
            epsilon: vec![0.0; rows],
        }
    }

    #[test]
    fn ring_wraps_and_keeps_the_newest_rows() {
        let mut rb = ReplayBuffer::new(10, 2, 0, Philox::new(0));
        rb.insert(&rollout(2, 3, 0.0)); // rows 0..6
        assert_eq!(rb.len(), 6);
        rb.insert(&rollout(2, 3, 100.0)); // 4 fit, 2 wrap to the front
        assert_eq!(rb.len(), 10);
        assert_eq!(rb.head, 2);
        assert_eq!(rb.rewards[0], 104.0);
        assert_eq!(rb.rewards[1], 105.0);
        assert_eq!(rb.rewards[2], 2.0);
        assert_eq!(rb.rewards[9], 103.0);
        // A rollout bigger than the ring keeps its last `capacity` rows.
        rb.insert(&rollout(4, 6, 1000.0));
        let mut kept = rb.rewards.clone();
        kept.sort_by(f32::total_cmp);
        assert_eq!(
            kept,
            (14..24).map(|r| 1000.0 + r as f32).collect::<Vec<_>>()
        );
    }

    /// n = 2, γ = 0.5, three instances, no episode ends: after two steps each instance releases
    /// its first step with R = r₀ + 0.5·r₁, s′ the second step's next observation and γ² — in
    /// the buffer and in what it samples; a saved state carries the queued steps on.
    #[test]
    fn an_n_step_buffer_stores_what_its_queues_release_and_resumes_them() {
        let make = || ReplayBuffer::new(64, 2, 0, Philox::new(5)).with_n_step(2, 0.5, 3);
        let mut rb = make();
        let mut r = rollout(2, 3, 0.0);
        r.terminated = vec![0; 6];
        rb.insert(&r);
        assert_eq!(rb.len(), 3);
        for i in 0..3 {
            let (first, second) = (i as f32, (3 + i) as f32);
            assert_eq!(rb.obs[2 * i], first);
            assert_eq!(rb.actions[i], i as u32 % 3);
            assert_eq!(rb.rewards[i], first + 0.5 * second);
            assert_eq!(rb.next_obs[2 * i], second + 0.5);
            assert_eq!(rb.discounts[i], 0.25);
        }
        let mut b = Batch::default();
        rb.sample(8, &mut b);
        assert_eq!(b.discounts, vec![0.25; 8]);

        let mut w = Writer::default();
        rb.save_state(&mut w);
        let mut back = make();
        back.load_state(&mut Reader::new(&w.buf)).unwrap();
        let next = rollout(2, 3, 100.0);
        rb.insert(&next);
        back.insert(&next);
        assert_eq!((back.len, back.head), (rb.len, rb.head));
        assert_eq!(back.rewards, rb.rewards);
        assert_eq!(back.discounts, rb.discounts);
        assert_eq!(back.next_obs, rb.next_obs);
        // A one-step buffer leaves the queues unread (`resume::load` refuses such a file), and
        // queues of another n are refused.
        let mut one_step = ReplayBuffer::new(64, 2, 0, Philox::new(5));
        let mut rd = Reader::new(&w.buf);
        one_step.load_state(&mut rd).unwrap();
        assert!(rd.finish().is_err());
        let mut wrong = ReplayBuffer::new(64, 2, 0, Philox::new(5)).with_n_step(3, 0.5, 3);
        assert!(wrong.load_state(&mut Reader::new(&w.buf)).is_err());
    }

    #[test]
    fn samples_are_consistent_rows_and_cover_the_buffer() {
        let mut rb = ReplayBuffer::new(64, 2, 0, Philox::new(3));
        rb.insert(&rollout(4, 8, 0.0)); // 32 rows
        let mut b = Batch::default();
        let mut seen = [0usize; 32];
        for _ in 0..200 {
            rb.sample(30, &mut b);
            for k in 0..30 {
                let r = b.rewards[k];
                assert_eq!(b.obs[2 * k], r);
                assert_eq!(b.next_obs[2 * k + 1], r + 0.5);
                assert_eq!(b.actions[k], r as u32 % 3);
                assert_eq!(b.terminated[k], (r as usize % 2) as f32);
                seen[r as usize] += 1;
            }
        }
        // 6000 draws over 32 rows: every row ~187 times; a broken sampler misses rows.
        assert!(seen.iter().all(|&c| c > 100 && c < 300), "{seen:?}");
    }
}
