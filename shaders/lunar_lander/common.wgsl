// The per-instance state of the lander program, kept on the device between dispatches
// (design.md §D); the host twin is `src/backend/wgpu/lunar_layout.rs` (same fields and order).

// Everything about an instance outside its physics world (the Rust `Meta` of env.rs, plus the
// exploration state and episode counters the fused loop keeps, as `Inst` does for Acrobot).
struct LunarMeta {
    // The previous step's shaping (valid when has_prev = 1), the episode's return, and the
    // engine powers of the step under way (fuel costs, §B.9), in f64.
    prev_shaping: f64,
    ep_return: f64,
    powers_main: f64,
    powers_side: f64,
    // The current observation (what the next action is chosen from).
    obs: array<f32, 8>,
    // The action of the step under way (rollout row).
    act_cont: vec2<f32>,
    act_discrete: u32,
    // PHASE_AGENT, or PHASE_RESET while the hidden reset step is under way (kernel.wgsl).
    phase: u32,
    has_prev: u32,
    // Wind and turbulence indices (§B.4 step 6; used when params.enable_wind = 1).
    wind_idx: i32,
    torque_idx: i32,
    // Steps taken since construction: the RNG step counter.
    gstep: u32,
    ep_step: u32,
    r_mt: f32,
    r_lt: f32,
    eps: f32,
    // Episodes finished in this `run_steps` call: count, summed lengths and returns.
    done_count: u32,
    done_len: u32,
    done_ret: f32,
    // 1 where the last finished episode ended by landing (sleep).
    landed: u32,
    // What the exploration update after an agent step reads (act.wgsl, `lunar_explore`): the
    // observation the step produced (before any reset), the ε and Q(s, a) the action was chosen
    // with, the step's reward, the finished episode's return, and STEP_TERMINATED | STEP_DONE.
    next_obs: array<f32, 8>,
    eps_used: f32,
    q_taken: f32,
    step_reward: f32,
    step_return: f32,
    step_flags: u32,
    pad: u32,
}

const STEP_TERMINATED: u32 = 1u;
const STEP_DONE: u32 = 2u;

struct LunarInst {
    world: World,
    info: LunarMeta,
}

// This dispatch's instances: params.first + local index is the global instance index.
@group(0) @binding(2) var<storage, read_write> lunar_state: array<LunarInst>;
