//! CI learning smoke test for DDPG: a short fixed-budget RB-DDPG run on LunarLanderContinuous-v3
//! with the shipped config's learner must end clearly above the random policy (final greedy
//! evaluation ≥ −50; random play scores ≈ −212, `tests/data/gymnasium-stats.json`).
//! About two minutes on 2 cores in release: `cargo test --release --test train_smoke_ddpg`.

mod common;

use vec_train::config::TrainConfig;

#[test]
fn rb_ddpg_lands_clear_of_the_random_policy_within_a_fixed_budget() {
    let path = common::config("lunar-rb-ddpg.toml");
    let mut cfg = TrainConfig::load(&path).unwrap();
    cfg.seed = SMOKE_SEED;
    cfg.total_steps = SMOKE_STEPS;
    cfg.eval_every_steps = 1_000_000;
    let mut d = cfg.ddpg();
    // The schedule's end comes with the shorter budget: the final policy is the settled one.
    d.actor_learning_rate_end = Some(d.actor_learning_rate / 10.0);
    d.critic_learning_rate_end = Some(d.critic_learning_rate / 10.0);
    cfg.ddpg = Some(d);
    cfg.validate(&path.display().to_string()).unwrap();
    let s = common::train_scratch(&cfg, &path, "smoke-ddpg");
    let fin = s.final_eval_mean.expect("evaluations ran");
    let random = common::random_return("LunarLanderContinuous-v3");
    println!(
        "final greedy evaluation {fin:.1} after {} env steps / {} updates, {:.0} s (random {random:.1})",
        s.env_steps, s.gradient_updates, s.wall_seconds
    );
    assert_eq!(s.algorithm, "ddpg");
    assert!(
        fin >= -50.0,
        "final greedy evaluation {fin} after {} env steps / {} updates (random ≈ {random})",
        s.env_steps,
        s.gradient_updates,
    );
    assert!(fin > random + 150.0);
}

const SMOKE_SEED: u64 = 7;
const SMOKE_STEPS: u64 = 3_500_000;
