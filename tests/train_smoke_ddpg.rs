//! CI learning smoke test for DDPG: a fixed-budget RB-DDPG run on LunarLanderContinuous-v3 with
//! the shipped config must end clearly above the random policy (final greedy evaluation ≥ −50;
//! random play scores ≈ −212, `tests/data/gymnasium-stats.json`).
//!
//! The run is the first `SMOKE_STEPS` of the shipped 30 M-step run itself: its learning rates end
//! where the shipped linear schedule stands at `SMOKE_STEPS`, so every collect and update is the
//! shipped run's (its evaluations match Table 2's to the digit). Early DDPG on the lander is too
//! noisy for a shorter budget to hold on every seed, while by `SMOKE_STEPS` every RB-DDPG seed of
//! Table 2 evaluates well clear of −50 (the figures: BENCHMARKS.md, "The DDPG smoke test's
//! budget"). About two minutes on 2 cores in release:
//! `cargo test --release --test train_smoke_ddpg`.

mod common;

use vec_train::config::{LrSchedule, TrainConfig};

#[test]
fn rb_ddpg_lands_clear_of_the_random_policy_within_a_fixed_budget() {
    let path = common::config("lunar-rb-ddpg.toml");
    let mut cfg = TrainConfig::load(&path).unwrap();
    let mut d = cfg.ddpg();
    assert_eq!(d.learning_rate_schedule, LrSchedule::Linear);
    let frac = SMOKE_STEPS as f64 / cfg.total_steps as f64;
    let cut = |lr0: f64, end: Option<f64>| Some(LrSchedule::Linear.at(lr0, end, frac));
    d.actor_learning_rate_end = cut(d.actor_learning_rate, d.actor_learning_rate_end);
    d.critic_learning_rate_end = cut(d.critic_learning_rate, d.critic_learning_rate_end);
    cfg.ddpg = Some(d);
    cfg.seed = SMOKE_SEED;
    cfg.total_steps = SMOKE_STEPS;
    cfg.eval_every_steps = 4_000_000;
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
const SMOKE_STEPS: u64 = 12_000_000;
