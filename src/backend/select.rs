//! `--backend auto|wgpu|cpu` (design.md §Backends and fallback): build the backend and print the
//! one start-up line naming the device, or saying why `auto` fell back to the CPU.

use super::cpu::CpuBackend;
use super::wgpu::lunar::{LunarActions, WgpuLunar};
use super::wgpu::{device::GpuContext, WgpuBackend};
use super::{Backend, BackendChoice, BackendConfig};
use crate::envs::{EnvId, Precision};

/// Why the WGSL backend cannot run this configuration, if it cannot.
pub fn wgpu_unsupported(config: &BackendConfig) -> Option<String> {
    let lander = matches!(
        config.env,
        EnvId::LunarLander | EnvId::LunarLanderContinuous
    );
    if lander {
        // The lander program runs every policy (random, Q-network, actor-critic); what does not
        // fit an env is reported when it is built, as on the CPU.
        return None;
    }
    if matches!(config.policy, super::Policy::ActorCritic(_)) {
        return Some(format!(
            "DDPG's actor and critic act on continuous actions; {} has discrete ones",
            config.env
        ));
    }
    if config.env_options.precision != Precision::F32 {
        return Some("the WGSL backend computes in f32 (precision = \"f64\" was asked for)".into());
    }
    None
}

/// The WGSL program for `config.env` on `ctx`: the lander program for both landers, the
/// Acrobot one otherwise.
fn build_wgpu(ctx: GpuContext, config: &BackendConfig) -> anyhow::Result<Box<dyn Backend>> {
    Ok(match config.env {
        EnvId::LunarLander | EnvId::LunarLanderContinuous => {
            Box::new(WgpuLunar::new(ctx, config, LunarActions::Policy)?)
        }
        _ => Box::new(WgpuBackend::new(ctx, config)?),
    })
}

/// Build the backend `choice` names and print its start-up line on stderr.
pub fn create(config: &BackendConfig, choice: BackendChoice) -> anyhow::Result<Box<dyn Backend>> {
    let (backend, line) = create_quiet(config, choice)?;
    eprintln!("{line}");
    Ok(backend)
}

/// [`create`] without printing: the backend and its start-up line.
pub fn create_quiet(
    config: &BackendConfig,
    choice: BackendChoice,
) -> anyhow::Result<(Box<dyn Backend>, String)> {
    let (mut parts, line) = create_for_seeds(config, &[config.seed], choice)?;
    match (parts.pop(), parts.is_empty()) {
        (Some(b), true) => Ok((b, line)),
        _ => anyhow::bail!("one seed built {} backends", parts.len() + 1),
    }
}

/// The backends of runs of `config` with each of `seeds` (`sweep --batch-seeds`,
/// docs/design.md §M) and the start-up line: the CPU backend, and the Acrobot WGSL program on a
/// hardware adapter, hold every run's instances in one backend; the lander's WGSL program holds
/// one run, so there (and on a software adapter) each run gets its own, on the one shared
/// device. Their [`Backend::runs`] add up to `seeds.len()`, in seed order.
pub fn create_for_seeds(
    config: &BackendConfig,
    seeds: &[u64],
    choice: BackendChoice,
) -> anyhow::Result<(Vec<Box<dyn Backend>>, String)> {
    let cpu = || -> anyhow::Result<Vec<Box<dyn Backend>>> {
        Ok(vec![Box::new(CpuBackend::for_seeds(config, seeds)?)])
    };
    let wgpu = |ctx: &GpuContext| -> anyhow::Result<Vec<Box<dyn Backend>>> {
        // On a software adapter one backend per run is the faster choice: llvmpipe reads the
        // unrolled forward's weights once for all lanes only at constant indices, and a run's
        // block of a shared buffer has a per-run index (BENCHMARKS.md, "Many seeds in one
        // process").
        if config.env == EnvId::Acrobot && (seeds.len() == 1 || !ctx.is_software()) {
            let b = WgpuBackend::for_seeds(ctx.clone(), config, seeds)?;
            return Ok(vec![Box::new(b)]);
        }
        seeds
            .iter()
            .map(|&seed| {
                let c = BackendConfig {
                    seed,
                    ..config.clone()
                };
                build_wgpu(ctx.clone(), &c)
            })
            .collect()
    };
    match choice {
        BackendChoice::Cpu => {
            let b = cpu()?;
            let line = format!("backend: cpu, {}", b[0].adapter());
            Ok((b, line))
        }
        BackendChoice::Wgpu => {
            if let Some(why) = wgpu_unsupported(config) {
                anyhow::bail!("--backend wgpu: {why}; use --backend cpu");
            }
            let ctx = GpuContext::shared().map_err(|e| anyhow::anyhow!("--backend wgpu: {e}"))?;
            let line = format!("backend: wgpu, adapter {}", ctx.describe());
            Ok((wgpu(&ctx)?, line))
        }
        BackendChoice::Auto => {
            let why = match wgpu_unsupported(config) {
                Some(why) => why,
                None => match GpuContext::shared() {
                    // A software rasterizer (lavapipe) runs the shaders on the same CPU cores as
                    // the CPU backend, only slower for the fused act-and-step loop (BENCHMARKS.md
                    // has the measured ratio). So `auto` takes hardware GPUs only; `--backend
                    // wgpu` still uses a software adapter when asked.
                    Ok(ctx) if ctx.is_software() => format!(
                        "the only adapter, {}, is a software rasterizer, slower than the CPU \
                         backend (--backend wgpu uses it anyway)",
                        ctx.describe()
                    ),
                    Ok(ctx) => {
                        let line = format!("backend: wgpu (auto), adapter {}", ctx.describe());
                        return Ok((wgpu(&ctx)?, line));
                    }
                    Err(e) => e.to_string(),
                },
            };
            let b = cpu()?;
            let line = format!(
                "backend: auto falls back to cpu ({}): {why}",
                b[0].adapter()
            );
            Ok((b, line))
        }
    }
}
