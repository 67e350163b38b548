//! Float helpers shared by the CPU f32 paths and mirrored in the shaders.
//!
//! `sin_cos_f32` is a branch-free Cody–Waite reduction to [−π/4, π/4] plus Cephes' minimax
//! polynomials (≈ 1 ulp for |x| ≲ 1e3). It is used instead of libm so that (a) the batched CPU
//! loops vectorise (libm calls are scalar) and (b) `shaders/acrobot.wgsl` runs the very same
//! arithmetic, which keeps CPU-vs-WGSL parity independent of a driver's `sin`/`cos`.

/// 2/π, and π/2 split in three parts so `q·C1` and `q·C2` are exact for |q| < 2^12.
const FRAC_2_PI: f32 = std::f32::consts::FRAC_2_PI;
const PIO2_1: f32 = 1.570_312_5;
#[allow(clippy::excessive_precision)] // Cephes' decimal value, kept as published
const PIO2_2: f32 = 4.837_512_969_970_703e-4;
#[allow(clippy::excessive_precision)]
const PIO2_3: f32 = 7.549_789_954_891_882e-8;

/// Arithmetic the environment kernels need, implemented for f32 (shader twin) and f64 (libm, for
/// Gymnasium parity).
pub trait Real:
    Copy
    + PartialOrd
    + std::ops::Add<Output = Self>
    + std::ops::Sub<Output = Self>
    + std::ops::Mul<Output = Self>
    + std::ops::Div<Output = Self>
    + std::ops::Neg<Output = Self>
{
    fn lit(x: f64) -> Self;
    fn sin_cos(self) -> (Self, Self);
    /// x², as Gymnasium's `x**2` computes it. f64: libm's `pow(x, 2)`, which is not always the
    /// correctly rounded x·x (docs/envs.md §A.5), so Acrobot's chaotic swing-up stays on
    /// Gymnasium's trajectory bit for bit. f32 (and the shaders): x·x.
    fn square(self) -> Self;
    fn cos(self) -> Self {
        self.sin_cos().1
    }
    /// cos(x − π/2). Gymnasium writes the gravity terms this way; f64 keeps the form for
    /// bit-exactness, f32 uses sin x, because rounding π/2 to f32 biases every gravity term by
    /// 4e-8 rad, which the chaotic swing-up amplifies (measured on the reference traces).
    fn cos_minus_half_pi(self) -> Self;
    /// Acrobot's two gravity terms (cos(θ1 − π/2), cos(θ1 + θ2 − π/2)) given θ2's (sin, cos).
    /// f64: Gymnasium's own form, bit for bit. f32: sin θ1 and the angle-sum identity
    /// sin θ1 cos θ2 + cos θ1 sin θ2, so a dynamics stage needs the sines and cosines of θ1 and
    /// θ2 only (two `sin_cos` instead of three; the shader carries them from the step before).
    fn gravity_terms(theta1: Self, theta2: Self, sin_t2: Self, cos_t2: Self) -> (Self, Self);
    /// (cos θ1, cos(θ1 + θ2)) for the height. f64: direct; f32: cos θ1 cos θ2 − sin θ1 sin θ2,
    /// from the same two `sin_cos` as the observation.
    fn cos_terms(theta1: Self, theta2: Self) -> (Self, Self);
    /// x / d as Acrobot's dynamics divide by d1: f64 divides (Gymnasium, bit for bit); f32
    /// multiplies by `inv_d` = 1/d, computed once per stage (two divisions of four saved).
    fn div_by(x: Self, d: Self, inv_d: Self) -> Self;
    fn to_f32(self) -> f32;
    fn to_f64(self) -> f64;
}

impl Real for f64 {
    #[inline(always)]
    fn lit(x: f64) -> Self {
        x
    }
    #[inline(always)]
    fn square(self) -> Self {
        // `black_box` keeps LLVM from folding pow(x, 2.0) into x·x.
        self.powf(std::hint::black_box(2.0))
    }
    #[inline(always)]
    fn sin_cos(self) -> (Self, Self) {
        (self.sin(), self.cos())
    }
    #[inline(always)]
    fn cos(self) -> Self {
        f64::cos(self)
    }
    #[inline(always)]
    fn cos_minus_half_pi(self) -> Self {
        f64::cos(self - std::f64::consts::FRAC_PI_2)
    }
    #[inline(always)]
    fn gravity_terms(theta1: f64, theta2: f64, _sin_t2: f64, _cos_t2: f64) -> (f64, f64) {
        (
            theta1.cos_minus_half_pi(),
            (theta1 + theta2).cos_minus_half_pi(),
        )
    }
    #[inline(always)]
    fn cos_terms(theta1: f64, theta2: f64) -> (f64, f64) {
        (f64::cos(theta1), f64::cos(theta1 + theta2))
    }
    #[inline(always)]
    fn div_by(x: f64, d: f64, _inv_d: f64) -> f64 {
        x / d
    }
    #[inline(always)]
    fn to_f32(self) -> f32 {
        self as f32
    }
    #[inline(always)]
    fn to_f64(self) -> f64 {
        self
    }
}

impl Real for f32 {
    #[inline(always)]
    fn lit(x: f64) -> Self {
        x as f32
    }
    #[inline(always)]
    fn square(self) -> Self {
        self * self
    }
    #[inline(always)]
    fn sin_cos(self) -> (Self, Self) {
        sin_cos_f32(self)
    }
    #[inline(always)]
    fn cos_minus_half_pi(self) -> Self {
        sin_cos_f32(self).0
    }
    #[inline(always)]
    fn gravity_terms(theta1: f32, _theta2: f32, sin_t2: f32, cos_t2: f32) -> (f32, f32) {
        let (sin_t1, cos_t1) = sin_cos_f32(theta1);
        (sin_t1, sin_t1 * cos_t2 + cos_t1 * sin_t2)
    }
    #[inline(always)]
    fn cos_terms(theta1: f32, theta2: f32) -> (f32, f32) {
        let (sin_t1, cos_t1) = sin_cos_f32(theta1);
        let (sin_t2, cos_t2) = sin_cos_f32(theta2);
        (cos_t1, cos_t1 * cos_t2 - sin_t1 * sin_t2)
    }
    #[inline(always)]
    fn div_by(x: f32, _d: f32, inv_d: f32) -> f32 {
        x * inv_d
    }
    #[inline(always)]
    fn to_f32(self) -> f32 {
        self
    }
    #[inline(always)]
    fn to_f64(self) -> f64 {
        self as f64
    }
}

/// (sin x, cos x) in f32, branch-free. Mirrored by `sin_cos_f32` in `shaders/math.wgsl`.
#[inline(always)]
pub fn sin_cos_f32(x: f32) -> (f32, f32) {
    // Quadrant q = round(x·2/π), ties to even (WGSL `round`), and r = x − q·π/2 in three parts.
    let q = (x * FRAC_2_PI).round_ties_even();
    let r = ((x - q * PIO2_1) - q * PIO2_2) - q * PIO2_3;
    let z = r * r;
    // Cephes sinf / cosf minimax polynomials on [−π/4, π/4].
    let s = r + r * z * (-1.666_665_5e-1 + z * (8.332_161e-3 + z * -1.951_529_6e-4));
    let c = 1.0 - 0.5 * z + z * z * (4.166_664_6e-2 + z * (-1.388_731_6e-3 + z * 2.443_315_7e-5));
    // Quadrant q mod 4: swap sin and cos on odd q, flip sin's sign when bit 1 of q is set and
    // cos's when bit 1 of q + 1 is: the flips XOR the sign bit (the same bits as negation).
    let qi = q as i32 as u32;
    let swap = (qi & 1) != 0;
    let (sn, cs) = if swap { (c, s) } else { (s, c) };
    let sign_s = (qi & 2) << 30;
    let sign_c = (qi.wrapping_add(1) & 2) << 30;
    (
        f32::from_bits(sn.to_bits() ^ sign_s),
        f32::from_bits(cs.to_bits() ^ sign_c),
    )
}

#[cfg(test)]
mod tests {
    use super::*;

    #[test]
    fn sin_cos_f32_matches_libm() {
        let mut worst = 0.0f64;
        let mut x = -40.0f64;
        while x < 40.0 {
            let (s, c) = sin_cos_f32(x as f32);
            let xf = x as f32 as f64;
            worst = worst.max((s as f64 - xf.sin()).abs());
            worst = worst.max((c as f64 - xf.cos()).abs());
            x += 0.000_731;
        }
        assert!(worst < 3e-7, "max abs error {worst}");
    }
}
