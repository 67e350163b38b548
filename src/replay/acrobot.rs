//! Acrobot-v1 trace replay: start from the recorded (f32-rounded) reset state, feed the recorded
//! actions, compare state, obs, reward and flags at every step (envs.md §A, reference README).

use super::{max_abs_diff, Tolerance};
use crate::envs::acrobot::{self, RewardKind, MAX_EPISODE_STEPS};
use crate::envs::Precision;
use crate::math::Real;
use crate::trace::{json, EpisodeReport};
use serde_json::Value;

/// Angle difference wrapped into [−π, π], so that −π vs +π counts as equal.
fn angle_diff(a: f64, b: f64) -> f64 {
    let tau = std::f64::consts::TAU;
    let d = (a - b).rem_euclid(tau);
    d.min(tau - d)
}

/// The columns of one recorded Acrobot episode.
pub struct AcrobotEpisode {
    pub seed: i64,
    pub policy: String,
    pub reset_state: [f64; 4],
    pub reset_obs: Vec<f64>,
    pub actions: Vec<u32>,
    pub obs: Vec<Vec<f64>>,
    pub rewards: Vec<f64>,
    pub terminated: Vec<bool>,
    pub truncated: Vec<bool>,
    pub states: Vec<Vec<f64>>,
}

impl AcrobotEpisode {
    pub fn parse(ep: &Value) -> Result<AcrobotEpisode, String> {
        let reset = json::f64_vec(ep, &["reset", "state"])?;
        let reset_state: [f64; 4] = reset
            .as_slice()
            .try_into()
            .map_err(|_| format!("reset.state has {} values, expected 4", reset.len()))?;
        let actions = json::f64_vec(ep, &["steps", "action"])?
            .into_iter()
            .enumerate()
            .map(|(t, a)| {
                if a == 0.0 || a == 1.0 || a == 2.0 {
                    Ok(a as u32)
                } else {
                    Err(format!("steps.action[{t}] = {a} is not 0, 1 or 2"))
                }
            })
            .collect::<Result<Vec<_>, _>>()?;
        let n = actions.len();
        json::check_length(ep, n)?;
        let (seed, policy) = json::seed_and_policy(ep)?;
        let e = AcrobotEpisode {
            seed,
            policy,
            reset_state,
            reset_obs: json::f64_vec(ep, &["reset_obs"])?,
            obs: json::f64_rows(ep, &["steps", "obs"], acrobot::OBS_DIM)?,
            rewards: json::f64_vec(ep, &["steps", "reward"])?,
            terminated: json::bool_vec(ep, &["steps", "terminated"])?,
            truncated: json::bool_vec(ep, &["steps", "truncated"])?,
            states: json::f64_rows(ep, &["steps", "state"], 4)?,
            actions,
        };
        for (name, len) in [
            ("obs", e.obs.len()),
            ("reward", e.rewards.len()),
            ("terminated", e.terminated.len()),
            ("truncated", e.truncated.len()),
            ("state", e.states.len()),
        ] {
            if len != n {
                return Err(format!(
                    "steps.{name} has {len} rows but steps.action has {n}"
                ));
            }
        }
        json::check_return(ep, &e.rewards)?;
        if e.reset_obs.len() != acrobot::OBS_DIM {
            return Err(format!(
                "reset_obs has {} values, expected {}",
                e.reset_obs.len(),
                acrobot::OBS_DIM
            ));
        }
        Ok(e)
    }
}

/// Replay one episode in f64 or f32 on the CPU.
pub fn replay_episode(
    index: usize,
    ep: &Value,
    precision: Precision,
    tol: Tolerance,
) -> Result<EpisodeReport, String> {
    let e = AcrobotEpisode::parse(ep)?;
    Ok(match precision {
        Precision::F64 => run::<f64>(index, &e, tol),
        Precision::F32 => run::<f32>(index, &e, tol),
    })
}

/// Compare one step's outputs with the trace; returns (obs, state, reward) errors and whether the
/// flags match.
pub fn compare_step(
    e: &AcrobotEpisode,
    t: usize,
    state: [f64; 4],
    obs: &[f32],
    reward: f64,
    terminated: bool,
) -> (f64, f64, f64, bool) {
    let obs64: Vec<f64> = obs.iter().map(|&x| x as f64).collect();
    let obs_err = max_abs_diff(&obs64, &e.obs[t]);
    let rs = &e.states[t];
    let state_err = angle_diff(state[0], rs[0])
        .max(angle_diff(state[1], rs[1]))
        .max(max_abs_diff(&state[2..], &rs[2..]));
    let reward_err = (reward - e.rewards[t]).abs();
    let truncated = !terminated && t + 1 >= MAX_EPISODE_STEPS as usize;
    let flags_ok = terminated == e.terminated[t] && truncated == e.truncated[t];
    (obs_err, state_err, reward_err, flags_ok)
}

/// Replay every episode through the WGSL Acrobot (`shaders/acrobot.wgsl`, f32), all episodes in
/// one dispatch, and compare exactly as the CPU replay does.
pub fn replay_wgpu(eps: &[AcrobotEpisode], tol: Tolerance) -> anyhow::Result<Vec<EpisodeReport>> {
    let window = |e: &AcrobotEpisode| tol.steps.unwrap_or(usize::MAX).min(e.actions.len());
    let resets: Vec<[f32; 4]> = eps
        .iter()
        .map(|e| e.reset_state.map(|x| x as f32))
        .collect();
    let actions: Vec<Vec<u32>> = eps
        .iter()
        .map(|e| e.actions[..window(e)].to_vec())
        .collect();
    let probe = crate::backend::wgpu::probe::Probe::open(8)?;
    let out = crate::backend::wgpu::replay_acrobot_f32_wgpu(
        &probe,
        &resets,
        &actions,
        RewardKind::Gymnasium,
    )?;
    Ok(eps
        .iter()
        .zip(out)
        .enumerate()
        .map(|(index, (e, rep))| {
            let s0 = e.reset_state.map(|x| x as f32);
            let reset_obs: Vec<f64> = acrobot::observe(s0).iter().map(|&x| x as f64).collect();
            let mut acc = Accumulator::new(max_abs_diff(&reset_obs, &e.reset_obs));
            for t in 0..rep.states.len() {
                let state = rep.states[t].map(|x| x as f64);
                acc.add(compare_step(
                    e,
                    t,
                    state,
                    &rep.obs[t],
                    rep.rewards[t] as f64,
                    rep.terminated[t],
                ));
            }
            acc.report(index, e, window(e), tol)
        })
        .collect())
}

/// Running maxima of one episode's errors.
struct Accumulator {
    obs: f64,
    state: f64,
    reward: f64,
    mismatches: usize,
}

impl Accumulator {
    fn new(reset_obs_error: f64) -> Self {
        Self {
            obs: reset_obs_error,
            state: 0.0,
            reward: 0.0,
            mismatches: 0,
        }
    }

    fn add(&mut self, (o, s, r, flags_ok): (f64, f64, f64, bool)) {
        self.obs = self.obs.max(o);
        self.state = self.state.max(s);
        self.reward = self.reward.max(r);
        self.mismatches += usize::from(!flags_ok);
    }

    fn report(
        &self,
        index: usize,
        e: &AcrobotEpisode,
        window: usize,
        tol: Tolerance,
    ) -> EpisodeReport {
        EpisodeReport {
            index,
            seed: e.seed,
            policy: e.policy.clone(),
            length: e.actions.len(),
            steps_compared: window,
            max_obs_error: self.obs,
            max_state_error: Some(self.state),
            max_reward_error: self.reward,
            flag_mismatches: self.mismatches,
            pass: self.obs <= tol.max_error
                && self.state <= tol.max_error
                && self.reward <= tol.max_error
                && self.mismatches == 0,
            note: None,
        }
    }
}

fn run<R: Real>(index: usize, e: &AcrobotEpisode, tol: Tolerance) -> EpisodeReport {
    let window = tol.steps.unwrap_or(usize::MAX).min(e.actions.len());
    // The recorded reset state is already f32-rounded; both precisions start from it exactly.
    let mut s: [R; 4] = e.reset_state.map(R::lit);
    let reset_obs: Vec<f64> = acrobot::observe(s).iter().map(|&x| x as f64).collect();
    let mut acc = Accumulator::new(max_abs_diff(&reset_obs, &e.reset_obs));
    for t in 0..window {
        let torque = R::lit(acrobot::AVAIL_TORQUE[e.actions[t] as usize]);
        s = acrobot::step_state(s, torque);
        let terminated = acrobot::height(s) > R::lit(1.0);
        let reward = acrobot::reward(RewardKind::Gymnasium, s, terminated).to_f64();
        let obs = acrobot::observe(s);
        acc.add(compare_step(
            e,
            t,
            s.map(|x| x.to_f64()),
            &obs,
            reward,
            terminated,
        ));
    }
    acc.report(index, e, window, tol)
}
