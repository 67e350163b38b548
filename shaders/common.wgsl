// The Acrobot program's per-instance state (binding 2). `src/backend/wgpu/layout.rs` holds the
// host twin of `Inst` with the same field order; change both together. `MAX_W` (widest layer) and
// `MAX_A` (actions) are prepended at pipeline build.

// Per-instance state that stays on the device between dispatches (design.md §Data flow).
struct Inst {
    // Acrobot [θ1, θ2, θ̇1, θ̇2] (f32).
    s: vec4<f32>,
    r_mt: f32,
    r_lt: f32,
    eps: f32,
    ep_ret: f32,
    ep_step: u32,
    // Steps taken since construction: the RNG step counter.
    gstep: u32,
    done_count: u32,
    done_len: u32,
    done_ret: f32,
    // The Philox key of the instance's run (fused.wgsl `enter_run`, docs/design.md §M).
    key0: u32,
    key1: u32,
    pad0: u32,
}

@group(0) @binding(2) var<storage, read_write> state: array<Inst>;
