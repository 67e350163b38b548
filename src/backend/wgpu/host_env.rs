//! A batch on the WGSL backend stepped with the caller's actions, one env step per call, with the
//! results as the CPU envs give them ([`StepBatch`]): what `vec_train.make_vec(...,
//! backend="wgpu")` steps from Python (docs/design.md §P). The instances stay on the device; a
//! step uploads the actions (one word or two per instance) and reads one rollout row block back.
//!
//! Acrobot runs the fused kernel's MODE 2 (`fused_host` of shaders/fused.wgsl), the landers the
//! lander program's `LunarActions::Host`; both write into the row's `obs` field the observation
//! after the step's auto-reset, so one readback holds everything a step returns.

use super::device::GpuContext;
use super::lunar::{LunarActions, WgpuLunar};
use super::WgpuBackend;
use crate::backend::select::wgpu_unsupported;
use crate::backend::{BackendConfig, Policy, Rollout};
use crate::envs::{Actions, EnvId, EnvOptions, StepBatch};
use anyhow::bail;

/// Why `id` under `options` cannot be stepped on the WGSL backend, if it cannot (f64 Acrobot).
pub fn unsupported(id: EnvId, options: &EnvOptions) -> Option<String> {
    wgpu_unsupported(&host_config(id, options, 1, 0))
}

/// The backend config of a host-stepped batch: the random policy's (no network acts).
fn host_config(id: EnvId, options: &EnvOptions, num_envs: usize, seed: u64) -> BackendConfig {
    BackendConfig {
        env: id,
        env_options: options.clone(),
        num_envs,
        seed,
        policy: Policy::Random,
        // No exploration runs here; the discount is only VDBE's.
        gamma: 0.99,
    }
}

enum Device {
    Acrobot(Box<WgpuBackend>),
    Lander(Box<WgpuLunar>),
}

/// N instances of one env on the WGSL backend, stepped by the host.
pub struct WgpuVecEnv {
    id: EnvId,
    n: usize,
    device: Device,
    out: StepBatch,
}

impl WgpuVecEnv {
    /// N instances of `id` on the adapter of `ctx`, reset as the CPU envs reset them (the same
    /// Philox streams under `seed`).
    pub fn new(
        ctx: GpuContext,
        id: EnvId,
        num_envs: usize,
        seed: u64,
        options: &EnvOptions,
    ) -> anyhow::Result<Self> {
        if let Some(why) = unsupported(id, options) {
            bail!("backend wgpu: {why}");
        }
        let config = host_config(id, options, num_envs, seed);
        let device = match id {
            EnvId::Acrobot => {
                Device::Acrobot(Box::new(WgpuBackend::with_host_actions(ctx, &config)?))
            }
            EnvId::LunarLander | EnvId::LunarLanderContinuous => {
                Device::Lander(Box::new(WgpuLunar::new(ctx, &config, LunarActions::Host)?))
            }
        };
        Ok(Self {
            id,
            n: num_envs,
            device,
            out: StepBatch::new(num_envs, id.obs_dim()),
        })
    }

    pub fn id(&self) -> EnvId {
        self.id
    }

    pub fn num_envs(&self) -> usize {
        self.n
    }

    /// The adapter the instances run on.
    pub fn adapter(&self) -> String {
        match &self.device {
            Device::Acrobot(b) => b.context().describe(),
            Device::Lander(b) => b.context().describe(),
        }
    }

    /// A new episode on every instance (from its current step counter, as the CPU envs'
    /// `reset`); returns the first observations, `N × obs_dim`.
    pub fn reset(&mut self) -> anyhow::Result<&[f32]> {
        match &mut self.device {
            Device::Acrobot(b) => self.out.obs.copy_from_slice(&b.reset_host()?),
            Device::Lander(b) => self.out.obs.copy_from_slice(b.reset_host()?),
        }
        Ok(&self.out.obs)
    }

    /// Acrobot only: every instance's state (θ1, θ2, dθ1, dθ2) as the device holds it, one
    /// readback (what a frame of `render` draws); None for the landers, whose worlds stay on
    /// the device.
    pub fn acrobot_states(&mut self) -> anyhow::Result<Option<Vec<[f32; 4]>>> {
        match &mut self.device {
            Device::Acrobot(b) => Ok(Some(b.read_state()?.iter().map(|x| x.s).collect())),
            Device::Lander(_) => Ok(None),
        }
    }

    /// Step every instance once with `actions` (checked as the CPU envs check them), with
    /// same-step auto-reset: `obs` is the next episode's first observation where one ended,
    /// `final_obs` the observation the step produced.
    pub fn step(&mut self, actions: Actions<'_>) -> anyhow::Result<&StepBatch> {
        let r: &Rollout = match &mut self.device {
            Device::Acrobot(b) => b.step_host(actions)?,
            Device::Lander(b) => b.step_host(actions)?,
        };
        let o = &mut self.out;
        o.obs.copy_from_slice(&r.obs);
        o.final_obs.copy_from_slice(&r.next_obs);
        o.reward.copy_from_slice(&r.rewards);
        o.terminated.copy_from_slice(&r.terminated);
        o.truncated.copy_from_slice(&r.truncated);
        o.episode_return.copy_from_slice(&r.episode_return);
        o.episode_length.copy_from_slice(&r.episode_length);
        Ok(&self.out)
    }
}
