//! The WGSL LunarLander (shaders/lunar_lander/) against the CPU backend, on whatever adapter wgpu
//! finds (lavapipe in CI). Without an adapter each test prints why and returns, unless
//! VEC_TRAIN_REQUIRE_GPU=1 (CI), where a missing adapter fails the test.
//!
//! The two backends run the same solver in f32 and the same env level in f64, in the same order;
//! on Vulkan the shaders go to the driver as SPIR-V with every float operation `NoContraction`
//! (docs/design.md §L), so a driver cannot fuse `a·b + c` and the results agree to the bit where
//! the f64 sin/cos/tanh round alike. What is checked is what issue 12 asks: the same seed and
//! actions give observations within 1e-4 until the first contact in every episode, and the same
//! episode ends (step, terminated / truncated) in at least 99 % of 1000 random and of 1000
//! heuristic episodes (500 per lander each).

mod common;

use vec_train::backend::cpu::CpuBackend;
use vec_train::backend::wgpu::device::GpuContext;
use vec_train::backend::wgpu::lunar::{LunarActions, WgpuLunar};
use vec_train::backend::{Backend, BackendConfig, Policy};
use vec_train::envs::lunar_lander::{heuristic, LunarLanderVec, LunarOptions};
use vec_train::envs::{Actions, EnvId, EnvOptions, VecEnv};

const OBS: usize = 8;
/// Episodes per env and kind: 1000 random and 1000 heuristic episodes over the two landers.
const EPISODES: usize = 500;
/// Steps per collect, and the most steps run while waiting for every first episode to end.
const CHUNK: usize = 100;
const MAX_STEPS: usize = 1000;

fn context() -> Option<GpuContext> {
    // On llvmpipe the lander program's first (cold-cache) compile takes about five minutes with
    // LLVM's optimisation passes and two without; the operations, and so the results, are the
    // same (every float operation is NoContraction, docs/design.md §L). Only this test process.
    static QUICK_COMPILE: std::sync::Once = std::sync::Once::new();
    QUICK_COMPILE.call_once(|| {
        if std::env::var_os("GALLIVM_PERF").is_none() {
            std::env::set_var("GALLIVM_PERF", "nopt");
        }
    });
    common::gpu()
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

    fn all_ended(&self) -> bool {
        (0..self.n).all(|i| self.first_end(i).is_some())
    }
}

/// What the comparison found.
struct Agreement {
    /// Largest observation difference over the steps before each instance's first contact.
    worst_before_contact: f32,
    /// Episodes whose observations stay within 1e-4 until their first contact.
    within: usize,
    /// Instances whose first episode ended at the same step with the same flags.
    same_end: usize,
}

fn compare(cpu: &Trace, gpu: &Trace) -> Agreement {
    let n = cpu.n;
    let mut worst = 0.0f32;
    let mut at = (0, 0);
    let mut same_end = 0;
    let mut within = 0;
    for i in 0..n {
        let end = cpu.first_end(i).expect("every CPU episode ended");
        // First contact: a leg touches, or the episode ends (a hull contact ends it).
        let contact = (0..=end)
            .find(|&t| {
                let row = t * n + i;
                cpu.next_obs[row * OBS + 6] != 0.0
                    || cpu.next_obs[row * OBS + 7] != 0.0
                    || cpu.done(t, i)
            })
            .unwrap_or(end);
        let mut episode_worst = 0.0f32;
        for t in 0..contact {
            let row = t * n + i;
            for d in 0..OBS {
                let k = row * OBS + d;
                let diff = (cpu.next_obs[k] - gpu.next_obs[k])
                    .abs()
                    .max((cpu.obs[k] - gpu.obs[k]).abs());
                episode_worst = episode_worst.max(diff);
                if diff > worst {
                    worst = diff;
                    at = (i, t);
                }
            }
        }
        if episode_worst <= 1e-4 {
            within += 1;
        }
        if let Some(g) = gpu.first_end(i) {
            let (rc, rg) = (end * n + i, g * n + i);
            if g == end
                && cpu.terminated[rc] == gpu.terminated[rg]
                && cpu.truncated[rc] == gpu.truncated[rg]
            {
                same_end += 1;
            }
        }
    }
    if worst > 1e-4 {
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
    Agreement {
        worst_before_contact: worst,
        within,
        same_end,
    }
}

fn check(env: EnvId, what: &str, cpu: &Trace, gpu: &Trace) {
    let a = compare(cpu, gpu);
    eprintln!(
        "{env} {what}: {} episodes; within 1e-4 until the first contact: {}/{} (largest \
         difference {:e}); same end: {}/{}",
        cpu.n, a.within, cpu.n, a.worst_before_contact, a.same_end, cpu.n
    );
    assert_eq!(
        a.within, cpu.n,
        "{env} {what}: observations differ by up to {:e} before the first contact",
        a.worst_before_contact
    );
    assert!(
        a.same_end * 100 >= cpu.n * 99,
        "{env} {what}: only {}/{} episodes end at the same step with the same flags",
        a.same_end,
        cpu.n
    );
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
    let mut tr = Trace {
        n,
        ..Trace::default()
    };
    let mut obs = env.reset().to_vec();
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
        let out = env.step(actions).unwrap();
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
    let Some(ctx) = context() else { return };
    let mut ctx = Some(ctx);
    for env in [EnvId::LunarLander, EnvId::LunarLanderContinuous] {
        let cfg = config(env, EPISODES, 11);
        let c = ctx.take().unwrap_or_else(|| GpuContext::open().unwrap());
        let mut gpu = WgpuLunar::new(c, &cfg, LunarActions::Random).unwrap();
        let mut cpu = CpuBackend::new(&cfg).unwrap();
        let tc = run_backend(&mut cpu);
        let mut tg = Trace {
            n: EPISODES,
            ..Trace::default()
        };
        while tg.steps() < tc.steps() {
            tg.push_rollout(gpu.collect(CHUNK).unwrap());
        }
        check(env, "random", &tc, &tg);
    }
}

#[test]
fn heuristic_episodes_end_as_on_the_cpu() {
    let Some(ctx) = context() else { return };
    let mut ctx = Some(ctx);
    for env in [EnvId::LunarLander, EnvId::LunarLanderContinuous] {
        let cfg = config(env, EPISODES, 12);
        let c = ctx.take().unwrap_or_else(|| GpuContext::open().unwrap());
        let mut gpu = WgpuLunar::new(c, &cfg, LunarActions::Heuristic).unwrap();
        let tg = run_backend(&mut gpu);
        let continuous = env == EnvId::LunarLanderContinuous;
        let tc = run_cpu_heuristic(continuous, EPISODES, 12, tg.steps());
        assert!(
            tc.all_ended(),
            "{env}: CPU heuristic episodes ran past {} steps",
            tg.steps()
        );
        check(env, "heuristic", &tc, &tg);
    }
}
