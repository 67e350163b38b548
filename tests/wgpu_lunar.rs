//! The WGSL LunarLander (shaders/lunar_lander/) against the CPU backend, on whatever adapter wgpu
//! finds (lavapipe in CI). Without an adapter each test prints why and returns, unless
//! VEC_TRAIN_REQUIRE_GPU=1 (CI), where a missing adapter fails the test.
//!
//! The two backends run the same solver in f32 and the same env level in f64, in the same order;
//! on Vulkan the shaders go to the driver as SPIR-V with every float operation `NoContraction`
//! (docs/design.md §L), so a driver cannot fuse `a·b + c` and the results agree to the bit where
//! the f64 sin/cos/tanh round alike. What is checked is what issue 12 asks: the same seed and
//! actions give observations within 1e-4 until the first contact in every episode, and the same
//! episode ends (step, terminated / truncated) in at least 99 % of at least 1000 random and of
//! at least 1000 heuristic episodes (500 or more per lander each: every episode that ends within
//! a fixed horizon, the later episodes of an instance as well as its first), in 100 random
//! episodes per lander with wind and turbulence on, and in random episodes under a short time
//! limit (truncations); and the fused kernels (the acting pass with the
//! Q-network and the four strategies, or the actor with the critic-scored candidates and the
//! three DDPG strategies, then the step and the exploration update) give the CPU backend's
//! transitions for the same weights and draws in at least 99 % of the rows, to f32 rounding
//! (the driver's tanh, exp, log, sin and cos round differently from Rust's); and the recorded
//! Gymnasium traces replay on the device (`vec-train replay --backend wgpu`) as on the CPU.

mod common;

use vec_train::backend::cpu::CpuBackend;
use vec_train::backend::wgpu::device::GpuContext;
use vec_train::backend::wgpu::lunar::{LunarActions, WgpuLunar};
use vec_train::backend::{ActorCritic, Backend, BackendConfig, MlpShape, Policy, Rollout};
use vec_train::envs::lunar_lander::{heuristic, LunarLanderVec, LunarOptions};
use vec_train::envs::{Actions, EnvId, EnvOptions, StepBatch, VecEnv};
use vec_train::explore::StrategyConfig;

const OBS: usize = 8;
/// Instances per env and kind, and the fewest episodes per lander each comparison must end
/// within its horizon: at least 1000 random and 1000 heuristic episodes over the two landers.
const EPISODES: usize = 500;
/// Steps compared per lander: random episodes end within about a hundred steps, the heuristic's
/// within a few hundred, so the later episodes of each instance make up the count; running until
/// every first episode has ended would step all instances for the longest one (up to the
/// thousand-step time limit).
const RANDOM_HORIZON: usize = 200;
const HEURISTIC_HORIZON: usize = 500;
/// Steps per collect, and the most steps run while waiting for every first episode to end.
const CHUNK: usize = 100;
const MAX_STEPS: usize = 1000;
/// Episodes per lander of the wind comparison.
const WIND_EPISODES: usize = 100;
/// Instances of the fused-kernel comparisons (two collects of 32 steps each).
const FUSED_ENVS: usize = 64;

/// One test at a time: on a cold cache llvmpipe compiles the lander program for minutes, and two
/// tests compiling it at once would both miss Mesa's shader cache; one after the other, every
/// test after the first finds its pipelines there.
static SERIAL: std::sync::Mutex<()> = std::sync::Mutex::new(());

fn serial() -> std::sync::MutexGuard<'static, ()> {
    SERIAL.lock().unwrap_or_else(|e| e.into_inner())
}

/// The device every test here uses, opened once: the lander program it builds stays with it
/// (`GpuContext::program`), so only the first test pays for the compile.
fn context() -> Option<GpuContext> {
    static CONTEXT: std::sync::OnceLock<Option<GpuContext>> = std::sync::OnceLock::new();
    CONTEXT
        .get_or_init(|| {
            // On llvmpipe the lander program's first (cold-cache) compile takes minutes with
            // LLVM's optimisation passes and far less without; the operations, and so the
            // results, are the same (every float operation is NoContraction, docs/design.md
            // §L). Only this test process.
            if std::env::var_os("GALLIVM_PERF").is_none() {
                std::env::set_var("GALLIVM_PERF", "nopt");
            }
            common::gpu()
        })
        .clone()
}

fn config(env: EnvId, n: usize, seed: u64) -> BackendConfig {
    BackendConfig {
        env,
        env_options: EnvOptions::default(),
        num_envs: n,
        seed,
        policy: Policy::Random,
        gamma: 0.99,
    }
}

/// Per step t and instance i: the observation the step produced (before any reset) and its
/// flags, and the observation it was taken from.
#[derive(Default)]
struct Trace {
    n: usize,
    obs: Vec<f32>,
    next_obs: Vec<f32>,
    terminated: Vec<u32>,
    truncated: Vec<u32>,
}

impl Trace {
    fn steps(&self) -> usize {
        self.terminated.len() / self.n
    }

    fn push_rollout(&mut self, r: &vec_train::backend::Rollout) {
        self.obs.extend_from_slice(&r.obs);
        self.next_obs.extend_from_slice(&r.next_obs);
        self.terminated.extend_from_slice(&r.terminated);
        self.truncated.extend_from_slice(&r.truncated);
    }

    fn done(&self, t: usize, i: usize) -> bool {
        let row = t * self.n + i;
        self.terminated[row] != 0 || self.truncated[row] != 0
    }

    /// The step at which instance i's first episode ends.
    fn first_end(&self, i: usize) -> Option<usize> {
        (0..self.steps()).find(|&t| self.done(t, i))
    }

    /// Instance i's episodes that end within the trace: their first and last steps.
    fn episodes(&self, i: usize) -> Vec<(usize, usize)> {
        let mut out = Vec::new();
        let mut start = 0;
        for t in 0..self.steps() {
            if self.done(t, i) {
                out.push((start, t));
                start = t + 1;
            }
        }
        out
    }

    fn all_ended(&self) -> bool {
        (0..self.n).all(|i| self.first_end(i).is_some())
    }
}

/// What the comparison found.
struct Agreement {
    /// Episodes the CPU trace ends, over all instances.
    episodes: usize,
    /// Of those, the episodes compared: every episode of an instance up to and including the
    /// first that ends otherwise on the device (after it, the instance's episodes start at other
    /// steps, and with other reset draws; they count as not ending alike).
    compared: usize,
    /// Largest observation difference over the steps before each compared episode's first
    /// contact.
    worst_before_contact: f32,
    /// Compared episodes whose observations stay within 1e-4 until their first contact.
    within: usize,
    /// Episodes that end on the device at the same step with the same flags.
    same_end: usize,
}

fn compare(cpu: &Trace, gpu: &Trace) -> Agreement {
    let n = cpu.n;
    let steps = cpu.steps().min(gpu.steps());
    let mut a = Agreement {
        episodes: 0,
        compared: 0,
        worst_before_contact: 0.0,
        within: 0,
        same_end: 0,
    };
    let mut at = (0, 0);
    for i in 0..n {
        let episodes: Vec<_> = cpu
            .episodes(i)
            .into_iter()
            .filter(|&(_, end)| end < steps)
            .collect();
        a.episodes += episodes.len();
        for (start, end) in episodes {
            a.compared += 1;
            // First contact: a leg touches, or the episode ends (a hull contact ends it).
            let contact = (start..=end)
                .find(|&t| {
                    let row = t * n + i;
                    cpu.next_obs[row * OBS + 6] != 0.0
                        || cpu.next_obs[row * OBS + 7] != 0.0
                        || cpu.done(t, i)
                })
                .unwrap_or(end);
            let mut episode_worst = 0.0f32;
            for t in start..contact {
                let row = t * n + i;
                for d in 0..OBS {
                    let k = row * OBS + d;
                    let diff = (cpu.next_obs[k] - gpu.next_obs[k])
                        .abs()
                        .max((cpu.obs[k] - gpu.obs[k]).abs());
                    episode_worst = episode_worst.max(diff);
                    if diff > a.worst_before_contact {
                        a.worst_before_contact = diff;
                        at = (i, t);
                    }
                }
            }
            if episode_worst <= 1e-4 {
                a.within += 1;
            }
            let row = end * n + i;
            let same = (start..end).all(|t| !gpu.done(t, i))
                && gpu.done(end, i)
                && cpu.terminated[row] == gpu.terminated[row]
                && cpu.truncated[row] == gpu.truncated[row];
            if !same {
                break;
            }
            a.same_end += 1;
        }
    }
    if a.worst_before_contact > 1e-4 {
        let (i, t) = at;
        for tt in t.saturating_sub(2)..=t {
            let row = tt * n + i;
            eprintln!(
                "instance {i} step {tt}:\n  cpu obs {:?}\n  gpu obs {:?}\n  cpu next {:?}\n  gpu next {:?}",
                &cpu.obs[row * OBS..row * OBS + OBS],
                &gpu.obs[row * OBS..row * OBS + OBS],
                &cpu.next_obs[row * OBS..row * OBS + OBS],
                &gpu.next_obs[row * OBS..row * OBS + OBS]
            );
        }
    }
    a
}

/// The device's trace against the CPU's: at least `min_episodes` episodes ended on the CPU, each
/// compared one within 1e-4 until its first contact, and at least 99 % ending alike.
fn check(env: EnvId, what: &str, cpu: &Trace, gpu: &Trace, min_episodes: usize) -> Agreement {
    let a = compare(cpu, gpu);
    eprintln!(
        "{env} {what}: {} episodes of {} instances over {} steps; within 1e-4 until the first \
         contact: {}/{} compared (largest difference {:e}); same end: {}/{}",
        a.episodes,
        cpu.n,
        cpu.steps(),
        a.within,
        a.compared,
        a.worst_before_contact,
        a.same_end,
        a.episodes
    );
    assert!(
        a.episodes >= min_episodes,
        "{env} {what}: only {} episodes ended ({min_episodes} wanted)",
        a.episodes
    );
    assert_eq!(
        a.within, a.compared,
        "{env} {what}: observations differ by up to {:e} before the first contact",
        a.worst_before_contact
    );
    assert!(
        a.same_end * 100 >= a.episodes * 99,
        "{env} {what}: only {}/{} episodes end at the same step with the same flags",
        a.same_end,
        a.episodes
    );
    a
}

/// Step `b` in collects of CHUNK for at least `steps` steps.
fn run_for(b: &mut dyn Backend, steps: usize) -> Trace {
    let mut tr = Trace {
        n: b.num_envs(),
        ..Trace::default()
    };
    while tr.steps() < steps {
        tr.push_rollout(b.collect(CHUNK).unwrap());
    }
    tr
}

/// Step `b` in collects of CHUNK until every first episode ended.
fn run_backend(b: &mut dyn Backend) -> Trace {
    let mut tr = Trace {
        n: b.num_envs(),
        ..Trace::default()
    };
    while !tr.all_ended() && tr.steps() < MAX_STEPS {
        let r = b.collect(CHUNK).unwrap();
        tr.push_rollout(r);
    }
    assert!(
        tr.all_ended(),
        "some first episodes ran past {MAX_STEPS} steps"
    );
    tr
}

/// Gymnasium's heuristic on the CPU env, for `steps` steps.
fn run_cpu_heuristic(continuous: bool, n: usize, seed: u64, steps: usize) -> Trace {
    let mut env = LunarLanderVec::new(continuous, n, seed, LunarOptions::default()).unwrap();
    let obs = env.reset().to_vec();
    run_heuristic(continuous, n, obs, steps, |a| env.step(a).unwrap().clone())
}

/// Gymnasium's heuristic, computed on the host from the observations `step` returns (starting
/// from `obs`), for `steps` steps.
fn run_heuristic(
    continuous: bool,
    n: usize,
    mut obs: Vec<f32>,
    steps: usize,
    mut step: impl FnMut(Actions<'_>) -> StepBatch,
) -> Trace {
    let mut tr = Trace {
        n,
        ..Trace::default()
    };
    let mut disc = vec![0u32; n];
    let mut cont = vec![0f32; 2 * n];
    for _ in 0..steps {
        for i in 0..n {
            let s = &obs[i * OBS..(i + 1) * OBS];
            if continuous {
                cont[2 * i..2 * i + 2].copy_from_slice(&heuristic::continuous(s));
            } else {
                disc[i] = heuristic::discrete(s);
            }
        }
        let actions = if continuous {
            Actions::Continuous(&cont)
        } else {
            Actions::Discrete(&disc)
        };
        let out = step(actions);
        tr.obs.extend_from_slice(&obs);
        tr.next_obs.extend_from_slice(&out.final_obs);
        tr.terminated.extend_from_slice(&out.terminated);
        tr.truncated.extend_from_slice(&out.truncated);
        obs.copy_from_slice(&out.obs);
    }
    tr
}

#[test]
fn random_episodes_end_as_on_the_cpu() {
    let _one = serial();
    let Some(ctx) = context() else { return };
    for env in [EnvId::LunarLander, EnvId::LunarLanderContinuous] {
        let cfg = config(env, EPISODES, 11);
        let c = ctx.clone();
        let mut gpu = WgpuLunar::new(c, &cfg, LunarActions::Random).unwrap();
        let mut cpu = CpuBackend::new(&cfg).unwrap();
        let tc = run_for(&mut cpu, RANDOM_HORIZON);
        let tg = run_for(&mut gpu, RANDOM_HORIZON);
        check(env, "random", &tc, &tg, EPISODES);
    }
}

/// Gymnasium's TimeLimit on the device: random episodes under a time limit shorter than most of
/// them, so that many end truncated, end as on the CPU.
#[test]
fn time_limited_random_episodes_end_as_on_the_cpu() {
    const ENVS: usize = 100;
    const LIMIT: u32 = 60;
    let _one = serial();
    let Some(ctx) = context() else { return };
    for env in [EnvId::LunarLander, EnvId::LunarLanderContinuous] {
        let mut cfg = config(env, ENVS, 14);
        cfg.env_options.max_episode_steps = Some(LIMIT);
        let mut gpu = WgpuLunar::new(ctx.clone(), &cfg, LunarActions::Random).unwrap();
        let mut cpu = CpuBackend::new(&cfg).unwrap();
        let tc = run_for(&mut cpu, 3 * LIMIT as usize);
        let tg = run_for(&mut gpu, 3 * LIMIT as usize);
        let truncated = tc.truncated.iter().filter(|&&f| f != 0).count();
        assert!(
            truncated >= ENVS,
            "{env}: only {truncated} truncated episodes"
        );
        eprintln!("{env} random, time-limited: {truncated} truncated");
        check(env, "random, time-limited", &tc, &tg, 2 * ENVS);
    }
}

#[test]
fn heuristic_episodes_end_as_on_the_cpu() {
    let _one = serial();
    let Some(ctx) = context() else { return };
    for env in [EnvId::LunarLander, EnvId::LunarLanderContinuous] {
        let cfg = config(env, EPISODES, 12);
        let c = ctx.clone();
        let mut gpu = WgpuLunar::new(c, &cfg, LunarActions::Heuristic).unwrap();
        let tg = run_for(&mut gpu, HEURISTIC_HORIZON);
        let continuous = env == EnvId::LunarLanderContinuous;
        let tc = run_cpu_heuristic(continuous, EPISODES, 12, tg.steps());
        check(env, "heuristic", &tc, &tg, EPISODES);
    }
}

/// The acting networks' weights both backends get: the seed's initial ones, scaled so the
/// Q-values and actions spread (the initial ones sit near 0).
fn weights(policy: &Policy, seed: u64) -> Vec<f32> {
    let n = policy.num_params();
    (0..n)
        .map(|j| {
            let x = ((j as u64 * 2654435761 + seed * 97) % 20011) as f32 / 20011.0;
            (2.0 * x - 1.0) * 0.3
        })
        .collect()
}

/// Row-by-row agreement of two rollouts of the same collect.
struct RowAgreement {
    rows: usize,
    /// Rows with the same discrete action (or continuous actions within 1e-4), observations
    /// within 1e-4, the same flags, reward within 1e-3 and ε within 1e-5.
    same: usize,
    worst_obs: f32,
    worst_action: f32,
    worst_eps: f32,
}

fn compare_rows(cpu: &Rollout, gpu: &Rollout) -> RowAgreement {
    let rows = cpu.rows();
    let ad = cpu.action_dim;
    let mut a = RowAgreement {
        rows,
        same: 0,
        worst_obs: 0.0,
        worst_action: 0.0,
        worst_eps: 0.0,
    };
    for row in 0..rows {
        let obs = (row * OBS..(row + 1) * OBS)
            .map(|k| {
                (cpu.obs[k] - gpu.obs[k])
                    .abs()
                    .max((cpu.next_obs[k] - gpu.next_obs[k]).abs())
            })
            .fold(0.0f32, f32::max);
        let action = if ad == 0 {
            if cpu.actions[row] == gpu.actions[row] {
                0.0
            } else {
                f32::INFINITY
            }
        } else {
            (row * ad..(row + 1) * ad)
                .map(|k| (cpu.actions_f32[k] - gpu.actions_f32[k]).abs())
                .fold(0.0f32, f32::max)
        };
        let eps = (cpu.epsilon[row] - gpu.epsilon[row]).abs();
        a.worst_obs = a.worst_obs.max(obs);
        a.worst_action = a.worst_action.max(action);
        a.worst_eps = a.worst_eps.max(eps);
        if obs <= 1e-4
            && action <= 1e-4
            && eps <= 1e-5
            && (cpu.rewards[row] - gpu.rewards[row]).abs() <= 1e-3
            && cpu.terminated[row] == gpu.terminated[row]
            && cpu.truncated[row] == gpu.truncated[row]
        {
            a.same += 1;
        }
    }
    a
}

/// The fused kernels (acting pass + the lander's step + exploration update) against the CPU
/// backend with the same weights and draws: `collects` collects of `k` steps, new weights pushed
/// before each, every transition compared row by row.
fn check_fused(what: &str, cfg: &BackendConfig, ctx: GpuContext, collects: usize, k: usize) {
    let start = std::time::Instant::now();
    let mut gpu = WgpuLunar::new(ctx, cfg, LunarActions::Policy).unwrap();
    let built = start.elapsed();
    let mut cpu = CpuBackend::new(cfg).unwrap();
    let mut gpu_time = std::time::Duration::ZERO;
    // Weights of the wrong length or not finite: one clear error, nothing uploaded.
    let mut bad = weights(&cfg.policy, 0);
    let short = gpu
        .set_weights(&bad[..bad.len() - 1])
        .unwrap_err()
        .to_string();
    assert!(short.contains("values"), "{short}");
    bad[3] = f32::NAN;
    let nan = gpu.set_weights(&bad).unwrap_err().to_string();
    assert!(nan.contains("not finite"), "{nan}");
    let (mut rows, mut same) = (0, 0);
    let (mut wo, mut wa, mut we) = (0.0f32, 0.0f32, 0.0f32);
    for c in 0..collects {
        let w = weights(&cfg.policy, c as u64);
        cpu.set_weights(&w).unwrap();
        gpu.set_weights(&w).unwrap();
        let rc = cpu.collect(k).unwrap().clone();
        let t = std::time::Instant::now();
        let rg = gpu.collect(k).unwrap();
        gpu_time += t.elapsed();
        let a = compare_rows(&rc, rg);
        rows += a.rows;
        same += a.same;
        wo = wo.max(a.worst_obs);
        wa = wa.max(a.worst_action);
        we = we.max(a.worst_eps);
    }
    let (ec, dc) = cpu.exploration_stats().unwrap();
    let (eg, dg) = gpu.exploration_stats().unwrap();
    eprintln!(
        "{} {what}: {same}/{rows} transitions agree (largest differences: obs {wo:e}, action \
         {wa:e}, ε {we:e}); mean ε {ec} / {eg}, mean Δr {dc} / {dg}; wgpu built in {:.1} s, \
         collected in {:.1} s",
        cfg.env,
        built.as_secs_f64(),
        gpu_time.as_secs_f64()
    );
    assert!(
        same * 100 >= rows * 99,
        "{} {what}: only {same}/{rows} transitions agree",
        cfg.env
    );
    assert!((ec - eg).abs() <= 1e-4 && (dc - dg).abs() <= 1e-3 * dc.abs().max(1.0));
}

fn strategy(toml: &str) -> StrategyConfig {
    toml::from_str(toml).unwrap()
}

#[test]
fn fused_q_network_steps_as_on_the_cpu() {
    let _one = serial();
    let Some(ctx) = context() else { return };
    for (what, s) in [
        (
            "epsilon-greedy",
            "strategy = \"epsilon-greedy\"\nepsilon = 0.2",
        ),
        ("softmax", "strategy = \"softmax\"\ntau = 0.5"),
        ("rbe-softmax", "strategy = \"rbe-softmax\"\ntau = 0.5"),
        ("vdbe-softmax", "strategy = \"vdbe-softmax\"\ntau = 0.5"),
    ] {
        let mut cfg = config(EnvId::LunarLander, FUSED_ENVS, 21);
        cfg.policy = Policy::Mlp {
            shape: MlpShape::new(vec![8, 64, 64, 4]),
            strategy: strategy(s),
        };
        let c = ctx.clone();
        check_fused(what, &cfg, c, 2, 32);
    }
}

#[test]
fn fused_actor_critic_steps_as_on_the_cpu() {
    let _one = serial();
    let Some(ctx) = context() else { return };
    for (what, s) in [
        (
            "epsilon-greedy",
            "strategy = \"epsilon-greedy\"\nepsilon = 0.1",
        ),
        ("softmax", "strategy = \"softmax\"\ntau = 5.0"),
        (
            "rb-ddpg",
            "strategy = \"rbe-softmax\"\ntau = 5.0\ntau_mt = 2.0\ntau_lt = 2.0",
        ),
    ] {
        let mut cfg = config(EnvId::LunarLanderContinuous, FUSED_ENVS, 22);
        cfg.policy = Policy::ActorCritic(ActorCritic {
            actor: MlpShape::new(vec![8, 64, 64, 2]),
            critic: MlpShape::new(vec![10, 64, 64, 1]),
            strategy: strategy(s),
            candidates: 16,
            candidate_sigma: 0.3,
            action_noise: 0.0,
        });
        let c = ctx.clone();
        check_fused(what, &cfg, c, 2, 32);
    }
}

/// The Softmax candidate set as large as the WGSL lander takes (`MAX_CANDIDATE_WORK`: 48
/// candidates of a 64-64 critic) acts as on the CPU; past it, the build is refused with the
/// count that fits (on lavapipe a larger set silently acted with μ(s) alone), and ε-greedy,
/// which scores no candidates, is not.
#[test]
fn the_largest_candidate_set_acts_as_on_the_cpu_and_a_larger_one_is_refused() {
    let _one = serial();
    let Some(ctx) = context() else { return };
    let ac_config = |hidden: &[usize], k: usize, s: &str| {
        let mut cfg = config(EnvId::LunarLanderContinuous, FUSED_ENVS, 22);
        let sizes = |input: usize, output: usize| {
            let mut v = vec![input];
            v.extend(hidden);
            v.push(output);
            MlpShape::new(v)
        };
        cfg.policy = Policy::ActorCritic(ActorCritic {
            actor: sizes(8, 2),
            critic: sizes(10, 1),
            strategy: strategy(s),
            candidates: k,
            candidate_sigma: 0.3,
            action_noise: 0.0,
        });
        cfg
    };
    let softmax = "strategy = \"softmax\"\ntau = 5.0";
    check_fused(
        "48 candidates",
        &ac_config(&[64, 64], 48, softmax),
        ctx.clone(),
        1,
        8,
    );
    for (hidden, k, fits) in [(vec![64, 64], 54, 53), (vec![400, 300], 16, 2)] {
        let cfg = ac_config(&hidden, k, softmax);
        let e = WgpuLunar::new(ctx.clone(), &cfg, LunarActions::Policy)
            .err()
            .unwrap_or_else(|| panic!("{hidden:?} k {k} was built"))
            .to_string();
        assert!(
            e.contains(&format!("candidates = {k} with a critic of"))
                && e.contains(&format!("lower `candidates` to {fits} or fewer")),
            "{e}"
        );
    }
    let eg = ac_config(
        &[400, 300],
        16,
        "strategy = \"epsilon-greedy\"\nepsilon = 0.1",
    );
    WgpuLunar::new(ctx, &eg, LunarActions::Policy).unwrap();
}

/// Solver iteration counts the CPU lander refuses are refused on the WGSL lander too (they ran
/// there: 0 velocity iterations crashed every heuristic episode).
#[test]
fn solver_iterations_out_of_range_are_refused_as_on_the_cpu() {
    let _one = serial();
    let Some(ctx) = context() else { return };
    for (v, p, want) in [
        (0, 3, "velocity_iterations = 0 is outside 1..=10000"),
        (
            6,
            20_000,
            "position_iterations = 20000 is outside 0..=10000",
        ),
    ] {
        let mut cfg = config(EnvId::LunarLander, 8, 1);
        cfg.env_options.lunar.velocity_iterations = v;
        cfg.env_options.lunar.position_iterations = p;
        let e = WgpuLunar::new(ctx.clone(), &cfg, LunarActions::Random)
            .err()
            .unwrap_or_else(|| panic!("{v}/{p} iterations were built"))
            .to_string();
        assert!(e.contains(want), "{e}");
        let cpu = CpuBackend::new(&cfg).err().expect("the CPU lander refuses");
        assert!(cpu.to_string().contains(want), "{cpu}");
    }
}

/// Wind and turbulence (Gymnasium's `enable_wind`, §B.4 step 6): the WGSL lander's f64 tanh and
/// sin (math64.wgsl) against the C library's, on random episodes of both landers.
#[test]
fn windy_random_episodes_end_as_on_the_cpu() {
    let _one = serial();
    let Some(ctx) = context() else { return };
    for env in [EnvId::LunarLander, EnvId::LunarLanderContinuous] {
        let mut cfg = config(env, WIND_EPISODES, 13);
        cfg.env_options.lunar = LunarOptions {
            enable_wind: true,
            wind_power: 15.0,
            turbulence_power: 1.5,
            ..LunarOptions::default()
        };
        let mut gpu = WgpuLunar::new(ctx.clone(), &cfg, LunarActions::Random).unwrap();
        let mut cpu = CpuBackend::new(&cfg).unwrap();
        let tc = run_backend(&mut cpu);
        // The wind is on: the same seed without it flies otherwise.
        let mut calm = CpuBackend::new(&config(env, WIND_EPISODES, 13)).unwrap();
        let rc = calm.collect(CHUNK).unwrap();
        assert_ne!(
            rc.next_obs[..],
            tc.next_obs[..rc.next_obs.len()],
            "{env}: wind changed nothing"
        );
        let tg = run_for(&mut gpu, tc.steps());
        check(env, "random with wind", &tc, &tg, WIND_EPISODES);
    }
}

/// `vec-train replay --backend wgpu` on the recorded Gymnasium lander traces
/// (`tests/data/traces/`): every episode's reset draws, actions and dispersion go to the device
/// (`LunarActions::Replay`), and the trace must pass the CPU replay's verdict: each episode's
/// criteria against the trace (obs within 1e-3 until first contact, the trace's own ending;
/// src/replay/lunar.rs), missed by no more episodes than contact chaos allows (`trace_passes`).
#[test]
fn recorded_gymnasium_traces_replay_on_the_device() {
    let _one = serial();
    let Some(ctx) = context() else { return };
    for (name, continuous) in [
        ("lunar-lander-v3.json", false),
        ("lunar-lander-continuous-v3.json", true),
    ] {
        let path = common::reference("traces").join(name);
        let trace = vec_train::trace::Trace::load(&path).unwrap_or_else(|e| panic!("{e}"));
        let eps = trace
            .episodes
            .iter()
            .map(|ep| vec_train::replay::lunar::EpisodeReplay::new(continuous, ep).unwrap())
            .collect();
        let reports = vec_train::replay::lunar::replay_wgpu(ctx.clone(), continuous, eps).unwrap();
        assert_eq!(reports.len(), trace.episodes.len());
        let mut failures = Vec::new();
        for r in &reports {
            println!(
                "wgpu {name} #{} seed {} {:9}: obs err {:.2e} over {} steps, reward err {:.2e}, {}",
                r.index,
                r.seed,
                r.policy,
                r.max_obs_error,
                r.steps_compared,
                r.max_reward_error,
                r.note.as_deref().unwrap_or("")
            );
            assert!(r.steps_compared > 0);
            if !r.pass {
                failures.push(format!("#{} ({} seed {})", r.index, r.policy, r.seed));
            }
        }
        assert!(
            vec_train::replay::trace_passes(trace.env, &reports),
            "{name} on the device: {} of {} episodes missing, more than the {} allowed: \
             {failures:?}",
            failures.len(),
            reports.len(),
            vec_train::replay::lunar_misses_allowed(reports.len())
        );
    }
}

/// Instances of the host-stepped comparison, per lander.
const HOST_ENVS: usize = 100;

#[test]
fn host_stepped_landers_step_as_the_cpu_env() {
    use vec_train::backend::wgpu::host_env::WgpuVecEnv;
    let _one = serial();
    let Some(ctx) = context() else { return };
    for env in [EnvId::LunarLander, EnvId::LunarLanderContinuous] {
        let continuous = env == EnvId::LunarLanderContinuous;
        let seed = 13;
        let mut g =
            WgpuVecEnv::new(ctx.clone(), env, HOST_ENVS, seed, &EnvOptions::default()).unwrap();
        let mut cpu =
            LunarLanderVec::new(continuous, HOST_ENVS, seed, LunarOptions::default()).unwrap();
        let mut og = g.reset().unwrap().to_vec();
        let mut oc = cpu.reset().to_vec();
        let (mut tg, mut tc) = (Trace::default(), Trace::default());
        (tg.n, tc.n) = (HOST_ENVS, HOST_ENVS);
        // Until every first episode has ended and the step after it (the next episode's first
        // observation) is recorded.
        while tc.steps() < MAX_STEPS
            && !(tc.all_ended() && (0..HOST_ENVS).all(|i| tc.first_end(i) < Some(tc.steps() - 1)))
        {
            // Actions the host computes from the observations, scrambled so that episodes end
            // within a couple of hundred steps; both sides take the CPU side's, so that a
            // rounding difference cannot fork the action sequences.
            let (mut disc, mut cont) = (vec![0u32; HOST_ENVS], vec![0f32; 2 * HOST_ENVS]);
            for (i, o) in oc.chunks_exact(OBS).enumerate() {
                let h = (o[0].to_bits() ^ o[3].to_bits().rotate_left(7)).wrapping_mul(2654435761);
                disc[i] = h >> 30;
                cont[2 * i] = (h >> 16) as f32 / 32768.0 - 1.0;
                cont[2 * i + 1] = (h & 0xFFFF) as f32 / 32768.0 - 1.0;
            }
            let actions = || {
                if continuous {
                    Actions::Continuous(&cont)
                } else {
                    Actions::Discrete(&disc)
                }
            };
            let bg = g.step(actions()).unwrap().clone();
            let bc = cpu.step(actions()).unwrap().clone();
            for (tr, o, b) in [(&mut tg, &mut og, &bg), (&mut tc, &mut oc, &bc)] {
                tr.obs.extend_from_slice(o);
                tr.next_obs.extend_from_slice(&b.final_obs);
                tr.terminated.extend_from_slice(&b.terminated);
                tr.truncated.extend_from_slice(&b.truncated);
                o.copy_from_slice(&b.obs);
            }
        }
        check(env, "host-stepped", &tc, &tg, HOST_ENVS);
        // The observation after each first episode's auto-reset: the next episode's first one,
        // from the same terrain and initial force draws.
        let mut reset_worst = 0.0f32;
        let mut compared = 0;
        for i in 0..HOST_ENVS {
            let (Some(e), Some(eg)) = (tc.first_end(i), tg.first_end(i)) else {
                continue;
            };
            if e != eg || e + 1 >= tg.steps() {
                continue;
            }
            let row = (e + 1) * HOST_ENVS + i;
            for d in 0..OBS {
                reset_worst =
                    reset_worst.max((tc.obs[row * OBS + d] - tg.obs[row * OBS + d]).abs());
            }
            compared += 1;
        }
        eprintln!("{env} host-stepped: {compared} auto-reset observations, largest difference {reset_worst:e}");
        assert!(
            compared * 100 >= HOST_ENVS * 99,
            "{compared} auto-resets compared"
        );
        assert!(
            reset_worst <= 1e-4,
            "auto-reset observations differ by {reset_worst:e}"
        );
        // Bad actions are refused, and the batch steps on.
        let bad = if continuous {
            g.step(Actions::Continuous(&[f32::NAN; 2 * HOST_ENVS]))
        } else {
            g.step(Actions::Discrete(&[4; HOST_ENVS]))
        };
        assert!(bad.is_err());
        let ok = if continuous {
            g.step(Actions::Continuous(&[0.0; 2 * HOST_ENVS]))
        } else {
            g.step(Actions::Discrete(&[0; HOST_ENVS]))
        };
        ok.unwrap();
    }
}
