//! 1000 episodes with the project's own seeds against Gymnasium's statistics
//! (`tests/data/gymnasium-stats.json`, issue 4): heuristic mean return within ±3% and
//! landed fraction within ±3 points; random-policy mean return and mean length within ±5%.
//! Both sides are samples of 1000 episodes: where the two samples' standard errors cannot
//! resolve the band, the means may also differ by up to three standard errors of their
//! difference (`within`): two 1000-episode samples of Gymnasium's own discrete heuristic differ
//! by more than the ±3 % band (docs/envs.md §D).
//! Slow in debug: CI runs `cargo test --release --test lunar_stats`.

mod common;

use vec_train::cli::heuristic::run_heuristic;
use vec_train::envs::lunar_lander::{LunarLanderVec, LunarOptions};
use vec_train::envs::{Actions, EnvId, VecEnv};
use vec_train::rng::{u32_to_unit_f32, Philox, Purpose};

const EPISODES: usize = 1000;
const SEED: u64 = 20_240_601;

struct Reference {
    return_mean: f64,
    return_sem: f64,
    length_mean: f64,
    landed: f64,
}

/// Whether two sample means agree: within `rel` of the reference, or within three standard
/// errors of their difference (`sem_a`, `sem_b` the samples' standard errors).
fn within(a: f64, b: f64, rel: f64, sem_a: f64, sem_b: f64) -> bool {
    (a - b).abs() <= (rel * b.abs()).max(3.0 * sem_a.hypot(sem_b))
}

fn reference(env: &str, policy: &str) -> Reference {
    let text = std::fs::read_to_string(common::reference("gymnasium-stats.json"))
        .expect("reference statistics");
    let v: serde_json::Value = serde_json::from_str(&text).expect("JSON");
    let r = v["results"]
        .as_array()
        .expect("results")
        .iter()
        .find(|r| r["env"] == env && r["policy"] == policy)
        .unwrap_or_else(|| panic!("no reference for {env} {policy}"));
    Reference {
        return_mean: r["return_mean"].as_f64().expect("return_mean"),
        return_sem: r["return_sem"].as_f64().expect("return_sem"),
        length_mean: r["length_mean"].as_f64().expect("length_mean"),
        landed: r["end_fraction"]["landed"].as_f64().unwrap_or(0.0),
    }
}

fn heuristic(id: EnvId) {
    let want = reference(id.as_str(), "heuristic");
    let s = run_heuristic(id, EPISODES, SEED, LunarOptions::default()).expect("runs");
    println!(
        "{id} heuristic: mean {:.2} (Gymnasium {:.2}), landed {:.3} ({:.3}), length {:.1} ({:.1})",
        s.return_mean,
        want.return_mean,
        s.landed_fraction,
        want.landed,
        s.length_mean,
        want.length_mean
    );
    let sem = s.return_std / (EPISODES as f64).sqrt();
    assert!(
        within(s.return_mean, want.return_mean, 0.03, sem, want.return_sem),
        "mean return {:.2} ± {sem:.2} vs {:.2} ± {:.2}",
        s.return_mean,
        want.return_mean,
        want.return_sem
    );
    assert!(
        (s.landed_fraction - want.landed).abs() <= 0.03,
        "landed {:.3} vs {:.3}",
        s.landed_fraction,
        want.landed
    );
}

fn random(id: EnvId) {
    let want = reference(id.as_str(), "random");
    let continuous = id == EnvId::LunarLanderContinuous;
    let mut env =
        LunarLanderVec::new(continuous, EPISODES, SEED, LunarOptions::default()).expect("env");
    env.reset();
    let rng = Philox::new(SEED).derive(2);
    let mut done = vec![false; EPISODES];
    let (mut returns, mut lengths) = (Vec::new(), Vec::new());
    let mut t = 0u32;
    let mut dact = vec![0u32; EPISODES];
    let mut cact = vec![0f32; 2 * EPISODES];
    while returns.len() < EPISODES {
        for i in 0..EPISODES {
            let u = rng.u32x4(i as u32, t, Purpose::RandomAction, 0);
            dact[i] = u[0] % 4;
            cact[2 * i] = -1.0 + 2.0 * u32_to_unit_f32(u[1]);
            cact[2 * i + 1] = -1.0 + 2.0 * u32_to_unit_f32(u[2]);
        }
        let out = if continuous {
            env.step(Actions::Continuous(&cact)).expect("step")
        } else {
            env.step(Actions::Discrete(&dact)).expect("step")
        };
        for (i, fin) in done.iter_mut().enumerate() {
            if out.done(i) && !*fin {
                *fin = true;
                returns.push(out.episode_return[i] as f64);
                lengths.push(out.episode_length[i] as f64);
            }
        }
        t += 1;
    }
    let mean = returns.iter().sum::<f64>() / EPISODES as f64;
    let var = returns.iter().map(|r| (r - mean).powi(2)).sum::<f64>() / (EPISODES - 1) as f64;
    let sem = (var / EPISODES as f64).sqrt();
    let len = lengths.iter().sum::<f64>() / EPISODES as f64;
    println!(
        "{id} random: mean {mean:.2} (Gymnasium {:.2}), length {len:.1} ({:.1})",
        want.return_mean, want.length_mean
    );
    assert!(
        within(mean, want.return_mean, 0.05, sem, want.return_sem),
        "mean return {mean:.2} ± {sem:.2} vs {:.2} ± {:.2}",
        want.return_mean,
        want.return_sem
    );
    assert!(
        (len - want.length_mean).abs() / want.length_mean <= 0.05,
        "mean length {len:.1} vs {:.1}",
        want.length_mean
    );
}

#[test]
#[cfg_attr(debug_assertions, ignore = "minutes in debug: run with --release")]
fn discrete_heuristic_matches_gymnasium() {
    heuristic(EnvId::LunarLander);
}

#[test]
#[cfg_attr(debug_assertions, ignore = "minutes in debug: run with --release")]
fn continuous_heuristic_matches_gymnasium() {
    heuristic(EnvId::LunarLanderContinuous);
}

#[test]
#[cfg_attr(debug_assertions, ignore = "minutes in debug: run with --release")]
fn discrete_random_policy_matches_gymnasium() {
    random(EnvId::LunarLander);
}

#[test]
#[cfg_attr(debug_assertions, ignore = "minutes in debug: run with --release")]
fn continuous_random_policy_matches_gymnasium() {
    random(EnvId::LunarLanderContinuous);
}
