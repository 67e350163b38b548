//! CI learning smoke test (issue 5): a short fixed-budget RB-DQN run on Acrobot-v1 with the
//! default config's learner must reach a greedy evaluation ≥ −150 (random play scores ≈ −499,
//! `tests/data/gymnasium-stats.json`). Run it in release:
//! `cargo test --release --test train_smoke` (≈ 3 M env steps; ~10 s on 2 cores).

mod common;

use vec_train::config::TrainConfig;

#[test]
fn rb_dqn_learns_acrobot_within_a_fixed_budget() {
    let path = common::config("default.toml");
    let mut cfg = TrainConfig::load(&path).unwrap();
    cfg.seed = 7;
    cfg.total_steps = 3_145_728; // 96 collects of 8 steps × 4096 instances
    cfg.eval_every_steps = 131_072;
    cfg.validate(&path.display().to_string()).unwrap();
    let s = common::train_scratch(&cfg, &path, "smoke");
    let best = s.best_eval_mean.expect("evaluations ran");
    let random = common::random_return("Acrobot-v1");
    assert!(
        best >= -150.0,
        "best greedy evaluation {best} after {} env steps / {} updates (random ≈ {random})",
        s.env_steps,
        s.gradient_updates,
    );
    assert!(best > random + 300.0);
}
