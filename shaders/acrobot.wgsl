// Acrobot-v1 in f32, the twin of the f32 path of src/envs/acrobot.rs (envs.md §A): "book"
// dynamics, one RK4 step of dt = 0.2, wrap and clip, observation, reward, termination, reset.
// Same formulas in the same order, so CPU and WGSL states agree to f32 rounding.

const ACRO_PI: f32 = 3.141592653589793f;
const ACRO_TAU: f32 = 6.283185307179586f;
const ACRO_DT: f32 = 0.2f;
const ACRO_HALF_DT: f32 = 0.1f;
// h / 6 of the RK4 combination, as the Rust code computes it in f32.
const ACRO_SIXTH_DT: f32 = 0.2f / 6.0f;
const ACRO_MAX_VEL_1: f32 = 12.566370614359172f;
const ACRO_MAX_VEL_2: f32 = 28.274333882308138f;

// (sin θ1, cos θ1, sin θ2, cos θ2) of a state: the only trigonometry the dynamics, the height
// and the observation need (angle-sum identities for θ1 + θ2, `Real::gravity_terms` and
// `Real::cos_terms` of src/math.rs). The kernels carry a state's `trig` from the step that made
// it (the same values the Rust code recomputes).
fn acrobot_trig(s: vec4<f32>) -> vec4<f32> {
    let a = sin_cos_f32(s.x);
    let b = sin_cos_f32(s.y);
    return vec4<f32>(a.x, a.y, b.x, b.y);
}

// §A.5 "book" dynamics: derivatives of [θ1, θ2, θ̇1, θ̇2] under torque `a`; `trig` of `s`.
fn acrobot_dsdt(s: vec4<f32>, trig: vec4<f32>, a: f32) -> vec4<f32> {
    let dtheta1 = s.z;
    let dtheta2 = s.w;
    let m1 = 1.0f;
    let m2 = 1.0f;
    let l1 = 1.0f;
    let lc1 = 0.5f;
    let lc2 = 0.5f;
    let i1 = 1.0f;
    let i2 = 1.0f;
    let g = 9.8f;
    let sin_t2 = trig.z;
    let cos_t2 = trig.w;
    let d1 = m1 * lc1 * lc1 + m2 * (l1 * l1 + lc2 * lc2 + 2.0 * l1 * lc2 * cos_t2) + i1 + i2;
    let d2 = m2 * (lc2 * lc2 + l1 * lc2 * cos_t2) + i2;
    // Gravity terms cos(θ1 − π/2) = sin θ1 and cos(θ1 + θ2 − π/2) = sin(θ1 + θ2) by the
    // angle-sum identity (`Real::gravity_terms` for f32).
    let grav1 = trig.x;
    let grav12 = trig.x * cos_t2 + trig.y * sin_t2;
    let phi2 = m2 * lc2 * g * grav12;
    let phi1 = -m2 * l1 * lc2 * square(dtheta2) * sin_t2
        - 2.0 * m2 * l1 * lc2 * dtheta2 * dtheta1 * sin_t2
        + (m1 * lc1 + m2 * l1) * g * grav1
        + phi2;
    // The divisions by d1 as products with 1/d1 (`Real::div_by` for f32).
    let inv_d1 = 1.0 / d1;
    let ddtheta2 = (a + d2 * inv_d1 * phi1 - m2 * l1 * lc2 * square(dtheta1) * sin_t2 - phi2)
        / (m2 * lc2 * lc2 + i2 - square(d2) * inv_d1);
    let ddtheta1 = -(d2 * ddtheta2 + phi1) * inv_d1;
    return vec4<f32>(dtheta1, dtheta2, ddtheta1, ddtheta2);
}

// Wrap into [−π, π]: two conditional corrections each way (|x| < 5π after one step).
fn acrobot_wrap(x0: f32) -> f32 {
    var x = x0;
    x = select(x, x - ACRO_TAU, x > ACRO_PI);
    x = select(x, x - ACRO_TAU, x > ACRO_PI);
    x = select(x, x + ACRO_TAU, x < -ACRO_PI);
    x = select(x, x + ACRO_TAU, x < -ACRO_PI);
    return x;
}

fn acrobot_clip(x: f32, lim: f32) -> f32 {
    return select(select(x, lim, x > lim), -lim, x < -lim);
}

// §A.4: RK4 over [0, 0.2] with constant torque, then wrap θ1, θ2 and clip θ̇1, θ̇2; `trig` of `s`.
fn acrobot_step_state(s: vec4<f32>, trig: vec4<f32>, torque: f32) -> vec4<f32> {
    let k1 = acrobot_dsdt(s, trig, torque);
    let s2 = s + ACRO_HALF_DT * k1;
    let k2 = acrobot_dsdt(s2, acrobot_trig(s2), torque);
    let s3 = s + ACRO_HALF_DT * k2;
    let k3 = acrobot_dsdt(s3, acrobot_trig(s3), torque);
    let s4 = s + ACRO_DT * k3;
    let k4 = acrobot_dsdt(s4, acrobot_trig(s4), torque);
    let ns = s + ACRO_SIXTH_DT * (k1 + 2.0 * k2 + 2.0 * k3 + k4);
    return vec4<f32>(
        acrobot_wrap(ns.x),
        acrobot_wrap(ns.y),
        acrobot_clip(ns.z, ACRO_MAX_VEL_1),
        acrobot_clip(ns.w, ACRO_MAX_VEL_2),
    );
}

// §A.4 steps 5–6: terminated iff −cos θ1 − cos(θ1 + θ2) > 1; `trig` of the state, and
// cos(θ1 + θ2) = cos θ1 cos θ2 − sin θ1 sin θ2 (`Real::cos_terms` for f32).
fn acrobot_height(trig: vec4<f32>) -> f32 {
    let c12 = trig.y * trig.w - trig.x * trig.z;
    return -trig.y - c12;
}

// Reward of a step that ended in a state with `trig`: kind 0 Gymnasium, 1 the paper's height reward.
fn acrobot_reward(kind: u32, trig: vec4<f32>, terminated: bool) -> f32 {
    if (kind == 0u) {
        return select(-1.0, 0.0, terminated);
    }
    let c12 = trig.y * trig.w - trig.x * trig.z;
    return -1.0 - trig.y - c12;
}

// One env step from state `s` (with its `trig`) under `torque` (envs.md §A.4–A.6), in the order
// of `physics_pass_body` / `Shard::chunk_step`: the next state and its trig, termination, then
// the reward of `kind`. Counters and the time limit are the callers'.
struct Transition {
    ns: vec4<f32>,
    trig_ns: vec4<f32>,
    r: f32,
    terminated: bool,
}

fn acrobot_transition(kind: u32, s: vec4<f32>, trig: vec4<f32>, torque: f32) -> Transition {
    let ns = acrobot_step_state(s, trig, torque);
    let trig_ns = acrobot_trig(ns);
    let terminated = acrobot_height(trig_ns) > 1.0;
    return Transition(ns, trig_ns, acrobot_reward(kind, trig_ns, terminated), terminated);
}

// §A.2 observation [cos θ1, sin θ1, cos θ2, sin θ2, θ̇1, θ̇2] into act_a[0..6].
fn acrobot_observe_into_input(s: vec4<f32>, trig: vec4<f32>) {
    act_a[0] = vec4<f32>(trig.y, trig.x, trig.w, trig.z);
    act_a[1] = vec4<f32>(s.z, s.w, 0.0, 0.0);
}

// §A.3 reset: (u − 2^23)·(0.2 / 2^24) from the top 24 bits u of each of four Philox words.
fn acrobot_reset_from_words(x: vec4<u32>) -> vec4<f32> {
    let c = 0.2f / 16777216.0f;
    return vec4<f32>(
        f32(i32(x.x >> 8u) - 8388608) * c,
        f32(i32(x.y >> 8u) - 8388608) * c,
        f32(i32(x.z >> 8u) - 8388608) * c,
        f32(i32(x.w >> 8u) - 8388608) * c,
    );
}

// The reset state of `instance` whose episode ended at the step before `step`.
fn acrobot_reset_state(instance: u32, step: u32) -> vec4<f32> {
    return acrobot_reset_from_words(rng_u32x4(instance, step, PURPOSE_RESET, 0u));
}
