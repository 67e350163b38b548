// The run parameters and the bindings every program shares (the Acrobot program of common.wgsl
// and the lander program of lunar_lander/common.wgsl add binding 2, their per-instance state).
// `src/backend/wgpu/layout.rs` holds the host twin of `Params` with the same field order; change
// both together.

struct Params {
    n: u32,
    k: u32,
    key0: u32,
    key1: u32,
    // Acrobot: 0 uniform random actions, 1 acting MLP + strategy, 2 actions from the host (the
    // fused kernel's MODE). The landers: the LUNAR_ACTIONS_* values (shaders/lunar_lander/).
    mode: u32,
    // 0 greedy, 1 ε-greedy, 2 Softmax, 3 RBE-Softmax, 4 VDBE-Softmax (method.md §1).
    strategy: u32,
    n_actions: u32,
    // 0 Gymnasium (−1 / 0 at the goal), 1 the paper's height reward (method.md §4).
    reward_kind: u32,
    // 1: write rollout rows; 0: only the per-instance counters (env-only benchmark).
    record: u32,
    num_layers: u32,
    max_steps: u32,
    // RBE granularity: 0 step, 1 episode.
    granularity: u32,
    inv_tau: f32,
    inv_tau_mt: f32,
    inv_tau_lt: f32,
    // 0.5 / τ of Eq. 6 (computed on the host, as src/explore/rbe.rs does).
    half_inv_tau_k: f32,
    theta: f32,
    one_minus_theta: f32,
    eps_init: f32,
    reset_on_end: u32,
    gamma: f32,
    vdbe_alpha: f32,
    vdbe_sigma: f32,
    xi_v: f32,
    eg_start: f32,
    eg_end: f32,
    eg_decay: f32,
    eg_has_decay: u32,
    // Env steps taken by all instances before this dispatch (ε-greedy schedule).
    total_lo: u32,
    total_hi: u32,
    // Rollout rows of the whole collect (K · n): the field stride of the SoA rollout buffer.
    rows: u32,
    // 1: zero the per-instance episode counters first (first dispatch of a `run_steps`).
    reset_counters: u32,
    // Step index of this dispatch's first step within the rollout (K split over dispatches).
    t_base: u32,
    // LunarLander (shaders/lunar_lander/): 1 for LunarLanderContinuous-v3, the solver's
    // iteration counts, wind (§B.4 step 6), and the global index of this dispatch's first
    // instance (the instances are split over several state buffers when one binding cannot
    // hold them).
    continuous: u32,
    velocity_iterations: u32,
    position_iterations: u32,
    enable_wind: u32,
    wind_power: f32,
    turbulence_power: f32,
    first: u32,
    // The lander kernel's operation (shaders/lunar_lander/kernel.wgsl).
    op: u32,
    // DDPG's acting side on the lander (shaders/lunar_lander/act.wgsl): |C(s)|, σ_c, the
    // action-noise σ, the critic's layer count, its first entry in `sizes`, its first weight.
    candidates: u32,
    candidate_sigma: f32,
    action_noise: f32,
    critic_num_layers: u32,
    critic_sizes_at: u32,
    critic_w_off: u32,
    // The ε-greedy schedule's ε after this step, computed on the host as src/explore does.
    eg_now: f32,
    sizes: array<vec4<u32>, 4>,
}

// One slot of the host's params buffer per dispatch (dynamic offset; read-only storage rather
// than uniform, see `ParamsSlots` in src/backend/wgpu/gpu.rs).
@group(0) @binding(0) var<storage, read> params: Params;
// The acting MLP in the flat layout of `MlpShape` (per layer W [out][in], then b), read as
// vec4 so aligned rows load four weights at once (the host pads the buffer to a multiple of 4).
@group(0) @binding(1) var<storage, read> weights: array<vec4<f32>>;
// Rollout, structure of arrays over `params.rows` rows, all words u32 (f32 by bitcast).
@group(0) @binding(3) var<storage, read_write> rollout: array<u32>;
// Inputs of the test entry points (probe.wgsl).
@group(0) @binding(4) var<storage, read> aux: array<u32>;
