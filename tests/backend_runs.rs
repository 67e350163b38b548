//! One CPU backend holding several runs' instances (`CpuBackend::for_seeds`, the
//! `sweep --batch-seeds` path of docs/design.md §M) against one backend per run: with each run's
//! own acting weights, every run's rollouts, ε statistics and saved state must be bit for bit
//! those of its backend alone — on the fused Acrobot engine (whose shards of all runs share one
//! pool of worker threads) and on the generic one (Acrobot in f64, both landers) — and a state
//! saved alone must load into its run of a shared backend.

mod common;

use common::{bits, same_rollout};
use vec_train::agents::ddpg::DdpgConfig;
use vec_train::backend::cpu::CpuBackend;
use vec_train::backend::mlp::init_weights;
use vec_train::backend::{ActorCritic, Backend, BackendConfig, MlpShape, Policy, Rollout};
use vec_train::envs::{ActionSpace, EnvId, EnvOptions, Precision};
use vec_train::explore::{RbeParams, StrategyConfig};
use vec_train::rng::Philox;
use vec_train::snapshot::{Reader, Writer};

const SEEDS: [u64; 3] = [3, 7, 11];

fn rbe() -> StrategyConfig {
    StrategyConfig::RbeSoftmax(RbeParams::default())
}

fn config(env: EnvId, precision: Precision, n: usize, policy: Policy) -> BackendConfig {
    BackendConfig {
        env,
        env_options: EnvOptions {
            precision,
            ..EnvOptions::default()
        },
        num_envs: n,
        seed: 0,
        policy,
        gamma: 0.99,
    }
}

fn q_policy(env: EnvId) -> Policy {
    let ActionSpace::Discrete(na) = env.action_space() else {
        panic!("{env} has continuous actions");
    };
    Policy::Mlp {
        shape: MlpShape::new(vec![env.obs_dim(), 32, 32, na]),
        strategy: rbe(),
    }
}

fn ddpg_policy() -> Policy {
    let d = DdpgConfig {
        actor_hidden: vec![32, 24],
        critic_hidden: vec![24, 16],
        ..DdpgConfig::default()
    };
    Policy::ActorCritic(ActorCritic {
        actor: d.actor_shape(8, 2),
        critic: d.critic_shape(8, 2),
        strategy: rbe(),
        candidates: 16,
        candidate_sigma: 0.3,
        action_noise: 0.0,
    })
}

/// Run `run`'s acting weights: distinct per run, large enough that the strategies' picks depend
/// on them.
fn weights(policy: &Policy, run: usize) -> Vec<f32> {
    let shapes: Vec<&MlpShape> = match policy {
        Policy::Mlp { shape, .. } => vec![shape],
        Policy::ActorCritic(ac) => vec![&ac.actor, &ac.critic],
        Policy::Random => vec![],
    };
    shapes
        .iter()
        .enumerate()
        .flat_map(|(i, s)| init_weights(s, &Philox::new(100 + 10 * run as u64 + i as u64)))
        .map(|x| 4.0 * x)
        .collect()
}

fn state_of(save: impl FnOnce(&mut Writer) -> anyhow::Result<()>) -> Vec<u8> {
    let mut w = Writer::default();
    save(&mut w).unwrap();
    w.buf
}

/// `calls` collects of `k` steps: the shared backend against one backend per seed, then a state
/// saved alone loaded into run 1 of a fresh shared backend, which must go on as the one alone.
fn check(cfg: BackendConfig, calls: usize, k: usize) {
    let mut shared = CpuBackend::for_seeds(&cfg, &SEEDS).unwrap();
    assert_eq!(shared.runs(), SEEDS.len());
    let mut alone: Vec<CpuBackend> = SEEDS
        .iter()
        .map(|&seed| {
            CpuBackend::new(&BackendConfig {
                seed,
                ..cfg.clone()
            })
            .unwrap()
        })
        .collect();
    for (r, b) in alone.iter_mut().enumerate() {
        let w = weights(&cfg.policy, r);
        b.set_weights(&w).unwrap();
        shared.set_run_weights(r, &w).unwrap();
    }
    let mut episodes = 0;
    for call in 0..calls {
        let got: Vec<Rollout> = shared.collect_runs(k).unwrap().to_vec();
        assert_eq!(got.len(), SEEDS.len());
        for (r, b) in alone.iter_mut().enumerate() {
            let want = b.collect(k).unwrap();
            same_rollout(
                &got[r],
                want,
                &format!("{} run {r} collect {call}", cfg.env),
            );
            episodes += (0..want.rows()).filter(|&row| want.done(row)).count();
            assert_eq!(
                shared.run_exploration_stats(r).unwrap(),
                b.exploration_stats().unwrap()
            );
        }
    }
    // The runs are distinct streams, not three copies of one.
    let got = shared.collect_runs(k).unwrap();
    assert!(
        bits(&got[0].obs) != bits(&got[1].obs),
        "run 0 and run 1 collected the same"
    );
    for b in alone.iter_mut() {
        b.collect(k).unwrap();
    }
    assert!(
        episodes > 0,
        "{}: no episode ended, auto-reset untested",
        cfg.env
    );
    for (r, b) in alone.iter_mut().enumerate() {
        assert_eq!(
            state_of(|w| shared.save_run_state(r, w)),
            state_of(|w| b.save_state(w)),
            "{} run {r} state",
            cfg.env
        );
    }
    let mut resumed = CpuBackend::for_seeds(&cfg, &SEEDS).unwrap();
    let saved = state_of(|w| alone[1].save_state(w));
    resumed.load_run_state(1, &mut Reader::new(&saved)).unwrap();
    resumed
        .set_run_weights(1, &weights(&cfg.policy, 1))
        .unwrap();
    let got = resumed.collect_runs(k).unwrap();
    same_rollout(&got[1], alone[1].collect(k).unwrap(), "after a resume");
}

#[test]
fn fused_acrobot_runs_step_as_they_do_alone() {
    // 2500 instances a run: two shards each where two cores exist, six in the shared pool.
    check(
        config(
            EnvId::Acrobot,
            Precision::F32,
            2500,
            q_policy(EnvId::Acrobot),
        ),
        3,
        200,
    );
}

#[test]
fn generic_acrobot_runs_step_as_they_do_alone() {
    check(
        config(
            EnvId::Acrobot,
            Precision::F64,
            300,
            q_policy(EnvId::Acrobot),
        ),
        2,
        300,
    );
}

#[test]
fn lander_runs_step_as_they_do_alone() {
    let discrete = EnvId::LunarLander;
    check(
        config(discrete, Precision::F32, 64, q_policy(discrete)),
        2,
        60,
    );
    check(
        config(
            EnvId::LunarLanderContinuous,
            Precision::F32,
            64,
            ddpg_policy(),
        ),
        2,
        60,
    );
}

#[test]
fn a_shared_backend_names_its_runs() {
    let cfg = config(EnvId::Acrobot, Precision::F32, 16, q_policy(EnvId::Acrobot));
    let mut b = CpuBackend::for_seeds(&cfg, &SEEDS).unwrap();
    let e = b.set_run_weights(3, &weights(&cfg.policy, 0)).unwrap_err();
    assert!(
        e.to_string()
            .contains("run 3 asked of a backend holding 3 runs"),
        "{e}"
    );
    let e = b.collect(1).unwrap_err();
    assert!(e.to_string().contains("holds 3 runs"), "{e}");
    let e = CpuBackend::for_seeds(&cfg, &[]).err().unwrap();
    assert!(e.to_string().contains("at least one run"), "{e}");
}

/// `vec-train bench --runs S` steps S runs in one backend and counts the steps of all of them,
/// with the networks `--hidden` asks for.
#[test]
fn bench_counts_every_run() {
    let out = std::process::Command::new(env!("CARGO_BIN_EXE_vec-train"))
        .args([
            "bench",
            "--backend",
            "cpu",
            "--policy",
            "mlp",
            "--envs",
            "64",
            "--runs",
            "3",
            "--hidden",
            "32,16",
        ])
        .args([
            "--steps",
            "4",
            "--steps-per-dispatch",
            "2",
            "--repeats",
            "1",
            "--json",
        ])
        .output()
        .unwrap();
    assert!(
        out.status.success(),
        "{}",
        String::from_utf8_lossy(&out.stderr)
    );
    let v: serde_json::Value = serde_json::from_slice(&out.stdout).unwrap();
    assert_eq!(
        (v["envs"].as_u64(), v["runs"].as_u64()),
        (Some(64), Some(3))
    );
    assert_eq!(v["hidden"], serde_json::json!([32, 16]));
    assert!(v["steps_per_sec"].as_f64().unwrap() > 0.0);
}
