//! The fused WGSL kernel against the CPU backend on the same configuration: the same Philox
//! streams, so random actions are identical, Acrobot states agree to f32 rounding, and the
//! MLP + RBE-Softmax decisions and ε agree except for rare f32 ties. Skips without an adapter
//! unless VEC_TRAIN_REQUIRE_GPU=1.

mod common;

use common::gpu;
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
