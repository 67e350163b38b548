//! Host twins of the shader's `Params` and `Inst` (shaders/common.wgsl), the shader source
//! assembled from `shaders/*.wgsl`, and the one bind-group layout every entry point uses.

use super::device::{DeviceError, GpuContext};
use crate::backend::{MlpShape, Policy};
use crate::explore::{Explorer, Granularity, StrategyConfig};
use std::collections::HashMap;

/// `struct Params` of shaders/common.wgsl, field for field.
#[repr(C)]
#[derive(Clone, Copy, Debug, Default, bytemuck::Pod, bytemuck::Zeroable)]
pub struct Params {
    pub n: u32,
    pub k: u32,
    pub key0: u32,
    pub key1: u32,
    pub mode: u32,
    pub strategy: u32,
    pub n_actions: u32,
    pub reward_kind: u32,
    pub record: u32,
    pub num_layers: u32,
    pub max_steps: u32,
    pub granularity: u32,
    pub inv_tau: f32,
    pub inv_tau_mt: f32,
    pub inv_tau_lt: f32,
    pub half_inv_tau_k: f32,
    pub theta: f32,
    pub one_minus_theta: f32,
    pub eps_init: f32,
    pub reset_on_end: u32,
    pub gamma: f32,
    pub vdbe_alpha: f32,
    pub vdbe_sigma: f32,
    pub xi_v: f32,
    pub eg_start: f32,
    pub eg_end: f32,
    pub eg_decay: f32,
    pub eg_has_decay: u32,
    pub total_lo: u32,
    pub total_hi: u32,
    pub rows: u32,
    pub reset_counters: u32,
    pub t_base: u32,
    pub pad: [u32; 3],
    pub sizes: [[u32; 4]; 4],
}

/// Most layer sizes (input and output included) the uniform holds.
pub const MAX_SIZES: usize = 16;

/// `struct Inst` of shaders/common.wgsl: per-instance state kept on the device.
#[repr(C)]
#[derive(Clone, Copy, Debug, Default, PartialEq, bytemuck::Pod, bytemuck::Zeroable)]
pub struct Inst {
    pub s: [f32; 4],
    pub r_mt: f32,
    pub r_lt: f32,
    pub eps: f32,
    pub ep_ret: f32,
    pub ep_step: u32,
    pub gstep: u32,
    pub done_count: u32,
    pub done_len: u32,
    pub done_ret: f32,
    pub pad: [u32; 3],
}

/// Words per rollout row (SoA fields: obs 6, next_obs 6, action, reward, terminated, truncated,
/// episode return, episode length, ε) — the `RO_*` offsets of shaders/fused.wgsl.
pub const ROLLOUT_WORDS: usize = 19;

/// Strategy code of the shader (`params.strategy`).
pub fn strategy_code(s: &StrategyConfig) -> u32 {
    match s {
        StrategyConfig::Greedy => 0,
        StrategyConfig::EpsilonGreedy { .. } => 1,
        StrategyConfig::Softmax { .. } => 2,
        StrategyConfig::RbeSoftmax(_) => 3,
        StrategyConfig::VdbeSoftmax(_) => 4,
    }
}

impl Params {
    /// Strategy fields, computed exactly as src/explore does on the host (1/τ, 0.5/τ, 1 − θ).
    pub fn set_strategy(&mut self, s: &StrategyConfig, n_actions: usize) {
        self.strategy = strategy_code(s);
        self.n_actions = n_actions as u32;
        self.eps_init = Explorer::new(s.clone(), 1, n_actions).epsilon[0];
        self.xi_v = 1.0 / n_actions as f32;
        self.vdbe_sigma = 1.0;
        match s {
            StrategyConfig::Greedy => {}
            StrategyConfig::EpsilonGreedy {
                epsilon_start,
                epsilon_end,
                decay_steps,
                ..
            } => {
                self.eg_start = *epsilon_start;
                self.eg_end = *epsilon_end;
                self.eg_decay = *decay_steps as f32;
                self.eg_has_decay = (*decay_steps > 0) as u32;
            }
            StrategyConfig::Softmax { tau } => self.inv_tau = 1.0 / tau,
            StrategyConfig::RbeSoftmax(p) => {
                self.inv_tau = 1.0 / p.tau;
                self.inv_tau_mt = 1.0 / p.tau_mt;
                self.inv_tau_lt = 1.0 / p.tau_lt;
                self.half_inv_tau_k = 0.5 / p.tau;
                self.theta = p.theta;
                self.one_minus_theta = 1.0 - p.theta;
                self.reset_on_end = p.reset_on_episode_end as u32;
                self.granularity = match p.granularity {
                    Granularity::Step => 0,
                    Granularity::Episode => 1,
                };
            }
            StrategyConfig::VdbeSoftmax(p) => {
                self.inv_tau = 1.0 / p.tau;
                self.vdbe_alpha = p.alpha;
                self.vdbe_sigma = p.sigma;
            }
        }
    }

    /// Layer sizes of the MLP (≤ [`MAX_SIZES`], checked by the caller).
    pub fn set_shape(&mut self, shape: &MlpShape) {
        self.num_layers = shape.num_layers() as u32;
        self.sizes = [[0; 4]; 4];
        for (j, &s) in shape.sizes.iter().enumerate().take(MAX_SIZES) {
            self.sizes[j / 4][j % 4] = s as u32;
        }
    }
}

/// Widest layer and action count a policy needs (the shader's `MAX_W`, `MAX_A`).
pub fn array_sizes(policy: &Policy, n_actions: usize) -> (u32, u32) {
    match policy {
        Policy::Random => (8, n_actions.max(1) as u32),
        Policy::Mlp { shape, .. } => (
            shape.sizes.iter().copied().max().unwrap_or(8).max(8) as u32,
            shape.output().max(n_actions) as u32,
        ),
        // Not run in WGSL (`select::wgpu_unsupported`); sized like the networks for completeness.
        Policy::ActorCritic(ac) => (
            ac.actor
                .sizes
                .iter()
                .chain(&ac.critic.sizes)
                .copied()
                .max()
                .unwrap_or(8)
                .max(8) as u32,
            n_actions.max(1) as u32,
        ),
    }
}

/// The WGSL program: array sizes, then shaders/ concatenated (one file per concern), with the
/// MLP markers spliced (unrolled for `fixed`, see [`super::mlp_fixed`]).
pub fn shader_source(max_w: u32, max_a: u32, fixed: Option<&MlpShape>) -> String {
    let mut s = format!("const MAX_W: u32 = {max_w}u;\nconst MAX_A: u32 = {max_a}u;\n");
    for part in [
        include_str!("../../../shaders/common.wgsl"),
        include_str!("../../../shaders/rng.wgsl"),
        include_str!("../../../shaders/math.wgsl"),
        include_str!("../../../shaders/mlp.wgsl"),
        include_str!("../../../shaders/acrobot.wgsl"),
        include_str!("../../../shaders/explore.wgsl"),
        include_str!("../../../shaders/fused.wgsl"),
        include_str!("../../../shaders/probe.wgsl"),
    ] {
        s.push_str(part);
        s.push('\n');
    }
    super::mlp_fixed::splice(&s, fixed)
}

/// A pipeline to build: its name, its entry point, and its `override` constants.
pub type Pipeline = (&'static str, &'static str, Vec<(&'static str, f64)>);

/// The compiled program and its pipelines, one per entry point.
pub struct Program {
    module: ::wgpu::ShaderModule,
    layout: ::wgpu::BindGroupLayout,
    pipeline_layout: ::wgpu::PipelineLayout,
    pipelines: HashMap<&'static str, ::wgpu::ComputePipeline>,
    /// Pipelines compiled on first use ([`Program::ensure`]): on llvmpipe the unrolled MLP
    /// takes seconds per pipeline, so only the ones a run needs are built.
    deferred: HashMap<&'static str, Pipeline>,
}

fn storage_entry(binding: u32, read_only: bool) -> ::wgpu::BindGroupLayoutEntry {
    ::wgpu::BindGroupLayoutEntry {
        binding,
        visibility: ::wgpu::ShaderStages::COMPUTE,
        ty: ::wgpu::BindingType::Buffer {
            ty: ::wgpu::BufferBindingType::Storage { read_only },
            has_dynamic_offset: false,
            min_binding_size: None,
        },
        count: None,
    }
}

impl Program {
    /// Compile the program and build the pipelines of `entries`; shader errors become
    /// [`DeviceError::Gpu`] (not panics).
    pub fn build(
        ctx: &GpuContext,
        max_w: u32,
        max_a: u32,
        entries: &[&'static str],
        fixed: Option<&MlpShape>,
    ) -> Result<Program, DeviceError> {
        let plain: Vec<Pipeline> = entries.iter().map(|&e| (e, e, vec![])).collect();
        Self::build_with(ctx, max_w, max_a, &plain, fixed)
    }

    /// Build pipelines `(name, entry point, pipeline constants)`.
    pub fn build_with(
        ctx: &GpuContext,
        max_w: u32,
        max_a: u32,
        entries: &[Pipeline],
        fixed: Option<&MlpShape>,
    ) -> Result<Program, DeviceError> {
        let dev = &ctx.device;
        let scope = dev.push_error_scope(::wgpu::ErrorFilter::Validation);
        let module = dev.create_shader_module(::wgpu::ShaderModuleDescriptor {
            label: Some("vec-train shaders"),
            source: ::wgpu::ShaderSource::Wgsl(shader_source(max_w, max_a, fixed).into()),
        });
        let layout = dev.create_bind_group_layout(&::wgpu::BindGroupLayoutDescriptor {
            label: Some("vec-train bindings"),
            entries: &[
                ::wgpu::BindGroupLayoutEntry {
                    binding: 0,
                    visibility: ::wgpu::ShaderStages::COMPUTE,
                    ty: ::wgpu::BindingType::Buffer {
                        ty: ::wgpu::BufferBindingType::Uniform,
                        has_dynamic_offset: false,
                        min_binding_size: None,
                    },
                    count: None,
                },
                storage_entry(1, true),
                storage_entry(2, false),
                storage_entry(3, false),
                storage_entry(4, true),
            ],
        });
        let pl = dev.create_pipeline_layout(&::wgpu::PipelineLayoutDescriptor {
            label: Some("vec-train pipeline layout"),
            bind_group_layouts: &[Some(&layout)],
            immediate_size: 0,
        });
        if let Some(err) = pollster::block_on(scope.pop()) {
            return Err(DeviceError::Gpu {
                adapter: ctx.describe(),
                message: format!("compiling the shaders: {err}"),
            });
        }
        let mut program = Program {
            module,
            layout,
            pipeline_layout: pl,
            pipelines: HashMap::new(),
            deferred: HashMap::new(),
        };
        for spec in entries {
            program.compile(ctx, spec)?;
        }
        ctx.check()?;
        Ok(program)
    }

    /// Register a pipeline to be compiled by the first [`Program::ensure`] of its name.
    pub fn defer(&mut self, spec: Pipeline) {
        self.deferred.insert(spec.0, spec);
    }

    /// Compile `name` now if it was deferred (a no-op once built).
    pub fn ensure(&mut self, ctx: &GpuContext, name: &str) -> Result<(), DeviceError> {
        if let Some(spec) = self.deferred.remove(name) {
            self.compile(ctx, &spec)?;
        }
        Ok(())
    }

    fn compile(&mut self, ctx: &GpuContext, spec: &Pipeline) -> Result<(), DeviceError> {
        let (name, entry, constants) = spec;
        let scope = ctx.device.push_error_scope(::wgpu::ErrorFilter::Validation);
        let p = ctx
            .device
            .create_compute_pipeline(&::wgpu::ComputePipelineDescriptor {
                label: Some(name),
                layout: Some(&self.pipeline_layout),
                module: &self.module,
                entry_point: Some(entry),
                compilation_options: ::wgpu::PipelineCompilationOptions {
                    constants,
                    zero_initialize_workgroup_memory: false,
                },
                cache: None,
            });
        if let Some(err) = pollster::block_on(scope.pop()) {
            return Err(DeviceError::Gpu {
                adapter: ctx.describe(),
                message: format!("building the compute pipeline {name}: {err}"),
            });
        }
        self.pipelines.insert(*name, p);
        Ok(())
    }

    pub fn layout(&self) -> &::wgpu::BindGroupLayout {
        &self.layout
    }

    pub fn pipeline(&self, entry: &str) -> Option<&::wgpu::ComputePipeline> {
        self.pipelines.get(entry)
    }
}
