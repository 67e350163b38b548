//! WGSL kernels against their Rust twins, on whatever adapter wgpu finds (lavapipe in CI).
//! Without an adapter each test prints why and returns, unless VEC_TRAIN_REQUIRE_GPU=1 (CI),
//! where a missing adapter fails the test.

// Index loops read side by side with the per-component tolerances they check.
#![allow(clippy::needless_range_loop)]

mod common;

use vec_train::backend::mlp::init_weights;
use vec_train::backend::wgpu::probe::{ExploreInputs, Probe};
use vec_train::backend::wgpu::replay_acrobot_f32_wgpu;
use vec_train::backend::MlpShape;
use vec_train::envs::acrobot::{self, RewardKind};
use vec_train::explore::{Explorer, RbeParams, StrategyConfig, VdbeParams};
use vec_train::rng::{philox4x32_10, u32_to_unit_f32, Philox, Purpose, KNOWN_ANSWERS};

fn probe(max_w: u32) -> Option<Probe> {
    match Probe::open(max_w) {
        Ok(p) => Some(p),
        Err(e) => {
            if std::env::var("VEC_TRAIN_REQUIRE_GPU").as_deref() == Ok("1") {
                panic!("VEC_TRAIN_REQUIRE_GPU=1 but no GPU device: {e}");
            }
            eprintln!("skipping: {e}");
            None
        }
    }
}

#[test]
fn philox_is_bit_identical_and_passes_the_known_answers() {
    let Some(p) = probe(8) else { return };
    let kat_in: Vec<_> = KNOWN_ANSWERS.iter().map(|(c, k, _)| (*c, *k)).collect();
    let got = p.philox(&kat_in).unwrap();
    for (g, (_, _, want)) in got.iter().zip(KNOWN_ANSWERS.iter()) {
        assert_eq!(g, want);
    }
    // 40 000 calls × 4 words = 160 000 draws: the run streams (instance, step, purpose) under a
    // seed key, plus counters and keys with high bits set (carries in the 16-bit-half multiply).
    let g = Philox::new(0xDEAD_BEEF_0123_4567);
    let mut items = Vec::new();
    for j in 0..40_000u32 {
        let c = if j % 2 == 0 {
            [j / 8, j % 997, 1 + j % 8, j % 3]
        } else {
            philox4x32_10([j, 7, 7, 7], [1, 2])
        };
        let key = if j % 3 == 0 {
            g.key
        } else {
            [j.wrapping_mul(0x9E37_79B9), !j]
        };
        items.push((c, key));
    }
    let got = p.philox(&items).unwrap();
    let mut draws = 0;
    for ((c, k), g) in items.iter().zip(&got) {
        assert_eq!(*g, philox4x32_10(*c, *k), "counter {c:?} key {k:?}");
        draws += 4;
    }
    assert!(draws >= 100_000);
}

#[test]
fn acrobot_reset_is_bit_identical() {
    let Some(p) = probe(8) else { return };
    let at: Vec<(u32, u32)> = (0..5000u32).map(|j| (j, j * 37 % 1001)).collect();
    let got = p.acrobot_reset(99, &at).unwrap();
    let rng = Philox::new(99);
    for (&(i, s), g) in at.iter().zip(&got) {
        assert_eq!(
            *g,
            acrobot::reset_state(&rng, i, s),
            "instance {i} step {s}"
        );
    }
}

#[test]
fn acrobot_wgsl_matches_rust_f32_for_20_steps_from_resets() {
    let Some(p) = probe(8) else { return };
    let (n, k) = (4096usize, 20usize);
    let rng = Philox::new(5);
    let init: Vec<[f32; 4]> = (0..n as u32)
        .map(|i| acrobot::reset_state(&rng, i, 0))
        .collect();
    // Actions: random, except instance i % 3 == 0 holds one torque (the largest swings).
    let actions: Vec<u32> = (0..k * n)
        .map(|row| {
            let (t, i) = (row / n, row % n);
            if i % 3 == 0 {
                (i / 3 % 3) as u32
            } else {
                rng.u32x4(i as u32, t as u32, Purpose::RandomAction, 0)[0] % 3
            }
        })
        .collect();
    let run = p
        .acrobot_run(&init, &actions, k, RewardKind::PaperHeight)
        .unwrap();
    let mut worst = 0.0f32;
    for i in 0..n {
        let mut s = init[i];
        for t in 0..k {
            let row = t * n + i;
            s = acrobot::step_state(s, actions[row] as f32 - 1.0);
            let g = run.states[row];
            for j in 0..4 {
                worst = worst.max((g[j] - s[j]).abs());
            }
            let o = acrobot::observe(s);
            for j in 0..6 {
                worst = worst.max((run.obs[row][j] - o[j]).abs());
            }
            let term = acrobot::height(s) > 1.0;
            worst = worst
                .max((run.rewards[row] - acrobot::reward(RewardKind::PaperHeight, s, term)).abs());
            // Keep comparing from the Rust state: the bound is per trajectory from the reset.
        }
    }
    assert!(
        worst <= 1e-5,
        "max |WGSL − Rust f32| over 20 steps = {worst:e}"
    );
}

#[test]
fn mlp_wgsl_matches_candle_forward() {
    // Both WGSL forwards: the looped one of shaders/mlp.wgsl and the unrolled one the fused
    // kernel takes on software adapters (src/backend/wgpu/mlp_fixed.rs).
    use candle_core::{DType, Device, Tensor};
    use candle_nn::Module;
    let Some(p) = probe(64) else { return };
    // The paper's net, and odd sizes (unaligned rows, a partial last vec4, three hidden layers).
    for (sizes, seed) in [(vec![6, 64, 64, 3], 77u64), (vec![6, 10, 7, 13, 3], 5)] {
        let shape = MlpShape::new(sizes);
        let flat = init_weights(&shape, &Philox::new(seed));
        let rows = 2000;
        let rng = Philox::new(8);
        let x: Vec<f32> = (0..rows * 6)
            .map(|j| 6.0 * rng.uniform4(j as u32, 0, Purpose::Init, 3)[0] - 3.0)
            .collect();
        let looped = p.mlp_forward(&shape, &flat, &x, rows).unwrap();
        let unrolled = p.mlp_forward_fixed(&shape, &flat, &x, rows).unwrap();
        // candle: the same weights as candle_nn::Linear layers, ReLU between.
        let dev = Device::Cpu;
        let mut h = Tensor::from_vec(x.clone(), (rows, 6), &dev).unwrap();
        for l in 0..shape.num_layers() {
            let (i, o) = (shape.sizes[l], shape.sizes[l + 1]);
            let (wo, bo) = shape.offsets(l);
            let w = Tensor::from_slice(&flat[wo..wo + i * o], (o, i), &dev).unwrap();
            let b = Tensor::from_slice(&flat[bo..bo + o], o, &dev).unwrap();
            h = candle_nn::Linear::new(w, Some(b)).forward(&h).unwrap();
            if l + 1 < shape.num_layers() {
                h = h.relu().unwrap();
            }
        }
        let want: Vec<f32> = h
            .to_dtype(DType::F32)
            .unwrap()
            .flatten_all()
            .unwrap()
            .to_vec1()
            .unwrap();
        for (name, got) in [("looped", &looped), ("unrolled", &unrolled)] {
            assert_eq!(got.len(), want.len());
            let mut worst = 0.0f32;
            for (g, w) in got.iter().zip(&want) {
                worst = worst.max((g - w).abs() / w.abs().max(1e-2));
            }
            assert!(
                worst <= 1e-5,
                "{name} {:?}: max relative error {worst:e}",
                shape.sizes
            );
        }
    }
}

/// Host twin of `probe_explore`: the Explorer from ε_0 on the same inputs.
fn explore_parity(strategy: StrategyConfig, rewards: impl Fn(usize, usize) -> (f32, bool)) {
    let Some(p) = probe(8) else { return };
    let (n, k, na) = (200usize, 1000usize, 3usize);
    let rows = n * k;
    let rng = Philox::new(3);
    let mut inp = ExploreInputs::default();
    for row in 0..rows {
        let (t, i) = (row / n, row % n);
        let u = rng.uniform4(i as u32, t as u32, Purpose::Init, 9);
        // Q-values spread over a few τ, so every branch of Eq. 8 is taken.
        inp.q.extend((0..na).map(|a| 20.0 * u[a] - 10.0));
        let v = rng.u32x4(i as u32, t as u32, Purpose::ExploreTest, 0);
        inp.xi.push(u32_to_unit_f32(v[0]));
        inp.u.push(u32_to_unit_f32(v[1]));
        let (r, done) = rewards(t, i);
        inp.reward.push(r);
        inp.done.push(done);
        inp.episode_return
            .push(if done { -50.0 - (i % 7) as f32 } else { 0.0 });
        inp.td_error.push(4.0 * u32_to_unit_f32(v[2]) - 2.0);
    }
    let got = p.explore_run(&strategy, na, n, k, &inp).unwrap();
    let mut ex = Explorer::new(strategy, n, na);
    let (mut differ, mut worst) = (0usize, 0.0f32);
    for t in 0..k {
        for i in 0..n {
            let row = t * n + i;
            // Same ε in force on both sides: the GPU's own trajectory (checked below).
            let a = ex.select_one(i, &inp.q[row * na..(row + 1) * na], inp.xi[row], inp.u[row]);
            if a != got.actions[row] {
                differ += 1;
            }
            ex.update_one(
                i,
                inp.reward[row],
                inp.done[row],
                inp.episode_return[row],
                inp.td_error[row],
                0,
            );
            worst = worst.max((ex.epsilon[i] - got.epsilon[row]).abs());
            if ex.epsilon[i] != got.epsilon[row] {
                // Continue from the same ε so later decisions compare like with like.
                ex.epsilon[i] = got.epsilon[row];
            }
        }
    }
    println!("decisions that differ: {differ} of {rows}; max |Δε| = {worst:e}");
    assert!(worst <= 1e-6, "ε trajectories differ by {worst:e}");
    assert!(
        differ as f64 <= 1e-4 * rows as f64,
        "{differ} of {rows} decisions differ"
    );
}

#[test]
fn rbe_softmax_matches_explorer_over_1000_steps() {
    explore_parity(StrategyConfig::RbeSoftmax(RbeParams::default()), |t, i| {
        // Acrobot-like rewards: −1, with a goal (0, episode end) now and then.
        let done = (t + 3 * i) % 97 == 0;
        (if done { 0.0 } else { -1.0 }, done)
    });
}

#[test]
fn rbe_softmax_dense_rewards_episode_granularity_matches() {
    let p = RbeParams {
        granularity: vec_train::explore::Granularity::Episode,
        reset_on_episode_end: false,
        ..RbeParams::default()
    };
    explore_parity(StrategyConfig::RbeSoftmax(p), |t, i| {
        let done = (t + i) % 50 == 49;
        ((((t * 31 + i * 17) % 23) as f32 - 11.0) * 0.37, done)
    });
    let p = RbeParams {
        reset_on_episode_end: true,
        ..RbeParams::default()
    };
    explore_parity(StrategyConfig::RbeSoftmax(p), |t, i| {
        let done = (t + i) % 40 == 39;
        ((((t * 13 + i * 7) % 19) as f32 - 9.0) * 0.5, done)
    });
}

#[test]
fn vdbe_softmax_and_epsilon_greedy_match() {
    explore_parity(
        StrategyConfig::VdbeSoftmax(VdbeParams::default()),
        |_, _| (-1.0, false),
    );
    explore_parity(StrategyConfig::Softmax { tau: 5.0 }, |_, _| (-1.0, false));
    explore_parity(
        StrategyConfig::EpsilonGreedy {
            epsilon: 0.3,
            epsilon_start: 1.0,
            epsilon_end: 0.05,
            decay_steps: 0,
        },
        |_, _| (-1.0, false),
    );
}

#[test]
fn wgpu_replay_of_the_reference_acrobot_trace_is_within_1e4() {
    let Some(p) = probe(8) else { return };
    let path = common::reference("traces/acrobot-v1.json");
    let trace = vec_train::trace::Trace::load(&path).expect("reference trace");
    let mut resets = Vec::new();
    let mut actions = Vec::new();
    let mut states = Vec::new();
    for ep in &trace.episodes {
        let r: Vec<f64> = serde_json::from_value(ep["reset"]["state"].clone()).unwrap();
        resets.push([r[0] as f32, r[1] as f32, r[2] as f32, r[3] as f32]);
        let a: Vec<u32> = serde_json::from_value(ep["steps"]["action"].clone()).unwrap();
        actions.push(a);
        let s: Vec<Vec<f64>> = serde_json::from_value(ep["steps"]["state"].clone()).unwrap();
        states.push(s);
    }
    let out = replay_acrobot_f32_wgpu(&p, &resets, &actions, RewardKind::Gymnasium).unwrap();
    assert_eq!(out.len(), trace.episodes.len());
    // As for the CPU f32 replay (tests/acrobot_replay.rs): `fixed` and `random` episodes within
    // 1e-4 over their first 100 steps; the chaotic `swingup` ones, where rounding Gymnasium's own
    // state to f32 drifts past 1e-4 before step 100, within 1e-4 over their first 50.
    for (e, rep) in out.iter().enumerate() {
        assert_eq!(rep.states.len(), actions[e].len());
        let ep = &trace.episodes[e];
        let rewards: Vec<f64> = serde_json::from_value(ep["steps"]["reward"].clone()).unwrap();
        let obs: Vec<Vec<f64>> = serde_json::from_value(ep["steps"]["obs"].clone()).unwrap();
        let term: Vec<bool> = serde_json::from_value(ep["steps"]["terminated"].clone()).unwrap();
        let policy = ep["policy"].as_str().unwrap_or("");
        let steps = if policy == "swingup" { 50 } else { 100 };
        let mut worst = 0.0f64;
        for t in 0..rep.states.len().min(steps) {
            for j in 0..4 {
                worst = worst.max((rep.states[t][j] as f64 - states[e][t][j]).abs());
            }
            for j in 0..6 {
                worst = worst.max((rep.obs[t][j] as f64 - obs[t][j]).abs());
            }
            worst = worst.max((rep.rewards[t] as f64 - rewards[t]).abs());
            assert_eq!(
                rep.terminated[t], term[t],
                "episode {e} step {t}: terminated flag"
            );
        }
        println!("episode {e} ({policy}): max |error| over {steps} steps = {worst:e}");
        assert!(
            worst <= 1e-4,
            "episode {e} ({policy}): max |error| = {worst:e}"
        );
    }
    // A bad action is an error, not a panic.
    assert!(
        replay_acrobot_f32_wgpu(&p, &resets[..1], &[vec![0, 3]], RewardKind::Gymnasium).is_err()
    );
}
