//! The fused WGSL kernel against the CPU backend on the same configuration: the same Philox
//! streams, so random actions are identical, Acrobot states agree to f32 rounding, and the
//! MLP + RBE-Softmax decisions and ε agree except for rare f32 ties. Skips without an adapter
//! unless VEC_TRAIN_REQUIRE_GPU=1.

mod common;

use common::{gpu, same_rollout};
use vec_train::backend::cpu::CpuBackend;
use vec_train::backend::mlp::init_weights;
use vec_train::backend::wgpu::WgpuBackend;
use vec_train::backend::{Backend, BackendConfig, MlpShape, Policy, Rollout, StepStats};
use vec_train::envs::{EnvId, EnvOptions};
use vec_train::explore::{RbeParams, StrategyConfig, VdbeParams};

fn config(n: usize, policy: Policy) -> BackendConfig {
    BackendConfig {
        env: EnvId::Acrobot,
        env_options: EnvOptions::default(),
        num_envs: n,
        seed: 2024,
        policy,
        gamma: 0.99,
    }
}

fn mlp(strategy: StrategyConfig) -> Policy {
    Policy::Mlp {
        shape: MlpShape::new(vec![6, 64, 64, 3]),
        strategy,
    }
}

/// Row-by-row comparison; returns (differing actions, max |Δobs| over rows with equal history).
fn compare(a: &Rollout, b: &Rollout) -> (usize, f32, f32) {
    assert_eq!((a.k, a.n, a.rows()), (b.k, b.n, b.rows()));
    let mut differ = 0;
    let (mut obs_err, mut eps_err) = (0.0f32, 0.0f32);
    for row in 0..a.rows() {
        if a.actions[row] != b.actions[row] {
            differ += 1;
        }
        for j in 0..6 {
            obs_err = obs_err.max((a.next_obs[row * 6 + j] - b.next_obs[row * 6 + j]).abs());
        }
        eps_err = eps_err.max((a.epsilon[row] - b.epsilon[row]).abs());
    }
    (differ, obs_err, eps_err)
}

#[test]
fn random_policy_fused_kernel_matches_cpu_backend() {
    let Some(ctx) = gpu() else { return };
    let cfg = config(1000, Policy::Random);
    let mut g = WgpuBackend::new(ctx, &cfg).unwrap();
    let mut c = CpuBackend::new(&cfg).unwrap();
    for call in 0..2 {
        let rg = g.collect(40).unwrap().clone();
        let rc = c.collect(40).unwrap().clone();
        let (differ, obs_err, _) = compare(&rg, &rc);
        assert_eq!(
            differ, 0,
            "random actions depend only on the Philox counters"
        );
        assert!(obs_err < 1e-3, "call {call}: max |Δobs| = {obs_err:e}");
        if call == 0 {
            // The reset states are the same bits on both backends.
            assert_eq!(rg.obs[..6000], rc.obs[..6000]);
        }
    }
    let (eg, _) = g.exploration_stats().unwrap();
    assert_eq!(eg, 1.0);
}

#[test]
fn truncation_and_auto_reset_match_the_cpu_backend() {
    let Some(ctx) = gpu() else { return };
    // Random torques rarely reach the goal in 550 steps: nearly every instance truncates at step
    // 500 and resets from Philox at the same global step on both backends. (Over hundreds of
    // steps the chaotic dynamics amplify f32 rounding, so an instance may end at a different
    // step on the two backends; those are few.)
    let cfg = config(300, Policy::Random);
    let mut g = WgpuBackend::new(ctx, &cfg).unwrap();
    let mut c = CpuBackend::new(&cfg).unwrap();
    let sg: Vec<StepStats> = (0..5).map(|_| g.run_steps(110).unwrap()).collect();
    let sc: Vec<StepStats> = (0..5).map(|_| c.run_steps(110).unwrap()).collect();
    let eg: u64 = sg.iter().map(|s| s.episodes).sum();
    let ec: u64 = sc.iter().map(|s| s.episodes).sum();
    assert!(
        ec >= 300,
        "550 steps cross the 500-step limit ({ec} episodes)"
    );
    assert!(eg.abs_diff(ec) <= 3, "episodes: wgpu {eg}, cpu {ec}");
    let rg = g.collect(30).unwrap().clone();
    let rc = c.collect(30).unwrap().clone();
    let (differ, _, _) = compare(&rg, &rc);
    assert_eq!(differ, 0);
    // After a reset both sides start from the same bits; drift is f32 rounding since then.
    let far = (0..rg.rows())
        .filter(|&row| {
            (0..6).any(|j| (rg.next_obs[row * 6 + j] - rc.next_obs[row * 6 + j]).abs() > 1e-3)
        })
        .count();
    assert!(
        far * 50 <= rg.rows(),
        "{far} of {} rows differ by > 1e-3",
        rg.rows()
    );
}

#[test]
fn random_kernel_resets_at_every_block_phase_match_the_cpu_backend() {
    let Some(ctx) = gpu() else { return };
    // A 7-step time limit ends episodes at steps 7, 14, 21, 28, … — every phase of the 8-step
    // random-action blocks of `fused_random` — and K = 13 splits blocks across dispatches; an
    // odd N leaves the last invocation's partner lane empty. Row for row the same actions, the
    // same flags and episode lengths, reset observations bit for bit, states to f32 rounding.
    let mut cfg = config(999, Policy::Random);
    cfg.env_options.max_episode_steps = Some(7);
    let mut g = WgpuBackend::new(ctx, &cfg).unwrap();
    let mut c = CpuBackend::new(&cfg).unwrap();
    let mut resets = 0;
    for call in 0..4 {
        let rg = g.collect(13).unwrap().clone();
        let rc = c.collect(13).unwrap().clone();
        let (differ, obs_err, _) = compare(&rg, &rc);
        assert_eq!(differ, 0, "call {call}: actions");
        assert!(obs_err < 1e-4, "call {call}: max |Δobs| = {obs_err:e}");
        assert_eq!(rg.truncated, rc.truncated, "call {call}: truncated");
        assert_eq!(rg.terminated, rc.terminated, "call {call}: terminated");
        assert_eq!(rg.episode_length, rc.episode_length, "call {call}");
        for row in 0..rg.rows() {
            if rg.truncated[row] == 1 {
                resets += 1;
                // The next row of the instance starts from its reset state: same bits.
                let next = row + rg.n;
                if next < rg.rows() {
                    assert_eq!(
                        rg.obs[next * 6..next * 6 + 6],
                        rc.obs[next * 6..next * 6 + 6]
                    );
                }
            }
        }
    }
    assert!(
        resets >= 999 * 7,
        "{resets} episode ends in 52 steps of 999 instances"
    );
    let sg = g.run_steps(50).unwrap();
    let sc = c.run_steps(50).unwrap();
    assert_eq!((sg.steps, sg.episodes), (sc.steps, sc.episodes));
    assert_eq!(sg.length_sum, sc.length_sum);
}

fn mlp_parity(strategy: StrategyConfig) {
    let Some(ctx) = gpu() else { return };
    let cfg = config(2048, mlp(strategy));
    let mut g = WgpuBackend::new(ctx, &cfg).unwrap();
    let mut c = CpuBackend::new(&cfg).unwrap();
    let mut rows = 0;
    let mut differ = 0;
    for call in 0..3 {
        if call == 1 {
            let w = init_weights(
                &MlpShape::new(vec![6, 64, 64, 3]),
                &vec_train::rng::Philox::new(99),
            );
            g.set_weights(&w).unwrap();
            c.set_weights(&w).unwrap();
        }
        let rg = g.collect(32).unwrap().clone();
        let rc = c.collect(32).unwrap().clone();
        let (d, _, eps_err) = compare(&rg, &rc);
        rows += rg.rows();
        differ += d;
        // Decisions can flip where the two f32 forwards straddle a tie; after a flip that
        // instance's trajectory differs, so ε is compared in aggregate below.
        let _ = eps_err;
    }
    let (eg, dg) = g.exploration_stats().unwrap();
    let (ec, dc) = c.exploration_stats().unwrap();
    println!("differing decisions: {differ} of {rows}; mean ε {eg} vs {ec}; mean Δr {dg} vs {dc}");
    assert!(
        differ as f64 <= 1e-3 * rows as f64,
        "{differ} of {rows} decisions differ"
    );
    assert!((eg - ec).abs() < 1e-3 && (dg - dc).abs() < 1e-2);
}

#[test]
fn mlp_rbe_softmax_fused_kernel_matches_cpu_backend() {
    mlp_parity(StrategyConfig::RbeSoftmax(RbeParams::default()));
}

#[test]
fn mlp_vdbe_softmax_fused_kernel_matches_cpu_backend() {
    mlp_parity(StrategyConfig::VdbeSoftmax(VdbeParams::default()));
}

#[test]
fn bad_input_is_an_error_not_a_panic() {
    let Some(ctx) = gpu() else { return };
    let cfg = config(64, mlp(StrategyConfig::RbeSoftmax(RbeParams::default())));
    let mut g = WgpuBackend::new(ctx, &cfg).unwrap();
    assert!(g
        .set_weights(&[0.0; 3])
        .unwrap_err()
        .to_string()
        .contains("needs 4803"));
    assert!(g.collect(0).is_err());
    let Some(ctx) = gpu() else { return };
    let lunar = BackendConfig {
        env: EnvId::LunarLander,
        ..config(64, Policy::Random)
    };
    let e = WgpuBackend::new(ctx, &lunar).err().unwrap().to_string();
    assert!(e.contains("Acrobot-v1 only"), "{e}");
}

/// Torque with the second joint's velocity: closes the loop on the host from the observations
/// each side returns, as a Python agent does, and swings up within about a hundred steps, so
/// episodes terminate and reset many times.
fn pump(obs: &[f32]) -> Vec<u32> {
    obs.chunks_exact(6)
        .map(|o| if o[5] > 0.0 { 2 } else { 0 })
        .collect()
}

#[test]
fn host_stepped_acrobot_steps_as_the_cpu_env() {
    use vec_train::backend::wgpu::host_env::WgpuVecEnv;
    use vec_train::envs::registry::make_cpu_acrobot;
    use vec_train::envs::{Actions, VecEnv};
    let Some(ctx) = gpu() else { return };
    let (n, seed, steps) = (200, 77, 700);
    let options = EnvOptions::default();
    let mut g = WgpuVecEnv::new(ctx, EnvId::Acrobot, n, seed, &options).unwrap();
    let mut c = make_cpu_acrobot(n, seed, &options).unwrap();
    let mut og = g.reset().unwrap().to_vec();
    let mut oc = c.reset().to_vec();
    assert_eq!(og, oc, "the first observations are the same bits");
    // An instance is compared while both sides' episodes have ended at the same steps: once
    // f32 rounding, amplified by the chaotic dynamics, moves one end by a step, the two resets
    // draw at different step counters and the instance leaves the comparison. The drift needs
    // time to grow (the observations agree to 1e-3 over each episode's first 50 steps), so every
    // episode that ends within its first SHORT steps must end alike; longer ones may part.
    const SHORT: usize = 100;
    let mut in_sync = vec![true; n];
    let (mut ends, mut same_end, mut terminations) = (0, 0, 0);
    let (mut short_ends, mut short_same) = (0, 0);
    let (mut rows, mut far) = (0, 0);
    let mut ep_step = vec![0usize; n];
    for t in 0..steps {
        // Both sides take the CPU side's choice, so a rounding difference cannot fork the
        // action sequences.
        let a = pump(&oc);
        let bg = g.step(Actions::Discrete(&a)).unwrap().clone();
        let bc = c.step(Actions::Discrete(&a)).unwrap().clone();
        for i in 0..n {
            if !in_sync[i] {
                continue;
            }
            ep_step[i] += 1;
            // Drift is compared over the first 50 steps of each episode.
            if ep_step[i] <= 50 {
                rows += 1;
                let d = (0..6)
                    .map(|j| (bg.final_obs[i * 6 + j] - bc.final_obs[i * 6 + j]).abs())
                    .fold(0.0f32, f32::max);
                far += (d > 1e-3) as usize;
            }
            let (dg, dc) = (bg.done(i), bc.done(i));
            if !dg && !dc {
                continue;
            }
            ends += 1;
            let same = dg
                && dc
                && bg.terminated[i] == bc.terminated[i]
                && bg.episode_length[i] == bc.episode_length[i];
            if ep_step[i] <= SHORT {
                short_ends += 1;
                short_same += same as usize;
            }
            if !same {
                in_sync[i] = false;
                continue;
            }
            same_end += 1;
            terminations += bc.terminated[i] as usize;
            ep_step[i] = 0;
            // The next episode starts from the same Philox draw on both sides.
            assert_eq!(
                bg.obs[i * 6..i * 6 + 4],
                bc.obs[i * 6..i * 6 + 4],
                "reset at step {t}, env {i}"
            );
        }
        og.copy_from_slice(&bg.obs);
        oc.copy_from_slice(&bc.obs);
    }
    eprintln!(
        "host-stepped Acrobot: {same_end} of {ends} episode ends at the same step with the same \
         flags ({terminations} terminated), {short_same} of the {short_ends} within {SHORT} \
         steps; {far} of {rows} rows differ by > 1e-3"
    );
    assert!(terminations >= 2 * n, "only {terminations} terminations");
    assert!(
        short_same * 100 >= short_ends * 99,
        "only {short_same} of {short_ends} episodes of at most {SHORT} steps end alike"
    );
    assert!(far * 50 <= rows, "{far} of {rows} rows differ by > 1e-3");
    assert_eq!(og.len(), n * 6);
}

#[test]
fn host_stepped_acrobot_refuses_bad_actions_and_device_actions() {
    use vec_train::backend::wgpu::host_env::WgpuVecEnv;
    use vec_train::envs::Actions;
    let Some(ctx) = gpu() else { return };
    let mut g = WgpuVecEnv::new(ctx.clone(), EnvId::Acrobot, 8, 1, &EnvOptions::default()).unwrap();
    g.reset().unwrap();
    let e = g.step(Actions::Discrete(&[0; 7])).unwrap_err();
    assert!(format!("{e:#}").contains('8'), "{e:#}");
    let e = g
        .step(Actions::Discrete(&[0, 1, 2, 3, 0, 0, 0, 0]))
        .unwrap_err();
    assert!(format!("{e:#}").contains('3'), "{e:#}");
    let e = g.step(Actions::Continuous(&[0.0; 8])).unwrap_err();
    assert!(format!("{e:#}").contains("discrete"), "{e:#}");
    // The batch is still usable after refused input.
    g.step(Actions::Discrete(&[1; 8])).unwrap();
    // A host-stepped batch does not choose its own actions.
    let mut b = WgpuBackend::with_host_actions(ctx, &config(8, Policy::Random)).unwrap();
    assert!(b.collect(1).is_err());
    assert!(b.run_steps(1).is_err());
    // f64 Acrobot does not run on the device.
    let f64_options = EnvOptions {
        precision: vec_train::envs::Precision::F64,
        ..EnvOptions::default()
    };
    let Some(ctx) = gpu() else { return };
    let e = WgpuVecEnv::new(ctx, EnvId::Acrobot, 8, 1, &f64_options)
        .err()
        .expect("f64 refused");
    assert!(format!("{e:#}").contains("f32"), "{e:#}");
}

/// One backend holding three runs side by side (`WgpuBackend::for_seeds`, `sweep --batch-seeds`,
/// docs/design.md §M): one state buffer, one dispatch, each run with its own key, weights and
/// rows. Every run's rollouts and ε statistics must be bit for bit those of the run's backend
/// alone, through auto-resets and K split over dispatches. 300 instances a run, so runs meet
/// inside a workgroup; a small network, so the unrolled forward compiles quickly on llvmpipe.
#[test]
fn runs_side_by_side_collect_what_each_collects_alone() {
    let Some(ctx) = gpu() else { return };
    let seeds = [5u64, 9, 13];
    let shape = MlpShape::new(vec![6, 16, 3]);
    let policies = [
        Policy::Mlp {
            shape: shape.clone(),
            strategy: StrategyConfig::RbeSoftmax(RbeParams::default()),
        },
        Policy::Random,
    ];
    for policy in policies {
        let cfg = config(300, policy.clone());
        let mut shared = WgpuBackend::for_seeds(ctx.clone(), &cfg, &seeds).unwrap();
        assert_eq!(shared.runs(), 3);
        let mut alone: Vec<WgpuBackend> = seeds
            .iter()
            .map(|&seed| {
                WgpuBackend::new(
                    ctx.clone(),
                    &BackendConfig {
                        seed,
                        ..cfg.clone()
                    },
                )
                .unwrap()
            })
            .collect();
        if let Policy::Mlp { .. } = policy {
            for (r, b) in alone.iter_mut().enumerate() {
                let w: Vec<f32> = init_weights(&shape, &vec_train::rng::Philox::new(70 + r as u64))
                    .into_iter()
                    .map(|x| 4.0 * x)
                    .collect();
                b.set_weights(&w).unwrap();
                shared.set_run_weights(r, &w).unwrap();
            }
        }
        let mut ended = 0;
        for call in 0..3 {
            let got: Vec<Rollout> = shared.collect_runs(200).unwrap().to_vec();
            for (r, b) in alone.iter_mut().enumerate() {
                let want = b.collect(200).unwrap();
                same_rollout(&got[r], want, &format!("{policy:?} run {r} collect {call}"));
                ended += (0..want.rows()).filter(|&row| want.done(row)).count();
                assert_eq!(
                    shared.run_exploration_stats(r).unwrap(),
                    b.exploration_stats().unwrap()
                );
            }
            assert!(got[0].obs != got[1].obs, "the runs are distinct streams");
        }
        assert!(ended > 0, "no episode ended: auto-reset untested");
    }
    let mut b = WgpuBackend::for_seeds(ctx, &config(64, Policy::Random), &seeds).unwrap();
    let e = b.collect(1).unwrap_err().to_string();
    assert!(e.contains("holds 3 runs"), "{e}");
}
