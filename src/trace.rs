//! `vec-train-trace/1` files (format: `tests/data/README.md`): episodes recorded from
//! real Gymnasium, replayed open loop through the project's environments.

use crate::envs::EnvId;
use serde::Serialize;
use std::path::Path;

/// Why a trace could not be read. Each is one line naming the problem (CLI exit code 2).
#[derive(Debug, thiserror::Error)]
pub enum TraceError {
    #[error("cannot read trace `{path}`: {cause}")]
    Io { path: String, cause: std::io::Error },
    #[error("`{path}` is not JSON: {cause}")]
    NotJson {
        path: String,
        cause: serde_json::Error,
    },
    #[error("`{path}` is not a vec-train-trace/1 file: {why}")]
    Format { path: String, why: String },
    #[error("`{path}`: {cause}")]
    UnknownEnv {
        path: String,
        cause: crate::envs::EnvError,
    },
    #[error("`{path}`, episode {episode}: {why}")]
    Episode {
        path: String,
        episode: usize,
        why: String,
    },
}

/// A parsed trace: its env and its episodes, kept as JSON for the env-specific replayers.
#[derive(Debug, Clone)]
pub struct Trace {
    pub path: String,
    pub env: EnvId,
    pub episodes: Vec<serde_json::Value>,
}

impl Trace {
    pub fn load(path: &Path) -> Result<Trace, TraceError> {
        let p = path.display().to_string();
        let text = std::fs::read_to_string(path).map_err(|cause| TraceError::Io {
            path: p.clone(),
            cause,
        })?;
        Self::parse(&p, &text)
    }

    pub fn parse(path: &str, text: &str) -> Result<Trace, TraceError> {
        let v: serde_json::Value =
            serde_json::from_str(text).map_err(|cause| TraceError::NotJson {
                path: path.to_string(),
                cause,
            })?;
        let format_err = |why: &str| TraceError::Format {
            path: path.to_string(),
            why: why.to_string(),
        };
        match v.get("format").and_then(|f| f.as_str()) {
            Some("vec-train-trace/1") => {}
            Some(other) => return Err(format_err(&format!("format is `{other}`"))),
            None => return Err(format_err("no \"format\" field")),
        }
        let env_str = v
            .get("env")
            .and_then(|e| e.as_str())
            .ok_or_else(|| format_err("no \"env\" string"))?;
        let env = EnvId::parse(env_str).map_err(|cause| TraceError::UnknownEnv {
            path: path.to_string(),
            cause,
        })?;
        let episodes = v
            .get("episodes")
            .and_then(|e| e.as_array())
            .ok_or_else(|| format_err("no \"episodes\" array"))?
            .clone();
        if episodes.is_empty() {
            return Err(format_err("\"episodes\" is empty"));
        }
        Ok(Trace {
            path: path.to_string(),
            env,
            episodes,
        })
    }

    /// An error about episode `episode` of this trace.
    pub fn episode_error(&self, episode: usize, why: impl Into<String>) -> TraceError {
        TraceError::Episode {
            path: self.path.clone(),
            episode,
            why: why.into(),
        }
    }
}

/// Per-episode result of a replay.
#[derive(Debug, Clone, Serialize)]
pub struct EpisodeReport {
    pub index: usize,
    pub seed: i64,
    pub policy: String,
    pub length: usize,
    /// Steps compared (the tolerance window may be shorter than the episode).
    pub steps_compared: usize,
    pub max_obs_error: f64,
    /// `None` where the env's internal state is not read back (the WGSL lander keeps its hull
    /// on the device).
    pub max_state_error: Option<f64>,
    pub max_reward_error: f64,
    /// Steps where terminated/truncated differ from the trace.
    pub flag_mismatches: usize,
    pub pass: bool,
    /// Free-form detail (e.g. how a LunarLander episode ended vs the trace).
    #[serde(skip_serializing_if = "Option::is_none")]
    pub note: Option<String>,
}

/// Helpers to pull typed columns out of an episode's JSON.
pub mod json {
    use serde_json::Value;

    /// An episode's `seed` and `policy`, which every trace records.
    pub fn seed_and_policy(ep: &Value) -> Result<(i64, String), String> {
        let seed = field(ep, &["seed"])?
            .as_i64()
            .ok_or("\"seed\" is not an integer")?;
        let policy = field(ep, &["policy"])?
            .as_str()
            .ok_or("\"policy\" is not a string")?
            .to_string();
        Ok((seed, policy))
    }

    /// An episode of `steps` rows has at least one and says so in its `length`: a trace whose
    /// columns were cut or padded would otherwise replay as a shorter (passing) episode.
    pub fn check_length(ep: &Value, steps: usize) -> Result<(), String> {
        if steps == 0 {
            return Err("the episode has no steps".into());
        }
        let length = field(ep, &["length"])?
            .as_u64()
            .ok_or("\"length\" is not a whole number")?;
        if length != steps as u64 {
            return Err(format!(
                "\"length\" is {length} but \"steps.action\" has {steps} rows"
            ));
        }
        Ok(())
    }

    /// An episode's `return` is the sum of its step rewards (Gymnasium's float64 sum, in step
    /// order): a trace with one edited would be replayed against rewards it does not total.
    pub fn check_return(ep: &Value, rewards: &[f64]) -> Result<f64, String> {
        let ret = field(ep, &["return"])?
            .as_f64()
            .ok_or("\"return\" is not a number")?;
        let sum: f64 = rewards.iter().sum();
        if (sum - ret).abs() > 1e-9 * ret.abs().max(1.0) {
            return Err(format!(
                "\"return\" is {ret} but \"steps.reward\" sums to {sum}"
            ));
        }
        Ok(ret)
    }

    pub fn field<'a>(v: &'a Value, path: &[&str]) -> Result<&'a Value, String> {
        let mut cur = v;
        for k in path {
            cur = cur
                .get(k)
                .ok_or_else(|| format!("missing field \"{}\"", path.join(".")))?;
        }
        Ok(cur)
    }

    pub fn f64_vec(v: &Value, path: &[&str]) -> Result<Vec<f64>, String> {
        let a = field(v, path)?
            .as_array()
            .ok_or_else(|| format!("\"{}\" is not an array", path.join(".")))?;
        a.iter()
            .map(|x| {
                x.as_f64()
                    .ok_or_else(|| format!("\"{}\" holds a non-number", path.join(".")))
            })
            .collect()
    }

    pub fn f64_rows(v: &Value, path: &[&str], width: usize) -> Result<Vec<Vec<f64>>, String> {
        let a = field(v, path)?
            .as_array()
            .ok_or_else(|| format!("\"{}\" is not an array", path.join(".")))?;
        a.iter()
            .enumerate()
            .map(|(t, row)| {
                let r = row
                    .as_array()
                    .ok_or_else(|| format!("\"{}\"[{t}] is not an array", path.join(".")))?;
                if r.len() != width {
                    return Err(format!(
                        "\"{}\"[{t}] has {} values, expected {width}",
                        path.join("."),
                        r.len()
                    ));
                }
                r.iter()
                    .map(|x| {
                        x.as_f64().ok_or_else(|| {
                            format!("\"{}\"[{t}] holds a non-number", path.join("."))
                        })
                    })
                    .collect()
            })
            .collect()
    }

    pub fn bool_vec(v: &Value, path: &[&str]) -> Result<Vec<bool>, String> {
        let a = field(v, path)?
            .as_array()
            .ok_or_else(|| format!("\"{}\" is not an array", path.join(".")))?;
        a.iter()
            .map(|x| {
                x.as_bool()
                    .ok_or_else(|| format!("\"{}\" holds a non-boolean", path.join(".")))
            })
            .collect()
    }
}

#[cfg(test)]
mod tests {
    use super::*;

    /// A trace's numbers are Python's shortest round-trip reprs; each must parse to the very
    /// f64 it was written from. This one is a recorded Acrobot velocity that a fast float
    /// parser (serde_json without `float_roundtrip`) reads one ulp off, which starts a chaotic
    /// episode's replay on another trajectory.
    #[test]
    fn numbers_parse_to_the_f64_they_were_written_from() {
        let text = r#"{"format": "vec-train-trace/1", "env": "Acrobot-v1",
            "episodes": [{"x": -0.050580854660036076}]}"#;
        let t = Trace::parse("t.json", text).unwrap();
        let x = t.episodes[0]["x"].as_f64().unwrap();
        let want: f64 = "-0.050580854660036076".parse().unwrap();
        assert_eq!(x.to_bits(), want.to_bits(), "{x:e} vs {want:e}");
    }
}
