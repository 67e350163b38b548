//! Host twins of the shader's `Params` and `Inst` (shaders/common.wgsl), the shader source
//! assembled from `shaders/*.wgsl`, and the one bind-group layout every entry point uses.

use super::device::{DeviceError, GpuContext};
use crate::backend::{MlpShape, Policy};
use crate::explore::{Explorer, Granularity, StrategyConfig};
use std::collections::HashMap;

/// `struct Params` of shaders/params.wgsl, field for field.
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
    /// LunarLander only (shaders/lunar_lander/): 1 for the continuous env, solver iterations,
    /// wind, and the global index of the dispatch's first instance.
    pub continuous: u32,
    pub velocity_iterations: u32,
    pub position_iterations: u32,
    pub enable_wind: u32,
    pub wind_power: f32,
    pub turbulence_power: f32,
    pub first: u32,
    /// The lander kernel's operation (act, step, explore, reset, counters).
    pub op: u32,
    /// DDPG's acting side on the lander (shaders/lunar_lander/act.wgsl): |C(s)|, σ_c, the
    /// action-noise σ, the critic's layer count, its first entry in `sizes` and its first weight.
    pub candidates: u32,
    pub candidate_sigma: f32,
    pub action_noise: f32,
    pub critic_num_layers: u32,
    pub critic_sizes_at: u32,
    pub critic_w_off: u32,
    /// The ε-greedy schedule's ε after this step, computed on the host as src/explore does
    /// (the lander's exploration update).
    pub eg_now: f32,
    pub sizes: [[u32; 4]; 4],
}

// `Params`' size: a multiple of 16 bytes with `sizes` 16-aligned, as WGSL lays it out, and one
// params slot (`gpu.rs: PARAMS_STRIDE`).
const _: () = assert!(std::mem::size_of::<Params>() == 256);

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
    /// The Philox key of the instance's run (shaders/fused.wgsl `enter_run`, docs/design.md §M).
    pub key0: u32,
    pub key1: u32,
    pub pad0: u32,
}

/// The fields of a structure-of-arrays rollout row, in buffer order, with their widths in words
/// (obs and next_obs are Acrobot's 6 observations). The shaders get their `RO_*` offsets from
/// this table ([`shared_constants`]), the host reads the rollout back with [`rollout_offset`].
pub const ROLLOUT_FIELDS: [(&str, usize); 9] = [
    ("OBS", 6),
    ("NEXT_OBS", 6),
    ("ACTION", 1),
    ("REWARD", 1),
    ("TERMINATED", 1),
    ("TRUNCATED", 1),
    ("EP_RETURN", 1),
    ("EP_LENGTH", 1),
    ("EPSILON", 1),
];

/// Words per row of a rollout laid out as `fields` (name, width in words).
pub const fn fields_words(fields: &[(&str, usize)]) -> usize {
    let mut n = 0;
    let mut i = 0;
    while i < fields.len() {
        n += fields[i].1;
        i += 1;
    }
    n
}

/// Offset (in rows) of field `name` in a rollout laid out as `fields`.
pub fn field_offset(fields: &[(&str, usize)], name: &str) -> usize {
    let mut off = 0;
    for &(f, w) in fields {
        if f == name {
            return off;
        }
        off += w;
    }
    unreachable!("no rollout field {name}")
}

/// Words per rollout row.
pub const ROLLOUT_WORDS: usize = fields_words(&ROLLOUT_FIELDS);

/// Offset (in rows) of rollout field `name`.
pub fn rollout_offset(name: &str) -> usize {
    field_offset(&ROLLOUT_FIELDS, name)
}

/// The shader's strategy codes (`params.strategy`, the `STRATEGY` override).
#[repr(u32)]
#[derive(Clone, Copy, Debug, PartialEq, Eq)]
pub enum StrategyCode {
    Greedy = 0,
    EpsilonGreedy = 1,
    Softmax = 2,
    RbeSoftmax = 3,
    VdbeSoftmax = 4,
}

impl StrategyCode {
    pub const ALL: [StrategyCode; 5] = [
        StrategyCode::Greedy,
        StrategyCode::EpsilonGreedy,
        StrategyCode::Softmax,
        StrategyCode::RbeSoftmax,
        StrategyCode::VdbeSoftmax,
    ];
}

/// Strategy code of the shader (`params.strategy`).
pub fn strategy_code(s: &StrategyConfig) -> u32 {
    (match s {
        StrategyConfig::Greedy => StrategyCode::Greedy,
        StrategyConfig::EpsilonGreedy { .. } => StrategyCode::EpsilonGreedy,
        StrategyConfig::Softmax { .. } => StrategyCode::Softmax,
        StrategyConfig::RbeSoftmax(_) => StrategyCode::RbeSoftmax,
        StrategyConfig::VdbeSoftmax(_) => StrategyCode::VdbeSoftmax,
    }) as u32
}

/// `PREFIX_UPPER_SNAKE` from a variant's name, e.g. (`PURPOSE`, `RandomAction`) →
/// `PURPOSE_RANDOM_ACTION`.
fn const_name(prefix: &str, variant: impl std::fmt::Debug) -> String {
    let mut out = String::from(prefix);
    for c in format!("{variant:?}").chars() {
        if c.is_uppercase() {
            out.push('_');
        }
        out.push(c.to_ascii_uppercase());
    }
    out
}

/// WGSL constants generated from the Rust definitions they must agree with — the RNG purposes
/// (`rng::Purpose`), the strategy codes and the rollout layout — so shader and host cannot drift.
pub fn shared_constants() -> String {
    let mut s = String::from("// Generated by backend::wgpu::layout::shared_constants.\n");
    for p in crate::rng::Purpose::ALL {
        s.push_str(&format!(
            "const {}: u32 = {}u;\n",
            const_name("PURPOSE", p),
            p as u32
        ));
    }
    for c in StrategyCode::ALL {
        s.push_str(&format!(
            "const {}: u32 = {}u;\n",
            const_name("STRATEGY", c),
            c as u32
        ));
    }
    for (f, _) in ROLLOUT_FIELDS {
        s.push_str(&format!("const RO_{f}: u32 = {}u;\n", rollout_offset(f)));
    }
    s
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
        // The WGSL lander's actor and critic (lunar_lander/act.wgsl): the widest layer of either.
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
    s.push_str(&shared_constants());
    for part in [
        include_str!("../../../shaders/params.wgsl"),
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

/// SPIR-V opcodes: `OpDecorate`, the arithmetic whose results get `NoContraction`, and the
/// instructions the annotation section must precede (types, constants, module variables).
const OP_DECORATE: u32 = 71;
const DECORATION_NO_CONTRACTION: u32 = 42;
const OP_FADD: u32 = 129;
const OP_FSUB: u32 = 131;
const OP_FMUL: u32 = 133;
const OP_FDIV: u32 = 136;
const OP_VECTOR_TIMES_SCALAR: u32 = 142;

/// Mark the result of every float add/sub/mul/div (`OpFAdd`, `OpFSub`, `OpFMul`, `OpFDiv`,
/// `OpVectorTimesScalar`) `NoContraction`, inserting the decorations with the module's others.
pub fn spirv_no_contraction(words: &mut Vec<u32>) {
    const HEADER: usize = 5;
    let mut ids = Vec::new();
    // The first instruction after the annotation section: a type, constant or global.
    let mut insert_at = None;
    let mut i = HEADER;
    while i < words.len() {
        let count = (words[i] >> 16) as usize;
        let op = words[i] & 0xFFFF;
        if count == 0 {
            break;
        }
        if insert_at.is_none() && (19..=59).contains(&op) {
            insert_at = Some(i);
        }
        if matches!(
            op,
            OP_FADD | OP_FSUB | OP_FMUL | OP_FDIV | OP_VECTOR_TIMES_SCALAR
        ) {
            ids.push(words[i + 2]);
        }
        i += count;
    }
    let Some(at) = insert_at else { return };
    let mut decorations = Vec::with_capacity(ids.len() * 3);
    for id in ids {
        decorations.extend_from_slice(&[(3 << 16) | OP_DECORATE, id, DECORATION_NO_CONTRACTION]);
    }
    words.splice(at..at, decorations);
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
        Self::from_source(ctx, shader_source(max_w, max_a, fixed), entries)
    }

    /// Compile `source` (a whole program over the shared bindings of shaders/params.wgsl) and
    /// build the pipelines of `entries`.
    pub fn from_source(
        ctx: &GpuContext,
        source: String,
        entries: &[Pipeline],
    ) -> Result<Program, DeviceError> {
        let (scope, module) = Self::wgsl_module(ctx, source);
        Self::with_module(ctx, scope, module, entries)
    }

    /// The shader module of `source` as wgpu translates it, inside a validation error scope.
    fn wgsl_module(
        ctx: &GpuContext,
        source: String,
    ) -> (::wgpu::ErrorScopeGuard, ::wgpu::ShaderModule) {
        let dev = &ctx.device;
        let scope = dev.push_error_scope(::wgpu::ErrorFilter::Validation);
        let module = dev.create_shader_module(::wgpu::ShaderModuleDescriptor {
            label: Some("vec-train shaders"),
            source: ::wgpu::ShaderSource::Wgsl(source.into()),
        });
        (scope, module)
    }

    /// [`Program::from_source`] with every floating-point add, subtract, multiply and divide
    /// marked `NoContraction`, so the driver rounds each one as the Rust twin does instead of
    /// fusing `a·b + c` (docs/design.md §L). Needs a Vulkan device opened with
    /// `PASSTHROUGH_SHADERS` ([`GpuContext::exact_spirv`]); the WGSL is translated and validated
    /// by naga here, as wgpu would.
    pub fn from_source_exact(
        ctx: &GpuContext,
        source: String,
        entries: &[Pipeline],
    ) -> Result<Program, DeviceError> {
        let (scope, module) = Self::exact_module(ctx, source, entries)?;
        Self::with_module(ctx, scope, module, entries)
    }

    /// The shader module of [`Program::from_source_exact`] (the entry points of `entries`
    /// declared, as passthrough modules need) inside a validation error scope.
    fn exact_module(
        ctx: &GpuContext,
        source: String,
        entries: &[Pipeline],
    ) -> Result<(::wgpu::ErrorScopeGuard, ::wgpu::ShaderModule), DeviceError> {
        let err = |m: String| DeviceError::Gpu {
            adapter: ctx.describe(),
            message: m,
        };
        let module = naga::front::wgsl::parse_str(&source).map_err(|e| {
            err(format!(
                "parsing the shaders: {}",
                e.emit_to_string(&source)
            ))
        })?;
        let info = naga::valid::Validator::new(
            naga::valid::ValidationFlags::all(),
            naga::valid::Capabilities::FLOAT64,
        )
        .validate(&module)
        .map_err(|e| {
            err(format!(
                "validating the shaders: {}",
                e.emit_to_string(&source)
            ))
        })?;
        let options = naga::back::spv::Options {
            lang_version: (1, 3),
            flags: naga::back::spv::WriterFlags::empty(),
            ..Default::default()
        };
        let mut words = naga::back::spv::write_vec(&module, &info, &options, None)
            .map_err(|e| err(format!("writing SPIR-V: {e}")))?;
        spirv_no_contraction(&mut words);
        let points: Vec<::wgpu::PassthroughShaderEntryPoint> = entries
            .iter()
            .map(|(_, entry, _)| ::wgpu::PassthroughShaderEntryPoint {
                name: (*entry).into(),
                workgroup_size: (super::WORKGROUP, 1, 1),
            })
            .collect();
        let dev = &ctx.device;
        let scope = dev.push_error_scope(::wgpu::ErrorFilter::Validation);
        // SAFETY: the SPIR-V is naga's own translation of WGSL it has just validated, plus
        // NoContraction decorations (which only forbid fusing).
        let module = unsafe {
            dev.create_shader_module_passthrough(::wgpu::ShaderModuleDescriptorPassthrough {
                label: Some("vec-train shaders (exact)"),
                entry_points: points.into(),
                spirv: Some(words.into()),
                ..Default::default()
            })
        };
        Ok((scope, module))
    }

    fn with_module(
        ctx: &GpuContext,
        scope: ::wgpu::ErrorScopeGuard,
        module: ::wgpu::ShaderModule,
        entries: &[Pipeline],
    ) -> Result<Program, DeviceError> {
        let dev = &ctx.device;
        let layout = dev.create_bind_group_layout(&::wgpu::BindGroupLayoutDescriptor {
            label: Some("vec-train bindings"),
            entries: &[
                ::wgpu::BindGroupLayoutEntry {
                    binding: 0,
                    visibility: ::wgpu::ShaderStages::COMPUTE,
                    ty: ::wgpu::BindingType::Buffer {
                        // One slot of a `ParamsSlots` buffer per dispatch (gpu.rs); storage,
                        // not uniform, for lavapipe's sake (gpu.rs `ParamsSlots`).
                        ty: ::wgpu::BufferBindingType::Storage { read_only: true },
                        has_dynamic_offset: true,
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
        Self::pop_scope(ctx, scope, "compiling the shaders")?;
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

    /// Build the pipelines of `entries` from another program over the same bindings (compiled
    /// exactly as [`Program::from_source_exact`] when `exact`): the lander's acting pass is a
    /// module of its own, so the solver's pipelines stay the same whatever the networks' sizes
    /// (on llvmpipe they take minutes to compile on a cold cache).
    pub fn add_module(
        &mut self,
        ctx: &GpuContext,
        source: String,
        entries: &[Pipeline],
        exact: bool,
    ) -> Result<(), DeviceError> {
        let (scope, module) = if exact {
            Self::exact_module(ctx, source, entries)?
        } else {
            Self::wgsl_module(ctx, source)
        };
        Self::pop_scope(ctx, scope, "compiling the shaders")?;
        for spec in entries {
            self.compile_in(ctx, &module, spec)?;
        }
        ctx.check()
    }

    /// The validation error of `scope`, if any, as a [`DeviceError`] saying what was being done.
    fn pop_scope(
        ctx: &GpuContext,
        scope: ::wgpu::ErrorScopeGuard,
        doing: &str,
    ) -> Result<(), DeviceError> {
        match pollster::block_on(scope.pop()) {
            Some(err) => Err(DeviceError::Gpu {
                adapter: ctx.describe(),
                message: format!("{doing}: {err}"),
            }),
            None => Ok(()),
        }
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
        let module = self.module.clone();
        self.compile_in(ctx, &module, spec)
    }

    fn compile_in(
        &mut self,
        ctx: &GpuContext,
        module: &::wgpu::ShaderModule,
        spec: &Pipeline,
    ) -> Result<(), DeviceError> {
        let (name, entry, constants) = spec;
        let scope = ctx.device.push_error_scope(::wgpu::ErrorFilter::Validation);
        let p = ctx
            .device
            .create_compute_pipeline(&::wgpu::ComputePipelineDescriptor {
                label: Some(name),
                layout: Some(&self.pipeline_layout),
                module,
                entry_point: Some(entry),
                compilation_options: ::wgpu::PipelineCompilationOptions {
                    constants,
                    zero_initialize_workgroup_memory: false,
                },
                cache: None,
            });
        Self::pop_scope(ctx, scope, &format!("building the compute pipeline {name}"))?;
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

#[cfg(test)]
mod tests {
    use super::*;

    #[test]
    fn the_shaders_shared_constants_come_from_the_rust_definitions_only() {
        let c = shared_constants();
        assert!(c.contains("const PURPOSE_RANDOM_ACTION: u32 = 2u;"), "{c}");
        assert!(
            c.contains("const PURPOSE_CANDIDATE_NOISE: u32 = 6u;"),
            "{c}"
        );
        assert!(c.contains("const STRATEGY_RBE_SOFTMAX: u32 = 3u;"), "{c}");
        assert!(c.contains("const RO_EPSILON: u32 = 18u;"), "{c}");
        assert_eq!(ROLLOUT_WORDS, 19);
        // No shader defines one of them by hand, and every one a shader names is generated.
        let src = shader_source(8, 3, None);
        let body = &src[src.find(&c).unwrap() + c.len()..];
        for prefix in ["PURPOSE_", "STRATEGY_", "RO_"] {
            assert!(
                !body.contains(&format!("const {prefix}")),
                "hand-written {prefix}*"
            );
            let mut rest = body;
            while let Some(i) = rest.find(prefix) {
                let start = &rest[i..];
                let name: String = start
                    .chars()
                    .take_while(|ch| ch.is_ascii_uppercase() || ch.is_ascii_digit() || *ch == '_')
                    .collect();
                // Only whole identifiers (not e.g. a field `foo_RO_x`).
                let whole = i == 0 || !rest.as_bytes()[i - 1].is_ascii_alphanumeric();
                if whole && name.len() > prefix.len() {
                    assert!(
                        c.contains(&format!("const {name}:")),
                        "{name} is not generated"
                    );
                }
                rest = &rest[i + prefix.len()..];
            }
        }
    }
}
