//! Learner-side costs (release): one DQN gradient update at several batch sizes, the acting
//! forward for 4096 rows (plain Rust vs candle), and one host-actor step of 4096 instances.
//! `cargo bench --bench learner`; set RAYON_NUM_THREADS=1 or 2 to compare candle threads.

use candle_core::{Device, Tensor};
use criterion::{criterion_group, criterion_main, Criterion};
use vec_train::agents::actor::HostActor;
use vec_train::agents::dqn::{DqnConfig, DqnLearner};
use vec_train::agents::nets::{init_flat, HostMlp, QNetwork};
use vec_train::agents::replay::Batch;
use vec_train::backend::{Backend, BackendConfig, MlpShape, Policy};
use vec_train::envs::{EnvId, EnvOptions};
use vec_train::explore::StrategyConfig;
use vec_train::rng::Philox;

fn batch(n: usize, rng: &Philox) -> Batch {
    let mut b = Batch {
        size: n,
        ..Batch::default()
    };
    for k in 0..n {
        let u = rng.uniform4(k as u32, 0, vec_train::rng::Purpose::Replay, 0);
        for j in 0..6 {
            b.obs.push(u[j % 4] * 2.0 - 1.0);
            b.next_obs.push(u[(j + 1) % 4] * 2.0 - 1.0);
        }
        b.actions.push((u[0] * 3.0) as u32 % 3);
        b.rewards.push(-1.0);
        b.terminated.push((u[1] < 0.01) as u32 as f32);
    }
    b
}

fn benches(c: &mut Criterion) {
    let shape = MlpShape::new(vec![6, 64, 64, 3]);
    let rng = Philox::new(0);
    for bs in [128usize, 256, 512] {
        let cfg = DqnConfig {
            batch_size: bs,
            ..DqnConfig::default()
        };
        let mut l = DqnLearner::new(cfg, shape.clone(), &rng).unwrap();
        let b = batch(bs, &rng);
        c.bench_function(&format!("dqn_update_6-64-64-3_batch{bs}"), |bch| {
            bch.iter(|| l.update(&b).unwrap())
        });
    }
    let w = init_flat(&shape, &rng);
    let x: Vec<f32> = (0..4096 * 6).map(|k| ((k as f32) * 0.1).sin()).collect();
    let mut host = HostMlp::new(shape.clone(), &w).unwrap();
    let mut out = Vec::new();
    c.bench_function("host_forward_4096", |b| {
        b.iter(|| host.forward(&x, 4096, &mut out))
    });
    let net = QNetwork::from_flat(shape.clone(), &w).unwrap();
    let xt = Tensor::from_slice(&x, (4096, 6), &Device::Cpu).unwrap();
    c.bench_function("candle_forward_4096", |b| {
        b.iter(|| net.forward(&xt).unwrap().to_vec2::<f32>().unwrap())
    });
    let mut actor = HostActor::new(&BackendConfig {
        env: EnvId::Acrobot,
        env_options: EnvOptions::default(),
        num_envs: 4096,
        seed: 1,
        policy: Policy::Mlp {
            shape: shape.clone(),
            strategy: StrategyConfig::paper_default("rbe-softmax").unwrap(),
        },
        gamma: 0.99,
    })
    .unwrap();
    actor.set_weights(&w).unwrap();
    c.bench_function("host_actor_step_4096", |b| {
        b.iter(|| actor.collect(1).unwrap().rows())
    });
    let mut cpu = vec_train::backend::cpu::CpuBackend::new(&BackendConfig {
        env: EnvId::Acrobot,
        env_options: EnvOptions::default(),
        num_envs: 4096,
        seed: 1,
        policy: Policy::Mlp {
            shape: shape.clone(),
            strategy: StrategyConfig::paper_default("rbe-softmax").unwrap(),
        },
        gamma: 0.99,
    })
    .unwrap();
    cpu.set_weights(&w).unwrap();
    c.bench_function("cpu_backend_step_4096", |b| {
        b.iter(|| cpu.collect(1).unwrap().rows())
    });
}

criterion_group! {
    name = learner;
    config = Criterion::default().sample_size(20).warm_up_time(std::time::Duration::from_millis(500)).measurement_time(std::time::Duration::from_secs(2));
    targets = benches
}
criterion_main!(learner);
