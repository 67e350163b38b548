//! Open-loop replay of recorded Gymnasium episodes through the project's environments
//! (`vec-train replay`): the reset state (and for LunarLander the terrain, force and dispersion
//! draws) comes from the trace, the actions are fed as recorded, and every step is compared.
//! `acrobot` and `lunar` hold the per-env replayers (CPU and, for Acrobot, WGSL).

pub mod acrobot;
pub mod lunar;

use crate::envs::{EnvId, Precision};
use crate::trace::{EpisodeReport, Trace, TraceError};
use serde::Serialize;

/// Which tolerances a replay checks, and over how many steps of each episode.
#[derive(Clone, Copy, Debug, PartialEq, Serialize)]
pub struct Tolerance {
    /// Max |error| allowed on obs, state and reward.
    pub max_error: f64,
    /// Compare only the first `steps` steps of an episode (None: the whole episode).
    pub steps: Option<usize>,
}

impl Tolerance {
    /// The defaults of issue 2 / issue 4: Acrobot 1e-9 over whole episodes in f64, 1e-4 over the
    /// first 100 steps in f32; LunarLander 1e-3 until the first contact event.
    pub fn default_for(env: EnvId, precision: Precision) -> Tolerance {
        match (env, precision) {
            (EnvId::Acrobot, Precision::F64) => Tolerance {
                max_error: 1e-9,
                steps: None,
            },
            (EnvId::Acrobot, Precision::F32) => Tolerance {
                max_error: 1e-4,
                steps: Some(100),
            },
            _ => Tolerance {
                max_error: 1e-3,
                steps: None,
            },
        }
    }
}

/// The whole replay result.
#[derive(Clone, Debug, Serialize)]
pub struct ReplayReport {
    pub env: String,
    pub precision: String,
    pub backend: String,
    pub tolerance: Tolerance,
    pub pass: bool,
    pub episodes: Vec<EpisodeReport>,
}

impl ReplayReport {
    fn new(
        trace: &Trace,
        precision: &str,
        backend: &str,
        tolerance: Tolerance,
        episodes: Vec<EpisodeReport>,
    ) -> Self {
        ReplayReport {
            env: trace.env.to_string(),
            precision: precision.into(),
            backend: backend.into(),
            tolerance,
            pass: episodes.iter().all(|e| e.pass),
            episodes,
        }
    }
}

/// Every episode of `trace` parsed by `parse`, an error naming the first that fails.
fn parse_episodes<T>(
    trace: &Trace,
    parse: impl Fn(&serde_json::Value) -> Result<T, String>,
) -> Result<Vec<T>, TraceError> {
    trace
        .episodes
        .iter()
        .enumerate()
        .map(|(i, ep)| parse(ep).map_err(|why| trace.episode_error(i, why)))
        .collect()
}

/// Replay every episode of `trace` on the CPU.
pub fn replay_cpu(
    trace: &Trace,
    precision: Precision,
    tol: Tolerance,
) -> Result<ReplayReport, TraceError> {
    let mut episodes = Vec::with_capacity(trace.episodes.len());
    for (i, ep) in trace.episodes.iter().enumerate() {
        let rep = match trace.env {
            EnvId::Acrobot => acrobot::replay_episode(i, ep, precision, tol),
            EnvId::LunarLander | EnvId::LunarLanderContinuous => lunar::replay_episode(
                trace.env == EnvId::LunarLanderContinuous,
                i,
                ep,
                &crate::envs::lunar_lander::LunarOptions::default(),
            ),
        }
        .map_err(|why| trace.episode_error(i, why))?;
        episodes.push(rep);
    }
    Ok(ReplayReport::new(
        trace,
        &format!("{precision:?}").to_lowercase(),
        "cpu",
        tol,
        episodes,
    ))
}

/// Replay a trace through the WGSL kernels (f32): Acrobot's through its probe kernel, the
/// landers' through the lander program with the trace's draws (`lunar::replay_wgpu`).
pub fn replay_wgpu(trace: &Trace, tol: Tolerance) -> anyhow::Result<ReplayReport> {
    let episodes = match trace.env {
        EnvId::Acrobot => {
            let parsed = parse_episodes(trace, acrobot::AcrobotEpisode::parse)?;
            acrobot::replay_wgpu(&parsed, tol)?
        }
        EnvId::LunarLander | EnvId::LunarLanderContinuous => {
            let continuous = trace.env == EnvId::LunarLanderContinuous;
            let parsed = parse_episodes(trace, |ep| lunar::EpisodeReplay::new(continuous, ep))?;
            let ctx = crate::backend::wgpu::device::GpuContext::shared()?;
            lunar::replay_wgpu(ctx, continuous, parsed)?
        }
    };
    Ok(ReplayReport::new(trace, "f32", "wgpu", tol, episodes))
}

/// Largest |a − b| over two equal-length slices (NaN counts as infinitely wrong).
pub fn max_abs_diff(a: &[f64], b: &[f64]) -> f64 {
    a.iter()
        .zip(b)
        .map(|(x, y)| {
            let d = (x - y).abs();
            if d.is_nan() {
                f64::INFINITY
            } else {
                d
            }
        })
        .fold(0.0, f64::max)
}
