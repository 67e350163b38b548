//! The fused Acrobot-v1 path of the CPU backend (f32): one worker's shard of instances walked in
//! chunks, each step the blocked MLP forward, the strategy's pick, the branch-free physics pass
//! and the scalar pass (reward, counters, exploration update, auto-reset, rollout row) — the
//! sequence `shaders/fused.wgsl` runs per invocation (module docs of `backend::cpu`).

use super::{StepCtx, CHUNK};
use crate::backend::mlp::Scratch;
use crate::backend::{Rollout, StepStats};
use crate::envs::acrobot;
use crate::explore::{Explorer, StrategyConfig};
use crate::rng::Philox;
use crate::snapshot::{Reader, SnapshotError, Writer};

/// One worker's contiguous range of Acrobot instances.
pub(super) struct Shard {
    start: usize,
    len: usize,
    th1: Vec<f32>,
    th2: Vec<f32>,
    dth1: Vec<f32>,
    dth2: Vec<f32>,
    /// Steps this instance has taken since construction: the RNG step counter.
    global_step: Vec<u32>,
    ep_step: Vec<u32>,
    ep_return: Vec<f32>,
    pub(super) explorer: Option<Explorer>,
    /// Rollout rows of this shard, `[K × len]` (discrete actions), scattered into the global
    /// rollout after the join.
    local: Rollout,
    /// What the last `run` stepped.
    pub(super) stats: StepStats,
    scratch: Scratch,
}

const OBS: usize = acrobot::OBS_DIM;
const NA: usize = acrobot::N_ACTIONS;

impl Shard {
    pub(super) fn new(start: usize, len: usize, rng: &Philox, explorer: Option<Explorer>) -> Self {
        let mut s = Self {
            start,
            len,
            th1: vec![0.0; len],
            th2: vec![0.0; len],
            dth1: vec![0.0; len],
            dth2: vec![0.0; len],
            global_step: vec![0; len],
            ep_step: vec![0; len],
            ep_return: vec![0.0; len],
            explorer,
            local: Rollout {
                obs_dim: OBS,
                ..Rollout::default()
            },
            stats: StepStats::default(),
            scratch: Scratch::default(),
        };
        for j in 0..len {
            s.set(j, acrobot::reset_state(rng, (start + j) as u32, 0));
        }
        s
    }

    #[inline(always)]
    fn get(&self, j: usize) -> [f32; 4] {
        [self.th1[j], self.th2[j], self.dth1[j], self.dth2[j]]
    }

    #[inline(always)]
    fn set(&mut self, j: usize, s: [f32; 4]) {
        self.th1[j] = s[0];
        self.th2[j] = s[1];
        self.dth1[j] = s[2];
        self.dth2[j] = s[3];
    }

    /// K steps of every instance of the shard.
    pub(super) fn run(&mut self, k: usize, ctx: StepCtx<'_>) {
        if ctx.record {
            self.local.resize(k * self.len);
        }
        self.stats = StepStats::default();
        #[cfg(target_arch = "x86_64")]
        {
            if crate::parallel::has_avx512f() {
                // SAFETY: the CPU supports AVX-512F (checked just above).
                unsafe { self.run_avx512(k, ctx) };
                return;
            }
            if std::arch::is_x86_feature_detected!("avx2") {
                // SAFETY: the CPU supports AVX2 (checked just above).
                unsafe { self.run_avx2(k, ctx) };
                return;
            }
        }
        self.run_impl(k, ctx);
    }

    /// The same code compiled for AVX2: wider lanes for the physics pass. Plain `+`/`*` are never
    /// contracted into FMAs by rustc, so the results are bit-identical to the SSE2 build.
    #[cfg(target_arch = "x86_64")]
    #[target_feature(enable = "avx2")]
    fn run_avx2(&mut self, k: usize, ctx: StepCtx<'_>) {
        self.run_impl(k, ctx)
    }

    /// The same code compiled for AVX-512F: 16 f32 lanes for the physics pass, bit-identical
    /// for the same reason.
    #[cfg(target_arch = "x86_64")]
    #[target_feature(enable = "avx512f")]
    fn run_avx512(&mut self, k: usize, ctx: StepCtx<'_>) {
        self.run_impl(k, ctx)
    }

    #[inline(always)]
    fn run_impl(&mut self, k: usize, ctx: StepCtx<'_>) {
        let mut c0 = 0;
        while c0 < self.len {
            let nb = CHUNK.min(self.len - c0);
            for t in 0..k {
                self.chunk_step(c0, nb, t, k, &ctx);
            }
            c0 += nb;
        }
    }

    /// One step of instances c0..c0+nb (local indices).
    #[inline(always)]
    fn chunk_step(&mut self, c0: usize, nb: usize, t: usize, k: usize, ctx: &StepCtx<'_>) {
        let mut obs = [0.0f32; CHUNK * OBS];
        let mut q = [0.0f32; CHUNK * NA];
        let mut act = [0u32; CHUNK];
        let mut eps_used = [1.0f32; CHUNK];
        // obs → MLP forward → strategy (Eq. 1, 2, 8), or a uniform random action.
        for b in 0..nb {
            let o = acrobot::observe(self.get(c0 + b));
            obs[b * OBS..(b + 1) * OBS].copy_from_slice(&o);
        }
        let total_steps = ctx.total_before + ((t + 1) * ctx.n_total) as u64;
        match (&self.explorer, ctx.net) {
            (Some(ex), Some(net)) => {
                net.forward(&obs[..nb * OBS], nb, &mut q[..nb * NA], &mut self.scratch);
                for b in 0..nb {
                    let j = c0 + b;
                    let (gi, gs) = ((self.start + j) as u32, self.global_step[j]);
                    let (xi, u) = ctx.rng.explore_uniforms(gi, gs);
                    eps_used[b] = ex.epsilon[j];
                    act[b] = ex.select_one(j, &q[b * NA..(b + 1) * NA], xi, u);
                }
            }
            _ => {
                for (b, a) in act.iter_mut().enumerate().take(nb) {
                    let j = c0 + b;
                    let (gi, gs) = ((self.start + j) as u32, self.global_step[j]);
                    *a = ctx.rng.random_discrete_action(gi, gs, NA as u32);
                }
            }
        }
        // Physics pass (envs.md §A.4), branch-free over the chunk's lanes.
        let mut ns = [[0.0f32; 4]; CHUNK];
        for b in 0..nb {
            ns[b] = acrobot::step_state(self.get(c0 + b), act[b] as f32 - 1.0);
        }
        let mut next_obs = [0.0f32; CHUNK * OBS];
        for b in 0..nb {
            let o = acrobot::observe(ns[b]);
            next_obs[b * OBS..(b + 1) * OBS].copy_from_slice(&o);
        }
        // VDBE's TD error needs max_a Q(s', a) from the acting net (method.md §1).
        let mut qn = [0.0f32; CHUNK * NA];
        let vdbe = matches!(
            self.explorer.as_ref().map(|e| &e.config),
            Some(StrategyConfig::VdbeSoftmax(_))
        );
        if let (true, Some(net)) = (vdbe, ctx.net) {
            net.forward(
                &next_obs[..nb * OBS],
                nb,
                &mut qn[..nb * NA],
                &mut self.scratch,
            );
        }
        // Scalar pass: reward, counters, time limit, exploration update, rollout row, auto-reset.
        for b in 0..nb {
            let j = c0 + b;
            let s1 = ns[b];
            let terminated = acrobot::height(s1) > 1.0;
            let r = acrobot::reward(ctx.kind, s1, terminated);
            self.global_step[j] = self.global_step[j].wrapping_add(1);
            self.ep_step[j] += 1;
            self.ep_return[j] += r;
            let truncated = !terminated && self.ep_step[j] >= ctx.max_steps;
            let done = terminated || truncated;
            if let Some(ex) = self.explorer.as_mut() {
                let td = if vdbe {
                    let qb = &qn[b * NA..(b + 1) * NA];
                    let max_next = qb.iter().copied().fold(f32::NEG_INFINITY, f32::max);
                    let not_term = if terminated { 0.0 } else { 1.0 };
                    r + ctx.gamma * not_term * max_next - q[b * NA + act[b] as usize]
                } else {
                    0.0
                };
                ex.update_one(j, r, done, self.ep_return[j], td, total_steps);
            }
            if ctx.record {
                let row = t * self.len + j;
                let l = &mut self.local;
                l.obs[row * OBS..(row + 1) * OBS].copy_from_slice(&obs[b * OBS..(b + 1) * OBS]);
                l.next_obs[row * OBS..(row + 1) * OBS]
                    .copy_from_slice(&next_obs[b * OBS..(b + 1) * OBS]);
                l.actions[row] = act[b];
                l.rewards[row] = r;
                l.terminated[row] = terminated as u32;
                l.truncated[row] = truncated as u32;
                l.episode_return[row] = if done { self.ep_return[j] } else { 0.0 };
                l.episode_length[row] = if done { self.ep_step[j] } else { 0 };
                l.epsilon[row] = eps_used[b];
            }
            self.advance(&ctx.rng, j, s1, done);
        }
        self.stats.steps += nb as u64;
        let _ = k;
    }

    /// Same-step auto-reset after a step of instance `j` to `s1` (shaders/fused.wgsl
    /// `advance`): where the episode ended, its counters go to the statistics and the next one
    /// starts from Philox at the step counter after the end; otherwise the instance moves on.
    fn advance(&mut self, rng: &Philox, j: usize, s1: [f32; 4], done: bool) {
        if done {
            self.stats.episodes += 1;
            self.stats.return_sum += self.ep_return[j] as f64;
            self.stats.length_sum += self.ep_step[j] as u64;
            let s0 = acrobot::reset_state(rng, (self.start + j) as u32, self.global_step[j]);
            self.set(j, s0);
            self.ep_step[j] = 0;
            self.ep_return[j] = 0.0;
        } else {
            self.set(j, s1);
        }
    }
}

/// One per-instance field of every shard, in instance order.
fn concat<T: Copy>(shards: &[Shard], field: fn(&Shard) -> &Vec<T>) -> Vec<T> {
    shards
        .iter()
        .flat_map(|s| field(s).iter().copied())
        .collect()
}

/// Copy each shard's `[K × len]` rows to rows t·N + start.. of the global rollout.
pub(super) fn scatter(shards: &[Shard], r: &mut Rollout, k: usize, n: usize) {
    for sh in shards {
        let l = &sh.local;
        for t in 0..k {
            let (src, dst, len) = (t * sh.len, t * n + sh.start, sh.len);
            let o = OBS;
            r.obs[dst * o..(dst + len) * o].copy_from_slice(&l.obs[src * o..(src + len) * o]);
            r.next_obs[dst * o..(dst + len) * o]
                .copy_from_slice(&l.next_obs[src * o..(src + len) * o]);
            r.actions[dst..dst + len].copy_from_slice(&l.actions[src..src + len]);
            r.rewards[dst..dst + len].copy_from_slice(&l.rewards[src..src + len]);
            r.terminated[dst..dst + len].copy_from_slice(&l.terminated[src..src + len]);
            r.truncated[dst..dst + len].copy_from_slice(&l.truncated[src..src + len]);
            r.episode_return[dst..dst + len].copy_from_slice(&l.episode_return[src..src + len]);
            r.episode_length[dst..dst + len].copy_from_slice(&l.episode_length[src..src + len]);
            r.epsilon[dst..dst + len].copy_from_slice(&l.epsilon[src..src + len]);
        }
    }
}

/// The shards' state in instance order, not shard order (the shards depend on this machine's
/// core count); their exploration state goes to `ex` (`Explorer::append_state`).
pub(super) fn save_state(shards: &[Shard], w: &mut Writer, ex: &mut [Vec<f32>; 3]) {
    w.section("fused acrobot");
    w.put(&concat(shards, |s| &s.th1));
    w.put(&concat(shards, |s| &s.th2));
    w.put(&concat(shards, |s| &s.dth1));
    w.put(&concat(shards, |s| &s.dth2));
    w.put(&concat(shards, |s| &s.global_step));
    w.put(&concat(shards, |s| &s.ep_step));
    w.put(&concat(shards, |s| &s.ep_return));
    for sh in shards {
        if let Some(e) = &sh.explorer {
            e.append_state(ex);
        }
    }
}

/// What [`save_state`] wrote for `n` instances, dealt back to the shards; whether they explore.
pub(super) fn load_state(
    shards: &mut [Shard],
    r: &mut Reader<'_>,
    n: usize,
) -> Result<bool, SnapshotError> {
    r.section("fused acrobot")?;
    let mut get = |what: &str| -> Result<Vec<f32>, SnapshotError> {
        let mut v = vec![0f32; n];
        r.fill(&mut v, what)?;
        Ok(v)
    };
    let (th1, th2, dth1, dth2) = (get("θ1")?, get("θ2")?, get("θ1'")?, get("θ2'")?);
    let mut gs = vec![0u32; n];
    let mut es = vec![0u32; n];
    let mut er = vec![0f32; n];
    r.fill(&mut gs, "the step counters")?;
    r.fill(&mut es, "the episode steps")?;
    r.fill(&mut er, "the episode returns")?;
    for sh in shards.iter_mut() {
        let span = sh.start..sh.start + sh.len;
        sh.th1.copy_from_slice(&th1[span.clone()]);
        sh.th2.copy_from_slice(&th2[span.clone()]);
        sh.dth1.copy_from_slice(&dth1[span.clone()]);
        sh.dth2.copy_from_slice(&dth2[span.clone()]);
        sh.global_step.copy_from_slice(&gs[span.clone()]);
        sh.ep_step.copy_from_slice(&es[span.clone()]);
        sh.ep_return.copy_from_slice(&er[span]);
    }
    Ok(shards.iter().any(|s| s.explorer.is_some()))
}

/// The exploration state of all instances (`Explorer::restore_state`), each shard its range.
pub(super) fn restore_explorers(shards: &mut [Shard], ex: &[Vec<f32>; 3]) {
    for sh in shards.iter_mut() {
        if let Some(e) = sh.explorer.as_mut() {
            e.restore_state(ex, sh.start);
        }
    }
}
