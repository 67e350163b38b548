// Twin of src/math.rs: branch-free f32 (sin x, cos x), Cody–Waite reduction to [−π/4, π/4] and
// Cephes' minimax polynomials, so the shader does not depend on a driver's `sin`/`cos`.

const FRAC_2_PI: f32 = 0.63661977236758134f;
const PIO2_1: f32 = 1.5703125f;
const PIO2_2: f32 = 4.837512969970703e-4f;
const PIO2_3: f32 = 7.549789954891882e-8f;

// x² (`Real::square` for f32; the f64 path squares with libm's pow, as Gymnasium does).
fn square(x: f32) -> f32 {
    return x * x;
}

fn sin_cos_f32(x: f32) -> vec2<f32> {
    // Quadrant q = round(x·2/π), ties to even, and r = x − q·π/2 in three parts.
    let q = round(x * FRAC_2_PI);
    let r = ((x - q * PIO2_1) - q * PIO2_2) - q * PIO2_3;
    let z = r * r;
    // Cephes sinf / cosf minimax polynomials on [−π/4, π/4].
    let s = r + r * z * (-1.6666655e-1f + z * (8.332161e-3f + z * -1.9515296e-4f));
    let c = 1.0 - 0.5 * z + z * z * (4.1666646e-2f + z * (-1.3887316e-3f + z * 2.4433157e-5f));
    // Quadrant q mod 4: swap sin and cos on odd q, flip sin's sign when bit 1 of q is set and
    // cos's when bit 1 of q + 1 is: the flips XOR the sign bit (the same bits as negation).
    let qi = u32(i32(q));
    let swap = (qi & 1u) != 0u;
    let sn = select(s, c, swap);
    let cs = select(c, s, swap);
    let sign_s = (qi & 2u) << 30u;
    let sign_c = ((qi + 1u) & 2u) << 30u;
    return vec2<f32>(bitcast<f32>(bitcast<u32>(sn) ^ sign_s), bitcast<f32>(bitcast<u32>(cs) ^ sign_c));
}
