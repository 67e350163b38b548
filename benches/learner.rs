//! Learner-side costs (release): one DQN gradient update at several batch sizes, one DDPG update
//! (critic + actor + Polyak) at several network sizes, the acting forward for 4096 rows (plain
//! Rust vs candle), and one CPU-backend step of 4096 instances.
//! `cargo bench --bench learner`; set RAYON_NUM_THREADS=1 or 2 to compare candle threads.

use candle_core::{Device, Tensor};
use criterion::{criterion_group, criterion_main, Criterion};
use vec_train::agents::ddpg::{DdpgConfig, DdpgLearner};
use vec_train::agents::dqn::{DqnConfig, DqnLearner};
use vec_train::agents::nets::QNetwork;
use vec_train::agents::replay_buffer::Batch;
use vec_train::backend::cpu::CpuBackend;
use vec_train::backend::mlp::{init_weights, MlpCpu, Scratch};
use vec_train::backend::{Backend, BackendConfig, MlpShape, Policy};
use vec_train::envs::{ActionBox, EnvId, EnvOptions};
use vec_train::explore::StrategyConfig;
use vec_train::rng::{Philox, Purpose};

fn batch(n: usize, obs_dim: usize, action_dim: usize, rng: &Philox) -> Batch {
    let mut b = Batch {
        size: n,
        ..Batch::default()
    };
    for k in 0..n {
        let u = rng.uniform4(k as u32, 0, Purpose::Replay, 0);
        for j in 0..obs_dim {
            b.obs.push(u[j % 4] * 2.0 - 1.0);
            b.next_obs.push(u[(j + 1) % 4] * 2.0 - 1.0);
        }
        if action_dim == 0 {
            b.actions.push((u[0] * 3.0) as u32 % 3);
        } else {
            b.actions_f32
                .extend((0..action_dim).map(|d| u[(d + 2) % 4] * 2.0 - 1.0));
        }
        b.rewards.push(-1.0);
        b.terminated.push((u[1] < 0.01) as u32 as f32);
    }
    b
}

fn benches(c: &mut Criterion) {
    // As the CLI runs (`train::keep_freed_memory`).
    vec_train::memory::keep_freed_memory();
    let shape = MlpShape::new(vec![6, 64, 64, 3]);
    let rng = Philox::new(0);
    for bs in [128usize, 256, 512] {
        let cfg = DqnConfig {
            batch_size: bs,
            ..DqnConfig::default()
        };
        let mut l = DqnLearner::new(cfg, shape.clone(), &rng).unwrap();
        let b = batch(bs, 6, 0, &rng);
        c.bench_function(&format!("dqn_update_6-64-64-3_batch{bs}"), |bch| {
            bch.iter(|| l.update(&b).unwrap())
        });
    }
    // `sweep --batch-seeds S`: S learners stacked, one update of all S (per-seed cost = this / S),
    // at the shipped Acrobot minibatch; a batch of 20 on two cores runs two stacks of 10. Both
    // widths: 64-64 is the one the older recorded figures used, 96-96 the one the Acrobot configs
    // train (docs/method.md §3).
    for width in [64usize, 96] {
        let stacked_shape = MlpShape::new(vec![6, width, width, 3]);
        for slots in [1usize, 10, 20] {
            let rngs: Vec<Philox> = (0..slots as u64).map(Philox::new).collect();
            let cfg = DqnConfig {
                double_dqn: true,
                polyak_tau: Some(0.01),
                ..DqnConfig::default()
            };
            let mut l = DqnLearner::stacked(cfg, stacked_shape.clone(), &rngs).unwrap();
            let bs: Vec<Batch> = rngs.iter().map(|r| batch(64, 6, 0, r)).collect();
            c.bench_function(
                &format!("dqn_update_6-{width}-{width}-3_batch64_stacked{slots}"),
                |bch| bch.iter(|| l.update_slots(&bs).unwrap()),
            );
        }
    }
    let lunar = ActionBox {
        dim: 2,
        low: -1.0,
        high: 1.0,
    };
    for (hidden, bs) in [
        (vec![64, 64], 256usize),
        (vec![128, 128], 256),
        (vec![256, 256], 256),
        (vec![400, 300], 256),
        (vec![256, 256], 1024),
    ] {
        let cfg = DdpgConfig {
            actor_hidden: hidden.clone(),
            critic_hidden: hidden.clone(),
            batch_size: bs,
            ..DdpgConfig::default()
        };
        let mut l = DdpgLearner::new(cfg, 8, lunar, &rng).unwrap();
        let b = batch(bs, 8, 2, &rng);
        let name = format!("ddpg_update_{}x{}_batch{bs}", hidden[0], hidden[1]);
        c.bench_function(&name, |bch| bch.iter(|| l.update(&b).unwrap()));
    }
    let w = init_weights(&shape, &rng);
    let x: Vec<f32> = (0..4096 * 6).map(|k| ((k as f32) * 0.1).sin()).collect();
    let host = MlpCpu::new(&shape, &w).unwrap();
    let mut out = vec![0.0; 4096 * 3];
    let mut scratch = Scratch::default();
    c.bench_function("cpu_mlp_forward_4096", |b| {
        b.iter(|| host.forward(&x, 4096, &mut out, &mut scratch))
    });
    let net = QNetwork::from_flat(shape.clone(), &w).unwrap();
    let xt = Tensor::from_slice(&x, (4096, 6), &Device::Cpu).unwrap();
    c.bench_function("candle_forward_4096", |b| {
        b.iter(|| net.forward(&xt).unwrap().to_vec2::<f32>().unwrap())
    });
    let mut cpu = CpuBackend::new(&BackendConfig {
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
