//! Acrobot-v1 stepping costs on the CPU (release): the batched `VecEnv` step (env only, f32 and
//! f64) and the fused act-and-step `CpuBackend::collect` (6→64→64→3 MLP + RBE-Softmax, K = 32).
//! `cargo bench --bench acrobot`; throughput is reported in env steps (elements).

use criterion::{criterion_group, criterion_main, Criterion, Throughput};
use vec_train::backend::cpu::CpuBackend;
use vec_train::backend::{Backend, BackendConfig, MlpShape, Policy};
use vec_train::envs::registry::make_cpu_env;
use vec_train::envs::{Actions, EnvId, EnvOptions, Precision};
use vec_train::explore::{RbeParams, StrategyConfig};

fn env_step(c: &mut Criterion) {
    let mut g = c.benchmark_group("acrobot_env_step");
    for (precision, n) in [
        (Precision::F32, 4096usize),
        (Precision::F32, 65536),
        (Precision::F64, 4096),
    ] {
        let options = EnvOptions {
            precision,
            ..EnvOptions::default()
        };
        let mut env = make_cpu_env(EnvId::Acrobot, n, 0, &options).expect("env");
        let actions: Vec<u32> = (0..n as u32).map(|i| (i * 7) % 3).collect();
        g.throughput(Throughput::Elements(n as u64));
        g.bench_function(format!("{precision:?}/N={n}"), |b| {
            b.iter(|| {
                env.step(Actions::Discrete(&actions)).expect("step");
            })
        });
    }
    g.finish();
}

fn fused_collect(c: &mut Criterion) {
    let mut g = c.benchmark_group("acrobot_fused_collect_k32");
    g.sample_size(10);
    for n in [4096usize, 65536] {
        let config = BackendConfig {
            env: EnvId::Acrobot,
            env_options: EnvOptions::default(),
            num_envs: n,
            seed: 0,
            policy: Policy::Mlp {
                shape: MlpShape::new(vec![6, 64, 64, 3]),
                strategy: StrategyConfig::RbeSoftmax(RbeParams::default()),
            },
            gamma: 0.99,
        };
        let mut backend = CpuBackend::new(&config).expect("cpu backend");
        g.throughput(Throughput::Elements((32 * n) as u64));
        g.bench_function(format!("N={n}"), |b| {
            b.iter(|| {
                backend.collect(32).expect("collect");
            })
        });
    }
    g.finish();
}

criterion_group!(benches, env_step, fused_collect);
criterion_main!(benches);
