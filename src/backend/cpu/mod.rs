//! The CPU backend: the fused act-and-step loop of design.md §Data flow in plain Rust.
//!
//! Acrobot-v1 in f32 (the shader's arithmetic) takes the fused path: the N instances are split
//! into one shard per worker thread, and each shard walks its instances in chunks of [`CHUNK`]:
//! for each of the K steps, the chunk's observations go through the blocked MLP forward
//! ([`super::mlp`]), then per instance the strategy picks an action from Philox uniforms
//! (counter = (instance, instance's step, purpose)), the physics pass steps all lanes of the chunk
//! (branch-free, vectorises), and a scalar pass does reward, counters, the exploration update,
//! auto-reset and the rollout row. `shaders/fused.wgsl` runs the same sequence per invocation
//! (`fused.rs`).
//!
//! Any other env (LunarLander, Acrobot in f64) goes through its [`VecEnv`](crate::envs::VecEnv)
//! with the same per-instance RNG streams, batched over all instances per step; continuous
//! actions come from DDPG's actor and the continuous strategies there ([`super::actor_critic`];
//! `generic.rs`). This module holds the runs' parts, the collect that steps them all, and the
//! backend's saved state.

mod fused;
mod generic;

use fused::{scatter, Shard};
use generic::Generic;

use super::actor_critic::ActorCriticCpu;
use super::mlp::{init_weights, MlpCpu};
use super::{Backend, BackendConfig, Policy, Rollout, StepStats};
use crate::envs::acrobot::RewardKind;
use crate::envs::registry::make_cpu_env;
use crate::envs::{ActionSpace, EnvId, Precision};
use crate::explore::Explorer;
use crate::rng::Philox;
use crate::snapshot::{Reader, Writer};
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
            let g = Generic::new(env, explorer, ac, space.width());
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

impl Backend for CpuBackend {
    fn name(&self) -> &'static str {
        "cpu"
    }
    fn adapter(&self) -> String {
        crate::parallel::cpu_adapter_name(self.threads)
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
        super::write_state_head(w, STATE_SECTION, n, part.total_steps);
        let mut ex = [Vec::new(), Vec::new(), Vec::new()];
        match &part.engine {
            Engine::Fused(shards) => fused::save_state(shards, w, &mut ex),
            Engine::Generic(g) => g.save_state(w, &mut ex),
        }
        w.put(&ex);
        Ok(())
    }
    fn load_run_state(&mut self, run: usize, r: &mut Reader<'_>) -> anyhow::Result<()> {
        let n = self.config.num_envs;
        let part = self.part(run)?;
        let total_steps = super::read_state_head(r, STATE_SECTION, n)?;
        let has_explorer = match &mut part.engine {
            Engine::Fused(shards) => fused::load_state(shards, r, n)?,
            Engine::Generic(g) => g.load_state(r)?,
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
            Engine::Fused(shards) => fused::restore_explorers(shards, &ex),
            Engine::Generic(g) => g.restore_explorer(&ex),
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
