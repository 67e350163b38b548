//! The host replay buffer (issue 5 §2): a ring of transitions, filled in bulk from a K × N
//! [`Rollout`] (no per-transition allocation), sampled uniformly with the run's Philox
//! generator. With n-step returns (`n_step` > 1) the rollouts pass through per-instance queues
//! first ([`NStep`]) and each row also keeps its bootstrap discount γ^m.
//!
//! Each transition is one row of whole cache lines (obs, next obs, action, reward, termination,
//! discount; docs/design.md §M): a sample reads rows at random out of gigabytes, so every
//! separate array it reads from costs a cache miss of its own, and one row costs one.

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

/// f32s in a 64-byte cache line: rows are whole lines, and row 0 starts on one.
const LINE: usize = 16;

/// Where a row's fields lie, in f32s from the row's start: obs `[d]`, next obs `[d]`, the
/// action (a discrete one as its u32 bits, else `[action_dim]`), reward, termination (0 or 1),
/// discount (γ^m with n-step returns; the slot is kept without them, as the padding to a whole
/// line holds it for every env here).
#[derive(Clone, Copy, Debug, PartialEq)]
struct RowLayout {
    obs_dim: usize,
    /// 0 for discrete actions, else the width of a continuous action.
    action_dim: usize,
    next_obs: usize,
    action: usize,
    reward: usize,
    terminated: usize,
    discount: usize,
    /// f32s per row, a whole number of cache lines.
    width: usize,
}

impl RowLayout {
    fn new(obs_dim: usize, action_dim: usize) -> Self {
        let action = 2 * obs_dim;
        let reward = action + action_dim.max(1);
        Self {
            obs_dim,
            action_dim,
            next_obs: obs_dim,
            action,
            reward,
            terminated: reward + 1,
            discount: reward + 2,
            width: (reward + 3).next_multiple_of(LINE),
        }
    }
}

/// Ring buffer of transitions.
#[derive(Clone, Debug)]
pub struct ReplayBuffer {
    capacity: usize,
    layout: RowLayout,
    len: usize,
    /// Next row to write.
    head: usize,
    /// `capacity` rows of `layout.width`, from `base` on (the rest pads row 0 to a line).
    rows: Vec<f32>,
    base: usize,
    /// The queues of steps waiting for their n rewards (None with one-step returns).
    n_step: Option<NStep>,
    rng: Philox,
    /// Sampling draws so far: the Philox step counter.
    draws: u64,
}

/// The rows go back to the process's keep (`memory::keep_for_reuse`): a sweep's next run of the
/// same config takes them instead of touching fresh memory.
impl Drop for ReplayBuffer {
    fn drop(&mut self) {
        keep_for_reuse(std::mem::take(&mut self.rows));
    }
}

impl ReplayBuffer {
    /// A ring of `capacity` transitions; `action_dim` = 0 stores discrete actions, d > 0
    /// continuous ones of width d (`Rollout::action_dim`).
    pub fn new(capacity: usize, obs_dim: usize, action_dim: usize, rng: Philox) -> Self {
        let layout = RowLayout::new(obs_dim, action_dim);
        let rows: Vec<f32> = huge_zeroed(capacity * layout.width + LINE);
        // The first f32 on a 64-byte boundary (an f32 vector is 4-byte aligned).
        let base = (rows.as_ptr() as usize).wrapping_neg() % 64 / 4;
        Self {
            capacity,
            layout,
            len: 0,
            head: 0,
            rows,
            base,
            n_step: None,
            rng,
            draws: 0,
        }
    }

    /// The same buffer storing n-step transitions of a rollout of `envs` instances (n ≥ 2; with
    /// n = 1 the buffer is unchanged).
    pub fn with_n_step(mut self, n: usize, gamma: f32, envs: usize) -> Self {
        if n > 1 {
            let (d, a) = (self.layout.obs_dim, self.layout.action_dim);
            self.n_step = Some(NStep::new(n, gamma, envs, d, a));
        }
        self
    }

    /// Bytes a buffer of `capacity` rows of these widths holds (what [`ReplayBuffer::new`]
    /// allocates).
    pub fn bytes_for(capacity: usize, obs_dim: usize, action_dim: usize) -> u64 {
        let width = RowLayout::new(obs_dim, action_dim).width as u64;
        (capacity as u64)
            .saturating_mul(width * 4)
            .saturating_add(4 * LINE as u64)
    }

    pub fn len(&self) -> usize {
        self.len
    }

    /// Bytes of the filled rows' fields (what [`ReplayBuffer::save_state`] writes, but for a few
    /// counters).
    pub fn filled_bytes(&self) -> u64 {
        let l = &self.layout;
        let per_row = 2 * l.obs_dim + l.action_dim.max(1) + 2 + self.n_step.is_some() as usize;
        (self.len as u64).saturating_mul(per_row as u64 * 4)
    }
    pub fn is_empty(&self) -> bool {
        self.len == 0
    }
    pub fn capacity(&self) -> usize {
        self.capacity
    }

    fn row(&self, i: usize) -> &[f32] {
        &self.rows[self.base + i * self.layout.width..][..self.layout.width]
    }

    fn row_mut(&mut self, i: usize) -> &mut [f32] {
        &mut self.rows[self.base + i * self.layout.width..][..self.layout.width]
    }

    /// `width` f32s from `offset` of each of the first `len` rows, one row after another: one
    /// field as the arrays of the snapshot format hold it.
    fn column(&self, offset: usize, width: usize) -> Vec<f32> {
        (0..self.len)
            .flat_map(|i| self.row(i)[offset..offset + width].iter().copied())
            .collect()
    }

    /// The inverse of [`Self::column`].
    fn set_column(&mut self, offset: usize, width: usize, values: &[f32]) {
        for (i, v) in values.chunks_exact(width).enumerate() {
            self.row_mut(i)[offset..offset + width].copy_from_slice(v);
        }
    }

    /// The stored rows, the ring position and the sampling counter (`vec-train --resume`,
    /// docs/design.md §S). Only the `len` filled rows are written, field by field (the format
    /// of a structure-of-arrays buffer, so older snapshots still load).
    pub fn save_state(&self, w: &mut Writer) {
        w.section("replay buffer");
        w.put(&self.len);
        w.put(&self.head);
        w.put(&self.draws);
        let l = self.layout;
        w.put_slice(&self.column(0, l.obs_dim));
        w.put_slice(&self.column(l.next_obs, l.obs_dim));
        if l.action_dim == 0 {
            let bits: Vec<u32> = self
                .column(l.action, 1)
                .iter()
                .map(|a| a.to_bits())
                .collect();
            w.put_slice(&bits);
        } else {
            w.put_slice(&self.column(l.action, l.action_dim));
        }
        w.put_slice(&self.column(l.reward, 1));
        w.put_slice(&self.column(l.terminated, 1));
        if let Some(q) = &self.n_step {
            w.put_slice(&self.column(l.discount, 1));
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
        let l = self.layout;
        let field = |r: &mut Reader<'_>, width: usize, what: &str| {
            let mut v = vec![0f32; len * width];
            r.fill(&mut v, what).map(|()| v)
        };
        let obs = field(r, l.obs_dim, "the replayed observations")?;
        let next_obs = field(r, l.obs_dim, "the replayed next observations")?;
        let actions = if l.action_dim == 0 {
            let mut bits = vec![0u32; len];
            r.fill(&mut bits, "the replayed actions")?;
            bits.into_iter().map(f32::from_bits).collect()
        } else {
            field(r, l.action_dim, "the replayed actions")?
        };
        let rewards = field(r, 1, "the replayed rewards")?;
        let terminated = field(r, 1, "the replayed termination flags")?;
        let discounts = match self.n_step.is_some() {
            true => Some(field(r, 1, "the replayed discounts")?),
            false => None,
        };
        if let Some(q) = &mut self.n_step {
            q.load_state(r)?;
        }
        self.len = len;
        self.set_column(0, l.obs_dim, &obs);
        self.set_column(l.next_obs, l.obs_dim, &next_obs);
        self.set_column(l.action, l.action_dim.max(1), &actions);
        self.set_column(l.reward, 1, &rewards);
        self.set_column(l.terminated, 1, &terminated);
        if let Some(d) = discounts {
            self.set_column(l.discount, 1, &d);
        }
        (self.head, self.draws) = (head, draws);
        Ok(())
    }

    /// Append every row of `r` (row t·N + i), overwriting the oldest rows once full. When the
    /// rollout alone exceeds the capacity, only its newest `capacity` rows are kept. With n-step
    /// returns the rows go through the queues and what they release is appended instead.
    pub fn insert(&mut self, r: &Rollout) {
        assert_eq!(
            r.action_dim, self.layout.action_dim,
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
        let (l, h) = (self.layout, self.head);
        let row = self.row_mut(h);
        row[..l.obs_dim].copy_from_slice(x.obs);
        row[l.next_obs..][..l.obs_dim].copy_from_slice(x.next_obs);
        if l.action_dim == 0 {
            row[l.action] = f32::from_bits(x.action);
        } else {
            row[l.action..][..l.action_dim].copy_from_slice(x.action_f32);
        }
        row[l.reward] = x.reward;
        row[l.terminated] = x.terminated as u32 as f32;
        row[l.discount] = x.discount;
        self.head = (h + 1) % self.capacity;
        self.len = (self.len + 1).min(self.capacity);
    }

    fn copy_rows(&mut self, r: &Rollout, src: usize, dst: usize, n: usize) {
        let l = self.layout;
        let d = l.obs_dim;
        for k in 0..n {
            let s = src + k;
            let row = self.row_mut(dst + k);
            row[..d].copy_from_slice(&r.obs[s * d..(s + 1) * d]);
            row[l.next_obs..][..d].copy_from_slice(&r.next_obs[s * d..(s + 1) * d]);
            if l.action_dim == 0 {
                row[l.action] = f32::from_bits(r.actions[s]);
            } else {
                let a = l.action_dim;
                row[l.action..][..a].copy_from_slice(&r.actions_f32[s * a..(s + 1) * a]);
            }
            row[l.reward] = r.rewards[s];
            row[l.terminated] = (r.terminated[s] != 0) as u32 as f32;
        }
    }

    /// Fill `b` with `size` rows drawn uniformly with replacement. Each Philox call gives four
    /// indices: counter = (draw low word, draw high word, Replay, 0) on the buffer's own key.
    pub fn sample(&mut self, size: usize, b: &mut Batch) {
        assert!(self.len > 0, "sample from an empty replay buffer");
        let l = self.layout;
        let (d, ad) = (l.obs_dim, l.action_dim);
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
        // The rows lie anywhere in gigabytes, so each copy below waits on memory; the row a few
        // ahead is requested first, so that the waits overlap.
        const AHEAD: usize = 8;
        for &idx in picks.iter().take(AHEAD) {
            self.prefetch_row(idx);
        }
        for (k, &idx) in picks.iter().enumerate() {
            if let Some(&next) = picks.get(k + AHEAD) {
                self.prefetch_row(next);
            }
            let row = self.row(idx);
            b.obs[k * d..(k + 1) * d].copy_from_slice(&row[..d]);
            b.next_obs[k * d..(k + 1) * d].copy_from_slice(&row[l.next_obs..][..d]);
            if ad == 0 {
                b.actions[k] = row[l.action].to_bits();
            } else {
                b.actions_f32[k * ad..(k + 1) * ad].copy_from_slice(&row[l.action..][..ad]);
            }
            b.rewards[k] = row[l.reward];
            b.terminated[k] = row[l.terminated];
            if discounted {
                b.discounts[k] = row[l.discount];
            }
        }
    }

    /// Ask the cache for row `idx` (a hint: it changes no value, and does nothing off x86-64).
    #[inline(always)]
    fn prefetch_row(&self, idx: usize) {
        #[cfg(target_arch = "x86_64")]
        {
            use std::arch::x86_64::{_mm_prefetch, _MM_HINT_T0};
            for line in self.row(idx).chunks(LINE) {
                // SAFETY: a prefetch reads nothing into the program and cannot fault; the
                // pointer is an element of the row besides.
                unsafe { _mm_prefetch::<_MM_HINT_T0>(line.as_ptr() as *const i8) };
            }
        }
        #[cfg(not(target_arch = "x86_64"))]
        let _ = idx;
    }
}

#[cfg(test)]
pub(crate) mod tests {
    use super::*;

    /// Which field [`ReplayBuffer::field`] reads.
    #[derive(Clone, Copy)]
    pub(crate) enum Field {
        Obs,
        NextObs,
        Action,
        Reward,
        Discount,
    }
    use Field::{Action as A, Discount as D, NextObs as N, Obs as O, Reward as R};

    impl ReplayBuffer {
        /// One field of the filled rows, in row order (a discrete action as its bits).
        pub(crate) fn field(&self, f: Field) -> Vec<f32> {
            let l = self.layout;
            match f {
                Field::Obs => self.column(0, l.obs_dim),
                Field::NextObs => self.column(l.next_obs, l.obs_dim),
                Field::Action => self.column(l.action, l.action_dim.max(1)),
                Field::Reward => self.column(l.reward, 1),
                Field::Discount => self.column(l.discount, 1),
            }
        }
    }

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
        assert_eq!(rb.field(R)[0], 104.0);
        assert_eq!(rb.field(R)[1], 105.0);
        assert_eq!(rb.field(R)[2], 2.0);
        assert_eq!(rb.field(R)[9], 103.0);
        // A rollout bigger than the ring keeps its last `capacity` rows.
        rb.insert(&rollout(4, 6, 1000.0));
        let mut kept = rb.field(R);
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
            assert_eq!(rb.field(O)[2 * i], first);
            assert_eq!(rb.field(A)[i].to_bits(), i as u32 % 3);
            assert_eq!(rb.field(R)[i], first + 0.5 * second);
            assert_eq!(rb.field(N)[2 * i], second + 0.5);
            assert_eq!(rb.field(D)[i], 0.25);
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
        for f in [R, D, N] {
            assert_eq!(back.field(f), rb.field(f));
        }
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
