//! Replay of the recorded Gymnasium LunarLander traces (`tests/data/traces/`): obs within 1e-3
//! until first contact, then each episode's ending as the trace's own (crash / out of bounds /
//! landed / truncated) within ±3 steps, heuristic episodes with a return within ±15 — including
//! the heuristic episodes on which Gymnasium itself crashes or leaves the screen. A trace passes
//! while no more of its episodes miss than contact chaos explains (`replay::trace_passes`).

mod common;

use vec_train::envs::lunar_lander::LunarOptions;
use vec_train::envs::EnvId;
use vec_train::replay::lunar::replay_episode;
use vec_train::replay::{lunar_misses_allowed, trace_passes};
use vec_train::trace::Trace;

fn replay_file(name: &str, continuous: bool) {
    let path = common::reference("traces").join(name);
    let trace = Trace::load(&path).unwrap_or_else(|e| panic!("{e}"));
    let want = if continuous {
        EnvId::LunarLanderContinuous
    } else {
        EnvId::LunarLander
    };
    assert_eq!(trace.env, want);
    let opts = LunarOptions::default();
    let mut failures = Vec::new();
    let mut reports = Vec::new();
    for (i, ep) in trace.episodes.iter().enumerate() {
        let r = replay_episode(continuous, i, ep, &opts).unwrap_or_else(|e| panic!("{e}"));
        println!(
            "{name} #{i} seed {} {:9}: obs err {:.2e} over {} steps, state err {:?}, \
             reward err {:.2e}, {}",
            r.seed,
            r.policy,
            r.max_obs_error,
            r.steps_compared,
            r.max_state_error,
            r.max_reward_error,
            r.note.as_deref().unwrap_or("")
        );
        assert!(r.steps_compared > 0);
        if !r.pass {
            failures.push(format!("#{i} ({} seed {})", r.policy, r.seed));
        }
        reports.push(r);
    }
    // The trace's verdict: after first contact the landers agree statistically, so a few
    // episodes may miss (vec_train::replay::trace_passes; docs/envs.md §D).
    assert!(
        trace_passes(want, &reports),
        "{name}: {} of {} episodes missing, more than the {} allowed: {failures:?}",
        failures.len(),
        reports.len(),
        lunar_misses_allowed(reports.len())
    );
}

#[test]
fn discrete_trace_replays() {
    replay_file("lunar-lander-v3.json", false);
}

#[test]
fn continuous_trace_replays() {
    replay_file("lunar-lander-continuous-v3.json", true);
}

/// A trace whose terrain is malformed is a clear error, not a panic.
#[test]
fn malformed_terrain_is_an_error() {
    let path = common::reference("traces/lunar-lander-v3.json");
    let trace = Trace::load(&path).unwrap_or_else(|e| panic!("{e}"));
    let opts = LunarOptions::default();
    let mut ep = trace.episodes[0].clone();
    ep["reset"]["terrain_heights"][4] = serde_json::json!(-1.0);
    let err = replay_episode(false, 0, &ep, &opts).unwrap_err();
    assert!(err.contains("terrain"), "{err}");
    let mut ep = trace.episodes[0].clone();
    ep["reset"]["terrain_heights"] = serde_json::json!([1.0, 2.0]);
    let err = replay_episode(false, 0, &ep, &opts).unwrap_err();
    assert!(err.contains("terrain_heights"), "{err}");
    let mut ep = trace.episodes[0].clone();
    ep["steps"]["action"][0] = serde_json::json!(7);
    assert!(replay_episode(false, 0, &ep, &opts).is_err());
}

/// The ending is judged against the trace's own: a heuristic episode that Gymnasium crashed
/// (recorded on seed 120 of the discrete trace) fails once the trace is edited to say it landed,
/// and a landed one fails once the trace says it crashed.
#[test]
fn heuristic_endings_are_judged_against_the_trace() {
    let path = common::reference("traces/lunar-lander-v3.json");
    let trace = Trace::load(&path).unwrap_or_else(|e| panic!("{e}"));
    let opts = LunarOptions::default();
    let mut crashed = 0;
    for (i, ep) in trace.episodes.iter().enumerate() {
        if ep["policy"] != "heuristic" {
            continue;
        }
        let n = ep["length"].as_u64().unwrap() as usize;
        let landed = ep["steps"]["reward"][n - 1].as_f64() == Some(100.0);
        assert!(replay_episode(false, i, ep, &opts).unwrap().pass, "#{i}");
        // The last reward and the return with it (a return that is not the rewards' sum is
        // refused as a malformed episode).
        let mut edited = ep.clone();
        let new = if landed { -100.0 } else { 100.0 };
        let last = ep["steps"]["reward"][n - 1].as_f64().unwrap();
        edited["steps"]["reward"][n - 1] = serde_json::json!(new);
        let ret = ep["return"].as_f64().unwrap();
        edited["return"] = serde_json::json!(ret - last + new);
        let r = replay_episode(false, i, &edited, &opts).unwrap();
        assert!(!r.pass, "#{i}: an edited ending must fail: {:?}", r.note);
        crashed += usize::from(!landed);
    }
    assert!(
        crashed >= 1,
        "the trace holds a heuristic episode that does not land"
    );
}

/// The first contact impulse is Box2D's: on the random / fixed-action episodes of both traces
/// (the trace's actions, open loop), the observation on the two steps after the first contact
/// event — the first steps whose contacts push back — stays as close to Gymnasium's as it was in
/// flight, near a few-ulp-nudged Box2D's own spread. Where a time of impact stops within its
/// tolerance band decides that impulse, so a search that stops elsewhere in the band than
/// `b2TimeOfImpact` fails here (docs/envs.md §D, "Where the gap to Box2D lies", has the figures).
#[test]
fn first_contact_impulses_match_box2d() {
    use vec_train::envs::lunar_lander::lander::Lander;
    use vec_train::envs::lunar_lander::physics::{Model, Terrain};
    use vec_train::replay::lunar::EpisodeReplay;
    let opts = LunarOptions::default();
    let model = Model::new();
    let mut errors = Vec::new();
    for (name, continuous) in [
        ("lunar-lander-v3.json", false),
        ("lunar-lander-continuous-v3.json", true),
    ] {
        let trace =
            Trace::load(&common::reference("traces").join(name)).unwrap_or_else(|e| panic!("{e}"));
        for ep in trace
            .episodes
            .iter()
            .filter(|ep| ep["policy"] != "heuristic")
        {
            let obs = |k: usize| -> Vec<f64> {
                ep["steps"]["obs"][k]
                    .as_array()
                    .unwrap()
                    .iter()
                    .map(|x| x.as_f64().unwrap())
                    .collect()
            };
            let n = ep["length"].as_u64().unwrap() as usize;
            let mut rep = EpisodeReplay::new(continuous, ep).unwrap();
            let w = rep.first_contact();
            if w + 2 >= n {
                continue;
            }
            let draws = rep.reset_draws();
            let terrain = Terrain::from_heights(&draws.heights).unwrap();
            let mut lander = Lander::new(&model, terrain, draws.force, None);
            rep.start(lander.reset_step(&model, &opts, continuous, draws.dispersion));
            let mut worst = 0.0f64;
            for k in 0..=w + 2 {
                let (action, dispersion) = rep.next_input().unwrap();
                let res = lander.step(&model, &opts, action, dispersion);
                if k > w {
                    let want = obs(k);
                    for (a, b) in res.obs[..6].iter().zip(&want) {
                        worst = worst.max((f64::from(*a) - b).abs());
                    }
                }
                rep.record(res.obs, res.reward, res.terminated, None);
            }
            errors.push(worst);
        }
    }
    errors.sort_by(f64::total_cmp);
    let shown: Vec<String> = errors.iter().map(|e| format!("{e:.2e}")).collect();
    println!("obs error on the two steps after first contact: {shown:?}");
    assert!(
        errors.len() >= 5,
        "too few contact episodes: {}",
        errors.len()
    );
    let median = errors[errors.len() / 2];
    assert!(
        median < 5e-5,
        "median observation error after first contact {median:.2e}: the contact impulses are not \
         Box2D's (docs/envs.md §D)"
    );
}
