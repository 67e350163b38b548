//! LunarLander-v3 and LunarLanderContinuous-v3 in WGSL (shaders/lunar_lander/): the Box2D-free
//! solver, the env level and the act-and-step loop, one invocation per instance, the instances'
//! worlds resident on the device between dispatches (design.md §B, §D).
//!
//! One instance's state is 3.6 kB, so at large N the instances are split over several state
//! buffers ("chunks"), each within the adapter's largest storage binding, each with its own
//! bind group and dispatch; `params.first` gives a chunk's first global instance index, so the
//! RNG streams are those of the CPU backend whatever the split.

use super::device::{DeviceError, GpuContext};
use super::gpu::{
    bind, plain, read_with, storage, submit_passes, words, write_or_grow, ParamsSlots, Pass,
};
use super::layout::{array_sizes, Params, Pipeline, Program};
use super::lunar_layout::{
    lunar_act_source, lunar_rollout_offset, lunar_shader_source, COUNTER_WORDS, INST_WORDS,
    LUNAR_ROLLOUT_WORDS, OP_AGENT, OP_COUNTERS, OP_EXPLORE, OP_INIT, OP_OBSERVE, OP_RESET,
    REPLAY_RESET_WORDS, REPLAY_STEP_WORDS,
};
use super::WORKGROUP;
use crate::backend::actor_critic;
use crate::backend::mlp::{check_shape, check_weights, init_weights};
use crate::backend::{ActorCritic, Backend, BackendConfig, MlpShape, Policy, Rollout, StepStats};
use crate::envs::lunar_lander::consts::{ACTION_DIM, CHUNKS, OBS_DIM};
use crate::envs::lunar_lander::lander::Action;
use crate::envs::EnvId;
use crate::explore::{epsilon_schedule, StrategyConfig};
use crate::rng::Philox;
use anyhow::{bail, ensure};

/// Where the kernel's actions come from (the shader's `params.mode`).
#[derive(Clone, Copy, Debug, PartialEq, Eq)]
pub enum LunarActions {
    /// Uniform random actions from Philox, as the CPU backend's random policy draws them.
    Random = 0,
    /// The config's policy: its networks and strategy, in the acting pass (act.wgsl).
    Policy = 1,
    /// Gymnasium's heuristic controller (`vec-train heuristic`).
    Heuristic = 2,
    /// Every draw from the host: a recorded episode's reset draws, actions and dispersion
    /// (`vec-train replay --backend wgpu`; [`WgpuLunar::replay`]).
    Replay = 3,
    /// The agent steps' actions from the host, every other draw from Philox: the Python API's
    /// `step(actions)` ([`WgpuLunar::step_host`]).
    Host = 4,
}

/// What one instance's reset draws in a replay: Gymnasium's recorded terrain heights, initial
/// force and the hidden step's dispersion (the reference traces' `reset` block).
#[derive(Clone, Copy, Debug)]
pub struct ReplayReset {
    pub heights: [f64; CHUNKS + 1],
    pub force: [f64; 2],
    pub dispersion: [f64; 2],
}

/// One agent step of one instance in a replay: the action and the step's dispersion draws.
#[derive(Clone, Copy, Debug)]
pub struct ReplayStep {
    pub action: Action,
    pub dispersion: [f64; 2],
}

/// An f64 as the two f32 words hi + lo that `replay_f64` of env.wgsl adds back.
fn split_f64(x: f64) -> [u32; 2] {
    let hi = x as f32;
    [hi.to_bits(), ((x - hi as f64) as f32).to_bits()]
}

/// The first section of this backend's saved state (`Backend::save_state`).
pub const STATE_SECTION: &str = "wgpu lunar";

/// One state buffer and its dispatch.
struct Chunk {
    first: usize,
    n: usize,
    params: ParamsSlots,
    weights: ::wgpu::Buffer,
    state: ::wgpu::Buffer,
    aux: ::wgpu::Buffer,
    rollout: ::wgpu::Buffer,
    staging: ::wgpu::Buffer,
    bind: ::wgpu::BindGroup,
}

/// N landers on the device.
pub struct WgpuLunar {
    ctx: GpuContext,
    program: std::sync::Arc<Program>,
    config: BackendConfig,
    actions: LunarActions,
    base: Params,
    chunks: Vec<Chunk>,
    /// The acting weights every chunk binds (binding 1), in the device layout of [`device_weights`].
    weights: ::wgpu::Buffer,
    /// Env steps taken by all instances together (the ε-greedy schedule).
    total_steps: u64,
    rollout: Rollout,
    landed: Vec<u32>,
    /// A replay's reset draws, REPLAY_RESET_WORDS per instance (`LunarActions::Replay`).
    replay_resets: Vec<u32>,
    /// A replay's next collect, REPLAY_STEP_WORDS per (step, instance) row.
    replay_steps: Vec<u32>,
}

/// The three passes of one env step (shaders/lunar_lander/kernel.wgsl); what varies between
/// dispatches (the operation, the action source, recording) is uniform, since on llvmpipe each
/// pipeline of this program takes tens of seconds to compile.
const SOLVE: &str = "lunar_solve";
const TOI: &str = "lunar_toi";
const FINISH: &str = "lunar_finish";
/// The acting and exploring pass of the policies with networks (shaders/lunar_lander/act.wgsl).
const ACT: &str = "lunar_act";
/// The most passes one env step takes (act, solve, TOI, finish, explore, the reset's three).
const PASSES_PER_STEP: usize = 8;
/// Layer sizes of each network in `params.sizes`: the actor's (or Q-network's) from entry 0, the
/// critic's from this one.
const CRITIC_SIZES_AT: usize = 8;

/// The flat weights as the device reads them: the Q-network's as they are, or the actor's
/// padded to a multiple of 4 followed by the critic's (so the critic's rows start on a vec4
/// boundary, `critic_w_off`).
fn device_weights(policy: &Policy, flat: &[f32]) -> Vec<f32> {
    match policy {
        Policy::ActorCritic(ac) => {
            let na = ac.actor.num_params();
            let mut w = flat[..na].to_vec();
            w.resize(na.next_multiple_of(4), 0.0);
            w.extend_from_slice(&flat[na..]);
            w
        }
        _ => flat.to_vec(),
    }
}

/// Check a network's shape for the WGSL forward: at most [`CRITIC_SIZES_AT`] sizes.
fn check_wgsl_shape(what: &str, shape: &MlpShape) -> anyhow::Result<()> {
    check_shape(shape)?;
    ensure!(
        shape.sizes.len() <= CRITIC_SIZES_AT,
        "the WGSL lander's {what} takes at most {} layers (shape {:?})",
        CRITIC_SIZES_AT - 1,
        shape.sizes
    );
    Ok(())
}

/// The most critic multiply-adds (k candidates × the critic's parameters) one instance's Softmax
/// branch may take on the WGSL lander. act.wgsl scores an instance's k candidates one after
/// another in one invocation; on lavapipe, past about 5.5·10⁵ of them (k = 114–120 of a 64-64
/// critic, k = 16 of a 400-300 one) every instance silently took μ(s), as with k = 1, while the
/// CPU backend explored. Why is not known (no real GPU has run the kernel yet), so larger sets
/// are refused at half that, rather than trained without exploring (docs/design.md §L).
pub const MAX_CANDIDATE_WORK: usize = 1 << 18;

/// The refusal of a Softmax candidate set past [`MAX_CANDIDATE_WORK`] on the WGSL lander.
fn check_candidate_work(ac: &ActorCritic) -> anyhow::Result<()> {
    let work = ac.candidates * ac.critic.num_params();
    ensure!(
        ac.strategy.tau().is_none() || work <= MAX_CANDIDATE_WORK,
        "candidates = {} with a critic of {:?} is {work} multiply-adds per Softmax step of an \
         instance, more than the {MAX_CANDIDATE_WORK} the WGSL lander is known to score \
         correctly (docs/design.md §L); lower `candidates` to {} or fewer, or train on \
         --backend cpu",
        ac.candidates,
        ac.critic.sizes,
        (MAX_CANDIDATE_WORK / ac.critic.num_params()).max(1)
    );
    Ok(())
}

/// The policy's parameters in `base` and its initial flat weights (empty for random actions).
fn set_policy(
    base: &mut Params,
    config: &BackendConfig,
    continuous: bool,
) -> anyhow::Result<Vec<f32>> {
    let env = config.env;
    match &config.policy {
        Policy::Random => Ok(Vec::new()),
        Policy::Mlp { shape, strategy } => {
            ensure!(
                !continuous,
                "policy `mlp` picks discrete actions; {env} has continuous actions"
            );
            check_wgsl_shape("Q-network", shape)?;
            ensure!(
                shape.input() == OBS_DIM && shape.output() == 4,
                "MLP shape {:?} does not fit {env} (obs {OBS_DIM}, 4 actions)",
                shape.sizes
            );
            strategy.validate().map_err(anyhow::Error::msg)?;
            base.set_shape(shape);
            base.set_strategy(strategy, 4);
            Ok(init_weights(shape, &Philox::new(config.seed)))
        }
        Policy::ActorCritic(ac) => {
            let Some(bounds) = env.action_space().as_box() else {
                bail!(
                    "an actor-critic policy picks continuous actions; {env} has discrete actions"
                );
            };
            actor_critic::validate(ac, OBS_DIM, bounds)?;
            check_wgsl_shape("actor", &ac.actor)?;
            check_wgsl_shape("critic", &ac.critic)?;
            check_candidate_work(ac)?;
            base.set_shape(&ac.actor);
            for (j, &s) in ac.critic.sizes.iter().enumerate() {
                let at = CRITIC_SIZES_AT + j;
                base.sizes[at / 4][at % 4] = s as u32;
            }
            base.critic_num_layers = ac.critic.num_layers() as u32;
            base.critic_sizes_at = CRITIC_SIZES_AT as u32;
            base.critic_w_off = ac.actor.num_params().next_multiple_of(4) as u32;
            base.set_strategy(&ac.strategy, bounds.dim);
            base.candidates = ac.candidates as u32;
            base.candidate_sigma = ac.candidate_sigma;
            base.action_noise = ac.action_noise;
            Ok(actor_critic::initial_weights(ac, config.seed))
        }
    }
}

impl WgpuLunar {
    /// Build and reset N landers of `config.env` on `ctx`.
    pub fn new(
        ctx: GpuContext,
        config: &BackendConfig,
        actions: LunarActions,
    ) -> anyhow::Result<Self> {
        ensure!(
            actions != LunarActions::Replay,
            "a replay's landers are built by WgpuLunar::replay, which takes their reset draws"
        );
        ensure!(
            actions != LunarActions::Host || matches!(config.policy, Policy::Random),
            "a batch stepped with the host's actions has no acting networks"
        );
        Self::build(ctx, config, actions, Vec::new())
    }

    /// N = `resets.len()` landers of `config.env` (random policy) that replay recorded episodes:
    /// every reset takes instance i's `resets[i]`, and every collect the steps given to
    /// [`WgpuLunar::set_replay_steps`].
    pub fn replay(
        ctx: GpuContext,
        config: &BackendConfig,
        resets: &[ReplayReset],
    ) -> anyhow::Result<Self> {
        ensure!(
            resets.len() == config.num_envs,
            "{} reset records for {} instances",
            resets.len(),
            config.num_envs
        );
        ensure!(
            matches!(config.policy, Policy::Random),
            "a replay takes its actions from the trace, not a policy"
        );
        let mut words = Vec::with_capacity(resets.len() * REPLAY_RESET_WORDS);
        for r in resets {
            let values = r.heights.iter().chain(&r.force).chain(&r.dispersion);
            words.extend(values.flat_map(|&x| split_f64(x)));
        }
        debug_assert_eq!(words.len(), resets.len() * REPLAY_RESET_WORDS);
        Self::build(ctx, config, LunarActions::Replay, words)
    }

    fn build(
        ctx: GpuContext,
        config: &BackendConfig,
        actions: LunarActions,
        replay_resets: Vec<u32>,
    ) -> anyhow::Result<Self> {
        let continuous = match config.env {
            EnvId::LunarLander => false,
            EnvId::LunarLanderContinuous => true,
            other => bail!("the WGSL lander program runs LunarLander only, not {other}"),
        };
        if !ctx.features.contains(::wgpu::Features::SHADER_F64) {
            bail!(
                "{} has no 64-bit shader floats (SHADER_F64), which the WGSL LunarLander needs \
                 (its env level computes in f64 as Gymnasium does); use --backend cpu",
                ctx.describe()
            );
        }
        // A policy with networks acts in the acting pass; the random policy can be replaced by the
        // kernel's heuristic (`vec-train heuristic`) or a replay's draws (`vec-train replay`).
        let nets = !matches!(config.policy, Policy::Random);
        let actions = match (nets, actions) {
            (true, _) => LunarActions::Policy,
            (false, LunarActions::Policy) => LunarActions::Random,
            (false, a) => a,
        };
        let n = config.num_envs;
        if n == 0 {
            bail!(crate::envs::EnvError::ZeroEnvs(0));
        }
        config.env_options.validate()?;
        let lo = &config.env_options.lunar;
        let rng = Philox::new(config.seed);
        let base = Params {
            key0: rng.key[0],
            key1: rng.key[1],
            n_actions: 4,
            max_steps: config.env_options.time_limit(config.env),
            gamma: config.gamma,
            continuous: continuous as u32,
            velocity_iterations: lo.velocity_iterations,
            position_iterations: lo.position_iterations,
            enable_wind: lo.enable_wind as u32,
            wind_power: lo.wind_power,
            turbulence_power: lo.turbulence_power,
            ..Params::default()
        };
        let mut base = Params {
            mode: actions as u32,
            ..base
        };
        let init = set_policy(&mut base, config, continuous)?;
        let entries: Vec<Pipeline> = vec![
            (SOLVE, SOLVE, vec![]),
            (TOI, TOI, vec![]),
            (FINISH, FINISH, vec![]),
        ];
        let exact = ctx.exact_spirv();
        let act_source = nets.then(|| {
            let (max_w, _) = array_sizes(&config.policy, 4);
            let candidates = match &config.policy {
                Policy::ActorCritic(ac) => ac.candidates,
                _ => 0,
            };
            // One size for the Q-values (4) and the default candidate count (16), so the
            // discrete and continuous landers share one acting program.
            lunar_act_source(max_w, candidates.max(16) as u32)
        });
        let source = lunar_shader_source();
        let key = {
            use std::hash::{Hash, Hasher};
            let mut h = std::collections::hash_map::DefaultHasher::new();
            (&source, &act_source, exact).hash(&mut h);
            h.finish()
        };
        let program = ctx.program(key, || {
            let mut program = if exact {
                Program::from_source_exact(&ctx, source, &entries)?
            } else {
                Program::from_source(&ctx, source, &entries)?
            };
            if let Some(act) = act_source {
                program.add_module(&ctx, act, &[(ACT, ACT, vec![])], exact)?;
            }
            Ok(program)
        })?;
        let weights = storage(
            &ctx,
            "lunar weights",
            bytemuck::cast_slice(&device_weights(&config.policy, &init)),
            ::wgpu::BufferUsages::COPY_DST,
        );
        let mut me = Self {
            ctx,
            program,
            config: config.clone(),
            actions,
            base,
            chunks: Vec::new(),
            weights,
            total_steps: 0,
            rollout: Rollout {
                n,
                obs_dim: OBS_DIM,
                action_dim: if continuous { ACTION_DIM } else { 0 },
                ..Rollout::default()
            },
            landed: Vec::new(),
            replay_resets,
            replay_steps: Vec::new(),
        };
        me.build_chunks()?;
        if me.actions == LunarActions::Replay {
            me.upload_replay(0, 0)?;
        }
        me.reset_all()?;
        Ok(me)
    }

    /// A new episode on every instance, from its current step counter (the first reset, and
    /// `reset` of a host-stepped batch, as `LunarLanderVec::reset` does on the CPU).
    fn reset_all(&mut self) -> anyhow::Result<()> {
        for c in 0..self.chunks.len() {
            let init = self.chunk_params(c, OP_INIT, false, 0, 0);
            let reset = self.chunk_params(c, OP_RESET, false, 0, 0);
            let passes = [
                (FINISH, init),
                (SOLVE, reset),
                (TOI, reset),
                (FINISH, reset),
            ];
            self.submit(c, &passes)?;
        }
        self.ctx.wait()?;
        Ok(())
    }

    /// Reset every instance of a host-stepped batch ([`LunarActions::Host`]) and return the
    /// first observations, `N × OBS_DIM`.
    pub fn reset_host(&mut self) -> anyhow::Result<&[f32]> {
        ensure!(
            self.actions == LunarActions::Host,
            "reset_host: this batch chooses its actions on the device"
        );
        self.reset_all()?;
        self.rollout.k = 1;
        self.rollout.resize(self.config.num_envs);
        self.landed.resize(self.config.num_envs, 0);
        for c in 0..self.chunks.len() {
            let cn = self.chunks[c].n;
            self.ensure_rollout(c, (cn * LUNAR_ROLLOUT_WORDS * 4) as u64);
            let p = self.chunk_params(c, OP_OBSERVE, true, cn, 0);
            self.submit(c, &[(FINISH, p)])?;
            self.read_chunk(c, 0, 1)?;
        }
        Ok(&self.rollout.obs)
    }

    /// One step of every instance of a host-stepped batch with `actions` (discrete, each below
    /// 4, or continuous, `N × 2`, no NaN; the box clips the rest as on the CPU). The rollout's one
    /// row block is the step's transitions, except that its `obs` is every instance's observation
    /// after the step and its auto-reset (`StepBatch::obs`; kernel.wgsl LUNAR_OP_OBSERVE).
    pub fn step_host(&mut self, actions: crate::envs::Actions<'_>) -> anyhow::Result<&Rollout> {
        ensure!(
            self.actions == LunarActions::Host,
            "step_host: this batch chooses its actions on the device"
        );
        let (env, n) = (self.config.env.as_str(), self.config.num_envs);
        // Two words per instance (a discrete action in the first), the layout `lunar_action`
        // of kernel.wgsl reads.
        let words: Vec<u32> = if self.rollout.action_dim > 0 {
            let a = crate::envs::check_continuous(env, actions, n, ACTION_DIM)?;
            a.iter().map(|x| x.to_bits()).collect()
        } else {
            let a = crate::envs::check_discrete(env, actions, n, 4)?;
            a.iter().flat_map(|&x| [x, 0]).collect()
        };
        self.rollout.k = 1;
        self.rollout.resize(n);
        self.landed.resize(n, 0);
        for c in 0..self.chunks.len() {
            let (first, cn) = (self.chunks[c].first, self.chunks[c].n);
            let mine = bytemuck::cast_slice(&words[2 * first..2 * (first + cn)]);
            if write_or_grow(&self.ctx, &mut self.chunks[c].aux, "aux", mine) {
                self.rebind(c);
            }
            self.ensure_rollout(c, (cn * LUNAR_ROLLOUT_WORDS * 4) as u64);
            let mut passes = Vec::with_capacity(PASSES_PER_STEP + 1);
            self.step_passes(c, true, cn, (0, 0), false, &mut passes);
            passes.push((FINISH, self.chunk_params(c, OP_OBSERVE, true, cn, 0)));
            self.submit(c, &passes)?;
        }
        for c in 0..self.chunks.len() {
            self.read_chunk(c, 0, 1)?;
        }
        self.total_steps += n as u64;
        Ok(&self.rollout)
    }

    /// The largest number of instances one state buffer may hold on this adapter.
    pub fn instances_per_binding(limits: &::wgpu::Limits) -> usize {
        let cap = limits
            .max_storage_buffer_binding_size
            .min(limits.max_buffer_size);
        (cap / (INST_WORDS as u64 * 4)) as usize
    }

    fn build_chunks(&mut self) -> anyhow::Result<()> {
        let n = self.config.num_envs;
        let limits = &self.ctx.limits;
        let per_binding = Self::instances_per_binding(limits);
        let per_dispatch =
            limits.max_compute_workgroups_per_dimension as usize * WORKGROUP as usize;
        let per = per_binding.min(per_dispatch);
        if per == 0 {
            bail!(
                "{}: one lander's state ({} bytes) exceeds the largest storage binding ({} bytes)",
                self.ctx.describe(),
                INST_WORDS * 4,
                limits.max_storage_buffer_binding_size
            );
        }
        let mut first = 0;
        while first < n {
            let cn = per.min(n - first);
            let bytes = vec![0u8; cn * INST_WORDS * 4];
            let state = storage(
                &self.ctx,
                "lunar state",
                &bytes,
                ::wgpu::BufferUsages::COPY_SRC,
            );
            let params = ParamsSlots::new(&self.ctx, PASSES_PER_STEP);
            let weights = self.weights.clone();
            let aux = storage(&self.ctx, "aux", &[], ::wgpu::BufferUsages::empty());
            let rollout = plain(
                &self.ctx,
                "lunar rollout",
                16,
                ::wgpu::BufferUsages::STORAGE | ::wgpu::BufferUsages::COPY_SRC,
            );
            let staging = plain(
                &self.ctx,
                "lunar staging",
                16,
                ::wgpu::BufferUsages::MAP_READ | ::wgpu::BufferUsages::COPY_DST,
            );
            let bind = bind(
                &self.ctx,
                &self.program,
                params.buffer(),
                &weights,
                &state,
                &rollout,
                &aux,
            );
            self.chunks.push(Chunk {
                first,
                n: cn,
                params,
                weights,
                state,
                aux,
                rollout,
                staging,
                bind,
            });
            first += cn;
        }
        self.ctx.check()?;
        Ok(())
    }

    fn rebind(&mut self, c: usize) {
        let ch = &mut self.chunks[c];
        ch.bind = bind(
            &self.ctx,
            &self.program,
            ch.params.buffer(),
            &ch.weights,
            &ch.state,
            &ch.rollout,
            &ch.aux,
        );
    }

    /// Grow chunk `c`'s rollout and staging buffers to `bytes`.
    fn ensure_rollout(&mut self, c: usize, bytes: u64) {
        let ch = &mut self.chunks[c];
        let mut changed = false;
        if ch.rollout.size() < bytes {
            ch.rollout = plain(
                &self.ctx,
                "lunar rollout",
                bytes,
                ::wgpu::BufferUsages::STORAGE | ::wgpu::BufferUsages::COPY_SRC,
            );
            changed = true;
        }
        if ch.staging.size() < bytes {
            ch.staging = plain(
                &self.ctx,
                "lunar staging",
                bytes,
                ::wgpu::BufferUsages::MAP_READ | ::wgpu::BufferUsages::COPY_DST,
            );
        }
        if changed {
            self.rebind(c);
        }
    }

    fn chunk_params(&self, c: usize, op: u32, record: bool, rows: usize, t_base: usize) -> Params {
        let ch = &self.chunks[c];
        Params {
            op,
            n: ch.n as u32,
            k: 1,
            record: record as u32,
            rows: rows as u32,
            t_base: t_base as u32,
            first: ch.first as u32,
            ..self.base
        }
    }

    /// Submit `passes` over chunk `c`'s instances at once (`submit_passes`).
    fn submit(&mut self, c: usize, passes: &[Pass]) -> Result<(), DeviceError> {
        if self.chunks[c].params.reserve(&self.ctx, passes.len()) {
            self.rebind(c);
        }
        let ch = &self.chunks[c];
        submit_passes(&self.ctx, &self.program, &ch.params, &ch.bind, ch.n, passes)
    }

    /// The passes of one env step of chunk `c`, appended to `out`: with networks the acting pass
    /// first; the agent step's three passes; with networks the exploration update; then the three
    /// passes of the hidden reset step of the instances whose episode ended (kernel.wgsl,
    /// act.wgsl; the others return at once, so the host need not know which). `t` is the step's
    /// index in this collect, `t_row` its row block in the chunk's rollout.
    fn step_passes(
        &self,
        c: usize,
        record: bool,
        rows: usize,
        (t, t_row): (usize, usize),
        reset_counters: bool,
        out: &mut Vec<Pass>,
    ) {
        let nets = self.actions == LunarActions::Policy;
        let mut p = self.chunk_params(c, OP_AGENT, record, rows, t_row);
        p.reset_counters = reset_counters as u32;
        if nets {
            out.push((ACT, p));
        }
        out.extend([(SOLVE, p), (TOI, p), (FINISH, p)]);
        if nets {
            let mut p = self.chunk_params(c, OP_EXPLORE, false, 0, 0);
            // ε-greedy's schedule after this step of all instances, as `Explorer::update_one`.
            if let Some(StrategyConfig::EpsilonGreedy {
                epsilon_start,
                epsilon_end,
                decay_steps,
                ..
            }) = self.config.policy.strategy()
            {
                if *decay_steps > 0 {
                    let total = self.total_steps + ((t + 1) * self.config.num_envs) as u64;
                    p.eg_now = epsilon_schedule(*epsilon_start, *epsilon_end, *decay_steps, total);
                }
            }
            out.push((ACT, p));
        }
        let p = self.chunk_params(c, OP_RESET, false, 0, 0);
        out.extend([(SOLVE, p), (TOI, p), (FINISH, p)]);
    }

    /// Rows of one chunk that fit its rollout binding: steps per readback.
    fn steps_per_read(&self, k: usize) -> usize {
        let limits = &self.ctx.limits;
        let cap = limits
            .max_storage_buffer_binding_size
            .min(limits.max_buffer_size);
        let largest = self.chunks.iter().map(|c| c.n).max().unwrap_or(1) as u64;
        let rows = (cap / (LUNAR_ROLLOUT_WORDS as u64 * 4)).min(u32::MAX as u64 / 32);
        ((rows / largest).max(1) as usize).min(k)
    }

    /// The steps of the next collect of `k` steps of a replay ([`WgpuLunar::replay`]): `k × N`
    /// rows, step-major (row `t·N + i`).
    pub fn set_replay_steps(&mut self, steps: &[ReplayStep]) {
        self.replay_steps.clear();
        for st in steps {
            let action = match st.action {
                Action::Discrete(a) => [a, 0],
                Action::Continuous([m, l]) => [(m as f32).to_bits(), (l as f32).to_bits()],
            };
            self.replay_steps.extend(action);
            self.replay_steps
                .extend(st.dispersion.iter().flat_map(|&x| split_f64(x)));
        }
    }

    /// 1 where row `t·N + i`'s episode ended by landing (valid on done rows of the last collect).
    pub fn landed(&self) -> &[u32] {
        &self.landed
    }

    /// The adapter this runs on.
    pub fn context(&self) -> &GpuContext {
        &self.ctx
    }

    /// Each chunk's `aux` for steps `t0..t0 + kc` of a replay's collect: its instances' reset
    /// draws, then their rows of those steps (the layout of env.wgsl's `replay_step_word`).
    fn upload_replay(&mut self, t0: usize, kc: usize) -> anyhow::Result<()> {
        let n = self.config.num_envs;
        let rows = self.replay_steps.len() / REPLAY_STEP_WORDS;
        if kc > 0 && rows < (t0 + kc) * n {
            bail!(
                "replay: {rows} step rows given for a collect that needs {} ({} instances)",
                (t0 + kc) * n,
                n
            );
        }
        for c in 0..self.chunks.len() {
            let (first, cn) = (self.chunks[c].first, self.chunks[c].n);
            let resets =
                &self.replay_resets[first * REPLAY_RESET_WORDS..][..cn * REPLAY_RESET_WORDS];
            let mut words = resets.to_vec();
            for t in t0..t0 + kc {
                let row = (t * n + first) * REPLAY_STEP_WORDS;
                words.extend_from_slice(&self.replay_steps[row..row + cn * REPLAY_STEP_WORDS]);
            }
            self.chunks[c].aux = storage(
                &self.ctx,
                "aux",
                bytemuck::cast_slice(&words),
                ::wgpu::BufferUsages::empty(),
            );
            self.rebind(c);
        }
        Ok(())
    }

    /// Copy chunk `c`'s `kc` steps of rows (its local layout `t·cn + li`) into rows
    /// `(t0 + t)·N + first + li` of the rollout.
    fn read_chunk(&mut self, c: usize, t0: usize, kc: usize) -> Result<(), DeviceError> {
        let n = self.config.num_envs;
        let (first, cn) = (self.chunks[c].first, self.chunks[c].n);
        let rows = kc * cn;
        let bytes = (rows * LUNAR_ROLLOUT_WORDS * 4) as u64;
        let mut enc = self
            .ctx
            .device
            .create_command_encoder(&::wgpu::CommandEncoderDescriptor {
                label: Some("lunar readback"),
            });
        let ch = &self.chunks[c];
        enc.copy_buffer_to_buffer(&ch.rollout, 0, &ch.staging, 0, bytes);
        let r = &mut self.rollout;
        let landed = &mut self.landed;
        read_with(&self.ctx, enc, &ch.staging, bytes, |b| {
            let w: Vec<u32> = words(b);
            // Field offsets in words, once per readback (not per row).
            let at = |f: &str| lunar_rollout_offset(f) * rows;
            let (obs, next_obs, act, act_f32) =
                (at("OBS"), at("NEXT_OBS"), at("ACTION"), at("ACTION_F32"));
            let (rew, term, trunc) = (at("REWARD"), at("TERMINATED"), at("TRUNCATED"));
            let (ret, len, eps, land) = (
                at("EP_RETURN"),
                at("EP_LENGTH"),
                at("EPSILON"),
                at("LANDED"),
            );
            for t in 0..kc {
                for li in 0..cn {
                    let src = t * cn + li;
                    let dst = (t0 + t) * n + first + li;
                    for d in 0..OBS_DIM {
                        r.obs[dst * OBS_DIM + d] = f32::from_bits(w[obs + src * OBS_DIM + d]);
                        r.next_obs[dst * OBS_DIM + d] =
                            f32::from_bits(w[next_obs + src * OBS_DIM + d]);
                    }
                    if r.action_dim > 0 {
                        for d in 0..ACTION_DIM {
                            r.actions_f32[dst * ACTION_DIM + d] =
                                f32::from_bits(w[act_f32 + src * ACTION_DIM + d]);
                        }
                    } else {
                        r.actions[dst] = w[act + src];
                    }
                    r.rewards[dst] = f32::from_bits(w[rew + src]);
                    r.terminated[dst] = w[term + src];
                    r.truncated[dst] = w[trunc + src];
                    r.episode_return[dst] = f32::from_bits(w[ret + src]);
                    r.episode_length[dst] = w[len + src];
                    r.epsilon[dst] = f32::from_bits(w[eps + src]);
                    landed[dst] = w[land + src];
                }
            }
        })
    }

    /// The per-instance episode counters since the last `run_steps` started and the
    /// exploration state, gathered on the device into a small buffer.
    fn read_counters(&mut self) -> anyhow::Result<Counters> {
        let mut out = Counters::default();
        for c in 0..self.chunks.len() {
            let cn = self.chunks[c].n;
            let bytes = (cn * COUNTER_WORDS * 4) as u64;
            self.ensure_rollout(c, bytes);
            let p = self.chunk_params(c, OP_COUNTERS, false, 0, 0);
            self.submit(c, &[(FINISH, p)])?;
            let ch = &self.chunks[c];
            let mut enc =
                self.ctx
                    .device
                    .create_command_encoder(&::wgpu::CommandEncoderDescriptor {
                        label: Some("lunar counters"),
                    });
            enc.copy_buffer_to_buffer(&ch.rollout, 0, &ch.staging, 0, bytes);
            let w = read_with(&self.ctx, enc, &ch.staging, bytes, words::<u32>)?;
            for row in w.chunks_exact(COUNTER_WORDS) {
                out.stats.episodes += row[0] as u64;
                out.stats.length_sum += row[1] as u64;
                out.stats.return_sum += f32::from_bits(row[2]) as f64;
                out.eps_sum += f32::from_bits(row[4]) as f64;
                out.delta_r_sum += f32::from_bits(row[5]) as f64;
            }
        }
        Ok(out)
    }
}

/// What the counters readback sums over instances.
#[derive(Default)]
struct Counters {
    stats: StepStats,
    eps_sum: f64,
    delta_r_sum: f64,
}

impl Backend for WgpuLunar {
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
        match &self.config.policy {
            Policy::Random => {
                bail!("set_weights: this backend runs the random policy, which has no network")
            }
            Policy::Mlp { shape, .. } => check_weights(shape, flat)?,
            Policy::ActorCritic(ac) => {
                let (actor, critic) = actor_critic::split_weights(ac, flat)?;
                check_weights(&ac.actor, actor)?;
                check_weights(&ac.critic, critic)?;
            }
        }
        let w = device_weights(&self.config.policy, flat);
        self.ctx
            .queue
            .write_buffer(&self.weights, 0, bytemuck::cast_slice(&w));
        self.ctx.check()?;
        Ok(())
    }
    fn collect(&mut self, k: usize) -> anyhow::Result<&Rollout> {
        if k == 0 {
            bail!("steps per collect must be at least 1");
        }
        if self.actions == LunarActions::Host {
            bail!("this batch steps with the host's actions (step_host), not its own");
        }
        let n = self.config.num_envs;
        self.rollout.k = k;
        self.rollout.resize(k * n);
        self.landed.resize(k * n, 0);
        let per_read = self.steps_per_read(k);
        let mut t0 = 0;
        while t0 < k {
            let kc = per_read.min(k - t0);
            if self.actions == LunarActions::Replay {
                self.upload_replay(t0, kc)?;
            }
            for c in 0..self.chunks.len() {
                let rows = kc * self.chunks[c].n;
                self.ensure_rollout(c, (rows * LUNAR_ROLLOUT_WORDS * 4) as u64);
                let mut passes = Vec::with_capacity(kc * PASSES_PER_STEP);
                for t in 0..kc {
                    self.step_passes(c, true, rows, (t0 + t, t), false, &mut passes);
                }
                self.submit(c, &passes)?;
            }
            for c in 0..self.chunks.len() {
                self.read_chunk(c, t0, kc)?;
            }
            t0 += kc;
        }
        self.total_steps += (k * n) as u64;
        Ok(&self.rollout)
    }
    fn run_steps(&mut self, k: usize) -> anyhow::Result<StepStats> {
        if k == 0 {
            bail!("steps per run must be at least 1");
        }
        if matches!(self.actions, LunarActions::Replay | LunarActions::Host) {
            bail!("run_steps needs kernel-drawn actions (random or heuristic)");
        }
        for c in 0..self.chunks.len() {
            let mut passes = Vec::with_capacity(k * PASSES_PER_STEP);
            for t in 0..k {
                self.step_passes(c, false, 0, (t, 0), t == 0, &mut passes);
            }
            self.submit(c, &passes)?;
        }
        self.total_steps += (k * self.config.num_envs) as u64;
        let mut out = self.read_counters()?.stats;
        out.steps = (k * self.config.num_envs) as u64;
        Ok(out)
    }
    fn can_save_state(&self) -> bool {
        // Replays and host-stepped batches take their draws from outside: not training runs.
        matches!(self.actions, LunarActions::Policy | LunarActions::Random)
    }
    fn save_state(&mut self, w: &mut crate::snapshot::Writer) -> anyhow::Result<()> {
        if !self.can_save_state() {
            bail!("a replay or a batch stepped with the host's actions has no state to save");
        }
        // Every lander's whole device state (bodies, contacts and their warm-start impulses,
        // terrain, RBE traces, counters) as its words, in instance order whatever the chunks:
        // the run continues with exactly these bits (docs/design.md §S).
        let n = self.config.num_envs;
        let mut all = Vec::with_capacity(n * INST_WORDS);
        for ch in &self.chunks {
            let bytes = (ch.n * INST_WORDS * 4) as u64;
            let staging = plain(
                &self.ctx,
                "lunar state readback",
                bytes,
                ::wgpu::BufferUsages::MAP_READ | ::wgpu::BufferUsages::COPY_DST,
            );
            let mut enc =
                self.ctx
                    .device
                    .create_command_encoder(&::wgpu::CommandEncoderDescriptor {
                        label: Some("lunar state"),
                    });
            enc.copy_buffer_to_buffer(&ch.state, 0, &staging, 0, bytes);
            all.extend(read_with(&self.ctx, enc, &staging, bytes, words::<u32>)?);
        }
        crate::backend::write_state_head(w, STATE_SECTION, n, self.total_steps);
        w.put_slice(&all);
        Ok(())
    }
    fn load_state(&mut self, r: &mut crate::snapshot::Reader<'_>) -> anyhow::Result<()> {
        let n = self.config.num_envs;
        let total_steps = crate::backend::read_state_head(r, STATE_SECTION, n)?;
        let mut words = vec![0u32; n * INST_WORDS];
        r.fill(&mut words, "the landers' device state")?;
        for ch in &self.chunks {
            let span = ch.first * INST_WORDS..(ch.first + ch.n) * INST_WORDS;
            self.ctx
                .queue
                .write_buffer(&ch.state, 0, bytemuck::cast_slice(&words[span]));
        }
        self.ctx.check()?;
        self.total_steps = total_steps;
        Ok(())
    }
    fn exploration_stats(&mut self) -> anyhow::Result<(f32, f32)> {
        if self.actions != LunarActions::Policy {
            // A policy without networks explores fully.
            return Ok((1.0, 0.0));
        }
        let c = self.read_counters()?;
        let n = self.config.num_envs as f64;
        Ok(((c.eps_sum / n) as f32, (c.delta_r_sum / n) as f32))
    }
}
