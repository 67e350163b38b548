//! `vec-train bench`: environment throughput with random actions and auto-reset, reported as
//! the median of several timed repetitions after a warm-up (release builds only mean anything).

use crate::backend::{MlpShape, Policy};
use crate::envs::{registry::make_cpu_env, ActionSpace, Actions, EnvId, EnvOptions, Precision};
use crate::rng::{u32_to_unit_f32, Philox, Purpose};
use serde::Serialize;
use std::time::Instant;

#[derive(clap::Args, Debug, Clone)]
pub struct BenchArgs {
    /// Environment id (see `vec-train envs`).
    #[arg(long, default_value = "Acrobot-v1")]
    pub env: String,
    /// cpu, wgpu, or auto (wgpu if an adapter exists, else cpu).
    #[arg(long, default_value = "cpu")]
    pub backend: String,
    /// Number of parallel instances N (default: 65536 for Acrobot-v1, 4096 for the landers, whose
    /// steps cost ≈ 100× more).
    #[arg(long = "envs", value_name = "ENVS")]
    pub envs_flag: Option<usize>,
    /// N in force (`--envs` or the env's default).
    #[arg(skip)]
    pub envs: usize,
    /// Batched steps per timed repetition (default: as many as take `--seconds`, measured after
    /// the warm-up).
    #[arg(long)]
    pub steps: Option<usize>,
    /// Target seconds of one timed repetition when `--steps` is not given.
    #[arg(long, default_value_t = 4.0)]
    pub seconds: f64,
    /// Timed repetitions; the median is reported.
    #[arg(long, default_value_t = 5)]
    pub repeats: usize,
    /// Arithmetic of the CPU environment (Acrobot only; LunarLander is always f32).
    #[arg(long, default_value = "f32")]
    pub precision: Precision,
    /// Steps per dispatch K of the fused backends (default: 128 for Acrobot-v1, 16 for the
    /// landers); not for the CPU env loop (`--backend cpu --policy random`, one run).
    #[arg(long = "steps-per-dispatch", value_name = "K")]
    pub steps_per_dispatch_flag: Option<usize>,
    /// K in force.
    #[arg(skip)]
    pub steps_per_dispatch: usize,
    /// random (env only) or mlp (fused act-and-step with randomly initialised networks: a
    /// Q-network and RBE-Softmax, or for a continuous env an actor and critic and RB-DDPG).
    #[arg(long, default_value = "random")]
    pub policy: String,
    /// Hidden-layer widths of the `--policy mlp` networks (the Q-network, or the actor and the
    /// critic), comma-separated [default: 64,64]; the Acrobot configs train 96,96.
    #[arg(long, value_delimiter = ',', value_name = "W,W")]
    pub hidden: Option<Vec<usize>>,
    /// LunarLander solver velocity iterations [default: Gymnasium's 180]; not for Acrobot-v1.
    #[arg(long)]
    pub velocity_iterations: Option<u32>,
    /// LunarLander solver position iterations [default: Gymnasium's 60]; not for Acrobot-v1.
    #[arg(long)]
    pub position_iterations: Option<u32>,
    /// Seed of the random actions and resets (of the first run).
    #[arg(long, default_value_t = 0)]
    pub seed: u64,
    /// Runs of N instances each, seeds `--seed`, `--seed`+1, …, stepped side by side as
    /// `sweep --batch-seeds` steps them (docs/design.md §M): one backend holding every run's
    /// instances where the backend can (CPU, WGSL Acrobot), else one per run. The rate counts
    /// the steps of all runs.
    #[arg(long, default_value_t = 1)]
    pub runs: usize,
    /// Print one JSON object.
    #[arg(long)]
    pub json: bool,
}

impl BenchArgs {
    /// `--hidden`, or the widths the figures in BENCHMARKS.md were measured with.
    fn hidden_or_default(&self) -> Vec<usize> {
        self.hidden.clone().unwrap_or_else(|| vec![64, 64])
    }
}

/// The `--policy` the backend runs: `Random`, or randomly initialised networks of
/// `--hidden` widths — a Q-network with RBE-Softmax, or for a continuous env an actor and a
/// critic with RB-DDPG (`DdpgConfig::default`'s 16 critic-scored candidates and σ_c).
fn bench_policy(env: EnvId, args: &BenchArgs) -> Policy {
    use crate::explore::{RbeParams, StrategyConfig};
    if args.policy != "mlp" {
        return Policy::Random;
    }
    let strategy = StrategyConfig::RbeSoftmax(RbeParams::default());
    let hidden = args.hidden_or_default();
    match env.action_space() {
        ActionSpace::Discrete(na) => Policy::Mlp {
            shape: MlpShape::with_hidden(env.obs_dim(), &hidden, na),
            strategy,
        },
        ActionSpace::Box { dim, .. } => {
            let d = crate::agents::ddpg::DdpgConfig {
                actor_hidden: hidden.clone(),
                critic_hidden: hidden,
                ..Default::default()
            };
            Policy::ActorCritic(crate::backend::ActorCritic {
                actor: d.actor_shape(env.obs_dim(), dim),
                critic: d.critic_shape(env.obs_dim(), dim),
                strategy,
                candidates: d.candidates,
                candidate_sigma: d.candidate_sigma,
                action_noise: 0.0,
            })
        }
    }
}

#[derive(Serialize, Debug)]
pub struct BenchResult {
    pub env: String,
    pub backend: String,
    pub envs: usize,
    /// Runs of `envs` instances each (`--runs`).
    pub runs: usize,
    pub steps_per_sec: f64,
    pub policy: String,
    /// Hidden-layer widths of the `--policy mlp` networks; absent for `--policy random`.
    pub hidden: Option<Vec<usize>>,
    pub steps_per_dispatch: Option<usize>,
    pub precision: String,
    pub adapter: String,
    pub repeats: usize,
    pub steps_per_repeat: usize,
    /// Every repetition's rate, in order.
    pub samples: Vec<f64>,
    pub threads: usize,
}

pub fn run(mut args: BenchArgs) -> anyhow::Result<i32> {
    let env = EnvId::parse(&args.env)?;
    let acrobot = env == EnvId::Acrobot;
    args.envs = args
        .envs_flag
        .unwrap_or(if acrobot { 65_536 } else { 4096 });
    args.steps_per_dispatch =
        args.steps_per_dispatch_flag
            .unwrap_or(if acrobot { 128 } else { 16 });
    anyhow::ensure!(args.envs > 0, "--envs must be at least 1 (got 0)");
    env.check_precision(args.precision)
        .map_err(|m| anyhow::anyhow!("--precision f64: {m}"))?;
    if acrobot {
        for (flag, given) in [
            ("--velocity-iterations", args.velocity_iterations),
            ("--position-iterations", args.position_iterations),
        ] {
            anyhow::ensure!(
                given.is_none(),
                "{flag} sets LunarLander's Box2D solver; {env} has none"
            );
        }
    }
    anyhow::ensure!(args.repeats > 0, "--repeats must be at least 1 (got 0)");
    anyhow::ensure!(args.runs > 0, "--runs must be at least 1 (got 0)");
    anyhow::ensure!(
        matches!(args.policy.as_str(), "random" | "mlp"),
        "unknown --policy `{}` (expected random or mlp)",
        args.policy
    );
    anyhow::ensure!(args.steps != Some(0), "--steps must be at least 1 (got 0)");
    if let Some(h) = &args.hidden {
        anyhow::ensure!(
            args.policy == "mlp",
            "--hidden sets the widths of the --policy mlp networks; --policy {} has none",
            args.policy
        );
        MlpShape::check_hidden("--hidden", h).map_err(anyhow::Error::msg)?;
    }
    let instances = (args.envs as u64).saturating_mul(args.runs as u64);
    let instances_bytes = env.instances_bytes(instances);
    let policy = bench_policy(env, &args);
    // f32 parameters of every run's networks: a lower bound, so that a width no machine holds
    // is refused in one line instead of failing an allocation.
    let networks = (policy.num_params() as u64)
        .saturating_mul(4)
        .saturating_mul(args.runs as u64);
    // The backends' rollouts of K steps: at least each step's observations (the plain env loop
    // of `bench_cpu_env` keeps none).
    let env_loop_only = args.backend == "cpu" && args.policy == "random" && args.runs == 1;
    anyhow::ensure!(
        !(env_loop_only && args.steps_per_dispatch_flag.is_some()),
        "--steps-per-dispatch sets K of the backends' rollouts (--policy mlp, --backend wgpu or \
         auto, --runs > 1); the CPU env loop of --policy random steps one step at a time"
    );
    let rollouts = if env_loop_only {
        0
    } else {
        instances
            .saturating_mul(args.steps_per_dispatch as u64)
            .saturating_mul(env.obs_dim() as u64 * 4)
    };
    let parts = [
        (
            instances_bytes,
            format!("bench of {instances} {env} instances"),
            "lower --envs or --runs",
        ),
        (
            networks,
            format!(
                "bench with --policy mlp networks of widths {:?}",
                args.hidden_or_default()
            ),
            "lower --hidden",
        ),
        (
            rollouts,
            format!(
                "bench's rollouts of {} steps of {instances} instances",
                args.steps_per_dispatch
            ),
            "lower --steps-per-dispatch",
        ),
    ];
    let need = parts.iter().fold(0u64, |a, p| a.saturating_add(p.0));
    crate::memory::ensure_fits(need, || {
        let largest = parts.iter().max_by_key(|p| p.0).unwrap_or(&parts[0]);
        (largest.1.clone(), largest.2.into())
    })?;
    anyhow::ensure!(
        args.seconds > 0.0 && args.seconds.is_finite(),
        "--seconds must be a positive number of seconds (got {})",
        args.seconds
    );
    let result = if env_loop_only {
        bench_cpu_env(env, &args)?
    } else {
        bench_backend(env, &args, policy)?
    };
    if args.json {
        crate::say!("{}", serde_json::to_string(&result)?);
    } else {
        crate::say!(
            "{} on {} ({}), N = {}{}, policy {}{}{}: {:.3} M env steps/s (median of {}; samples {})",
            result.env,
            result.backend,
            result.adapter,
            result.envs,
            if result.runs > 1 {
                format!(" × {} runs", result.runs)
            } else {
                String::new()
            },
            result.policy,
            result
                .hidden
                .as_ref()
                .map(|h| format!(" (hidden {h:?})"))
                .unwrap_or_default(),
            result
                .steps_per_dispatch
                .map(|k| format!(", K = {k}"))
                .unwrap_or_default(),
            result.steps_per_sec / 1e6,
            result.repeats,
            result
                .samples
                .iter()
                .map(|s| format!("{:.3}", s / 1e6))
                .collect::<Vec<_>>()
                .join(" ")
        );
        // `--steps` counts whole dispatches (or collects): say when that rounded it up.
        if let Some(asked) = args.steps.filter(|&s| s != result.steps_per_repeat) {
            crate::say!(
                "each repetition ran {} steps of every instance: --steps {asked} rounded up to \
                 whole dispatches",
                result.steps_per_repeat
            );
        }
    }
    Ok(0)
}

/// Warm up with `run(units)` and size a timed repetition: `--steps` (in batched steps, `per`
/// of them per unit) if given, else the units that take `--seconds` at the rate of the last
/// warm-up round (rounds double from one unit until one takes 0.25 s).
fn size_repetition(
    args: &BenchArgs,
    per: usize,
    mut run: impl FnMut(usize) -> anyhow::Result<()>,
) -> anyhow::Result<usize> {
    let mut units = 1usize;
    loop {
        let start = Instant::now();
        run(units)?;
        let dt = start.elapsed().as_secs_f64();
        if let Some(steps) = args.steps {
            return Ok(steps.div_ceil(per).max(1));
        }
        if dt >= 0.25 || units >= 1 << 30 {
            return Ok(((units as f64 * args.seconds / dt.max(1e-9)).round() as usize).max(1));
        }
        units *= 2;
    }
}

/// Median of a non-empty sample.
pub fn median(xs: &[f64]) -> f64 {
    let mut v = xs.to_vec();
    v.sort_by(|a, b| a.total_cmp(b));
    let m = v.len() / 2;
    if v.len() % 2 == 1 {
        v[m]
    } else {
        0.5 * (v[m - 1] + v[m])
    }
}

/// Random actions for the env-only CPU `VecEnv` bench, from Philox with the bench's own derived
/// key. Discrete: the mapping of [`Philox::random_discrete_action`] (one call of (instance, t / 8,
/// RandomAction) gives 8 actions as 16-bit fractions ⌊h·n / 2^16⌋), with the call's words kept
/// for its 8 steps, so the generator does not dominate the env's own cost. Continuous: one call
/// per instance and 2 steps (4 uniforms).
struct RandomActions {
    rng: Philox,
    space: ActionSpace,
    words: Vec<[u32; 4]>,
    discrete: Vec<u32>,
    cont: Vec<f32>,
}

impl RandomActions {
    fn new(rng: Philox, space: ActionSpace, n: usize) -> Self {
        Self {
            rng,
            space,
            words: vec![[0; 4]; n],
            discrete: vec![0; n],
            cont: vec![0.0; n * space.width()],
        }
    }

    fn fill(&mut self, t: u32) -> Actions<'_> {
        match self.space {
            ActionSpace::Discrete(n) => {
                if t.is_multiple_of(8) {
                    for (i, w) in self.words.iter_mut().enumerate() {
                        *w = self.rng.u32x4(i as u32, t / 8, Purpose::RandomAction, 0);
                    }
                }
                let (word, shift) = (((t % 8) / 2) as usize, 16 * (t % 2));
                for (a, w) in self.discrete.iter_mut().zip(&self.words) {
                    *a = (((w[word] >> shift) & 0xFFFF) * n as u32) >> 16;
                }
                Actions::Discrete(&self.discrete)
            }
            ActionSpace::Box { dim, low, high } => {
                for (i, row) in self.cont.chunks_mut(dim).enumerate() {
                    let u = self
                        .rng
                        .u32x4(i as u32, t / 2, Purpose::RandomAction, 0)
                        .map(u32_to_unit_f32);
                    for (j, a) in row.iter_mut().enumerate() {
                        *a = low + (high - low) * u[(2 * (t % 2) as usize + j) % 4];
                    }
                }
                Actions::Continuous(&self.cont)
            }
        }
    }
}

/// The env options the flags give, for every backend and policy alike.
fn env_options(args: &BenchArgs) -> EnvOptions {
    let mut options = EnvOptions {
        precision: args.precision,
        ..EnvOptions::default()
    };
    let lunar = &mut options.lunar;
    lunar.velocity_iterations = args
        .velocity_iterations
        .unwrap_or(lunar.velocity_iterations);
    lunar.position_iterations = args
        .position_iterations
        .unwrap_or(lunar.position_iterations);
    options
}

/// Env-only throughput of the CPU `VecEnv` (actions drawn inside the timed loop).
fn bench_cpu_env(env: EnvId, args: &BenchArgs) -> anyhow::Result<BenchResult> {
    let mut venv = make_cpu_env(env, args.envs, args.seed, &env_options(args))?;
    let space = venv.action_space();
    let mut actions = RandomActions::new(Philox::new(args.seed).derive(0xBE4C), space, args.envs);
    let mut t = 0u32;
    let mut run_steps = |venv: &mut dyn crate::envs::VecEnv, count: usize| -> anyhow::Result<()> {
        for _ in 0..count {
            venv.step(actions.fill(t))?;
            t = t.wrapping_add(1);
        }
        Ok(())
    };
    let steps = size_repetition(args, 1, |n| run_steps(venv.as_mut(), n))?;
    let mut samples = Vec::with_capacity(args.repeats);
    for _ in 0..args.repeats {
        let start = Instant::now();
        run_steps(venv.as_mut(), steps)?;
        samples.push((steps * args.envs) as f64 / start.elapsed().as_secs_f64());
    }
    Ok(BenchResult {
        env: env.to_string(),
        backend: "cpu".into(),
        envs: args.envs,
        runs: 1,
        steps_per_sec: median(&samples),
        policy: "random".into(),
        hidden: None,
        steps_per_dispatch: None,
        precision: format!("{:?}", args.precision).to_lowercase(),
        adapter: crate::parallel::cpu_adapter_name(crate::parallel::max_threads()),
        repeats: args.repeats,
        steps_per_repeat: steps,
        samples,
        threads: crate::parallel::max_threads(),
    })
}

/// Throughput through a [`Backend`] (the CPU fused loop or the WGSL kernels), K steps per call:
/// `--policy random` is env-only (`run_steps`: only counters cross back), `--policy mlp` is the
/// fused act-and-step with the networks of [`bench_policy`] (`collect`: the whole K × N rollout
/// is read back, as the trainer does).
fn bench_backend(env: EnvId, args: &BenchArgs, policy: Policy) -> anyhow::Result<BenchResult> {
    use crate::backend::group::RunGroup;
    use crate::backend::{BackendChoice, BackendConfig};
    let choice: BackendChoice = args.backend.parse().map_err(anyhow::Error::msg)?;
    let k = args.steps_per_dispatch;
    anyhow::ensure!(k > 0, "--steps-per-dispatch must be at least 1 (got 0)");
    let config = BackendConfig {
        env,
        env_options: env_options(args),
        num_envs: args.envs,
        seed: args.seed,
        policy,
        gamma: 0.99,
    };
    let seeds: Vec<u64> = (0..args.runs as u64)
        .map(|r| args.seed.wrapping_add(r))
        .collect();
    let (parts, line) = crate::backend::select::create_for_seeds(&config, &seeds, choice)?;
    eprintln!("{line}");
    let mut group = RunGroup::new(parts);
    let fused = args.policy == "mlp";
    let live = vec![true; args.runs];
    let run = |g: &mut RunGroup, count: usize| -> anyhow::Result<()> {
        for _ in 0..count {
            if fused {
                for r in g.collect(k, &live) {
                    r.unwrap_or_else(|| Err(anyhow::anyhow!("a run was not stepped")))?;
                }
            } else {
                g.run_steps(k)?;
            }
        }
        Ok(())
    };
    run(&mut group, 1)?; // pipeline compile, buffer allocation: not part of the sizing
    let calls = size_repetition(args, k, |n| run(&mut group, n))?;
    let mut samples = Vec::with_capacity(args.repeats);
    for _ in 0..args.repeats {
        let start = Instant::now();
        run(&mut group, calls)?;
        let steps = calls * k * args.envs * args.runs;
        samples.push(steps as f64 / start.elapsed().as_secs_f64());
    }
    let backend = group.first();
    Ok(BenchResult {
        env: env.to_string(),
        backend: backend.name().into(),
        envs: args.envs,
        runs: args.runs,
        steps_per_sec: median(&samples),
        policy: args.policy.clone(),
        hidden: fused.then(|| args.hidden_or_default()),
        steps_per_dispatch: Some(k),
        precision: format!("{:?}", args.precision).to_lowercase(),
        adapter: backend.adapter(),
        repeats: args.repeats,
        steps_per_repeat: calls * k,
        samples,
        threads: crate::parallel::max_threads(),
    })
}
