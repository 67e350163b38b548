// Twin of src/envs/lunar_lander/physics/b2.rs: Box2D 2.3's 2-D vector helpers with `b2Math.h`'s
// exact operation order, f32. `dot` and `cross` are written out (a WGSL `dot` may fuse or reorder).
// Box2D's `b2Min`/`b2Max` (`a < b ? a : b`) are `b2_min`/`b2_max`: WGSL's `min`/`max` treat
// signed zeros and NaN as they please.

fn b2_dot(a: vec2<f32>, b: vec2<f32>) -> f32 {
    return a.x * b.x + a.y * b.y;
}

fn b2_cross(a: vec2<f32>, b: vec2<f32>) -> f32 {
    return a.x * b.y - a.y * b.x;
}

// `b2Vec2::Normalize` (zero vector for a length below `b2_epsilon`).
fn b2_normalize(a: vec2<f32>) -> vec2<f32> {
    let len = sqrt(a.x * a.x + a.y * a.y);
    if (len < F32_EPSILON) {
        return vec2<f32>(0.0, 0.0);
    }
    let inv = 1.0 / len;
    return vec2<f32>(a.x * inv, a.y * inv);
}

fn b2_min(a: f32, b: f32) -> f32 {
    return select(b, a, a < b);
}

fn b2_max(a: f32, b: f32) -> f32 {
    return select(b, a, a > b);
}

// `b2Clamp(a, low, high) = b2Max(low, b2Min(a, high))`.
fn b2_clamp(a: f32, low: f32, high: f32) -> f32 {
    return b2_max(low, b2_min(a, high));
}

// `x > 0 ? 1/x : 0` (Box2D's guarded effective masses; `V::recip_or_zero`).
fn recip_or_zero(x: f32) -> f32 {
    let pos = x > 0.0;
    // Divide by 1 where masked off so no invocation computes 1/0.
    return select(0.0, 1.0 / select(1.0, x, pos), pos);
}

// `x != 0 ? 1/x : 0` (`b2Mat22::Solve`, `b2Mat33::Solve33` determinants; `V::inv_det`).
fn inv_det(x: f32) -> f32 {
    let nz = x != 0.0;
    return select(0.0, 1.0 / select(1.0, x, nz), nz);
}

// A rotation as (sin, cos), `b2Rot`.
struct Rot {
    s: f32,
    c: f32,
}

// `b2Rot::Set(angle)` with the project's shared sin/cos kernel (math.wgsl).
fn rot_new(angle: f32) -> Rot {
    let sc = sin_cos_f32(angle);
    return Rot(sc.x, sc.y);
}

// `b2Mul(q, v)`.
fn rot_apply(q: Rot, v: vec2<f32>) -> vec2<f32> {
    return vec2<f32>(q.c * v.x - q.s * v.y, q.s * v.x + q.c * v.y);
}

// `b2MulT(q, v)`.
fn rot_apply_t(q: Rot, v: vec2<f32>) -> vec2<f32> {
    return vec2<f32>(q.c * v.x + q.s * v.y, -q.s * v.x + q.c * v.y);
}

// A body transform, `b2Transform`.
struct Transform {
    p: vec2<f32>,
    q: Rot,
}

// The origin transform of a body whose centre of mass is `c` at angle `a`
// (`xf.p = c − b2Mul(xf.q, localCenter)`).
fn transform_from_center(c: vec2<f32>, a: f32, local_center: vec2<f32>) -> Transform {
    let q = rot_new(a);
    return Transform(c - rot_apply(q, local_center), q);
}

// `b2Mul(xf, v)`.
fn transform_apply(xf: Transform, v: vec2<f32>) -> vec2<f32> {
    return rot_apply(xf.q, v) + xf.p;
}

// `b2MulT(xf, v)`.
fn transform_apply_t(xf: Transform, v: vec2<f32>) -> vec2<f32> {
    return rot_apply_t(xf.q, v - xf.p);
}
