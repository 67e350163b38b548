//! Buffers, dispatch and readback (wgpu's hello_compute idiom: storage buffer → copy → MAP_READ
//! staging buffer → `map_async` + `poll`). Every wgpu failure comes back as a [`DeviceError`].

use super::device::{DeviceError, GpuContext};
use super::layout::{rollout_offset, Inst, Params, Program, ROLLOUT_WORDS};
use super::WORKGROUP;
use crate::backend::Rollout;
use ::wgpu::util::DeviceExt;

pub(super) fn gpu_err(ctx: &GpuContext, message: String) -> DeviceError {
    DeviceError::Gpu {
        adapter: ctx.describe(),
        message,
    }
}

pub(super) fn storage(
    ctx: &GpuContext,
    label: &str,
    bytes: &[u8],
    extra: ::wgpu::BufferUsages,
) -> ::wgpu::Buffer {
    // wgpu rejects zero-sized bindings, and `weights` is read as vec4: pad to a multiple of 16.
    let mut data = bytes.to_vec();
    data.resize(bytes.len().div_ceil(16).max(1) * 16, 0);
    ctx.device
        .create_buffer_init(&::wgpu::util::BufferInitDescriptor {
            label: Some(label),
            contents: &data,
            usage: ::wgpu::BufferUsages::STORAGE | ::wgpu::BufferUsages::COPY_DST | extra,
        })
}

pub(super) fn plain(
    ctx: &GpuContext,
    label: &str,
    size: u64,
    usage: ::wgpu::BufferUsages,
) -> ::wgpu::Buffer {
    ctx.device.create_buffer(&::wgpu::BufferDescriptor {
        label: Some(label),
        size: size.max(16),
        usage,
        mapped_at_creation: false,
    })
}

/// Copy `bytes` of `src` into `staging`, map it, and hand the bytes to `f`.
pub(super) fn read_with<R>(
    ctx: &GpuContext,
    encoder: ::wgpu::CommandEncoder,
    staging: &::wgpu::Buffer,
    bytes: u64,
    f: impl FnOnce(&[u8]) -> R,
) -> Result<R, DeviceError> {
    ctx.queue.submit([encoder.finish()]);
    let slice = staging.slice(0..bytes);
    let (tx, rx) = std::sync::mpsc::channel();
    slice.map_async(::wgpu::MapMode::Read, move |r| {
        let _ = tx.send(r);
    });
    ctx.wait()?;
    match rx.recv() {
        Ok(Ok(())) => {}
        Ok(Err(e)) => return Err(gpu_err(ctx, format!("mapping the readback buffer: {e}"))),
        Err(_) => return Err(gpu_err(ctx, "readback callback never ran".into())),
    }
    let out = {
        let view = slice
            .get_mapped_range()
            .map_err(|e| gpu_err(ctx, format!("reading the mapped buffer: {e}")))?;
        f(&view)
    };
    staging.unmap();
    Ok(out)
}

/// `&[u8]` → `Vec<T>` (a copy: the mapped range need not be aligned for `T`).
pub(super) fn words<T: bytemuck::Pod>(b: &[u8]) -> Vec<T> {
    bytemuck::pod_collect_to_vec(b)
}

/// Copy field `f` (`width` words per row, `rows` rows) of a SoA rollout into `dst`.
pub(super) fn field<T: bytemuck::Pod>(
    b: &[u8],
    rows: usize,
    f: usize,
    width: usize,
    dst: &mut [T],
) {
    let start = rows * f * 4;
    let len = rows * width * 4;
    let src = &b[start..start + len];
    match bytemuck::try_cast_slice::<u8, T>(src) {
        Ok(s) => dst.copy_from_slice(s),
        Err(_) => dst.copy_from_slice(&words::<T>(src)),
    }
}

/// Write `bytes` to the start of storage buffer `buf`; where it is too small, replace it by a new
/// one holding them. Returns whether the buffer was replaced (its bind group must be rebuilt).
pub(super) fn write_or_grow(
    ctx: &GpuContext,
    buf: &mut ::wgpu::Buffer,
    label: &str,
    bytes: &[u8],
) -> bool {
    if buf.size() < bytes.len() as u64 {
        *buf = storage(ctx, label, bytes, ::wgpu::BufferUsages::empty());
        true
    } else {
        ctx.queue.write_buffer(buf, 0, bytes);
        false
    }
}

/// Bytes between two dispatches' `Params` in a params buffer: the size of `Params`, 256, which
/// is also the largest storage offset alignment WebGPU lets an adapter ask for, so every adapter
/// accepts these offsets.
pub(super) const PARAMS_STRIDE: u64 = std::mem::size_of::<Params>() as u64;

/// A buffer of `Params` slots, one per dispatch of a submission, bound with a dynamic offset:
/// the dispatches of many env steps, each with its own parameters, go to the device in one
/// submission (docs/design.md §L "Submissions"). A read-only storage binding, not a uniform one:
/// on lavapipe the lander's steps bound as a uniform ran two orders of magnitude slower, and its
/// memory grew by megabytes per step (§L).
pub(super) struct ParamsSlots {
    buf: ::wgpu::Buffer,
    slots: usize,
}

impl ParamsSlots {
    pub fn new(ctx: &GpuContext, slots: usize) -> Self {
        let slots = slots.max(1);
        ParamsSlots {
            buf: plain(
                ctx,
                "params",
                slots as u64 * PARAMS_STRIDE,
                ::wgpu::BufferUsages::STORAGE | ::wgpu::BufferUsages::COPY_DST,
            ),
            slots,
        }
    }

    pub fn buffer(&self) -> &::wgpu::Buffer {
        &self.buf
    }

    /// Make room for `slots` dispatches; true when the buffer was replaced, so the bind group
    /// that names it must be rebuilt.
    pub fn reserve(&mut self, ctx: &GpuContext, slots: usize) -> bool {
        if slots <= self.slots {
            return false;
        }
        *self = ParamsSlots::new(ctx, slots.next_power_of_two());
        true
    }
}

/// One dispatch of a submission: the entry point and its parameters.
pub(super) type Pass = (&'static str, Params);

/// Write the parameters of `passes` into `slots`, encode the passes in order in one compute pass
/// of `n` invocations each (every dispatch bound at its own params slot; WebGPU orders the
/// storage writes of one dispatch before the next's reads), and submit them at once. `slots`
/// must hold `passes.len()` entries (`ParamsSlots::reserve`).
pub(super) fn submit_passes(
    ctx: &GpuContext,
    program: &Program,
    slots: &ParamsSlots,
    bind_group: &::wgpu::BindGroup,
    n: usize,
    passes: &[Pass],
) -> Result<(), DeviceError> {
    if passes.is_empty() {
        return Ok(());
    }
    if passes.len() > slots.slots {
        return Err(gpu_err(
            ctx,
            format!(
                "{} dispatches for {} params slots",
                passes.len(),
                slots.slots
            ),
        ));
    }
    let mut bytes = Vec::with_capacity(passes.len() * PARAMS_STRIDE as usize);
    for (_, p) in passes {
        bytes.extend_from_slice(bytemuck::bytes_of(p));
    }
    ctx.queue.write_buffer(&slots.buf, 0, &bytes);
    let mut enc = ctx
        .device
        .create_command_encoder(&::wgpu::CommandEncoderDescriptor {
            label: Some(passes[0].0),
        });
    {
        let mut pass = enc.begin_compute_pass(&::wgpu::ComputePassDescriptor {
            label: Some(passes[0].0),
            timestamp_writes: None,
        });
        for (j, (name, _)) in passes.iter().enumerate() {
            let pipeline = program
                .pipeline(name)
                .ok_or_else(|| gpu_err(ctx, format!("{name} pipeline missing")))?;
            pass.set_pipeline(pipeline);
            pass.set_bind_group(0, bind_group, &[(j as u64 * PARAMS_STRIDE) as u32]);
            pass.dispatch_workgroups((n as u32).div_ceil(WORKGROUP), 1, 1);
        }
    }
    ctx.queue.submit([enc.finish()]);
    ctx.check()
}

/// The persistent buffers of a [`super::WgpuBackend`].
pub struct Buffers {
    params: ParamsSlots,
    weights: ::wgpu::Buffer,
    state: ::wgpu::Buffer,
    aux: ::wgpu::Buffer,
    rollout: ::wgpu::Buffer,
    staging: ::wgpu::Buffer,
    bind_group: ::wgpu::BindGroup,
    n: usize,
    /// Invocations of a dispatch: each run's instances rounded up to whole workgroups.
    invocations: usize,
}

impl Buffers {
    pub fn new(
        ctx: &GpuContext,
        program: &Program,
        init: &[Inst],
        weights: &[f32],
        invocations: usize,
    ) -> Result<Self, DeviceError> {
        let n = init.len();
        let params = ParamsSlots::new(ctx, 1);
        let weights = storage(
            ctx,
            "weights",
            bytemuck::cast_slice(weights),
            ::wgpu::BufferUsages::empty(),
        );
        let state = storage(
            ctx,
            "state",
            bytemuck::cast_slice(init),
            ::wgpu::BufferUsages::COPY_SRC,
        );
        let aux = storage(ctx, "aux", &[], ::wgpu::BufferUsages::empty());
        let rollout = plain(
            ctx,
            "rollout",
            16,
            ::wgpu::BufferUsages::STORAGE | ::wgpu::BufferUsages::COPY_SRC,
        );
        let staging = plain(
            ctx,
            "staging",
            std::mem::size_of_val(init) as u64,
            ::wgpu::BufferUsages::MAP_READ | ::wgpu::BufferUsages::COPY_DST,
        );
        let bind_group = bind(
            ctx,
            program,
            params.buffer(),
            &weights,
            &state,
            &rollout,
            &aux,
        );
        ctx.check()?;
        Ok(Self {
            params,
            weights,
            state,
            aux,
            rollout,
            staging,
            bind_group,
            n,
            invocations,
        })
    }

    /// Write `flat` at f32 `offset` of the weights buffer (a run's block, docs/design.md §M).
    pub fn write_weights(
        &mut self,
        ctx: &GpuContext,
        offset: usize,
        flat: &[f32],
    ) -> Result<(), DeviceError> {
        ctx.queue.write_buffer(
            &self.weights,
            (offset * 4) as u64,
            bytemuck::cast_slice(flat),
        );
        ctx.check()
    }

    /// Replace every instance's state (a reset from the host).
    pub fn write_state(&mut self, ctx: &GpuContext, st: &[Inst]) -> Result<(), DeviceError> {
        self.write_state_range(ctx, 0, st)
    }

    /// Overwrite the states of instances `first..first + st.len()` (one run's of a shared
    /// buffer).
    pub fn write_state_range(
        &mut self,
        ctx: &GpuContext,
        first: usize,
        st: &[Inst],
    ) -> Result<(), DeviceError> {
        let at = (first * std::mem::size_of::<Inst>()) as u64;
        ctx.queue
            .write_buffer(&self.state, at, bytemuck::cast_slice(st));
        ctx.check()
    }

    /// Write `words` to the `aux` binding (the host's actions), growing it first if needed.
    pub fn write_aux(
        &mut self,
        ctx: &GpuContext,
        program: &Program,
        words: &[u32],
    ) -> Result<(), DeviceError> {
        if write_or_grow(ctx, &mut self.aux, "aux", bytemuck::cast_slice(words)) {
            self.rebind(ctx, program);
        }
        ctx.check()
    }

    fn rebind(&mut self, ctx: &GpuContext, program: &Program) {
        self.bind_group = bind(
            ctx,
            program,
            self.params.buffer(),
            &self.weights,
            &self.state,
            &self.rollout,
            &self.aux,
        );
    }

    /// Grow the rollout and staging buffers to `bytes` (and rebind).
    fn ensure(&mut self, ctx: &GpuContext, program: &Program, bytes: u64) {
        if self.rollout.size() < bytes {
            self.rollout = plain(
                ctx,
                "rollout",
                bytes,
                ::wgpu::BufferUsages::STORAGE | ::wgpu::BufferUsages::COPY_SRC,
            );
            self.rebind(ctx, program);
        }
        if self.staging.size() < bytes {
            self.staging = plain(
                ctx,
                "staging",
                bytes,
                ::wgpu::BufferUsages::MAP_READ | ::wgpu::BufferUsages::COPY_DST,
            );
        }
    }

    /// Submit the dispatches of the fused kernel with parameters `ps`, in order, at once (no
    /// wait; `submit_passes`).
    pub fn submit(
        &mut self,
        ctx: &GpuContext,
        program: &Program,
        ps: &[Params],
    ) -> Result<(), DeviceError> {
        if self.params.reserve(ctx, ps.len()) {
            self.rebind(ctx, program);
        }
        let passes: Vec<Pass> = ps
            .iter()
            .map(|p| {
                let name = if p.record == 1 {
                    super::FUSED_RECORD
                } else {
                    super::FUSED_STATS
                };
                (name, *p)
            })
            .collect();
        submit_passes(
            ctx,
            program,
            &self.params,
            &self.bind_group,
            self.invocations,
            &passes,
        )
    }

    /// Make room for a rollout of `rows` rows (before the dispatches that write it).
    pub fn ensure_rollout(&mut self, ctx: &GpuContext, program: &Program, rows: usize) {
        self.ensure(ctx, program, (rows * ROLLOUT_WORDS * 4) as u64);
    }

    /// Read the rows written by the submitted dispatches, `rows` per run in one block per run
    /// (fused.wgsl `enter_run`), into rows `row0..` of each run's rollout in `outs`.
    pub fn read_rollout(
        &mut self,
        ctx: &GpuContext,
        rows: usize,
        outs: &mut [Rollout],
        row0: usize,
    ) -> Result<(), DeviceError> {
        let all = rows * outs.len();
        let bytes = (all * ROLLOUT_WORDS * 4) as u64;
        let mut enc = ctx
            .device
            .create_command_encoder(&::wgpu::CommandEncoderDescriptor {
                label: Some("readback"),
            });
        enc.copy_buffer_to_buffer(&self.rollout, 0, &self.staging, 0, bytes);
        let od = 6;
        read_with(ctx, enc, &self.staging, bytes, |b| {
            let (r0, r1) = (row0, row0 + rows);
            let at = rollout_offset;
            for (run, out) in outs.iter_mut().enumerate() {
                // Run `run`'s block of every field: its rows start at run·rows.
                let f = |name: &str, width: usize| {
                    let start = (all * at(name) + run * rows * width) * 4;
                    &b[start..start + rows * width * 4]
                };
                field(f("OBS", od), rows, 0, od, &mut out.obs[r0 * od..r1 * od]);
                field(
                    f("NEXT_OBS", od),
                    rows,
                    0,
                    od,
                    &mut out.next_obs[r0 * od..r1 * od],
                );
                field(f("ACTION", 1), rows, 0, 1, &mut out.actions[r0..r1]);
                field(f("REWARD", 1), rows, 0, 1, &mut out.rewards[r0..r1]);
                field(f("TERMINATED", 1), rows, 0, 1, &mut out.terminated[r0..r1]);
                field(f("TRUNCATED", 1), rows, 0, 1, &mut out.truncated[r0..r1]);
                field(
                    f("EP_RETURN", 1),
                    rows,
                    0,
                    1,
                    &mut out.episode_return[r0..r1],
                );
                field(
                    f("EP_LENGTH", 1),
                    rows,
                    0,
                    1,
                    &mut out.episode_length[r0..r1],
                );
                field(f("EPSILON", 1), rows, 0, 1, &mut out.epsilon[r0..r1]);
            }
        })
    }

    pub fn read_state(&mut self, ctx: &GpuContext) -> Result<Vec<Inst>, DeviceError> {
        self.read_state_range(ctx, 0, self.n)
    }

    /// The states of instances `first..first + count` (one run's of a shared buffer).
    pub fn read_state_range(
        &mut self,
        ctx: &GpuContext,
        first: usize,
        count: usize,
    ) -> Result<Vec<Inst>, DeviceError> {
        let size = std::mem::size_of::<Inst>();
        let bytes = (count * size) as u64;
        let mut enc = ctx
            .device
            .create_command_encoder(&::wgpu::CommandEncoderDescriptor {
                label: Some("state"),
            });
        enc.copy_buffer_to_buffer(&self.state, (first * size) as u64, &self.staging, 0, bytes);
        read_with(ctx, enc, &self.staging, bytes, words::<Inst>)
    }
}

pub(super) fn bind(
    ctx: &GpuContext,
    program: &Program,
    params: &::wgpu::Buffer,
    weights: &::wgpu::Buffer,
    state: &::wgpu::Buffer,
    rollout: &::wgpu::Buffer,
    aux: &::wgpu::Buffer,
) -> ::wgpu::BindGroup {
    // `params` is one slot of a `ParamsSlots` buffer, picked by the dispatch's dynamic offset.
    let params = ::wgpu::BindGroupEntry {
        binding: 0,
        resource: ::wgpu::BindingResource::Buffer(::wgpu::BufferBinding {
            buffer: params,
            offset: 0,
            size: ::wgpu::BufferSize::new(PARAMS_STRIDE),
        }),
    };
    let entries = std::iter::once(params)
        .chain(
            [weights, state, rollout, aux]
                .iter()
                .enumerate()
                .map(|(j, b)| ::wgpu::BindGroupEntry {
                    binding: j as u32 + 1,
                    resource: b.as_entire_binding(),
                }),
        )
        .collect::<Vec<_>>();
    ctx.device.create_bind_group(&::wgpu::BindGroupDescriptor {
        label: Some("vec-train bind group"),
        layout: program.layout(),
        entries: &entries,
    })
}

#[allow(clippy::too_many_arguments)]
/// Run a test entry point once on fresh buffers: `aux` in, `out_words` u32 out (probe.wgsl).
pub fn run_probe(
    ctx: &GpuContext,
    program: &Program,
    entry: &str,
    p: &Params,
    invocations: u32,
    weights: &[f32],
    aux: &[u32],
    out_words: usize,
) -> Result<Vec<u32>, DeviceError> {
    let pipeline = program
        .pipeline(entry)
        .ok_or_else(|| gpu_err(ctx, format!("entry point {entry} not built")))?;
    let params = params_buffer(ctx, p);
    let w = storage(
        ctx,
        "weights",
        bytemuck::cast_slice(weights),
        ::wgpu::BufferUsages::empty(),
    );
    let state = storage(ctx, "state", &[], ::wgpu::BufferUsages::empty());
    let a = storage(
        ctx,
        "aux",
        bytemuck::cast_slice(aux),
        ::wgpu::BufferUsages::empty(),
    );
    let bytes = (out_words * 4) as u64;
    let out = plain(
        ctx,
        "probe out",
        bytes,
        ::wgpu::BufferUsages::STORAGE | ::wgpu::BufferUsages::COPY_SRC,
    );
    let staging = plain(
        ctx,
        "probe staging",
        bytes,
        ::wgpu::BufferUsages::MAP_READ | ::wgpu::BufferUsages::COPY_DST,
    );
    let bg = bind(ctx, program, &params, &w, &state, &out, &a);
    let mut enc = ctx
        .device
        .create_command_encoder(&::wgpu::CommandEncoderDescriptor { label: Some(entry) });
    {
        let mut pass = enc.begin_compute_pass(&::wgpu::ComputePassDescriptor {
            label: Some(entry),
            timestamp_writes: None,
        });
        pass.set_pipeline(pipeline);
        pass.set_bind_group(0, &bg, &[0]);
        pass.dispatch_workgroups(invocations.div_ceil(WORKGROUP), 1, 1);
    }
    enc.copy_buffer_to_buffer(&out, 0, &staging, 0, bytes.max(16));
    read_with(ctx, enc, &staging, bytes.max(16), |b| {
        let mut v = words::<u32>(b);
        v.truncate(out_words);
        v
    })
}

pub(super) fn params_buffer(ctx: &GpuContext, p: &Params) -> ::wgpu::Buffer {
    ctx.device
        .create_buffer_init(&::wgpu::util::BufferInitDescriptor {
            label: Some("params"),
            contents: bytemuck::bytes_of(p),
            usage: ::wgpu::BufferUsages::STORAGE,
        })
}
