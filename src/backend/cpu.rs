//! The CPU backend: the fused act-and-step loop of design.md §Data flow in plain Rust.
//!
//! Acrobot-v1 in f32 (the shader's arithmetic) takes the fused path: the N instances are split
//! into one shard per worker thread, and each shard walks its instances in chunks of [`CHUNK`]:
//! for each of the K steps, the chunk's observations go through the blocked MLP forward
//! ([`super::mlp`]), then per instance the strategy picks an action from Philox uniforms
//! (counter = (instance, instance's step, purpose)), the physics pass steps all lanes of the chunk
//! (branch-free, vectorises), and a scalar pass does reward, counters, the exploration update,
//! auto-reset and the rollout row. `shaders/fused.wgsl` runs the same sequence per invocation.
//!
//! Any other env (LunarLander, Acrobot in f64) goes through its [`VecEnv`] with the same
//! per-instance RNG streams, batched over all instances per step; continuous actions come from
//! DDPG's actor and the continuous strategies there ([`super::actor_critic`]).

use super::actor_critic::ActorCriticCpu;
use super::mlp::{init_weights, MlpCpu, Scratch};
use super::{Backend, BackendConfig, Policy, Rollout, StepStats};
use crate::envs::acrobot::{self, RewardKind};
use crate::envs::registry::make_cpu_env;
use crate::envs::{ActionBox, ActionSpace, Actions, EnvId, Precision, VecEnv};
use crate::explore::continuous::uniform_box_action;
use crate::explore::{Explorer, StrategyConfig};
use crate::rng::Philox;
use crate::snapshot::{Reader, SnapshotError, Writer};
use anyhow::{bail, Context};

/// The first section of this backend's saved state (`Backend::save_run_state`).
pub const STATE_SECTION: &str = "cpu backend";

/// Instances per chunk of the fused loop: the chunk's state, activations and Q-values stay in L1.
pub const CHUNK: usize = 64;
/// Fewest instances per worker thread (below this one thread is faster than forking).
const MIN_PER_THREAD: usize = 1024;

/// The strategy-independent per-step inputs every shard needs.
#[derive(Clone, Copy)]
struct StepCtx<'a> {
    rng: Philox,
    kind: RewardKind,
    /// TimeLimit of an episode (`EnvOptions::time_limit`).
    max_steps: u32,
    gamma: f32,
    net: Option<&'a MlpCpu>,
    /// Env steps taken by all instances before this `collect` (ε-greedy schedule).
    total_before: u64,
    n_total: usize,
    record: bool,
}

/// Rollout rows of one shard, `[K × len]`, scattered into the global rollout after the join.
#[derive(Default)]
struct LocalRollout {
    obs: Vec<f32>,
    actions: Vec<u32>,
    rewards: Vec<f32>,
    next_obs: Vec<f32>,
    terminated: Vec<u32>,
    truncated: Vec<u32>,
    episode_return: Vec<f32>,
    episode_length: Vec<u32>,
    epsilon: Vec<f32>,
}

impl LocalRollout {
    fn resize(&mut self, rows: usize, obs_dim: usize) {
        self.obs.resize(rows * obs_dim, 0.0);
        self.actions.resize(rows, 0);
        self.rewards.resize(rows, 0.0);
        self.next_obs.resize(rows * obs_dim, 0.0);
        self.terminated.resize(rows, 0);
        self.truncated.resize(rows, 0);
        self.episode_return.resize(rows, 0.0);
        self.episode_length.resize(rows, 0);
        self.epsilon.resize(rows, 0.0);
    }
}

/// One worker's contiguous range of Acrobot instances.
struct Shard {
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
    explorer: Option<Explorer>,
    local: LocalRollout,
    stats: StepStats,
    scratch: Scratch,
}

const OBS: usize = acrobot::OBS_DIM;
const NA: usize = acrobot::N_ACTIONS;

impl Shard {
    fn new(start: usize, len: usize, rng: &Philox, explorer: Option<Explorer>) -> Self {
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
            local: LocalRollout::default(),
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
    fn run(&mut self, k: usize, ctx: StepCtx<'_>) {
        if ctx.record {
            self.local.resize(k * self.len, OBS);
        }
        self.stats = StepStats::default();
        #[cfg(target_arch = "x86_64")]
        {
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

/// The generic path: any [`VecEnv`], batched over all instances per step.
struct Generic {
    env: Box<dyn VecEnv>,
    global_step: Vec<u32>,
    explorer: Option<Explorer>,
    /// DDPG's actor and critic (continuous actions).
    ac: Option<ActorCriticCpu>,
    scratch: Scratch,
    q: Vec<f32>,
    qn: Vec<f32>,
    act_u32: Vec<u32>,
    act_f32: Vec<f32>,
    eps_used: Vec<f32>,
}

enum Engine {
    Fused(Vec<Shard>),
    Generic(Box<Generic>),
}

/// One run's instances, RNG streams, acting weights and rollout. A backend built for S seeds
/// (`CpuBackend::for_seeds`, docs/design.md §M) holds S of them side by side, each exactly what
/// a backend of that seed alone holds.
struct RunPart {
    rng: Philox,
    net: Option<MlpCpu>,
    engine: Engine,
    /// Env steps taken by this run's instances together.
    total_steps: u64,
}

/// The CPU implementation of [`Backend`].
pub struct CpuBackend {
    config: BackendConfig,
    parts: Vec<RunPart>,
    /// One per run, in run order.
    rollouts: Vec<Rollout>,
    threads: usize,
}

impl RunPart {
    /// The instances of `config` (whose seed is this run's); also the worker threads a backend
    /// of this run alone would use.
    fn new(config: &BackendConfig) -> anyhow::Result<(Self, usize)> {
        let n = config.num_envs;
        let rng = Philox::new(config.seed);
        let obs_dim = config.env.obs_dim();
        let space = config.env.action_space();
        let mut ac = None;
        let (net, strategy) = match &config.policy {
            Policy::Random => (None, None),
            Policy::ActorCritic(spec) => {
                let Some(bounds) = space.as_box() else {
                    bail!(
                        "an actor-critic policy picks continuous actions; {} has discrete actions ({})",
                        config.env,
                        space.describe()
                    );
                };
                ac = Some(ActorCriticCpu::new(spec, obs_dim, bounds, config.seed)?);
                (None, Some((spec.strategy.clone(), bounds.dim)))
            }
            Policy::Mlp { shape, strategy } => {
                let ActionSpace::Discrete(na) = config.env.action_space() else {
                    bail!(
                        "policy `mlp` picks discrete actions; {} has continuous actions",
                        config.env
                    );
                };
                if shape.input() != obs_dim || shape.output() != na {
                    bail!(
                        "MLP shape {:?} does not fit {} (obs {obs_dim}, {na} actions)",
                        shape.sizes,
                        config.env
                    );
                }
                strategy.validate().map_err(anyhow::Error::msg)?;
                let net = MlpCpu::new(shape, &init_weights(shape, &Philox::new(config.seed)))?;
                (Some(net), Some((strategy.clone(), na)))
            }
        };
        let fused = config.env == EnvId::Acrobot
            && config.env_options.precision == Precision::F32
            && ac.is_none();
        let (engine, threads) = if fused {
            let threads = crate::parallel::threads_for(n, MIN_PER_THREAD);
            let per = n.div_ceil(threads);
            let shards = (0..n)
                .step_by(per)
                .map(|start| {
                    let len = per.min(n - start);
                    let ex = strategy
                        .as_ref()
                        .map(|(s, na)| Explorer::new(s.clone(), len, *na));
                    Shard::new(start, len, &rng, ex)
                })
                .collect::<Vec<_>>();
            (Engine::Fused(shards), threads)
        } else {
            let env = make_cpu_env(config.env, n, config.seed, &config.env_options)
                .with_context(|| format!("building {} on the CPU", config.env))?;
            let explorer = strategy.map(|(s, na)| Explorer::new(s, n, na));
            let g = Generic {
                env,
                global_step: vec![0; n],
                explorer,
                ac,
                scratch: Scratch::default(),
                q: Vec::new(),
                qn: Vec::new(),
                act_u32: vec![0; n],
                act_f32: vec![0.0; n * config.env.action_space().width()],
                eps_used: vec![1.0; n],
            };
            (Engine::Generic(Box::new(g)), 1)
        };
        let part = Self {
            rng,
            net,
            engine,
            total_steps: 0,
        };
        Ok((part, threads))
    }
}

impl CpuBackend {
    pub fn new(config: &BackendConfig) -> anyhow::Result<Self> {
        Self::for_seeds(config, &[config.seed])
    }

    /// One backend holding the instances of one run per seed (`sweep --batch-seeds`,
    /// docs/design.md §M): `config` with each seed in turn, run r's instances and streams
    /// exactly those of a backend built for `seeds[r]` alone. One collect steps every run, the
    /// fused Acrobot shards of all runs spread over one set of worker threads.
    pub fn for_seeds(config: &BackendConfig, seeds: &[u64]) -> anyhow::Result<Self> {
        let n = super::check_runs(config, seeds)?;
        let mut parts = Vec::with_capacity(seeds.len());
        let mut threads = 1;
        for &seed in seeds {
            let (part, t) = RunPart::new(&BackendConfig {
                seed,
                ..config.clone()
            })?;
            parts.push(part);
            threads = t;
        }
        // The fused shards of every run share one pool of workers, as many as one run of S·N
        // instances would have.
        if matches!(parts[0].engine, Engine::Fused(_)) {
            threads = crate::parallel::threads_for(n * seeds.len(), MIN_PER_THREAD);
        }
        let space = config.env.action_space();
        let rollout = Rollout {
            n,
            obs_dim: config.env.obs_dim(),
            action_dim: space.as_box().map_or(0, |b| b.dim),
            ..Rollout::default()
        };
        Ok(Self {
            config: config.clone(),
            rollouts: vec![rollout; seeds.len()],
            parts,
            threads,
        })
    }

    /// Worker threads of the fused loop.
    pub fn threads(&self) -> usize {
        self.threads
    }

    fn run(&mut self, k: usize, record: bool) -> anyhow::Result<StepStats> {
        if k == 0 {
            bail!("steps per collect must be at least 1");
        }
        let n = self.config.num_envs;
        if record {
            for r in &mut self.rollouts {
                r.k = k;
                r.resize(k * n);
            }
        }
        let config = &self.config;
        let mut stats = StepStats::default();
        // Every fused shard of every run with its run's step inputs, dealt round-robin to the
        // workers; a run's shards are those it has alone, so each computes what it would alone.
        let mut work: Vec<Vec<(&mut Shard, StepCtx<'_>)>> =
            (0..self.threads).map(|_| Vec::new()).collect();
        let mut dealt = 0;
        for (part, rollout) in self.parts.iter_mut().zip(&mut self.rollouts) {
            let ctx = StepCtx {
                rng: part.rng,
                kind: config.env_options.acrobot_reward,
                max_steps: config.env_options.time_limit(EnvId::Acrobot),
                gamma: config.gamma,
                net: part.net.as_ref(),
                total_before: part.total_steps,
                n_total: n,
                record,
            };
            match &mut part.engine {
                Engine::Fused(shards) => {
                    for sh in shards.iter_mut() {
                        let w = dealt % work.len();
                        work[w].push((sh, ctx));
                        dealt += 1;
                    }
                }
                Engine::Generic(g) => stats = stats.add(&g.run(k, &ctx, config, rollout)?),
            }
        }
        work.retain(|w| !w.is_empty());
        match &mut work[..] {
            [] => {}
            [one] => one.iter_mut().for_each(|(sh, ctx)| sh.run(k, *ctx)),
            many => std::thread::scope(|scope| {
                for w in many.iter_mut() {
                    scope.spawn(move || w.iter_mut().for_each(|(sh, ctx)| sh.run(k, *ctx)));
                }
            }),
        }
        drop(work);
        for (part, rollout) in self.parts.iter_mut().zip(&mut self.rollouts) {
            if let Engine::Fused(shards) = &part.engine {
                if record {
                    scatter(shards, rollout, k, n);
                }
                stats = shards.iter().fold(stats, |a, s| a.add(&s.stats));
            }
            part.total_steps += (k * n) as u64;
        }
        Ok(stats)
    }

    /// Run `run`'s part, or a clear error naming the runs there are.
    fn part(&mut self, run: usize) -> anyhow::Result<&mut RunPart> {
        super::check_run(self.parts.len(), run)?;
        Ok(&mut self.parts[run])
    }
}

/// Copy each shard's `[K × len]` rows to rows t·N + start.. of the global rollout.
fn scatter(shards: &[Shard], r: &mut Rollout, k: usize, n: usize) {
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

impl Generic {
    fn run(
        &mut self,
        k: usize,
        ctx: &StepCtx<'_>,
        config: &BackendConfig,
        r: &mut Rollout,
    ) -> anyhow::Result<StepStats> {
        let n = config.num_envs;
        let od = config.env.obs_dim();
        let space = config.env.action_space();
        let mut stats = StepStats::default();
        for t in 0..k {
            let obs = self.env.obs().to_vec();
            let total_steps = ctx.total_before + ((t + 1) * n) as u64;
            match (&self.explorer, ctx.net, self.ac.as_mut()) {
                (Some(ex), _, Some(ac)) => {
                    ac.act(
                        &ctx.rng,
                        ex,
                        &obs,
                        &self.global_step,
                        &mut self.act_f32,
                        &mut self.eps_used,
                    );
                }
                (Some(ex), Some(net), None) => {
                    let na = ex.n_actions;
                    self.q.resize(n * na, 0.0);
                    net.forward(&obs, n, &mut self.q, &mut self.scratch);
                    for i in 0..n {
                        let gs = self.global_step[i];
                        let (xi, u) = ctx.rng.explore_uniforms(i as u32, gs);
                        self.eps_used[i] = ex.epsilon[i];
                        self.act_u32[i] = ex.select_one(i, &self.q[i * na..(i + 1) * na], xi, u);
                    }
                }
                _ => {
                    for i in 0..n {
                        let gs = self.global_step[i];
                        match space {
                            ActionSpace::Discrete(na) => {
                                self.act_u32[i] =
                                    ctx.rng.random_discrete_action(i as u32, gs, na as u32);
                            }
                            ActionSpace::Box { dim, low, high } => {
                                let row = &mut self.act_f32[i * dim..(i + 1) * dim];
                                let b = ActionBox { dim, low, high };
                                uniform_box_action(&ctx.rng, i as u32, gs, b, row);
                            }
                        }
                    }
                }
            }
            let actions = match space {
                ActionSpace::Discrete(_) => Actions::Discrete(&self.act_u32),
                ActionSpace::Box { .. } => Actions::Continuous(&self.act_f32),
            };
            let out = self.env.step(actions)?;
            let vdbe = matches!(
                self.explorer.as_ref().map(|e| &e.config),
                Some(StrategyConfig::VdbeSoftmax(_))
            );
            if let (true, Some(net), Some(ex)) = (vdbe, ctx.net, self.explorer.as_ref()) {
                self.qn.resize(n * ex.n_actions, 0.0);
                net.forward(&out.final_obs, n, &mut self.qn, &mut self.scratch);
            }
            for i in 0..n {
                self.global_step[i] = self.global_step[i].wrapping_add(1);
                let done = out.done(i);
                let ep_ret = if done { out.episode_return[i] } else { 0.0 };
                if let Some(ex) = self.explorer.as_mut() {
                    let na = ex.n_actions;
                    let td = if vdbe {
                        let qb = &self.qn[i * na..(i + 1) * na];
                        let mx = qb.iter().copied().fold(f32::NEG_INFINITY, f32::max);
                        let not_term = if out.terminated[i] != 0 { 0.0 } else { 1.0 };
                        out.reward[i] + ctx.gamma * not_term * mx
                            - self.q[i * na + self.act_u32[i] as usize]
                    } else {
                        0.0
                    };
                    ex.update_one(i, out.reward[i], done, ep_ret, td, total_steps);
                }
                if done {
                    stats.episodes += 1;
                    stats.return_sum += out.episode_return[i] as f64;
                    stats.length_sum += out.episode_length[i] as u64;
                }
                if ctx.record {
                    let row = t * n + i;
                    r.obs[row * od..(row + 1) * od].copy_from_slice(&obs[i * od..(i + 1) * od]);
                    r.next_obs[row * od..(row + 1) * od]
                        .copy_from_slice(&out.final_obs[i * od..(i + 1) * od]);
                    match space {
                        ActionSpace::Discrete(_) => r.actions[row] = self.act_u32[i],
                        ActionSpace::Box { dim, .. } => r.actions_f32[row * dim..(row + 1) * dim]
                            .copy_from_slice(&self.act_f32[i * dim..(i + 1) * dim]),
                    }
                    r.rewards[row] = out.reward[i];
                    r.terminated[row] = out.terminated[i];
                    r.truncated[row] = out.truncated[i];
                    r.episode_return[row] = ep_ret;
                    r.episode_length[row] = if done { out.episode_length[i] } else { 0 };
                    r.epsilon[row] = self.eps_used[i];
                }
            }
            stats.steps += n as u64;
        }
        Ok(stats)
    }
}

impl Backend for CpuBackend {
    fn name(&self) -> &'static str {
        "cpu"
    }
    fn adapter(&self) -> String {
        format!("CPU ({} worker threads)", self.threads)
    }
    fn env_id(&self) -> EnvId {
        self.config.env
    }
    fn num_envs(&self) -> usize {
        self.config.num_envs
    }
    fn set_weights(&mut self, flat: &[f32]) -> anyhow::Result<()> {
        super::single_run(self.parts.len(), "set_weights")?;
        self.set_run_weights(0, flat)
    }
    fn collect(&mut self, k: usize) -> anyhow::Result<&Rollout> {
        super::single_run(self.parts.len(), "collect")?;
        self.run(k, true)?;
        Ok(&self.rollouts[0])
    }
    fn can_save_state(&self) -> bool {
        true
    }
    fn save_state(&mut self, w: &mut Writer) -> anyhow::Result<()> {
        super::single_run(self.parts.len(), "save_state")?;
        self.save_run_state(0, w)
    }
    fn load_state(&mut self, r: &mut Reader<'_>) -> anyhow::Result<()> {
        super::single_run(self.parts.len(), "load_state")?;
        self.load_run_state(0, r)
    }
    fn run_steps(&mut self, k: usize) -> anyhow::Result<StepStats> {
        self.run(k, false)
    }
    fn exploration_stats(&mut self) -> anyhow::Result<(f32, f32)> {
        super::single_run(self.parts.len(), "exploration_stats")?;
        self.run_exploration_stats(0)
    }

    fn runs(&self) -> usize {
        self.parts.len()
    }
    fn set_run_weights(&mut self, run: usize, flat: &[f32]) -> anyhow::Result<()> {
        let policy = self.config.policy.clone();
        let part = self.part(run)?;
        match (&policy, &mut part.engine) {
            (Policy::Mlp { shape, .. }, _) => part.net = Some(MlpCpu::new(shape, flat)?),
            (Policy::ActorCritic(_), Engine::Generic(g)) => match g.ac.as_mut() {
                Some(ac) => ac.set_weights(flat)?,
                None => bail!("set_weights: the actor-critic policy has no networks here"),
            },
            _ => bail!("set_weights: this backend runs the random policy, which has no network"),
        }
        Ok(())
    }
    fn collect_runs(&mut self, k: usize) -> anyhow::Result<&[Rollout]> {
        self.run(k, true)?;
        Ok(&self.rollouts)
    }
    fn save_run_state(&mut self, run: usize, w: &mut Writer) -> anyhow::Result<()> {
        let n = self.config.num_envs;
        let part = self.part(run)?;
        // Instance order, not shard order: the shards depend on this machine's core count.
        super::write_state_head(w, STATE_SECTION, n, part.total_steps);
        let mut ex = [Vec::new(), Vec::new(), Vec::new()];
        match &part.engine {
            Engine::Fused(shards) => {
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
                        e.append_state(&mut ex);
                    }
                }
            }
            Engine::Generic(g) => {
                w.section("generic");
                g.env.save_state(w);
                w.put(&g.global_step);
                w.put(&g.eps_used);
                if let Some(e) = &g.explorer {
                    e.append_state(&mut ex);
                }
            }
        }
        w.put(&ex);
        Ok(())
    }
    fn load_run_state(&mut self, run: usize, r: &mut Reader<'_>) -> anyhow::Result<()> {
        let n = self.config.num_envs;
        let part = self.part(run)?;
        let total_steps = super::read_state_head(r, STATE_SECTION, n)?;
        let has_explorer = match &mut part.engine {
            Engine::Fused(shards) => {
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
                shards.iter().any(|s| s.explorer.is_some())
            }
            Engine::Generic(g) => {
                r.section("generic")?;
                g.env.load_state(r)?;
                r.fill(&mut g.global_step, "the step counters")?;
                r.fill(&mut g.eps_used, "the ε in use")?;
                g.explorer.is_some()
            }
        };
        let ex: [Vec<f32>; 3] = r.get()?;
        let want = if has_explorer { n } else { 0 };
        if ex.iter().any(|v| v.len() != want) {
            bail!(r.invalid(format!(
                "exploration state for {} instances, expected {want}",
                ex[0].len()
            )));
        }
        match &mut part.engine {
            Engine::Fused(shards) => {
                for sh in shards.iter_mut() {
                    if let Some(e) = sh.explorer.as_mut() {
                        e.restore_state(&ex, sh.start);
                    }
                }
            }
            Engine::Generic(g) => {
                if let Some(e) = g.explorer.as_mut() {
                    e.restore_state(&ex, 0);
                }
            }
        }
        part.total_steps = total_steps;
        Ok(())
    }
    fn run_exploration_stats(&mut self, run: usize) -> anyhow::Result<(f32, f32)> {
        let part = self.part(run)?;
        let (mut eps, mut dr, mut cnt) = (0.0f64, 0.0f64, 0usize);
        let mut add = |ex: &Explorer| {
            let m = ex.num_envs();
            eps += ex.mean_epsilon() as f64 * m as f64;
            dr += ex.mean_delta_r() as f64 * m as f64;
            cnt += m;
        };
        match &part.engine {
            Engine::Fused(shards) => shards
                .iter()
                .filter_map(|s| s.explorer.as_ref())
                .for_each(&mut add),
            Engine::Generic(g) => g.explorer.iter().for_each(&mut add),
        }
        if cnt == 0 {
            // The random policy explores fully.
            return Ok((1.0, 0.0));
        }
        Ok(((eps / cnt as f64) as f32, (dr / cnt as f64) as f32))
    }
}
