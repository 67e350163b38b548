//! LunarLander CPU throughput (issue 4): N = 4096 instances, random actions, both cores, for the
//! Gymnasium-faithful solver settings (180/60) and 60/60, the faster setting whose statistics
//! still pass (envs.md §C.11; BENCHMARKS.md).
//! Run: `cargo bench --bench lunar`; one iteration is one batched step (4096 env steps).

use criterion::{criterion_group, criterion_main, Criterion, Throughput};
use vec_train::envs::lunar_lander::{LunarLanderVec, LunarOptions};
use vec_train::envs::{Actions, VecEnv};
use vec_train::rng::{u32_to_unit_f32, Philox, Purpose};

const N: usize = 4096;
/// Pre-drawn action batches, cycled (drawing is not what is measured).
const BATCHES: usize = 64;

fn bench_env(c: &mut Criterion, continuous: bool, velocity: u32, position: u32) {
    let name = if continuous {
        "LunarLanderContinuous-v3"
    } else {
        "LunarLander-v3"
    };
    let opts = LunarOptions {
        velocity_iterations: velocity,
        position_iterations: position,
        ..LunarOptions::default()
    };
    let mut env = LunarLanderVec::new(continuous, N, 1, opts).expect("env");
    let rng = Philox::new(1).derive(2);
    let disc: Vec<Vec<u32>> = (0..BATCHES)
        .map(|t| {
            (0..N)
                .map(|i| rng.u32x4(i as u32, t as u32, Purpose::RandomAction, 0)[0] % 4)
                .collect()
        })
        .collect();
    let cont: Vec<Vec<f32>> = (0..BATCHES)
        .map(|t| {
            (0..N)
                .flat_map(|i| {
                    let u = rng.u32x4(i as u32, t as u32, Purpose::RandomAction, 0);
                    [
                        -1.0 + 2.0 * u32_to_unit_f32(u[1]),
                        -1.0 + 2.0 * u32_to_unit_f32(u[2]),
                    ]
                })
                .collect()
        })
        .collect();
    // Warm up into the steady state of staggered episodes.
    for t in 0..200 {
        let a = if continuous {
            Actions::Continuous(&cont[t % BATCHES])
        } else {
            Actions::Discrete(&disc[t % BATCHES])
        };
        env.step(a).expect("step");
    }
    let mut group = c.benchmark_group(format!("{name}/N={N}"));
    group.throughput(Throughput::Elements(N as u64));
    group.sample_size(20);
    let mut t = 0usize;
    group.bench_function(format!("iterations {velocity}/{position}"), |b| {
        b.iter(|| {
            let a = if continuous {
                Actions::Continuous(&cont[t % BATCHES])
            } else {
                Actions::Discrete(&disc[t % BATCHES])
            };
            t += 1;
            env.step(a).expect("step").reward[0]
        })
    });
    group.finish();
}

fn lunar(c: &mut Criterion) {
    for continuous in [false, true] {
        for (v, p) in [(180, 60), (60, 60)] {
            bench_env(c, continuous, v, p);
        }
    }
}

criterion_group!(benches, lunar);
criterion_main!(benches);
