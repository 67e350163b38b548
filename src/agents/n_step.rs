//! n-step returns (docs/method.md §3, "n-step returns"; Sutton & Barto 2018 §7.1, the
//! multi-step targets of Hessel et al. 2018). Each instance's newest steps wait in a short queue
//! until n rewards are known, or until the episode ends, and then leave as one transition
//!
//!   (s_t, a_t, R = Σ_{k<m} γ^k r_{t+k}, s_{t+m}, terminated, γ^m)
//!
//! with m = n, or fewer at an episode's end: every step still queued there leaves with the rest
//! of the episode's rewards, the kept final observation as s′ and that step's termination flag.
//! The learner bootstraps with γ^m · (1 − terminated) instead of γ · (1 − terminated).

use crate::backend::Rollout;
use crate::snapshot::{Reader, SnapshotError, Writer};

/// One finished transition, borrowed from the queue and the rollout.
pub struct Ready<'a> {
    pub obs: &'a [f32],
    /// The discrete action (0 for a continuous one).
    pub action: u32,
    /// The continuous action (empty for a discrete one).
    pub action_f32: &'a [f32],
    /// R, the discounted sum of the m rewards.
    pub reward: f32,
    pub next_obs: &'a [f32],
    pub terminated: bool,
    /// γ^m, the bootstrap's discount.
    pub discount: f32,
}

/// The queues of the steps not yet n rewards old, one ring of n steps per instance.
#[derive(Clone, Debug)]
pub struct NStep {
    n: usize,
    gamma: f64,
    envs: usize,
    obs_dim: usize,
    /// 0 for discrete actions, else the width of a continuous action.
    action_dim: usize,
    /// `[envs × n × obs_dim]`
    obs: Vec<f32>,
    /// `[envs × n]` (empty for continuous actions)
    actions: Vec<u32>,
    /// `[envs × n × action_dim]`
    actions_f32: Vec<f32>,
    /// `[envs × n]`
    rewards: Vec<f32>,
    /// Each ring's oldest step and how many it holds.
    start: Vec<usize>,
    len: Vec<usize>,
}

impl NStep {
    /// Queues for `envs` instances; `n` ≥ 2 (n = 1 needs no queue).
    pub fn new(n: usize, gamma: f32, envs: usize, obs_dim: usize, action_dim: usize) -> Self {
        let discrete = action_dim == 0;
        Self {
            n,
            gamma: gamma as f64,
            envs,
            obs_dim,
            action_dim,
            obs: vec![0.0; envs * n * obs_dim],
            actions: vec![0; if discrete { envs * n } else { 0 }],
            actions_f32: vec![0.0; envs * n * action_dim],
            rewards: vec![0.0; envs * n],
            start: vec![0; envs],
            len: vec![0; envs],
        }
    }

    /// Queue the rollout's steps in time order (row t·N + i) and hand every transition that
    /// becomes ready to `emit`, oldest first per instance.
    pub fn fold(&mut self, r: &Rollout, mut emit: impl FnMut(Ready<'_>)) {
        assert_eq!(
            r.n, self.envs,
            "the n-step queues were made for another number of instances"
        );
        let d = self.obs_dim;
        for t in 0..r.k {
            for i in 0..r.n {
                let row = t * r.n + i;
                self.push(i, r, row);
                let next = &r.next_obs[row * d..(row + 1) * d];
                if r.done(row) {
                    let terminated = r.terminated[row] != 0;
                    while self.len[i] > 0 {
                        self.emit_oldest(i, next, terminated, &mut emit);
                    }
                    self.start[i] = 0;
                } else if self.len[i] == self.n {
                    self.emit_oldest(i, next, false, &mut emit);
                }
            }
        }
    }

    /// Append rollout row `row` to instance `i`'s ring (which has room: a full ring was emptied
    /// by one when it filled).
    fn push(&mut self, i: usize, r: &Rollout, row: usize) {
        let (n, d, a) = (self.n, self.obs_dim, self.action_dim);
        let q = i * n + (self.start[i] + self.len[i]) % n;
        self.obs[q * d..(q + 1) * d].copy_from_slice(&r.obs[row * d..(row + 1) * d]);
        if a == 0 {
            self.actions[q] = r.actions[row];
        } else {
            self.actions_f32[q * a..(q + 1) * a]
                .copy_from_slice(&r.actions_f32[row * a..(row + 1) * a]);
        }
        self.rewards[q] = r.rewards[row];
        self.len[i] += 1;
    }

    /// Emit instance `i`'s oldest queued step with the rewards of every step queued after it.
    fn emit_oldest(
        &mut self,
        i: usize,
        next_obs: &[f32],
        terminated: bool,
        emit: &mut impl FnMut(Ready<'_>),
    ) {
        let (n, d, a) = (self.n, self.obs_dim, self.action_dim);
        let (s, l) = (self.start[i], self.len[i]);
        let (mut ret, mut discount) = (0.0f64, 1.0f64);
        for k in 0..l {
            ret += discount * self.rewards[i * n + (s + k) % n] as f64;
            discount *= self.gamma;
        }
        let q = i * n + s;
        emit(Ready {
            obs: &self.obs[q * d..(q + 1) * d],
            action: if a == 0 { self.actions[q] } else { 0 },
            action_f32: &self.actions_f32[q * a..(q + 1) * a],
            reward: ret as f32,
            next_obs,
            terminated,
            discount: discount as f32,
        });
        self.start[i] = (s + 1) % n;
        self.len[i] = l - 1;
    }

    /// The queued steps (`--resume`, docs/design.md §S).
    pub fn save_state(&self, w: &mut Writer) {
        w.section("n-step queues");
        w.put(&self.n);
        w.put(&self.envs);
        w.put_slice(&self.start);
        w.put_slice(&self.len);
        w.put_slice(&self.obs);
        w.put_slice(&self.actions);
        w.put_slice(&self.actions_f32);
        w.put_slice(&self.rewards);
    }

    /// Restore what `save_state` wrote into queues of the same n, instances and widths.
    pub fn load_state(&mut self, r: &mut Reader<'_>) -> Result<(), SnapshotError> {
        r.section("n-step queues")?;
        let n: usize = r.get()?;
        let envs: usize = r.get()?;
        if (n, envs) != (self.n, self.envs) {
            return Err(r.invalid(format!(
                "n-step queues of n = {n} for {envs} instances, expected n = {} for {}",
                self.n, self.envs
            )));
        }
        r.fill(&mut self.start, "the n-step queue starts")?;
        r.fill(&mut self.len, "the n-step queue lengths")?;
        if self
            .start
            .iter()
            .zip(&self.len)
            .any(|(&s, &l)| s >= n || l >= n)
        {
            return Err(r.invalid("an n-step queue start or length outside 0..n".into()));
        }
        r.fill(&mut self.obs, "the queued observations")?;
        r.fill(&mut self.actions, "the queued actions")?;
        r.fill(&mut self.actions_f32, "the queued continuous actions")?;
        r.fill(&mut self.rewards, "the queued rewards")?;
        Ok(())
    }
}

#[cfg(test)]
mod tests {
    use super::*;

    /// One instance (N = 1), obs_dim 1: step t has observation t, action t, reward 1, next
    /// observation t + 1, and the flags given.
    fn steps(rewards: &[f32], terminated: &[u32], truncated: &[u32]) -> Rollout {
        let k = rewards.len();
        Rollout {
            k,
            n: 1,
            obs_dim: 1,
            action_dim: 0,
            obs: (0..k).map(|t| t as f32).collect(),
            actions: (0..k as u32).collect(),
            actions_f32: Vec::new(),
            rewards: rewards.to_vec(),
            next_obs: (0..k).map(|t| t as f32 + 1.0).collect(),
            terminated: terminated.to_vec(),
            truncated: truncated.to_vec(),
            episode_return: vec![0.0; k],
            episode_length: vec![0; k],
            epsilon: vec![0.0; k],
        }
    }

    type Row = (f32, u32, f32, f32, bool, f32);

    fn collect(q: &mut NStep, r: &Rollout) -> Vec<Row> {
        let mut out = Vec::new();
        q.fold(r, |x| {
            out.push((
                x.obs[0],
                x.action,
                x.reward,
                x.next_obs[0],
                x.terminated,
                x.discount,
            ))
        });
        out
    }

    #[test]
    fn returns_sum_n_rewards_and_an_episode_end_flushes_the_queue_with_shorter_ones() {
        let g = 0.5f32;
        let mut q = NStep::new(3, g, 1, 1, 0);
        // Steps 0..5 with rewards 1, 2, 4, 8, 16; step 4 terminates.
        let r = steps(&[1.0, 2.0, 4.0, 8.0, 16.0], &[0, 0, 0, 0, 1], &[0; 5]);
        let out = collect(&mut q, &r);
        let want: Vec<Row> = vec![
            (0.0, 0, 1.0 + 0.5 * 2.0 + 0.25 * 4.0, 3.0, false, 0.125),
            (1.0, 1, 2.0 + 0.5 * 4.0 + 0.25 * 8.0, 4.0, false, 0.125),
            // The terminal step flushes steps 2, 3, 4, each with s′ the final observation 5.
            (2.0, 2, 4.0 + 0.5 * 8.0 + 0.25 * 16.0, 5.0, true, 0.125),
            (3.0, 3, 8.0 + 0.5 * 16.0, 5.0, true, 0.25),
            (4.0, 4, 16.0, 5.0, true, 0.5),
        ];
        assert_eq!(out, want);
    }

    #[test]
    fn a_truncated_episode_flushes_unterminated_and_a_queue_carries_over_rollouts() {
        let g = 0.5f32;
        let mut q = NStep::new(3, g, 1, 1, 0);
        // Two steps: nothing is ready yet; the queue carries them into the next rollout.
        assert!(collect(&mut q, &steps(&[1.0, 1.0], &[0, 0], &[0, 0])).is_empty());
        // The next rollout's steps are numbered 0.. again; its second step is truncated.
        let out = collect(&mut q, &steps(&[1.0, 1.0], &[0, 0], &[0, 1]));
        let want: Vec<Row> = vec![
            (0.0, 0, 1.75, 1.0, false, 0.125),
            (1.0, 1, 1.75, 2.0, false, 0.125),
            (0.0, 0, 1.5, 2.0, false, 0.25),
            (1.0, 1, 1.0, 2.0, false, 0.5),
        ];
        assert_eq!(out, want);
    }

    #[test]
    fn instances_queue_apart_and_a_saved_queue_continues_the_same() {
        let mut r = steps(&[1.0; 4], &[0; 4], &[0; 4]);
        // Two instances, rows t·2 + i: instance 1's observations are 10 + t, its rewards 3.
        r.n = 2;
        r.k = 2;
        r.obs = vec![0.0, 10.0, 1.0, 11.0];
        r.next_obs = vec![1.0, 11.0, 2.0, 12.0];
        r.rewards = vec![1.0, 3.0, 1.0, 3.0];
        r.actions = vec![0, 1, 0, 1];
        let mut q = NStep::new(2, 1.0, 2, 1, 0);
        let first = collect(&mut q, &r);
        assert_eq!(
            first,
            vec![
                (0.0, 0, 2.0, 2.0, false, 1.0),
                (10.0, 1, 6.0, 12.0, false, 1.0)
            ]
        );
        let mut w = Writer::default();
        q.save_state(&mut w);
        let mut restored = NStep::new(2, 1.0, 2, 1, 0);
        restored.load_state(&mut Reader::new(&w.buf)).unwrap();
        assert_eq!(collect(&mut restored, &r), collect(&mut q, &r));
        let mut other = NStep::new(3, 1.0, 2, 1, 0);
        let e = other.load_state(&mut Reader::new(&w.buf)).unwrap_err();
        assert!(e.to_string().contains("n = 2"), "{e}");
    }
}
