// Philox4x32-10, the twin of src/rng.rs (Salmon et al., SC'11; Random123 `philox.h`).
// counter = (instance, step, purpose, block), key = run seed (design.md §Randomness).
// WGSL has no 64-bit integers: the 32×32→64 multiply is built from 16-bit halves (`mul_hi_lo`).

const PHILOX_M0: u32 = 0xD2511F53u;
const PHILOX_M1: u32 = 0xCD9E8D57u;
const PHILOX_W0: u32 = 0x9E3779B9u;
const PHILOX_W1: u32 = 0xBB67AE85u;

// The PURPOSE_* constants (the third counter word) are generated from `rng::Purpose` by
// `backend::wgpu::layout::shared_constants`; PURPOSE_EXPLORE_TEST gives ξ (word 0) and u (word 1)
// of a step's exploring action.

// (hi, lo) of the 64-bit product a·b.
fn mul_hi_lo(a: u32, b: u32) -> vec2<u32> {
    // Hacker's Delight §8-2 (mulhu): the partial products of the 16-bit halves, carries folded
    // in two steps so no sum overflows; the low word is the wrapping u32 product.
    let a0 = a & 0xFFFFu;
    let a1 = a >> 16u;
    let b0 = b & 0xFFFFu;
    let b1 = b >> 16u;
    let t = a1 * b0 + ((a0 * b0) >> 16u);
    let w1 = a0 * b1 + (t & 0xFFFFu);
    let hi = a1 * b1 + (t >> 16u) + (w1 >> 16u);
    return vec2<u32>(hi, a * b);
}

// One round: two 32×32→64 multiplies, then the word permutation of Random123.
fn philox_round(c: vec4<u32>, k: vec2<u32>) -> vec4<u32> {
    let p0 = mul_hi_lo(PHILOX_M0, c.x);
    let p1 = mul_hi_lo(PHILOX_M1, c.z);
    return vec4<u32>(p1.x ^ c.y ^ k.x, p1.y, p0.x ^ c.w ^ k.y, p0.y);
}

// Ten rounds, the key bumped by the Weyl constants before rounds 2..10.
fn philox4x32_10(counter: vec4<u32>, key: vec2<u32>) -> vec4<u32> {
    var c = counter;
    var k = key;
    c = philox_round(c, k);
    for (var r = 1u; r < 10u; r += 1u) {
        k.x += PHILOX_W0;
        k.y += PHILOX_W1;
        c = philox_round(c, k);
    }
    return c;
}

// u32 → uniform f32 in [0, 1): the top 24 bits, exactly representable, never 1.0.
fn u32_to_unit_f32(x: u32) -> f32 {
    return f32(x >> 8u) * (1.0 / 16777216.0);
}

// The key of the run this invocation draws for: the params' (`rng_key_from_params`, the first
// statement of every entry point whose dispatch holds one run), or in the Acrobot kernel, whose
// dispatch may hold several runs (design.md §M), the instance's own (fused.wgsl `enter_run`).
var<private> rng_key: vec2<u32>;

fn rng_key_from_params() {
    rng_key = vec2<u32>(params.key0, params.key1);
}

// Four u32 for (instance, step, purpose, block) under the run's key.
fn rng_u32x4(instance: u32, step: u32, purpose: u32, block: u32) -> vec4<u32> {
    return philox4x32_10(vec4<u32>(instance, step, purpose, block), rng_key);
}

// Standard normals from two uniforms (Box–Muller, `rng::box_muller`); u1 ∈ [0, 1) is mapped to
// (0, 1]. The driver's log, cos and sin round differently from Rust's, so the two backends'
// normals agree to f32 rounding, not to the bit.
fn box_muller(u1: f32, u2: f32) -> vec2<f32> {
    let r = sqrt(-2.0 * log(1.0 - u1));
    let a = 6.28318530717958647692 * u2;
    return vec2<f32>(r * cos(a), r * sin(a));
}

// Four standard normals for (instance, step, purpose, block) (`Philox::normals4`): words 0, 1 →
// normals 0, 1; words 2, 3 → normals 2, 3.
fn normals4(instance: u32, step: u32, purpose: u32, block: u32) -> vec4<f32> {
    let x = rng_u32x4(instance, step, purpose, block);
    let a = box_muller(u32_to_unit_f32(x.x), u32_to_unit_f32(x.y));
    let b = box_muller(u32_to_unit_f32(x.z), u32_to_unit_f32(x.w));
    return vec4<f32>(a, b);
}
