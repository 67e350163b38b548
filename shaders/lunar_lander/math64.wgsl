// The f64 functions the lander's env level needs (Gymnasium computes it in Python floats, and so
// does src/envs/lunar_lander/lander.rs). SPIR-V's GLSL.std.450 has no 64-bit sin, cos or tanh, so
// they are written here: fdlibm's `__kernel_sin` / `__kernel_cos` after a Cody–Waite reduction by
// π/2, and tanh through a Horner-form expm1 series. Each is within an ulp or two of the C library
// the CPU backend calls, and the results are rounded to f32 before they reach the solver, so the
// two backends agree except when an f64 result straddles an f32 rounding boundary (envs.md §B.5).

const FRAC_2_PI_F64: f64 = 6.36619772367581382433e-01lf;
const PIO2_1_F64: f64 = 1.57079632673412561417e+00lf;
const PIO2_1T_F64: f64 = 6.07710050650619224932e-11lf;

// (sin x, cos x) in f64.
fn sin_cos_f64(x: f64) -> vec2<f64> {
    let n = round(x * FRAC_2_PI_F64);
    let r = (x - n * PIO2_1_F64) - n * PIO2_1T_F64;
    let z = r * r;
    // fdlibm __kernel_sin(r, 0, 0).
    let v = z * r;
    let ps = 8.33333333332248946124e-03lf + z * (-1.98412698298579493134e-04lf
        + z * (2.75573137070700676789e-06lf + z * (-2.50507602534068634195e-08lf
        + z * 1.58969099521155010221e-10lf)));
    let s = r + v * (-1.66666666666666324348e-01lf + z * ps);
    // fdlibm __kernel_cos(r, 0).
    let pc = z * (4.16666666666666019037e-02lf + z * (-1.38888888888741095749e-03lf
        + z * (2.48015872894767294178e-05lf + z * (-2.75573143513906633035e-07lf
        + z * (2.08757232129817482790e-09lf + z * -1.13596475577881948265e-11lf)))));
    let hz = 0.5lf * z;
    let wc = 1.0lf - hz;
    let c = wc + (((1.0lf - wc) - hz) + z * pc);
    // Quadrant n mod 4.
    let q = u32(i32(n)) & 3u;
    let sn = select(s, c, (q & 1u) != 0u);
    let cs = select(c, s, (q & 1u) != 0u);
    return vec2<f64>(select(sn, -sn, (q & 2u) != 0u), select(cs, -cs, ((q + 1u) & 2u) != 0u));
}

// tanh x = −t / (t + 2) with t = expm1(−2|x|), the sign restored. expm1(y) as the Horner form
// y·(1 + y/2·(1 + y/3·(…))) to 40 terms: exact to rounding for |y| ≤ 4, i.e. |x| ≤ 2, the only
// range the wind curve tanh(sin + sin) uses (§B.4 step 6).
fn tanh_f64(x: f64) -> f64 {
    let y = -2.0lf * abs(x);
    var p = 1.0lf;
    for (var k = 40u; k >= 2u; k -= 1u) {
        p = 1.0lf + y * p / f64(k);
    }
    let t = y * p;
    let th = -t / (t + 2.0lf);
    return select(th, -th, x < 0.0lf);
}
