//! Greedy evaluation (docs/method.md §4) and checkpoints.
//!
//! An evaluation plays `episodes` episodes greedily (argmax Q, or the actor's μ(s)) on CPU
//! instances of its own (never the training instances), seeded from the run seed through
//! `Philox::derive`, so evaluation `j` of a run always sees the same start states and no two
//! evaluations share them. Every instance plays exactly one episode; the score is the mean return.

use crate::backend::cpu::CpuBackend;
use crate::backend::{Backend, BackendConfig, MlpShape, Policy};
use crate::envs::{EnvId, EnvOptions};
use crate::rng::Philox;
use candle_core::{Device, Tensor};
use std::collections::HashMap;
use std::path::Path;

/// Tag of the evaluation sub-stream (`Philox::derive`), distinct from training's.
const EVAL_TAG: u32 = 0xE7A1_0000;

/// Steps per `collect` while evaluating: small, so finished instances waste little.
const EVAL_CHUNK: usize = 25;

/// The result of one evaluation.
#[derive(Clone, Debug, serde::Serialize)]
pub struct EvalResult {
    pub episodes: usize,
    pub mean: f64,
    /// Sample standard deviation of the returns (0 for one episode).
    pub std: f64,
    pub min: f64,
    pub max: f64,
    pub mean_length: f64,
    pub returns: Vec<f32>,
    pub lengths: Vec<u32>,
}

crate::snapshot_struct!(EvalResult {
    episodes,
    mean,
    std,
    min,
    max,
    mean_length,
    returns,
    lengths
});

impl EvalResult {
    /// Whether this evaluation solves the env: a mean return at Gymnasium's `reward_threshold`
    /// or above, with at least one episode ended before the time limit `limit`. A limit short
    /// enough that a truncated episode scores the threshold (Acrobot-v1 at 100 steps or fewer:
    /// −100) would otherwise count a policy that never swings up as solved.
    pub fn solves(&self, threshold: f64, limit: u32) -> bool {
        self.mean >= threshold && self.lengths.iter().any(|&l| l < limit)
    }

    pub fn from_episodes(returns: Vec<f32>, lengths: Vec<u32>) -> Self {
        let n = returns.len().max(1) as f64;
        let mean = returns.iter().map(|&r| r as f64).sum::<f64>() / n;
        let var = if returns.len() > 1 {
            returns
                .iter()
                .map(|&r| (r as f64 - mean).powi(2))
                .sum::<f64>()
                / (returns.len() - 1) as f64
        } else {
            0.0
        };
        Self {
            episodes: returns.len(),
            mean,
            std: var.sqrt(),
            min: returns.iter().copied().fold(f32::INFINITY, f32::min) as f64,
            max: returns.iter().copied().fold(f32::NEG_INFINITY, f32::max) as f64,
            mean_length: lengths.iter().map(|&l| l as f64).sum::<f64>() / n,
            returns,
            lengths,
        }
    }
}

/// The most episodes one evaluation plays: each is an instance of one backend, all played at
/// once, so memory grows with them (a lander instance holds its terrain and bodies).
pub const MAX_EVAL_EPISODES: usize = 1 << 20;

/// Plays greedy episodes on fresh instances.
#[derive(Clone, Debug)]
pub struct Evaluator {
    pub env: EnvId,
    pub env_options: EnvOptions,
    pub episodes: usize,
    rng: Philox,
}

impl Evaluator {
    /// `seed` is the run seed; evaluation instances get derived keys.
    pub fn new(env: EnvId, env_options: EnvOptions, episodes: usize, seed: u64) -> Self {
        Self {
            env,
            env_options,
            episodes,
            rng: Philox::new(seed).derive(EVAL_TAG),
        }
    }

    /// The env seed of evaluation number `round`.
    pub fn seed_for(&self, round: u32) -> u64 {
        let k = self.rng.derive(round).key;
        k[0] as u64 | (k[1] as u64) << 32
    }

    /// Evaluation number `round` of `policy`'s networks with the flat `weights`
    /// (`Policy::num_params` long), acting greedily whatever the policy's strategy.
    pub fn evaluate(
        &self,
        policy: &Policy,
        weights: &[f32],
        round: u32,
    ) -> anyhow::Result<EvalResult> {
        let n = self.episodes;
        let mut actor = CpuBackend::new(&BackendConfig {
            env: self.env,
            env_options: self.env_options.clone(),
            num_envs: n,
            seed: self.seed_for(round),
            policy: policy.greedy(),
            gamma: 0.0,
        })?;
        // The random policy has no network (the report's random baseline).
        if !matches!(policy, Policy::Random) {
            actor.set_weights(weights)?;
        }
        let mut returns = vec![f32::NAN; n];
        let mut lengths = vec![0u32; n];
        let mut left = n;
        // The time limit ends every episode, so this loop ends (the bound is a safeguard).
        let max_chunks = (self.env_options.time_limit(self.env) as usize).div_ceil(EVAL_CHUNK) + 1;
        for _ in 0..max_chunks {
            let r = actor.collect(EVAL_CHUNK)?;
            for t in 0..r.k {
                for i in 0..n {
                    let row = t * n + i;
                    if r.done(row) && returns[i].is_nan() {
                        returns[i] = r.episode_return[row];
                        lengths[i] = r.episode_length[row];
                        left -= 1;
                    }
                }
            }
            if left == 0 {
                break;
            }
        }
        anyhow::ensure!(
            left == 0,
            "evaluation: {left} episodes did not end within the time limit"
        );
        Ok(EvalResult::from_episodes(returns, lengths))
    }
}

/// Why a checkpoint could not be used.
#[derive(Debug, thiserror::Error)]
pub enum CheckpointError {
    #[error("cannot read checkpoint `{path}`: {message}")]
    Read { path: String, message: String },
    #[error("checkpoint `{path}` does not match the network {sizes:?} of the config: {why}")]
    Mismatch {
        path: String,
        sizes: Vec<usize>,
        why: String,
    },
}

/// Tensor names: `{prefix}.{layer}.weight` `[out, in]` and `{prefix}.{layer}.bias` `[out]`
/// (PyTorch's `nn.Linear` convention). DQN writes `q` (online) and `target`; DDPG `actor`,
/// `critic`, `actor_target` and `critic_target`.
fn tensor_names(prefix: &str, l: usize) -> (String, String) {
    (format!("{prefix}.{l}.weight"), format!("{prefix}.{l}.bias"))
}

fn split_layers(
    prefix: &str,
    shape: &MlpShape,
    flat: &[f32],
    out: &mut HashMap<String, Tensor>,
) -> candle_core::Result<()> {
    for l in 0..shape.num_layers() {
        let (w_off, b_off) = shape.offsets(l);
        let (n_in, n_out) = (shape.sizes[l], shape.sizes[l + 1]);
        let (wn, bn) = tensor_names(prefix, l);
        let w = Tensor::from_slice(
            &flat[w_off..w_off + n_in * n_out],
            (n_out, n_in),
            &Device::Cpu,
        )?;
        let b = Tensor::from_slice(&flat[b_off..b_off + n_out], n_out, &Device::Cpu)?;
        out.insert(wn, w);
        out.insert(bn, b);
    }
    Ok(())
}

/// Write networks, each (prefix, shape, flat parameters), to `path` atomically (temp file +
/// rename).
pub fn save_checkpoint(path: &Path, nets: &[(&str, &MlpShape, &[f32])]) -> anyhow::Result<()> {
    let mut tensors = HashMap::new();
    for (prefix, shape, flat) in nets {
        split_layers(prefix, shape, flat, &mut tensors)?;
    }
    let tmp = path.with_extension("safetensors.tmp");
    candle_core::safetensors::save(&tensors, &tmp)?;
    std::fs::rename(&tmp, path)?;
    Ok(())
}

/// Read the flat parameters under `prefix` (`q`, `target`, `actor`, …), checking every layer's
/// shape against `shape` and that the checkpoint has no further layers.
pub fn load_checkpoint(
    path: &Path,
    shape: &MlpShape,
    prefix: &str,
) -> Result<Vec<f32>, CheckpointError> {
    let p = path.display().to_string();
    let tensors =
        candle_core::safetensors::load(path, &Device::Cpu).map_err(|e| CheckpointError::Read {
            path: p.clone(),
            message: e.to_string(),
        })?;
    let mismatch = |why: String| CheckpointError::Mismatch {
        path: p.clone(),
        sizes: shape.sizes.clone(),
        why,
    };
    let mut flat = vec![0.0f32; shape.num_params()];
    for l in 0..shape.num_layers() {
        let (w_off, b_off) = shape.offsets(l);
        let (n_in, n_out) = (shape.sizes[l], shape.sizes[l + 1]);
        let (wn, bn) = tensor_names(prefix, l);
        for (name, dims, off) in [(wn, vec![n_out, n_in], w_off), (bn, vec![n_out], b_off)] {
            let t = tensors
                .get(&name)
                .ok_or_else(|| mismatch(format!("it has no tensor `{name}`")))?;
            if t.dims() != dims.as_slice() {
                return Err(mismatch(format!(
                    "`{name}` has shape {:?}, the network needs {dims:?}",
                    t.dims()
                )));
            }
            // Parameters are floats; a float of another width (a PyTorch export in f16 or f64)
            // converts exactly or by rounding, while integers would be read as numbers that
            // were never weights.
            if !t.dtype().is_float() {
                return Err(mismatch(format!(
                    "`{name}` holds {:?}, not floating-point parameters",
                    t.dtype()
                )));
            }
            let v = t
                .flatten_all()
                .and_then(|t| t.to_dtype(candle_core::DType::F32))
                .and_then(|t| t.to_vec1::<f32>())
                .map_err(|e| mismatch(format!("`{name}`: {e}")))?;
            flat[off..off + v.len()].copy_from_slice(&v);
        }
    }
    let (extra, _) = tensor_names(prefix, shape.num_layers());
    if tensors.contains_key(&extra) {
        return Err(mismatch(format!(
            "it has more layers (found `{extra}`) than the network's {}",
            shape.num_layers()
        )));
    }
    if let Some(bad) = flat.iter().find(|v| !v.is_finite()) {
        return Err(mismatch(format!("it holds a non-finite parameter ({bad})")));
    }
    Ok(flat)
}

#[cfg(test)]
mod tests {
    use super::*;
    use crate::backend::mlp::init_weights;

    /// Rewrite the checkpoint at `path` with every tensor converted to `dtype`.
    fn resave_as(path: &Path, dtype: candle_core::DType) {
        let tensors: HashMap<String, Tensor> = candle_core::safetensors::load(path, &Device::Cpu)
            .unwrap()
            .into_iter()
            .map(|(k, t)| (k, t.to_dtype(dtype).unwrap()))
            .collect();
        candle_core::safetensors::save(&tensors, path).unwrap();
    }

    #[test]
    fn checkpoint_round_trip_and_mismatch_errors() {
        let dir = std::env::temp_dir().join(format!("vt-ckpt-{}", std::process::id()));
        std::fs::create_dir_all(&dir).unwrap();
        let path = dir.join("c.safetensors");
        let shape = MlpShape::new(vec![6, 16, 3]);
        let on = init_weights(&shape, &Philox::new(1));
        let tg = init_weights(&shape, &Philox::new(2));
        save_checkpoint(&path, &[("q", &shape, &on), ("target", &shape, &tg)]).unwrap();
        assert_eq!(load_checkpoint(&path, &shape, "q").unwrap(), on);
        assert_eq!(load_checkpoint(&path, &shape, "target").unwrap(), tg);
        let wider = MlpShape::new(vec![6, 32, 3]);
        let e = load_checkpoint(&path, &wider, "q").unwrap_err().to_string();
        assert!(
            e.contains("`q.0.weight` has shape [16, 6], the network needs [32, 6]"),
            "{e}"
        );
        let deeper = MlpShape::new(vec![6, 16, 16, 3]);
        let e = load_checkpoint(&path, &deeper, "q")
            .unwrap_err()
            .to_string();
        assert!(
            e.contains("does not match the network [6, 16, 16, 3]"),
            "{e}"
        );
        resave_as(&path, candle_core::DType::I64);
        let e = load_checkpoint(&path, &shape, "q").unwrap_err().to_string();
        assert!(
            e.contains("holds I64, not floating-point parameters"),
            "{e}"
        );
        resave_as(&path, candle_core::DType::F64);
        assert!(load_checkpoint(&path, &shape, "q").is_ok());
        std::fs::write(&path, b"not a safetensors file").unwrap();
        let e = load_checkpoint(&path, &shape, "q").unwrap_err().to_string();
        assert!(e.starts_with("cannot read checkpoint"), "{e}");
        std::fs::remove_dir_all(&dir).unwrap();
    }

    #[test]
    fn evaluation_plays_each_episode_once_with_its_own_seeds() {
        let shape = MlpShape::new(vec![6, 8, 3]);
        let w = init_weights(&shape, &Philox::new(0));
        let policy = Policy::Mlp {
            shape,
            strategy: crate::explore::StrategyConfig::Greedy,
        };
        let ev = Evaluator::new(EnvId::Acrobot, EnvOptions::default(), 7, 42);
        let a = ev.evaluate(&policy, &w, 0).unwrap();
        assert_eq!(a.returns.len(), 7);
        assert!(a.returns.iter().all(|r| (-500.0..=0.0).contains(r)));
        assert!(a.lengths.iter().all(|&l| (1..=500).contains(&l)));
        // Acrobot-v1's return is −(length − 1) if it terminated, −500 if truncated.
        for (r, l) in a.returns.iter().zip(&a.lengths) {
            assert!(*r == -(*l as f32 - 1.0) || (*l == 500 && *r == -500.0));
        }
        assert_eq!(ev.evaluate(&policy, &w, 0).unwrap().returns, a.returns);
        assert_ne!(ev.seed_for(0), ev.seed_for(1));
    }

    /// Solving needs the threshold and an episode that ended before the limit: at a limit of
    /// 100, Acrobot-v1's truncated episodes score −100, its threshold, having never swung up.
    #[test]
    fn an_evaluation_of_truncated_episodes_only_does_not_solve() {
        let truncated = EvalResult::from_episodes(vec![-100.0; 4], vec![100; 4]);
        assert!(!truncated.solves(-100.0, 100));
        let one_ended =
            EvalResult::from_episodes(vec![-100.0, -100.0, -100.0, -80.0], vec![100, 100, 100, 81]);
        assert!(one_ended.solves(-100.0, 100));
        let solved = EvalResult::from_episodes(vec![-80.0; 4], vec![81; 4]);
        assert!(solved.solves(-100.0, 500) && !solved.solves(-70.0, 500));
    }

    /// A configured time limit above the registered one is the evaluation's too: it plays the
    /// longer episodes to their end instead of failing when the registered 500 steps run out.
    #[test]
    fn evaluation_keeps_to_the_configured_time_limit() {
        let opts = EnvOptions {
            max_episode_steps: Some(700),
            ..EnvOptions::default()
        };
        let ev = Evaluator::new(EnvId::Acrobot, opts, 16, 3);
        let r = ev.evaluate(&Policy::Random, &[], 0).unwrap();
        assert!(r.lengths.iter().all(|&l| (1..=700).contains(&l)));
        // Uniform random actions rarely swing up: most episodes run past 500 steps.
        assert!(r.lengths.iter().any(|&l| l > 500), "{:?}", r.lengths);
    }
}
