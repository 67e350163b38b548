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
            pass: trace_passes(trace.env, &episodes),
            episodes,
        }
    }
}

/// The share of LunarLander episodes the project accepts missing the per-episode criteria
/// (`lunar` module docs). After the first contact the landers agree statistically only
/// (docs/envs.md §D): Box2D misses the same criteria against its own trace when its reset is
/// nudged by a float32 ulp, and this engine misses them a little more often; the rate sits above
/// both (docs/envs.md §D, "Replay verdict").
pub const LUNAR_EPISODE_MISS_RATE: f64 = 0.03;
/// A LunarLander trace fails when an engine missing at `LUNAR_EPISODE_MISS_RATE` would miss as
/// many of its episodes with a probability below this.
pub const LUNAR_VERDICT_ALPHA: f64 = 0.01;

/// The trace's verdict from its episodes'. Acrobot is deterministic and exact, so every episode
/// must pass. A LunarLander trace passes unless its missed episodes are too many for
/// `LUNAR_EPISODE_MISS_RATE`: one-sided binomial test, P(X ≥ missed) < `LUNAR_VERDICT_ALPHA`.
pub fn trace_passes(env: EnvId, episodes: &[EpisodeReport]) -> bool {
    let missed = episodes.iter().filter(|e| !e.pass).count();
    match env {
        EnvId::Acrobot => missed == 0,
        EnvId::LunarLander | EnvId::LunarLanderContinuous => {
            missed <= lunar_misses_allowed(episodes.len())
        }
    }
}

/// The most missed episodes a LunarLander trace of `n` episodes may hold and pass.
pub fn lunar_misses_allowed(n: usize) -> usize {
    use statrs::distribution::{Binomial, DiscreteCDF};
    let Ok(b) = Binomial::new(LUNAR_EPISODE_MISS_RATE, n as u64) else {
        return 0;
    };
    // P(X ≥ k) = 1 − P(X ≤ k − 1); the largest k whose tail is still ≥ α.
    (1..=n)
        .take_while(|&k| 1.0 - b.cdf(k as u64 - 1) >= LUNAR_VERDICT_ALPHA)
        .last()
        .unwrap_or(0)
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

#[cfg(test)]
mod tests {
    use super::*;

    fn episodes(n: usize, missed: usize) -> Vec<EpisodeReport> {
        (0..n)
            .map(|i| EpisodeReport {
                index: i,
                seed: i as i64,
                policy: "random".into(),
                length: 100,
                steps_compared: 50,
                max_obs_error: 0.0,
                max_state_error: None,
                max_reward_error: 0.0,
                flag_mismatches: 0,
                pass: i >= missed,
                note: None,
            })
            .collect()
    }

    #[test]
    fn a_lander_trace_passes_a_few_chaotic_endings_but_not_a_systematic_miss() {
        // P(X ≥ 3 | 21, 3 %) ≈ 0.024 and P(X ≥ 4) ≈ 0.0047: three of 21 may miss, not four.
        assert_eq!(lunar_misses_allowed(21), 3);
        assert_eq!(lunar_misses_allowed(0), 0);
        assert!(lunar_misses_allowed(1500) > 45 && lunar_misses_allowed(1500) < 75);
        let lander = EnvId::LunarLander;
        assert!(trace_passes(lander, &episodes(21, 0)));
        assert!(trace_passes(lander, &episodes(21, 3)));
        assert!(!trace_passes(lander, &episodes(21, 4)));
        assert!(!trace_passes(
            EnvId::LunarLanderContinuous,
            &episodes(300, 60)
        ));
        // Acrobot is exact: one missed episode fails the trace.
        assert!(trace_passes(EnvId::Acrobot, &episodes(21, 0)));
        assert!(!trace_passes(EnvId::Acrobot, &episodes(21, 1)));
    }
}
