//! The report's "beside the paper" section: the random-policy baseline it measures (50 episodes
//! of uniform random actions on the runs' env and reward) against Gymnasium's random policy over
//! 1000 recorded seeds (`tests/data/gymnasium-stats.json`), per env.

mod common;

use vec_train::config::TrainConfig;
use vec_train::report::paper::{random_baseline, RANDOM_EPISODES};

#[test]
fn random_baseline_is_gymnasiums_random_policy() {
    for (config, env) in [
        ("acrobot-rb-dqn.toml", "Acrobot-v1"),
        ("lunar-dqn.toml", "LunarLander-v3"),
        ("lunar-rb-ddpg.toml", "LunarLanderContinuous-v3"),
    ] {
        let cfg = TrainConfig::load(&common::config(config)).unwrap();
        let (mean, std) = random_baseline(&cfg).unwrap();
        let gym = common::random_return(env);
        // Four standard errors of a 50-episode mean (with this sample's std; at least 1 for
        // Acrobot, where most episodes score exactly −500).
        let tol = 4.0 * std.max(1.0) / (RANDOM_EPISODES as f64).sqrt();
        println!("{env}: random {mean:.1} ± {std:.1} here, Gymnasium {gym:.1} (±{tol:.1} allowed)");
        assert!(
            (mean - gym).abs() <= tol,
            "{env}: {mean} vs Gymnasium {gym}"
        );
    }
}

/// On the paper's height reward the same random policy scores far below Gymnasium's −500 floor
/// (−1 − cos θ1 − cos(θ1 + θ2) ≈ −3 per step while it hangs), which is why the report keeps
/// the two scales apart.
#[test]
fn paper_height_random_baseline_is_on_another_scale() {
    let cfg = TrainConfig::load(&common::config("acrobot-rb-dqn-paper-height.toml")).unwrap();
    let (mean, _) = random_baseline(&cfg).unwrap();
    println!("paper-height random {mean:.1}");
    assert!(mean < -900.0, "{mean}");
}
