//! CI learning smoke test (issue 5): a short fixed-budget RB-DQN run on Acrobot-v1 with the
//! default config's learner must reach a greedy evaluation ≥ −150 (random play scores ≈ −499,
//! `tests/data/gymnasium-stats.json`). Run it in release:
//! `cargo test --release --test train_smoke` (≈ 3 M env steps; ~10 s on 2 cores).

mod common;

use vec_train::config::TrainConfig;
use vec_train::train::{train, Progress, RunOptions};

/// Gymnasium's random-policy mean return for Acrobot-v1 over 1000 episodes (reference data).
fn random_baseline() -> f64 {
    let text = std::fs::read_to_string(common::reference("gymnasium-stats.json"))
        .expect("tests/data/gymnasium-stats.json");
    let v: serde_json::Value = serde_json::from_str(&text).unwrap();
    v["results"]
        .as_array()
        .expect("results")
        .iter()
        .find(|r| r["env"] == "Acrobot-v1" && r["policy"] == "random")
        .and_then(|r| r["return_mean"].as_f64())
        .expect("Acrobot-v1 random return_mean")
}

#[test]
fn rb_dqn_learns_acrobot_within_a_fixed_budget() {
    let path = common::config("default.toml");
    let mut cfg = TrainConfig::load(&path).unwrap();
    cfg.seed = 7;
    cfg.total_steps = 3_145_728; // 96 collects of 8 steps × 4096 instances
    cfg.eval_every_steps = 131_072;
    cfg.validate(&path.display().to_string()).unwrap();
    let out = std::env::temp_dir().join(format!("vt-smoke-{}", std::process::id()));
    let s = train(
        &cfg,
        &RunOptions {
            out: out.clone(),
            name: Some("smoke".into()),
            force: true,
            progress: Progress::Quiet,
            config_path: path.display().to_string(),
        },
    )
    .unwrap();
    let best = s.best_eval_mean.expect("evaluations ran");
    assert!(
        best >= -150.0,
        "best greedy evaluation {best} after {} env steps / {} updates (random ≈ {})",
        s.env_steps,
        s.gradient_updates,
        random_baseline()
    );
    assert!(best > random_baseline() + 300.0);
    std::fs::remove_dir_all(&out).ok();
}
