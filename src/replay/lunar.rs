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
//! (envs.md §C.11, §D), so its end step is not compared. For the same reason a trace is judged
//! by how many of its episodes miss these criteria (`super::trace_passes`), not by every one.

use crate::backend::wgpu::lunar::ReplayReset;
use crate::envs::lunar_lander::consts::{CHUNKS, MAX_EPISODE_STEPS, OBS_DIM};
use crate::envs::lunar_lander::heuristic;
use crate::envs::lunar_lander::lander::{Action, Lander};
use crate::envs::lunar_lander::physics::{Model, Terrain};
use crate::envs::lunar_lander::LunarOptions;
use crate::rng::{u32_to_unit_f32, Philox, Purpose};
use crate::trace::json::{
    bool_vec, check_length, check_return, f64_rows, f64_vec, field, seed_and_policy,
};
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
    let (seed, policy) = seed_and_policy(ep)?;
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
    check_length(ep, n)?;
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
    let ret = check_return(ep, &reward)?;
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

/// One recorded episode being replayed: what to feed the env at each step, and the running
/// errors against the trace. The CPU replay (`replay_episode`) and the WGSL one
/// (`replay_wgpu`, all episodes as instances of one batch) both drive it.
pub struct EpisodeReplay {
    continuous: bool,
    r: Recorded,
    window: usize,
    heuristic_policy: bool,
    limit: usize,
    extra: Philox,
    obs: [f32; OBS_DIM],
    steps: usize,
    ret: f64,
    max_obs: f64,
    max_state: Option<f64>,
    max_reward: f64,
    flag_mismatches: usize,
    last: (f64, bool, bool, f64),
    ended: bool,
}

impl EpisodeReplay {
    /// Parse episode `episode` of a trace (LunarLanderContinuous-v3 when `continuous`).
    pub fn new(continuous: bool, episode: &Value) -> Result<Self, String> {
        let r = parse(continuous, episode)?;
        let window = first_contact(&r);
        let n = r.actions.len();
        let heuristic_policy = r.policy == "heuristic";
        // Beyond the trace: heuristic episodes run on (Philox dispersion keyed by the seed) until
        // they end; other policies need only END_STEP_TOLERANCE more steps to be judged.
        let limit = if heuristic_policy {
            MAX_EPISODE_STEPS as usize
        } else {
            n + END_STEP_TOLERANCE
        };
        let extra = Philox::new(r.seed as u64).derive(0x4C4E_4452);
        Ok(EpisodeReplay {
            continuous,
            r,
            window,
            heuristic_policy,
            limit,
            extra,
            obs: [0.0; OBS_DIM],
            steps: 0,
            ret: 0.0,
            max_obs: 0.0,
            max_state: None,
            max_reward: 0.0,
            flag_mismatches: 0,
            last: (0.0, false, false, 0.0),
            ended: false,
        })
    }

    /// The recorded reset: terrain heights, initial force, the hidden step's dispersion.
    pub fn reset_draws(&self) -> ReplayReset {
        ReplayReset {
            heights: self.r.heights,
            force: self.r.force,
            dispersion: self.r.reset_dispersion,
        }
    }

    /// The trace's first step with a contact event (its length if none).
    pub fn first_contact(&self) -> usize {
        self.window
    }

    /// The env's first observation, compared with the trace's.
    pub fn start(&mut self, obs0: [f32; OBS_DIM]) {
        self.max_obs = obs0
            .iter()
            .zip(self.r.reset_obs.iter())
            .map(|(a, b)| (*a as f64 - b).abs())
            .fold(0.0f64, f64::max);
        self.obs = obs0;
    }

    /// The next step's action and dispersion draws, or `None` when the replay of this episode
    /// is over: the trace's until first contact; then a heuristic episode's controller on this
    /// env's observation; past the trace's end, its last action and Philox dispersion.
    pub fn next_input(&self) -> Option<(Action, [f64; 2])> {
        if self.ended || self.steps >= self.limit {
            return None;
        }
        let (t, n) = (self.steps, self.r.actions.len());
        let action = if self.heuristic_policy && t >= self.window {
            if self.continuous {
                let a = heuristic::continuous(&self.obs);
                Action::Continuous([a[0] as f64, a[1] as f64])
            } else {
                Action::Discrete(heuristic::discrete(&self.obs))
            }
        } else if t < n {
            self.r.actions[t]
        } else {
            self.r.actions[n - 1]
        };
        let d = if t < n {
            self.r.dispersion[t]
        } else {
            let u = self.extra.u32x4(0, t as u32, Purpose::Dispersion, 0);
            [
                -1.0 + 2.0 * u32_to_unit_f32(u[0]) as f64,
                -1.0 + 2.0 * u32_to_unit_f32(u[1]) as f64,
            ]
        };
        Some((action, d))
    }

    /// The result of the step `next_input` gave: its observation, reward and termination, and
    /// where the env can tell, the hull's [x, y, angle, vx, vy, ω] (the trace's `lander`).
    pub fn record(
        &mut self,
        obs: [f32; OBS_DIM],
        reward: f64,
        terminated: bool,
        hull: Option<[f64; 6]>,
    ) {
        let t = self.steps;
        let n = self.r.actions.len();
        self.steps += 1;
        self.ret += reward;
        let truncated = !terminated && self.steps >= MAX_EPISODE_STEPS as usize;
        if t < self.window {
            for (a, b) in obs.iter().zip(self.r.obs[t].iter()) {
                self.max_obs = self.max_obs.max((*a as f64 - b).abs());
            }
            self.max_reward = self.max_reward.max((reward - self.r.reward[t]).abs());
            if let (Some(l), Some(mine)) = (&self.r.lander, hull) {
                let worst = mine.iter().zip(l[t].iter()).map(|(a, b)| (a - b).abs());
                let prev = self.max_state.unwrap_or(0.0);
                self.max_state = Some(worst.fold(prev, f64::max));
            }
        }
        if t < n && (terminated != self.r.terminated[t] || truncated != self.r.truncated[t]) {
            self.flag_mismatches += 1;
        }
        self.obs = obs;
        self.last = (reward, terminated, truncated, obs[0] as f64);
        self.ended = terminated || truncated;
    }

    /// The verdict (see the module docs) as episode `index` of the report.
    pub fn report(self, index: usize) -> EpisodeReport {
        let r = &self.r;
        let n = r.actions.len();
        let mine = Ending::of(self.last.0, self.last.1, self.last.2, self.last.3);
        let t_last = n - 1;
        let theirs = Ending::of(
            r.reward[t_last],
            r.terminated[t_last],
            r.truncated[t_last],
            r.obs[t_last][0],
        );
        let obs_ok = self.max_obs <= OBS_TOLERANCE;
        let end_ok = mine == theirs
            && if self.heuristic_policy {
                (self.ret - r.ret).abs() <= HEURISTIC_RETURN_TOLERANCE
            } else {
                self.steps.abs_diff(n) <= END_STEP_TOLERANCE
            };
        // Steps counted from 1, as `length` counts them; the reset's observation is compared too.
        let compared = if self.window < n {
            format!(
                "obs compared at reset and over the {} steps before the first contact (step {})",
                self.window,
                self.window + 1
            )
        } else {
            format!("obs compared at reset and over all {n} steps (no contact)")
        };
        let note = format!(
            "{} after {} steps, return {:.2}; trace {} after {n} steps, return {:.2}; {compared}",
            mine.name(),
            self.steps,
            self.ret,
            theirs.name(),
            r.ret,
        );
        EpisodeReport {
            index,
            seed: r.seed,
            policy: r.policy.clone(),
            length: n,
            steps_compared: self.window.min(n),
            max_obs_error: self.max_obs,
            max_state_error: self.max_state,
            max_reward_error: self.max_reward,
            flag_mismatches: self.flag_mismatches,
            pass: obs_ok && end_ok,
            note: Some(note),
        }
    }
}

/// Replay episode `index` of a LunarLander trace through this env (see the module docs).
pub fn replay_episode(
    continuous: bool,
    index: usize,
    episode: &Value,
    options: &LunarOptions,
) -> Result<EpisodeReport, String> {
    let mut ep = EpisodeReplay::new(continuous, episode)?;
    let draws = ep.reset_draws();
    let model = Model::new();
    let terrain = Terrain::from_heights(&draws.heights).map_err(|e| e.to_string())?;
    let mut lander = Lander::new(&model, terrain, draws.force, None);
    ep.start(lander.reset_step(&model, options, continuous, draws.dispersion));
    while let Some((action, d)) = ep.next_input() {
        let res = lander.step(&model, options, action, d);
        let (p, angle) = lander.world.hull_origin(&model);
        let h = &lander.world.bodies[0];
        let hull = [p[0], p[1], angle, h.v[0], h.v[1], h.w].map(|x| x as f64);
        ep.record(res.obs, res.reward, res.terminated, Some(hull));
    }
    Ok(ep.report(index))
}

/// Replay the episodes `eps` at once on the WGSL lander: episode i is instance i, fed the trace's
/// reset draws, actions and dispersion (`LunarActions::Replay`), one step per collect, so that
/// after first contact a heuristic episode's controller sees the device's observation, as the
/// CPU replay's sees the CPU's. The device keeps the hull's state to itself, so the state
/// error is not compared here (`None`), and its rewards come back as f32.
pub fn replay_wgpu(
    ctx: crate::backend::wgpu::device::GpuContext,
    continuous: bool,
    mut eps: Vec<EpisodeReplay>,
) -> anyhow::Result<Vec<EpisodeReport>> {
    use crate::backend::wgpu::lunar::{ReplayStep, WgpuLunar};
    use crate::backend::{Backend, BackendConfig, Policy};
    use crate::envs::{EnvId, EnvOptions};
    // The first step's action is chosen before the first observation is back; only a heuristic
    // episode in contact at its first step would need it, which a lander dropped from the top of
    // the screen cannot be.
    if let Some(i) = eps.iter().position(|e| e.heuristic_policy && e.window == 0) {
        anyhow::bail!("episode {i}: a heuristic episode in contact at its first step cannot be replayed on the wgpu backend");
    }
    let n = eps.len();
    anyhow::ensure!(n > 0, "the trace has no episodes");
    let config = BackendConfig {
        env: if continuous {
            EnvId::LunarLanderContinuous
        } else {
            EnvId::LunarLander
        },
        env_options: EnvOptions::default(),
        num_envs: n,
        seed: 0,
        policy: Policy::Random,
        gamma: 0.99,
    };
    let resets: Vec<ReplayReset> = eps.iter().map(EpisodeReplay::reset_draws).collect();
    let mut gpu = WgpuLunar::replay(ctx, &config, &resets)?;
    // What an instance whose episode is over takes while the others go on.
    let idle = ReplayStep {
        action: if continuous {
            Action::Continuous([0.0, 0.0])
        } else {
            Action::Discrete(0)
        },
        dispersion: [0.0, 0.0],
    };
    let mut first = true;
    loop {
        let inputs: Vec<Option<(Action, [f64; 2])>> =
            eps.iter().map(EpisodeReplay::next_input).collect();
        if inputs.iter().all(Option::is_none) {
            break;
        }
        let steps: Vec<ReplayStep> = inputs
            .iter()
            .map(|x| match x {
                Some((action, dispersion)) => ReplayStep {
                    action: *action,
                    dispersion: *dispersion,
                },
                None => idle,
            })
            .collect();
        gpu.set_replay_steps(&steps);
        let r = gpu.collect(1)?;
        let row = |v: &[f32], i: usize| -> [f32; OBS_DIM] {
            let mut o = [0.0; OBS_DIM];
            o.copy_from_slice(&v[i * OBS_DIM..(i + 1) * OBS_DIM]);
            o
        };
        for (i, ep) in eps.iter_mut().enumerate() {
            if first {
                ep.start(row(&r.obs, i));
            }
            if inputs[i].is_some() {
                let terminated = r.terminated[i] != 0;
                ep.record(row(&r.next_obs, i), r.rewards[i] as f64, terminated, None);
            }
        }
        first = false;
    }
    Ok(eps
        .into_iter()
        .enumerate()
        .map(|(i, e)| e.report(i))
        .collect())
}
