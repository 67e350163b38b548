//! The CPU backend against the pieces it fuses: the batched `AcrobotVec` (same actions → same
//! transitions, bit for bit, across shards and auto-resets), the exploration strategies (actions
//! and ε recomputed on the host from the same Q-values and Philox uniforms), and bad input.

use vec_train::backend::cpu::CpuBackend;
use vec_train::backend::mlp::{init_weights, MlpCpu, Scratch};
use vec_train::backend::{Backend, BackendConfig, MlpShape, Policy};
use vec_train::envs::acrobot::{AcrobotVec, RewardKind};
use vec_train::envs::{Actions, EnvId, EnvOptions, Precision, VecEnv};
use vec_train::explore::{Explorer, RbeParams, StrategyConfig, VdbeParams};
use vec_train::rng::{Philox, Purpose};

fn config(n: usize, policy: Policy, precision: Precision) -> BackendConfig {
    BackendConfig {
        env: EnvId::Acrobot,
        env_options: EnvOptions {
            precision,
            ..EnvOptions::default()
        },
        num_envs: n,
        seed: 42,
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

/// Replays the backend's actions through `AcrobotVec` and demands identical rows.
fn check_against_vec_env(policy: Policy, precision: Precision, n: usize, calls: usize, k: usize) {
    let cfg = config(n, policy, precision);
    let mut b = CpuBackend::new(&cfg).unwrap();
    let mut env = AcrobotVec::new(n, cfg.seed, precision, RewardKind::Gymnasium);
    let mut episodes = 0;
    for _ in 0..calls {
        let r = b.collect(k).unwrap().clone();
        assert_eq!((r.k, r.n, r.rows()), (k, n, k * n));
        for t in 0..k {
            let rows = t * n..(t + 1) * n;
            assert_eq!(
                &r.obs[rows.start * 6..rows.end * 6],
                env.obs(),
                "obs at step {t}"
            );
            let out = env
                .step(Actions::Discrete(&r.actions[rows.clone()]))
                .unwrap();
            assert_eq!(
                &r.next_obs[rows.start * 6..rows.end * 6],
                &out.final_obs[..]
            );
            assert_eq!(&r.rewards[rows.clone()], &out.reward[..]);
            assert_eq!(&r.terminated[rows.clone()], &out.terminated[..]);
            assert_eq!(&r.truncated[rows.clone()], &out.truncated[..]);
            for (j, row) in rows.enumerate() {
                if out.done(j) {
                    episodes += 1;
                    assert_eq!(r.episode_return[row], out.episode_return[j]);
                    assert_eq!(r.episode_length[row], out.episode_length[j]);
                }
            }
        }
    }
    assert!(episodes > 0, "the run must cross episode ends (auto-reset)");
}

#[test]
fn random_policy_matches_acrobot_vec_across_shards_and_resets() {
    // 2100 instances → two shards on two cores; 6 × 90 = 540 steps crosses the 500-step limit.
    check_against_vec_env(Policy::Random, Precision::F32, 2100, 6, 90);
}

#[test]
fn generic_path_f64_matches_acrobot_vec() {
    check_against_vec_env(Policy::Random, Precision::F64, 64, 2, 260);
}

#[test]
fn mlp_rbe_transitions_match_acrobot_vec() {
    let s = StrategyConfig::RbeSoftmax(RbeParams::default());
    check_against_vec_env(mlp(s), Precision::F32, 1500, 3, 180);
}

/// Recompute every decision and ε of a fused run on the host from the rollout's observations.
fn check_decisions(strategy: StrategyConfig, k: usize, calls: usize) {
    let n = 1100;
    let cfg = config(n, mlp(strategy.clone()), Precision::F32);
    let shape = MlpShape::new(vec![6, 64, 64, 3]);
    // Fresh weights after the first call: set_weights must take effect.
    let w1 = init_weights(&shape, &Philox::new(1234));
    let mut b = CpuBackend::new(&cfg).unwrap();
    let mut ex = Explorer::new(strategy.clone(), n, 3);
    let rng = Philox::new(cfg.seed);
    let mut nets =
        vec![MlpCpu::new(&shape, &init_weights(&shape, &Philox::new(cfg.seed))).unwrap()];
    nets.push(MlpCpu::new(&shape, &w1).unwrap());
    let mut scratch = Scratch::default();
    let mut step_of = vec![0u32; n];
    let mut total = 0u64;
    for call in 0..calls {
        if call == 1 {
            b.set_weights(&w1).unwrap();
        }
        let net = &nets[call.min(1)];
        let r = b.collect(k).unwrap().clone();
        let mut q = vec![0.0f32; n * 3];
        let mut qn = vec![0.0f32; n * 3];
        for t in 0..k {
            let rows = t * n..(t + 1) * n;
            net.forward(
                &r.obs[rows.start * 6..rows.end * 6],
                n,
                &mut q,
                &mut scratch,
            );
            net.forward(
                &r.next_obs[rows.start * 6..rows.end * 6],
                n,
                &mut qn,
                &mut scratch,
            );
            total += n as u64;
            for i in 0..n {
                let row = t * n + i;
                // ξ and u: words 0 and 1 of one (instance, step, ExploreTest) call.
                let [xi, u, _, _] = rng.uniform4(i as u32, step_of[i], Purpose::ExploreTest, 0);
                assert_eq!(r.epsilon[row], ex.epsilon[i], "ε in force, row {row}");
                let a = ex.select_one(i, &q[i * 3..i * 3 + 3], xi, u);
                assert_eq!(
                    r.actions[row], a,
                    "action, call {call} step {t} instance {i}"
                );
                let mx = qn[i * 3..i * 3 + 3]
                    .iter()
                    .copied()
                    .fold(f32::MIN, f32::max);
                let nt = if r.terminated[row] != 0 { 0.0 } else { 1.0 };
                let td = r.rewards[row] + cfg.gamma * nt * mx - q[i * 3 + a as usize];
                let done = r.done(row);
                ex.update_one(i, r.rewards[row], done, r.episode_return[row], td, total);
                step_of[i] += 1;
            }
        }
    }
    let (eps, dr) = b.exploration_stats().unwrap();
    assert!(
        (eps - ex.mean_epsilon()).abs() < 1e-6,
        "{eps} vs {}",
        ex.mean_epsilon()
    );
    assert!((dr - ex.mean_delta_r()).abs() < 1e-5);
}

#[test]
fn rbe_softmax_decisions_and_epsilon_match_the_explorer() {
    check_decisions(StrategyConfig::RbeSoftmax(RbeParams::default()), 40, 2);
}

#[test]
fn vdbe_softmax_decisions_and_epsilon_match_the_explorer() {
    check_decisions(StrategyConfig::VdbeSoftmax(VdbeParams::default()), 30, 2);
}

#[test]
fn epsilon_greedy_schedule_matches_the_explorer() {
    let s = StrategyConfig::EpsilonGreedy {
        epsilon: 0.1,
        epsilon_start: 1.0,
        epsilon_end: 0.05,
        decay_steps: 50_000,
    };
    check_decisions(s, 25, 2);
}

#[test]
fn bad_input_is_an_error_not_a_panic() {
    let shape = MlpShape::new(vec![6, 64, 64, 3]);
    let s = StrategyConfig::RbeSoftmax(RbeParams::default());
    let mut b = CpuBackend::new(&config(8, mlp(s.clone()), Precision::F32)).unwrap();
    let e = b.set_weights(&[0.0; 10]).unwrap_err().to_string();
    assert!(e.contains("needs 4803"), "{e}");
    let mut w = init_weights(&shape, &Philox::new(1));
    w[3] = f32::INFINITY;
    assert!(b
        .set_weights(&w)
        .unwrap_err()
        .to_string()
        .contains("not finite"));
    assert!(b.collect(0).is_err());
    assert!(CpuBackend::new(&config(0, Policy::Random, Precision::F32)).is_err());
    let wrong = Policy::Mlp {
        shape: MlpShape::new(vec![8, 16, 3]),
        strategy: s,
    };
    let e = CpuBackend::new(&config(8, wrong, Precision::F32))
        .err()
        .unwrap()
        .to_string();
    assert!(e.contains("does not fit Acrobot-v1"), "{e}");
    let mut r = CpuBackend::new(&config(8, Policy::Random, Precision::F32)).unwrap();
    assert!(r.set_weights(&w).is_err());
}

#[test]
fn run_steps_counts_the_same_episodes_as_collect() {
    let mut a = CpuBackend::new(&config(700, Policy::Random, Precision::F32)).unwrap();
    let mut b = CpuBackend::new(&config(700, Policy::Random, Precision::F32)).unwrap();
    let mut sa = vec![];
    let mut sb = vec![];
    for _ in 0..3 {
        sa.push(a.run_steps(200).unwrap());
        let r = b.collect(200).unwrap();
        sb.push(vec_train::backend::StepStats::of_rollout(r));
    }
    assert_eq!(sa, sb);
    assert!(sa.iter().map(|s| s.episodes).sum::<u64>() >= 700);
}
