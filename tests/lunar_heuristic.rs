//! `vec-train heuristic` core: bad input is an error, and a small batch reports consistent
//! fractions (the 1000-episode statistics are in `lunar_stats.rs`).

use vec_train::cli::heuristic::run_heuristic;
use vec_train::envs::lunar_lander::LunarOptions;
use vec_train::envs::EnvId;

#[test]
fn rejects_non_lunar_envs_and_zero_episodes() {
    let err = run_heuristic(EnvId::Acrobot, 4, 0, LunarOptions::default()).unwrap_err();
    assert!(err.to_string().contains("Acrobot-v1"), "{err}");
    let err = run_heuristic(EnvId::LunarLander, 0, 0, LunarOptions::default()).unwrap_err();
    assert!(err.to_string().contains("--episodes"), "{err}");
    let bad = LunarOptions {
        velocity_iterations: 0,
        ..LunarOptions::default()
    };
    assert!(run_heuristic(EnvId::LunarLander, 4, 0, bad).is_err());
}

#[test]
fn fractions_add_up_and_most_episodes_land() {
    let s = run_heuristic(EnvId::LunarLanderContinuous, 16, 5, LunarOptions::default()).unwrap();
    assert_eq!(s.episodes, 16);
    let total = s.landed_fraction + s.crashed_fraction + s.truncated_fraction;
    assert!((total - 1.0).abs() < 1e-12, "{total}");
    // Gymnasium's continuous heuristic lands 99.8 % of episodes.
    assert!(s.landed_fraction >= 0.75, "{s:?}");
    assert!(s.return_mean > 100.0, "{s:?}");
    assert!(s.length_mean > 50.0 && s.length_mean <= 1000.0);
}
