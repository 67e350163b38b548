//! The WGSL backend (design.md §Data flow): Acrobot-v1, the acting MLP and the exploration
//! strategies in compute shaders (`shaders/`). The per-instance state ([`layout::Inst`]: env, RBE
//! traces and ε, counters, episode return) lives in a storage buffer between dispatches; one
//! `collect(K)` is one dispatch of the fused kernel and one readback of the K × N rollout
//! (split into several only when the rollout exceeds the adapter's largest storage binding).
//! One backend may hold the instances of S runs side by side ([`WgpuBackend::for_seeds`],
//! docs/design.md §M): one state buffer of S·N instances, S blocks of acting weights, one
//! dispatch and one readback for all S.

pub mod device;
pub mod gpu;
pub mod host_env;
pub mod layout;
pub mod lunar;
pub mod lunar_layout;
pub mod mlp_fixed;
pub mod probe;

use self::device::{DeviceError, GpuContext};
use self::gpu::Buffers;
use self::layout::{array_sizes, Inst, Params, Program, MAX_SIZES, ROLLOUT_WORDS};
use super::mlp::{check_shape, check_weights, init_weights};
use super::{Backend, BackendConfig, Policy, Rollout, StepStats};
use crate::envs::acrobot::{self, RewardKind};
use crate::envs::EnvId;
use crate::explore::Explorer;
use crate::rng::Philox;
use anyhow::bail;

pub use self::probe::{replay_acrobot_f32_wgpu, AcrobotReplay};

/// Pipeline names of the fused kernel: writing rollout rows, or only counters.
pub const FUSED_RECORD: &str = "fused_record";
pub const FUSED_STATS: &str = "fused_stats";

/// The first section of this backend's saved state (`Backend::save_run_state`).
pub const STATE_SECTION: &str = "wgpu acrobot";

/// Invocations per workgroup of every entry point (`@workgroup_size(64)`).
pub const WORKGROUP: u32 = 64;

/// The WGSL implementation of [`Backend`].
pub struct WgpuBackend {
    ctx: GpuContext,
    program: Program,
    config: BackendConfig,
    base: Params,
    bufs: Buffers,
    /// One per run, in run order.
    rollouts: Vec<Rollout>,
    /// The f32 stride of the runs' blocks of acting weights (the flat vector padded to a
    /// multiple of 4, `mlp_run_stride4` in shaders/mlp.wgsl).
    w_stride: usize,
    /// Env steps taken by each run's instances together (the runs move in step).
    total_steps: u64,
    /// Most steps per dispatch (see [`loop_cap`]).
    loop_cap: usize,
}

/// Loop iterations one invocation may run on llvmpipe/lavapipe: gallivm stops a shader's loops
/// after 65 535 iterations (`LP_MAX_TGSI_LOOP_ITERATIONS`, counted over the whole invocation), so
/// on a software adapter K is split over several dispatches, each well inside the limit. The
/// state stays on the device and the rollout is still read back once per K steps.
pub const SOFTWARE_LOOP_BUDGET: usize = 60_000;

/// Steps per dispatch on `info`'s adapter for `policy` (unbounded on real GPUs).
pub fn loop_cap(info: &::wgpu::AdapterInfo, policy: &Policy) -> usize {
    if info.device_type != ::wgpu::DeviceType::Cpu {
        return usize::MAX;
    }
    // Philox (9 rounds looped) × 2 draws, wrap/clip and the strategy's loops over actions: an
    // upper bound per step (the random-action kernel draws about once per 8 steps).
    let mut per_step = 48;
    if let Policy::Mlp { shape, strategy } = policy {
        // The unrolled forward (mlp_fixed.rs) has no loops; the looped one has one per layer row.
        let unrolled = mlp_fixed::wanted(info.device_type, shape);
        let looped: usize = if unrolled {
            0
        } else {
            shape.sizes.windows(2).map(|w| w[1] * (w[0] + 1)).sum()
        };
        let mlp = looped + 16;
        let passes = if matches!(strategy, crate::explore::StrategyConfig::VdbeSoftmax(_)) {
            2
        } else {
            1
        };
        per_step += passes * mlp;
    }
    (SOFTWARE_LOOP_BUDGET / per_step).max(1)
}

impl WgpuBackend {
    /// Build N Acrobot instances on `ctx` (reset exactly as the CPU backend does).
    pub fn new(ctx: GpuContext, config: &BackendConfig) -> anyhow::Result<Self> {
        Self::build(ctx, config, false, &[config.seed])
    }

    /// One backend holding the N instances of one run per seed (`sweep --batch-seeds`,
    /// docs/design.md §M): run r's instances, streams and rollouts exactly those of a backend
    /// built for `seeds[r]` alone, all S·N stepped by one dispatch.
    pub fn for_seeds(
        ctx: GpuContext,
        config: &BackendConfig,
        seeds: &[u64],
    ) -> anyhow::Result<Self> {
        Self::build(ctx, config, false, seeds)
    }

    /// N Acrobot instances stepped with the host's actions ([`WgpuBackend::step_host`]; the
    /// kernel's MODE 2): what the Python API's `backend="wgpu"` steps. `config.policy` must be
    /// `Random` (no network acts).
    pub fn with_host_actions(ctx: GpuContext, config: &BackendConfig) -> anyhow::Result<Self> {
        if !matches!(config.policy, Policy::Random) {
            bail!("a batch stepped with the host's actions has no acting network");
        }
        Self::build(ctx, config, true, &[config.seed])
    }

    fn build(
        ctx: GpuContext,
        config: &BackendConfig,
        host: bool,
        seeds: &[u64],
    ) -> anyhow::Result<Self> {
        if let Some(why) = super::select::wgpu_unsupported(config) {
            bail!("{why}");
        }
        if config.env != EnvId::Acrobot {
            bail!(
                "the Acrobot WGSL program runs Acrobot-v1 only, not {} (the landers have their \
                 own: backend::wgpu::lunar)",
                config.env
            );
        }
        let n = crate::backend::check_runs(config, seeds)?;
        let runs = seeds.len();
        let max_groups = ctx.limits.max_compute_workgroups_per_dimension as usize;
        // Each run's instances start on a workgroup boundary (shaders/fused.wgsl `enter_run`).
        let invocations = runs * n.div_ceil(WORKGROUP as usize) * WORKGROUP as usize;
        if invocations > max_groups * WORKGROUP as usize {
            let what = if runs > 1 {
                format!("{runs} runs of --envs {n}")
            } else {
                format!("--envs {n}")
            };
            bail!(
                "{what} exceed what one dispatch on {} can hold ({} instances)",
                ctx.describe(),
                max_groups * WORKGROUP as usize
            );
        }
        let rng = Philox::new(seeds[0]);
        let na = acrobot::N_ACTIONS;
        let mut base = Params {
            n: n as u32,
            key0: rng.key[0],
            key1: rng.key[1],
            n_actions: na as u32,
            reward_kind: match config.env_options.acrobot_reward {
                RewardKind::Gymnasium => 0,
                RewardKind::PaperHeight => 1,
            },
            max_steps: config.env_options.time_limit(EnvId::Acrobot),
            gamma: config.gamma,
            vdbe_sigma: 1.0,
            ..Params::default()
        };
        let mut weights = vec![0.0f32; 4];
        let mut eps0 = 1.0f32;
        if let Policy::Mlp { shape, strategy } = &config.policy {
            check_shape(shape)?;
            if shape.input() != acrobot::OBS_DIM || shape.output() != na {
                bail!(
                    "MLP shape {:?} does not fit {} (obs {}, {na} actions)",
                    shape.sizes,
                    EnvId::Acrobot,
                    acrobot::OBS_DIM
                );
            }
            if shape.sizes.len() > MAX_SIZES {
                bail!(
                    "the WGSL MLP takes at most {} layers (shape {:?})",
                    MAX_SIZES - 1,
                    shape.sizes
                );
            }
            strategy.validate().map_err(anyhow::Error::msg)?;
            base.mode = 1;
            base.set_shape(shape);
            base.set_strategy(strategy, na);
            eps0 = Explorer::new(strategy.clone(), 1, na).epsilon[0];
            let stride = shape.num_params().div_ceil(4) * 4;
            weights = vec![0.0; stride * runs];
            for (block, &seed) in weights.chunks_mut(stride).zip(seeds) {
                let w = init_weights(shape, &Philox::new(seed));
                block[..w.len()].copy_from_slice(&w);
            }
        }
        let w_stride = weights.len() / runs;
        if host {
            base.mode = 2;
        }
        let (max_w, max_a) = array_sizes(&config.policy, na);
        // Two pipelines of the fused kernel, with and without rollout rows (shaders/fused.wgsl).
        let consts = |record: f64| {
            vec![
                ("MODE", base.mode as f64),
                ("RECORD", record),
                ("STRATEGY", base.strategy as f64),
                ("REWARD_KIND", base.reward_kind as f64),
                ("MULTI_RUN", (runs > 1) as u32 as f64),
            ]
        };
        let fixed = match &config.policy {
            Policy::Mlp { shape, .. } if mlp_fixed::wanted(ctx.info.device_type, shape) => {
                Some(shape)
            }
            _ => None,
        };
        if let Some(shape) = fixed {
            eprintln!(
                "wgpu: the {:?} forward is unrolled for the software adapter; its first compile \
                 takes one to two minutes (Mesa's shader cache keeps it for later runs)",
                shape.sizes
            );
        }
        // The rollout pipeline now; the counters-only one (`run_steps`) when first used.
        let mut program = Program::build_with(
            &ctx,
            max_w,
            max_a,
            &[(FUSED_RECORD, "fused_main", consts(1.0))],
            fixed,
        )?;
        program.defer((FUSED_STATS, "fused_main", consts(0.0)));
        let init: Vec<Inst> = seeds
            .iter()
            .flat_map(|&seed| {
                let rng = Philox::new(seed);
                (0..n).map(move |i| Inst {
                    s: acrobot::reset_state(&rng, i as u32, 0),
                    eps: eps0,
                    key0: rng.key[0],
                    key1: rng.key[1],
                    ..Inst::default()
                })
            })
            .collect();
        let bufs = Buffers::new(&ctx, &program, &init, &weights, invocations)?;
        let info = ctx.info.clone();
        Ok(Self {
            ctx,
            program,
            config: config.clone(),
            base,
            bufs,
            rollouts: vec![
                Rollout {
                    n,
                    obs_dim: acrobot::OBS_DIM,
                    ..Rollout::default()
                };
                runs
            ],
            w_stride,
            total_steps: 0,
            loop_cap: loop_cap(&info, &config.policy),
        })
    }

    /// The adapter this backend runs on.
    pub fn context(&self) -> &GpuContext {
        &self.ctx
    }

    /// Steps per dispatch that fit the largest storage binding when recording rollouts.
    fn max_steps_per_dispatch(&self) -> usize {
        let n = (self.config.num_envs * self.rollouts.len()) as u64;
        let row_bytes = (ROLLOUT_WORDS * 4) as u64;
        let cap = self
            .ctx
            .limits
            .max_storage_buffer_binding_size
            .min(self.ctx.limits.max_buffer_size);
        // The u32 row index of the shader also bounds the rows.
        let rows = (cap / row_bytes).min(u32::MAX as u64 / ROLLOUT_WORDS as u64);
        (rows / n).max(1) as usize
    }

    fn params(&self, k: usize, record: bool, total: u64, reset_counters: bool) -> Params {
        let n = self.config.num_envs;
        Params {
            k: k as u32,
            record: record as u32,
            total_lo: total as u32,
            total_hi: (total >> 32) as u32,
            rows: if record {
                (k * n * self.rollouts.len()) as u32
            } else {
                0
            },
            reset_counters: reset_counters as u32,
            ..self.base
        }
    }

    /// Read the per-instance state back (exploration statistics, tests).
    pub fn read_state(&mut self) -> Result<Vec<Inst>, DeviceError> {
        self.bufs.read_state(&self.ctx)
    }

    /// One step of every instance with `actions` (discrete, one per instance, each below
    /// `acrobot::N_ACTIONS`; checked as the CPU env checks them), on a batch built by
    /// [`WgpuBackend::with_host_actions`]. The rollout's one row block is the step's
    /// transitions, except that its `obs` is the observation after the step and its auto-reset
    /// (`StepBatch::obs`; fused.wgsl `fused_host`).
    pub fn step_host(&mut self, actions: crate::envs::Actions<'_>) -> anyhow::Result<&Rollout> {
        if self.base.mode != 2 {
            bail!("step_host: this batch chooses its actions on the device");
        }
        let env = EnvId::Acrobot.as_str();
        let a =
            crate::envs::check_discrete(env, actions, self.config.num_envs, acrobot::N_ACTIONS)?;
        self.bufs.write_aux(&self.ctx, &self.program, a)?;
        Ok(&self.record(1)?[0])
    }

    /// K steps of every instance of every run, their transitions read back
    /// (`Backend::collect_runs`).
    fn record(&mut self, k: usize) -> anyhow::Result<&[Rollout]> {
        if k == 0 {
            bail!("steps per collect must be at least 1");
        }
        let n = self.config.num_envs;
        let runs = self.rollouts.len();
        let per_read = self.max_steps_per_dispatch().min(k);
        let per_dispatch = self.loop_cap;
        for r in &mut self.rollouts {
            r.k = k;
            r.resize(k * n);
        }
        let mut t0 = 0;
        while t0 < k {
            let kc = per_read.min(k - t0);
            self.bufs
                .ensure_rollout(&self.ctx, &self.program, kc * n * runs);
            let mut ps = Vec::new();
            let mut s = 0;
            while s < kc {
                let ks = per_dispatch.min(kc - s);
                let total = self.total_steps + ((t0 + s) * n) as u64;
                let mut p = self.params(ks, true, total, false);
                p.rows = (kc * n * runs) as u32;
                p.t_base = s as u32;
                ps.push(p);
                s += ks;
            }
            self.bufs.submit(&self.ctx, &self.program, &ps)?;
            self.bufs
                .read_rollout(&self.ctx, kc * n, &mut self.rollouts, t0 * n)?;
            t0 += kc;
        }
        self.total_steps += (k * n) as u64;
        Ok(&self.rollouts)
    }

    /// Start a new episode on every instance from its current step counter, as
    /// `AcrobotVec::reset` does on the CPU; returns the first observations (computed here from
    /// the f32 states the device now holds).
    pub fn reset_host(&mut self) -> anyhow::Result<Vec<f32>> {
        let rng = Philox::new(self.config.seed);
        let mut st = self.read_state()?;
        let mut obs = Vec::with_capacity(st.len() * acrobot::OBS_DIM);
        for (i, x) in st.iter_mut().enumerate() {
            x.s = acrobot::reset_state(&rng, i as u32, x.gstep);
            x.ep_step = 0;
            x.ep_ret = 0.0;
            obs.extend(acrobot::observe(x.s));
        }
        self.bufs.write_state(&self.ctx, &st)?;
        Ok(obs)
    }
}

impl Backend for WgpuBackend {
    fn name(&self) -> &'static str {
        "wgpu"
    }
    fn adapter(&self) -> String {
        self.ctx.describe()
    }
    fn env_id(&self) -> EnvId {
        self.config.env
    }
    fn num_envs(&self) -> usize {
        self.config.num_envs
    }
    fn set_weights(&mut self, flat: &[f32]) -> anyhow::Result<()> {
        crate::backend::single_run(self.rollouts.len(), "set_weights")?;
        self.set_run_weights(0, flat)
    }
    fn collect(&mut self, k: usize) -> anyhow::Result<&Rollout> {
        crate::backend::single_run(self.rollouts.len(), "collect")?;
        Ok(&self.collect_runs(k)?[0])
    }
    fn runs(&self) -> usize {
        self.rollouts.len()
    }
    fn set_run_weights(&mut self, run: usize, flat: &[f32]) -> anyhow::Result<()> {
        let Policy::Mlp { shape, .. } = &self.config.policy else {
            bail!("set_weights: this backend runs the random policy, which has no network");
        };
        crate::backend::check_run(self.rollouts.len(), run)?;
        check_weights(shape, flat)?;
        self.bufs
            .write_weights(&self.ctx, run * self.w_stride, flat)?;
        Ok(())
    }
    fn collect_runs(&mut self, k: usize) -> anyhow::Result<&[Rollout]> {
        if self.base.mode == 2 {
            bail!("this batch steps with the host's actions (step_host), not its own");
        }
        self.record(k)
    }
    fn run_steps(&mut self, k: usize) -> anyhow::Result<StepStats> {
        if k == 0 {
            bail!("steps per run must be at least 1");
        }
        if self.base.mode == 2 {
            bail!("this batch steps with the host's actions (step_host), not its own");
        }
        let n = self.config.num_envs;
        self.program.ensure(&self.ctx, FUSED_STATS)?;
        let mut ps = Vec::new();
        let mut s = 0;
        while s < k {
            let ks = self.loop_cap.min(k - s);
            ps.push(self.params(ks, false, self.total_steps + (s * n) as u64, s == 0));
            s += ks;
        }
        self.bufs.submit(&self.ctx, &self.program, &ps)?;
        let st = self.bufs.read_state(&self.ctx)?;
        self.total_steps += (k * n) as u64;
        let mut out = StepStats {
            steps: (k * n) as u64,
            ..StepStats::default()
        };
        for x in &st {
            out.episodes += x.done_count as u64;
            out.length_sum += x.done_len as u64;
            out.return_sum += x.done_ret as f64;
        }
        Ok(out)
    }
    fn exploration_stats(&mut self) -> anyhow::Result<(f32, f32)> {
        crate::backend::single_run(self.rollouts.len(), "exploration_stats")?;
        self.run_exploration_stats(0)
    }
    fn can_save_state(&self) -> bool {
        // A batch stepped with the host's actions (the Python API) is not a training run.
        self.base.mode != 2
    }
    fn save_state(&mut self, w: &mut crate::snapshot::Writer) -> anyhow::Result<()> {
        crate::backend::single_run(self.rollouts.len(), "save_state")?;
        self.save_run_state(0, w)
    }
    fn load_state(&mut self, r: &mut crate::snapshot::Reader<'_>) -> anyhow::Result<()> {
        crate::backend::single_run(self.rollouts.len(), "load_state")?;
        self.load_run_state(0, r)
    }
    fn save_run_state(
        &mut self,
        run: usize,
        w: &mut crate::snapshot::Writer,
    ) -> anyhow::Result<()> {
        crate::backend::check_run(self.rollouts.len(), run)?;
        if !self.can_save_state() {
            bail!("a batch stepped with the host's actions has no training state to save");
        }
        // Every instance's whole device state (env, RBE traces, ε, counters, its run's Philox
        // key) as its words: the run continues with exactly these bits (docs/design.md §S).
        let n = self.config.num_envs;
        let st = self.bufs.read_state_range(&self.ctx, run * n, n)?;
        crate::backend::write_state_head(w, STATE_SECTION, n, self.total_steps);
        w.put_slice(bytemuck::cast_slice::<Inst, u32>(&st));
        Ok(())
    }
    fn load_run_state(
        &mut self,
        run: usize,
        r: &mut crate::snapshot::Reader<'_>,
    ) -> anyhow::Result<()> {
        crate::backend::check_run(self.rollouts.len(), run)?;
        let n = self.config.num_envs;
        let total_steps = crate::backend::read_state_head(r, STATE_SECTION, n)?;
        let mut words = vec![0u32; n * std::mem::size_of::<Inst>() / 4];
        r.fill(&mut words, "the instances' device state")?;
        let st: Vec<Inst> = bytemuck::pod_collect_to_vec(&words);
        self.bufs.write_state_range(&self.ctx, run * n, &st)?;
        // The runs of a batch move in step: they are resumed from states of one env step.
        self.total_steps = total_steps;
        Ok(())
    }
    fn run_exploration_stats(&mut self, run: usize) -> anyhow::Result<(f32, f32)> {
        crate::backend::check_run(self.rollouts.len(), run)?;
        if matches!(self.config.policy, Policy::Random) {
            return Ok((1.0, 0.0));
        }
        // This run's instances only: the trainer asks every run of a batch in turn.
        let n = self.config.num_envs;
        let st = self.bufs.read_state_range(&self.ctx, run * n, n)?;
        let n = st.len().max(1) as f64;
        let eps = st.iter().map(|x| x.eps as f64).sum::<f64>() / n;
        let dr = st
            .iter()
            .map(|x| (x.r_lt - x.r_mt).abs() as f64)
            .sum::<f64>()
            / n;
        Ok((eps as f32, dr as f32))
    }
}
