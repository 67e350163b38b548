//! Acrobot-v1 parity with real Gymnasium: replay every recorded episode of
//! `tests/data/traces/acrobot-v1.json` open loop (issue 2, envs.md §A).

mod common;

use vec_train::envs::acrobot;
use vec_train::envs::Precision;
use vec_train::replay::acrobot::AcrobotEpisode;
use vec_train::replay::{replay_cpu, Tolerance};
use vec_train::trace::Trace;

fn trace() -> Trace {
    Trace::load(&common::reference("traces/acrobot-v1.json")).expect("reference trace")
}

#[test]
fn f64_matches_gymnasium_within_1e9_over_whole_episodes() {
    let t = trace();
    let tol = Tolerance::default_for(t.env, Precision::F64);
    assert_eq!(tol.max_error, 1e-9);
    assert_eq!(tol.steps, None);
    let r = replay_cpu(&t, Precision::F64, tol).unwrap();
    assert_eq!(r.episodes.len(), t.episodes.len());
    for e in &r.episodes {
        assert_eq!(
            e.steps_compared, e.length,
            "episode {} compared whole",
            e.index
        );
        assert!(
            e.max_obs_error <= 1e-9,
            "episode {}: obs {}",
            e.index,
            e.max_obs_error
        );
        assert!(
            e.max_state_error.is_some_and(|x| x <= 1e-9),
            "episode {}: state {:?}",
            e.index,
            e.max_state_error
        );
        assert!(e.max_reward_error <= 1e-9, "episode {}: reward", e.index);
        assert_eq!(e.flag_mismatches, 0, "episode {}: flags", e.index);
    }
    assert!(r.pass);
}

/// Stronger than the tolerance: one f64 step from each recorded state gives the next recorded
/// state to the bit, on every step of every episode. This holds with glibc's libm, which numpy
/// calls on Linux for Gymnasium's `sin`, `cos` and `x**2` (docs/envs.md §A.5).
#[cfg(all(target_os = "linux", target_env = "gnu"))]
#[test]
fn f64_steps_reproduce_gymnasium_to_the_bit() {
    let t = trace();
    let mut steps = 0;
    for (i, ep) in t.episodes.iter().enumerate() {
        let e = AcrobotEpisode::parse(ep).unwrap();
        let mut prev = e.reset_state;
        for (k, &a) in e.actions.iter().enumerate() {
            let next = acrobot::step_state(prev, acrobot::AVAIL_TORQUE[a as usize]);
            let want: [f64; 4] = e.states[k].clone().try_into().unwrap();
            assert_eq!(
                next.map(f64::to_bits),
                want.map(f64::to_bits),
                "episode {i} step {k}: {next:?} vs Gymnasium's {want:?}"
            );
            prev = want;
            steps += 1;
        }
    }
    assert!(steps > 4000, "{steps} steps compared");
}

/// f32 (the shader's arithmetic) within 1e-4 over the first 100 steps for the `fixed` and `random`
/// episodes. The `swingup` episodes are chaotic near the goal: merely rounding Gymnasium's own f64
/// state to f32 after every step already drifts by 7.4e-4 on seed 120 before step 100, so no f32
/// implementation can hold 1e-4 there; they are held to 1e-4 over their first 50 steps.
#[test]
fn f32_within_1e4_over_first_100_steps() {
    let t = trace();
    let tol = Tolerance::default_for(t.env, Precision::F32);
    assert_eq!(tol.max_error, 1e-4);
    assert_eq!(tol.steps, Some(100));
    let r = replay_cpu(&t, Precision::F32, tol).unwrap();
    for e in r.episodes.iter().filter(|e| e.policy != "swingup") {
        assert_eq!(e.steps_compared, 100);
        assert!(
            e.max_obs_error <= 1e-4,
            "episode {}: {:?}",
            e.index,
            e.max_obs_error
        );
        assert!(
            e.max_state_error.is_some_and(|x| x <= 1e-4),
            "episode {}: {:?}",
            e.index,
            e.max_state_error
        );
        assert_eq!(e.flag_mismatches, 0);
        assert!(e.pass);
    }
    let short = Tolerance {
        max_error: 1e-4,
        steps: Some(50),
    };
    let r = replay_cpu(&t, Precision::F32, short).unwrap();
    assert!(r.pass, "{:#?}", r.episodes);
}

/// The replay must be able to fail: perturb one recorded observation by 1e-6 and the f64 check
/// (1e-9) must catch it at exactly that episode.
#[test]
fn perturbed_trace_fails_f64_replay() {
    let mut t = trace();
    let obs = t.episodes[3]["steps"]["obs"][10][4].as_f64().unwrap();
    t.episodes[3]["steps"]["obs"][10][4] = serde_json::json!(obs + 1e-6);
    let r = replay_cpu(
        &t,
        Precision::F64,
        Tolerance::default_for(t.env, Precision::F64),
    )
    .unwrap();
    assert!(!r.pass);
    let failed: Vec<usize> = r
        .episodes
        .iter()
        .filter(|e| !e.pass)
        .map(|e| e.index)
        .collect();
    assert_eq!(failed, vec![3]);
}
