//! Replay of recorded Gymnasium LunarLander episodes (`vec-train-trace/1`, reference README):
//! the trace's terrain draws, initial force and every step's dispersion draws are fed to the
//! project's env, so the two run the same episode.
//!
//! Criteria: until the first contact event the observations agree to 1e-3 (this covers the
//! reset step, motors, engines and dispersion). Every episode is judged against the trace's own
//! outcome: `fixed`/`random` episodes end the same way (landed, crashed, out of bounds or
//! truncated) within ±3 steps; `heuristic` episodes end the same way as the trace's with a return
//! within ±15 — Gymnasium's heuristic crashes or leaves the screen on a few percent of seeds, and
//! reproducing that is a pass. After first contact a heuristic episode is run closed loop (the
//! controller sees this env's observations), because contact phases only agree statistically
//! (envs.md §C.11, §D), so its end step is not compared.

use crate::envs::lunar_lander::consts::{CHUNKS, OBS_DIM};
use crate::envs::lunar_lander::heuristic;
use crate::envs::lunar_lander::lander::{Action, Lander};
use crate::envs::lunar_lander::physics::{Model, Terrain};
use crate::envs::lunar_lander::LunarOptions;
use crate::rng::{u32_to_unit_f32, Philox, Purpose};
use crate::trace::json::{bool_vec, f64_rows, f64_vec, field};
use crate::trace::EpisodeReport;
use serde_json::Value;

/// Observation tolerance until the first contact event.
pub const OBS_TOLERANCE: f64 = 1e-3;
/// How far (steps) a crash may move.
pub const END_STEP_TOLERANCE: usize = 3;
/// How far a heuristic return may move.
pub const HEURISTIC_RETURN_TOLERANCE: f64 = 15.0;

/// How an episode ended.
#[derive(Clone, Copy, Debug, PartialEq, Eq)]
pub enum Ending {
    Landed,
    Crashed,
    OutOfBounds,
    Truncated,
    /// Still running when the replay stopped.
    Running,
}

impl Ending {
    fn of(reward: f64, terminated: bool, truncated: bool, obs0: f64) -> Ending {
        if terminated && reward == 100.0 {
            Ending::Landed
        } else if terminated && obs0.abs() >= 1.0 {
            Ending::OutOfBounds
        } else if terminated {
            Ending::Crashed
        } else if truncated {
            Ending::Truncated
        } else {
            Ending::Running
        }
    }

    fn name(self) -> &'static str {
        match self {
            Ending::Landed => "landed",
            Ending::Crashed => "crashed",
            Ending::OutOfBounds => "out of bounds",
            Ending::Truncated => "truncated",
            Ending::Running => "still running",
        }
    }
}

fn fixed<const N: usize>(v: &Value, path: &[&str]) -> Result<[f64; N], String> {
    let x = f64_vec(v, path)?;
    let n = x.len();
    let arr: [f64; N] = x
        .try_into()
        .map_err(|_| format!("\"{}\" has {n} numbers, expected {N}", path.join(".")))?;
    if let Some(k) = arr.iter().position(|x| !x.is_finite()) {
        return Err(format!("\"{}\"[{k}] is not finite", path.join(".")));
    }
    Ok(arr)
}

/// The recorded episode, parsed and checked.
struct Recorded {
    seed: i64,
    policy: String,
    heights: [f64; CHUNKS + 1],
    force: [f64; 2],
    reset_dispersion: [f64; 2],
    reset_obs: [f64; OBS_DIM],
    actions: Vec<Action>,
    dispersion: Vec<[f64; 2]>,
    obs: Vec<Vec<f64>>,
    reward: Vec<f64>,
    terminated: Vec<bool>,
    truncated: Vec<bool>,
    lander: Option<Vec<Vec<f64>>>,
    ret: f64,
}

fn parse(continuous: bool, ep: &Value) -> Result<Recorded, String> {
    let seed = field(ep, &["seed"])?
        .as_i64()
        .ok_or("\"seed\" is not an integer")?;
    let policy = field(ep, &["policy"])?
        .as_str()
        .ok_or("\"policy\" is not a string")?
        .to_string();
    let heights = fixed::<{ CHUNKS + 1 }>(ep, &["reset", "terrain_heights"])?;
    Terrain::from_heights(&heights).map_err(|e| format!("reset.terrain_heights: {e}"))?;
    let force = fixed::<2>(ep, &["reset", "initial_force"])?;
    let reset_dispersion = fixed::<2>(ep, &["reset", "dispersion"])?;
    let reset_obs = fixed::<OBS_DIM>(ep, &["reset_obs"])?;
    let acts = field(ep, &["steps", "action"])?
        .as_array()
        .ok_or("\"steps.action\" is not an array")?;
    let actions = if continuous {
        f64_rows(ep, &["steps", "action"], 2)?
            .into_iter()
            .enumerate()
            .map(|(t, a)| {
                if a.iter().any(|x| x.is_nan()) {
                    Err(format!("\"steps.action\"[{t}] is NaN"))
                } else {
                    Ok(Action::Continuous([a[0], a[1]]))
                }
            })
            .collect::<Result<Vec<_>, _>>()?
    } else {
        acts.iter()
            .enumerate()
            .map(|(t, a)| match a.as_u64() {
                Some(k) if k < 4 => Ok(Action::Discrete(k as u32)),
                _ => Err(format!("\"steps.action\"[{t}] is not an action in 0..4")),
            })
            .collect::<Result<Vec<_>, _>>()?
    };
    let dispersion = f64_rows(ep, &["steps", "dispersion"], 2)?
        .into_iter()
        .map(|d| [d[0], d[1]])
        .collect::<Vec<_>>();
    let obs = f64_rows(ep, &["steps", "obs"], OBS_DIM)?;
    let reward = f64_vec(ep, &["steps", "reward"])?;
    let terminated = bool_vec(ep, &["steps", "terminated"])?;
    let truncated = bool_vec(ep, &["steps", "truncated"])?;
    let lander = f64_rows(ep, &["steps", "lander"], 6).ok();
    let n = actions.len();
    if n == 0 {
        return Err("the episode has no steps".into());
    }
    for (name, len) in [
        ("dispersion", dispersion.len()),
        ("obs", obs.len()),
        ("reward", reward.len()),
        ("terminated", terminated.len()),
        ("truncated", truncated.len()),
    ] {
        if len != n {
            return Err(format!(
                "\"steps.{name}\" has {len} rows but \"steps.action\" has {n}"
            ));
        }
    }
    let ret = field(ep, &["return"])?
        .as_f64()
        .ok_or("\"return\" is not a number")?;
    Ok(Recorded {
        seed,
        policy,
        heights,
        force,
        reset_dispersion,
        reset_obs,
        actions,
        dispersion,
        obs,
        reward,
        terminated,
        truncated,
        lander: lander.filter(|l| l.len() == n),
        ret,
    })
}

/// The first step whose result shows a contact event in the trace: a leg flag, or a termination
/// that is not out of bounds (the hull touched, or the lander fell asleep on the ground).
fn first_contact(r: &Recorded) -> usize {
    (0..r.obs.len())
        .find(|&t| {
            r.obs[t][6] != 0.0 || r.obs[t][7] != 0.0 || (r.terminated[t] && r.obs[t][0].abs() < 1.0)
        })
        .unwrap_or(r.obs.len())
}

/// Replay episode `index` of a LunarLander trace through this env (see the module docs).
pub fn replay_episode(
    continuous: bool,
    index: usize,
    episode: &Value,
    options: &LunarOptions,
) -> Result<EpisodeReport, String> {
    let r = parse(continuous, episode)?;
    let model = Model::new();
    let terrain = Terrain::from_heights(&r.heights).map_err(|e| e.to_string())?;
    let mut lander = Lander::new(&model, terrain, r.force, None);
    let obs0 = lander.reset_step(&model, options, continuous, r.reset_dispersion);
    let window = first_contact(&r);
    let n = r.actions.len();
    let heuristic_policy = r.policy == "heuristic";

    let mut max_obs = obs0
        .iter()
        .zip(r.reset_obs.iter())
        .map(|(a, b)| (*a as f64 - b).abs())
        .fold(0.0f64, f64::max);
    let (mut max_state, mut max_reward) = (0.0f64, 0.0f64);
    let mut flag_mismatches = 0;
    let mut ret = 0.0f64;
    let mut obs = obs0;
    let mut steps = 0usize;
    let mut last = (0.0f64, false, false, 0.0f64);
    // Beyond the trace: heuristic episodes run on (Philox dispersion keyed by the seed) until
    // they end; other policies need only END_STEP_TOLERANCE more steps to be judged.
    let limit = if heuristic_policy {
        crate::envs::lunar_lander::consts::MAX_EPISODE_STEPS as usize
    } else {
        n + END_STEP_TOLERANCE
    };
    let extra = Philox::new(r.seed as u64).derive(0x4C4E_4452);
    while steps < limit {
        let t = steps;
        let action = if heuristic_policy && t >= window {
            if continuous {
                let a = heuristic::continuous(&obs);
                Action::Continuous([a[0] as f64, a[1] as f64])
            } else {
                Action::Discrete(heuristic::discrete(&obs))
            }
        } else if t < n {
            r.actions[t]
        } else {
            r.actions[n - 1]
        };
        let d = if t < n {
            r.dispersion[t]
        } else {
            let u = extra.u32x4(0, t as u32, Purpose::Dispersion, 0);
            [
                -1.0 + 2.0 * u32_to_unit_f32(u[0]) as f64,
                -1.0 + 2.0 * u32_to_unit_f32(u[1]) as f64,
            ]
        };
        let res = lander.step(&model, options, action, d);
        steps += 1;
        ret += res.reward;
        let truncated = !res.terminated
            && steps >= crate::envs::lunar_lander::consts::MAX_EPISODE_STEPS as usize;
        if t < window {
            for (a, b) in res.obs.iter().zip(r.obs[t].iter()) {
                max_obs = max_obs.max((*a as f64 - b).abs());
            }
            max_reward = max_reward.max((res.reward - r.reward[t]).abs());
            if let Some(l) = &r.lander {
                let (p, angle) = lander.world.hull_origin(&model);
                let h = &lander.world.bodies[0];
                let mine = [p[0], p[1], angle, h.v[0], h.v[1], h.w];
                for (a, b) in mine.iter().zip(l[t].iter()) {
                    max_state = max_state.max((*a as f64 - b).abs());
                }
            }
        }
        if t < n && (res.terminated != r.terminated[t] || truncated != r.truncated[t]) {
            flag_mismatches += 1;
        }
        obs = res.obs;
        last = (res.reward, res.terminated, truncated, res.obs[0] as f64);
        if res.terminated || truncated {
            break;
        }
    }
    let mine = Ending::of(last.0, last.1, last.2, last.3);
    let t_last = n - 1;
    let theirs = Ending::of(
        r.reward[t_last],
        r.terminated[t_last],
        r.truncated[t_last],
        r.obs[t_last][0],
    );
    let obs_ok = max_obs <= OBS_TOLERANCE;
    let end_ok = mine == theirs
        && if heuristic_policy {
            (ret - r.ret).abs() <= HEURISTIC_RETURN_TOLERANCE
        } else {
            steps.abs_diff(n) <= END_STEP_TOLERANCE
        };
    let note = format!(
        "{} after {steps} steps, return {ret:.2}; trace {} after {n} steps, return {:.2}; \
         obs compared over {} steps (first contact at step {window})",
        mine.name(),
        theirs.name(),
        r.ret,
        window.min(n) + 1
    );
    Ok(EpisodeReport {
        index,
        seed: r.seed,
        policy: r.policy,
        length: n,
        steps_compared: window.min(n),
        max_obs_error: max_obs,
        max_state_error: max_state,
        max_reward_error: max_reward,
        flag_mismatches,
        pass: obs_ok && end_ok,
        note: Some(note),
    })
}
