//! Single pieces of the shaders run on their own — Philox, Acrobot reset and steps, the MLP
//! forward, the exploration strategies — so the parity tests (tests/wgpu_*.rs) and
//! `vec-train replay --backend wgpu` can hold them against the Rust code and the reference traces.

use super::device::{DeviceError, GpuContext};
use super::gpu::run_probe;
use super::layout::{Params, Program, MAX_SIZES};
use crate::backend::mlp::check_weights;
use crate::backend::MlpShape;
use crate::envs::acrobot::{RewardKind, N_ACTIONS};
use crate::explore::StrategyConfig;
use crate::rng::Philox;

const ENTRIES: [&str; 5] = [
    "probe_rng",
    "probe_reset",
    "probe_acrobot",
    "probe_mlp",
    "probe_explore",
];

/// A device with the probe entry points built.
pub struct Probe {
    pub ctx: GpuContext,
    program: Program,
    max_w: u32,
}

/// What `probe_acrobot` returns: per row t·n + i the state, observation, reward, termination.
#[derive(Clone, Debug, Default)]
pub struct AcrobotRun {
    pub states: Vec<[f32; 4]>,
    pub obs: Vec<[f32; 6]>,
    pub rewards: Vec<f32>,
    pub terminated: Vec<bool>,
}

/// What `probe_explore` returns per row t·n + i.
#[derive(Clone, Debug, Default)]
pub struct ExploreRun {
    pub actions: Vec<u32>,
    /// ε after the update of that step.
    pub epsilon: Vec<f32>,
    pub r_mt: Vec<f32>,
    pub r_lt: Vec<f32>,
}

/// Inputs of `probe_explore`, per row t·n + i.
#[derive(Clone, Debug, Default)]
pub struct ExploreInputs {
    /// `[rows × n_actions]`.
    pub q: Vec<f32>,
    pub xi: Vec<f32>,
    pub u: Vec<f32>,
    pub reward: Vec<f32>,
    pub done: Vec<bool>,
    pub episode_return: Vec<f32>,
    pub td_error: Vec<f32>,
}

fn f2u(x: &[f32]) -> impl Iterator<Item = u32> + '_ {
    x.iter().map(|v| v.to_bits())
}

impl Probe {
    /// Open the best adapter and build the probes for layers up to `max_w` wide.
    pub fn open(max_w: u32) -> Result<Probe, DeviceError> {
        let ctx = GpuContext::open()?;
        Self::with_context(ctx, max_w)
    }

    pub fn with_context(ctx: GpuContext, max_w: u32) -> Result<Probe, DeviceError> {
        let max_w = max_w.max(8);
        let program = Program::build(&ctx, max_w, 16, &ENTRIES, None)?;
        Ok(Probe {
            ctx,
            program,
            max_w,
        })
    }

    /// Philox4x32-10 of each (counter, key).
    pub fn philox(&self, items: &[([u32; 4], [u32; 2])]) -> Result<Vec<[u32; 4]>, DeviceError> {
        let aux: Vec<u32> = items
            .iter()
            .flat_map(|(c, k)| c.iter().chain(k.iter()).copied())
            .collect();
        let p = Params {
            n: items.len() as u32,
            ..Params::default()
        };
        let out = run_probe(
            &self.ctx,
            &self.program,
            "probe_rng",
            &p,
            p.n,
            &[0.0],
            &aux,
            4 * items.len(),
        )?;
        Ok(out
            .chunks_exact(4)
            .map(|c| [c[0], c[1], c[2], c[3]])
            .collect())
    }

    /// `acrobot_reset_state` of each (instance, step) under the run key of `seed`.
    pub fn acrobot_reset(
        &self,
        seed: u64,
        at: &[(u32, u32)],
    ) -> Result<Vec<[f32; 4]>, DeviceError> {
        let rng = Philox::new(seed);
        let aux: Vec<u32> = at.iter().flat_map(|&(i, s)| [i, s]).collect();
        let p = Params {
            n: at.len() as u32,
            key0: rng.key[0],
            key1: rng.key[1],
            ..Params::default()
        };
        let out = run_probe(
            &self.ctx,
            &self.program,
            "probe_reset",
            &p,
            p.n,
            &[0.0],
            &aux,
            4 * at.len(),
        )?;
        Ok(out
            .chunks_exact(4)
            .map(|c| [c[0], c[1], c[2], c[3]].map(f32::from_bits))
            .collect())
    }

    /// `k` open-loop steps of `init.len()` instances; `actions[t·n + i]` ∈ {0, 1, 2}.
    pub fn acrobot_run(
        &self,
        init: &[[f32; 4]],
        actions: &[u32],
        k: usize,
        reward: RewardKind,
    ) -> Result<AcrobotRun, DeviceError> {
        let n = init.len();
        let rows = n * k;
        let mut aux: Vec<u32> = init.iter().flat_map(|s| s.map(f32::to_bits)).collect();
        aux.extend_from_slice(&actions[..rows]);
        let p = Params {
            n: n as u32,
            k: k as u32,
            rows: rows as u32,
            reward_kind: (reward == RewardKind::PaperHeight) as u32,
            ..Params::default()
        };
        let out = run_probe(
            &self.ctx,
            &self.program,
            "probe_acrobot",
            &p,
            p.n,
            &[0.0],
            &aux,
            12 * rows,
        )?;
        let f = |j: usize| f32::from_bits(out[j]);
        Ok(AcrobotRun {
            states: (0..rows)
                .map(|r| [f(4 * r), f(4 * r + 1), f(4 * r + 2), f(4 * r + 3)])
                .collect(),
            obs: (0..rows)
                .map(|r| std::array::from_fn(|c| f(4 * rows + 6 * r + c)))
                .collect(),
            rewards: (0..rows).map(|r| f(10 * rows + r)).collect(),
            terminated: (0..rows).map(|r| out[11 * rows + r] != 0).collect(),
        })
    }

    /// The WGSL MLP forward (the looped one of `shaders/mlp.wgsl`) of `rows` inputs
    /// (`[rows × in]`) → `[rows × out]`.
    pub fn mlp_forward(
        &self,
        shape: &MlpShape,
        flat: &[f32],
        x: &[f32],
        rows: usize,
    ) -> anyhow::Result<Vec<f32>> {
        let widest = shape.sizes.iter().copied().max().unwrap_or(0);
        if widest > self.max_w as usize || shape.output() > 16 {
            anyhow::bail!(
                "probe built for layers ≤ {} wide, got {:?}",
                self.max_w,
                shape.sizes
            );
        }
        self.run_mlp(&self.program, shape, flat, x, rows)
    }

    /// The same through the unrolled forward the fused kernel takes on software adapters
    /// ([`super::mlp_fixed`]): `probe_mlp` of a program built for `shape` alone.
    pub fn mlp_forward_fixed(
        &self,
        shape: &MlpShape,
        flat: &[f32],
        x: &[f32],
        rows: usize,
    ) -> anyhow::Result<Vec<f32>> {
        let widest = shape.sizes.iter().copied().max().unwrap_or(8).max(8) as u32;
        let program = Program::build(
            &self.ctx,
            widest,
            shape.output().max(1) as u32,
            &["probe_mlp"],
            Some(shape),
        )?;
        self.run_mlp(&program, shape, flat, x, rows)
    }

    fn run_mlp(
        &self,
        program: &Program,
        shape: &MlpShape,
        flat: &[f32],
        x: &[f32],
        rows: usize,
    ) -> anyhow::Result<Vec<f32>> {
        check_weights(shape, flat)?;
        if shape.sizes.len() > MAX_SIZES {
            anyhow::bail!(
                "the WGSL MLP takes at most {} sizes, got {:?}",
                MAX_SIZES,
                shape.sizes
            );
        }
        if x.len() != rows * shape.input() {
            anyhow::bail!("{} inputs for {rows} rows of {}", x.len(), shape.input());
        }
        let mut p = Params {
            n: rows as u32,
            ..Params::default()
        };
        p.set_shape(shape);
        let aux: Vec<u32> = f2u(x).collect();
        let out = run_probe(
            &self.ctx,
            program,
            "probe_mlp",
            &p,
            p.n,
            flat,
            &aux,
            rows * shape.output(),
        )?;
        Ok(out.into_iter().map(f32::from_bits).collect())
    }

    /// `k` steps of `n` instances' exploration from given Q-values and uniforms (ε from ε_0).
    pub fn explore_run(
        &self,
        strategy: &StrategyConfig,
        n_actions: usize,
        n: usize,
        k: usize,
        inp: &ExploreInputs,
    ) -> anyhow::Result<ExploreRun> {
        let rows = n * k;
        if inp.q.len() != rows * n_actions
            || [
                inp.xi.len(),
                inp.u.len(),
                inp.reward.len(),
                inp.done.len(),
                inp.episode_return.len(),
                inp.td_error.len(),
            ]
            .iter()
            .any(|&l| l != rows)
            || n_actions == 0
            || n_actions > 16
        {
            anyhow::bail!(
                "explore_run: inputs do not match {n} instances × {k} steps × {n_actions} actions"
            );
        }
        let mut p = Params {
            n: n as u32,
            k: k as u32,
            rows: rows as u32,
            ..Params::default()
        };
        p.set_strategy(strategy, n_actions);
        let mut aux: Vec<u32> = f2u(&inp.q).collect();
        aux.extend(f2u(&inp.xi));
        aux.extend(f2u(&inp.u));
        aux.extend(f2u(&inp.reward));
        aux.extend(inp.done.iter().map(|&d| d as u32));
        aux.extend(f2u(&inp.episode_return));
        aux.extend(f2u(&inp.td_error));
        let out = run_probe(
            &self.ctx,
            &self.program,
            "probe_explore",
            &p,
            p.n,
            &[0.0],
            &aux,
            4 * rows,
        )?;
        let f = |j: usize| f32::from_bits(out[j]);
        Ok(ExploreRun {
            actions: out[..rows].to_vec(),
            epsilon: (0..rows).map(|r| f(rows + r)).collect(),
            r_mt: (0..rows).map(|r| f(2 * rows + r)).collect(),
            r_lt: (0..rows).map(|r| f(3 * rows + r)).collect(),
        })
    }
}

/// One episode replayed through the WGSL Acrobot: per step the f32 state, obs, reward, termination.
#[derive(Clone, Debug, Default)]
pub struct AcrobotReplay {
    pub states: Vec<[f32; 4]>,
    pub obs: Vec<[f32; 6]>,
    pub rewards: Vec<f32>,
    pub terminated: Vec<bool>,
}

/// Replay episodes open loop through `shaders/acrobot.wgsl` (no auto-reset, no time limit), all
/// episodes in one dispatch: episode e starts from `resets[e]` (the recorded f32 reset state) and
/// takes `actions[e]` (each 0, 1 or 2). For `vec-train replay --backend wgpu`.
pub fn replay_acrobot_f32_wgpu(
    probe: &Probe,
    resets: &[[f32; 4]],
    actions: &[Vec<u32>],
    reward: RewardKind,
) -> anyhow::Result<Vec<AcrobotReplay>> {
    if resets.len() != actions.len() {
        anyhow::bail!(
            "{} reset states for {} action lists",
            resets.len(),
            actions.len()
        );
    }
    for (e, acts) in actions.iter().enumerate() {
        if let Some((t, a)) = acts
            .iter()
            .enumerate()
            .find(|(_, &a)| a as usize >= N_ACTIONS)
        {
            anyhow::bail!("episode {e}, step {t}: action {a} is outside 0..{N_ACTIONS}");
        }
    }
    let n = resets.len();
    let k = actions.iter().map(|a| a.len()).max().unwrap_or(0);
    if n == 0 || k == 0 {
        return Ok(vec![AcrobotReplay::default(); n]);
    }
    // Steps past an episode's end take torque 0 and are dropped below.
    let mut flat = vec![1u32; n * k];
    for (e, acts) in actions.iter().enumerate() {
        for (t, &a) in acts.iter().enumerate() {
            flat[t * n + e] = a;
        }
    }
    let run = probe.acrobot_run(resets, &flat, k, reward)?;
    Ok((0..n)
        .map(|e| {
            let rows = (0..actions[e].len()).map(|t| t * n + e);
            AcrobotReplay {
                states: rows.clone().map(|r| run.states[r]).collect(),
                obs: rows.clone().map(|r| run.obs[r]).collect(),
                rewards: rows.clone().map(|r| run.rewards[r]).collect(),
                terminated: rows.map(|r| run.terminated[r]).collect(),
            }
        })
        .collect())
}
