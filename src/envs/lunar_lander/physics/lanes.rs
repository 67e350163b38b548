//! `L` f32 lanes, one per instance, stepped in lock step (issue 4: "structure of arrays over
//! instances, f32 lanes").
//!
//! Every instance runs the same iteration counts, so the island solver is written once over
//! `V<L>` with branch-free selects instead of `if`s; with `L = 1` it is the scalar solver and with
//! `L = 8` LLVM turns each operation into SIMD instructions. The WGSL twin uses one invocation
//! per instance and the same selects (`select(f, t, cond)`).

use std::ops::{Add, AddAssign, Div, Mul, Neg, Sub, SubAssign};

/// One f32 per lane.
#[derive(Clone, Copy, Debug, PartialEq)]
#[repr(transparent)]
pub struct V<const L: usize>(pub [f32; L]);

/// One condition per lane.
#[derive(Clone, Copy, Debug, PartialEq)]
#[repr(transparent)]
pub struct M<const L: usize>(pub [bool; L]);

macro_rules! lanewise {
    ($tr:ident, $f:ident, $op:tt) => {
        impl<const L: usize> $tr for V<L> {
            type Output = V<L>;
            #[inline(always)]
            fn $f(self, o: V<L>) -> V<L> {
                let mut r = self.0;
                for i in 0..L {
                    r[i] = self.0[i] $op o.0[i];
                }
                V(r)
            }
        }
        impl<const L: usize> $tr<f32> for V<L> {
            type Output = V<L>;
            #[inline(always)]
            fn $f(self, o: f32) -> V<L> {
                let mut r = self.0;
                for i in 0..L {
                    r[i] = self.0[i] $op o;
                }
                V(r)
            }
        }
        impl<const L: usize> $tr<V<L>> for f32 {
            type Output = V<L>;
            #[inline(always)]
            fn $f(self, o: V<L>) -> V<L> {
                let mut r = o.0;
                for i in 0..L {
                    r[i] = self $op o.0[i];
                }
                V(r)
            }
        }
    };
}
lanewise!(Add, add, +);
lanewise!(Sub, sub, -);
lanewise!(Mul, mul, *);
lanewise!(Div, div, /);

impl<const L: usize> Neg for V<L> {
    type Output = V<L>;
    #[inline(always)]
    fn neg(self) -> V<L> {
        let mut r = self.0;
        for x in r.iter_mut() {
            *x = -*x;
        }
        V(r)
    }
}

impl<const L: usize> AddAssign for V<L> {
    #[inline(always)]
    fn add_assign(&mut self, o: V<L>) {
        *self = *self + o;
    }
}

impl<const L: usize> SubAssign for V<L> {
    #[inline(always)]
    fn sub_assign(&mut self, o: V<L>) {
        *self = *self - o;
    }
}

macro_rules! compare {
    ($name:ident, $op:tt) => {
        #[inline(always)]
        pub fn $name(self, o: V<L>) -> M<L> {
            let mut r = [false; L];
            for i in 0..L {
                r[i] = self.0[i] $op o.0[i];
            }
            M(r)
        }
    };
}

impl<const L: usize> V<L> {
    pub const ZERO: V<L> = V([0.0; L]);

    #[inline(always)]
    pub fn splat(x: f32) -> V<L> {
        V([x; L])
    }

    /// `if m { t } else { f }` per lane (WGSL `select(f, t, m)`).
    #[inline(always)]
    pub fn select(m: M<L>, t: V<L>, f: V<L>) -> V<L> {
        let mut r = f.0;
        for i in 0..L {
            r[i] = if m.0[i] { t.0[i] } else { f.0[i] };
        }
        V(r)
    }

    compare!(lt, <);
    compare!(le, <=);
    compare!(gt, >);
    compare!(ge, >=);
    compare!(ne, !=);

    /// Box2D's `b2Min`: `a < b ? a : b`.
    #[inline(always)]
    pub fn min(self, o: V<L>) -> V<L> {
        V::select(self.lt(o), self, o)
    }

    /// Box2D's `b2Max`: `a > b ? a : b`.
    #[inline(always)]
    pub fn max(self, o: V<L>) -> V<L> {
        V::select(self.gt(o), self, o)
    }

    /// Box2D's `b2Clamp(a, low, high) = b2Max(low, b2Min(a, high))`.
    #[inline(always)]
    pub fn clamp(self, low: V<L>, high: V<L>) -> V<L> {
        low.max(self.min(high))
    }

    #[inline(always)]
    pub fn abs(self) -> V<L> {
        let mut r = self.0;
        for x in r.iter_mut() {
            *x = x.abs();
        }
        V(r)
    }

    #[inline(always)]
    pub fn sqrt(self) -> V<L> {
        let mut r = self.0;
        for x in r.iter_mut() {
            *x = x.sqrt();
        }
        V(r)
    }

    /// `x > 0 ? 1/x : 0` (Box2D's guarded effective masses).
    #[inline(always)]
    pub fn recip_or_zero(self) -> V<L> {
        let one = V::splat(1.0);
        // Divide by 1 in the masked-off lanes so no lane computes 1/0.
        let safe = V::select(self.gt(V::ZERO), self, one);
        V::select(self.gt(V::ZERO), one / safe, V::ZERO)
    }

    /// `x != 0 ? 1/x : 0` (`b2Mat22::Solve`, `b2Mat33::Solve33` determinants).
    #[inline(always)]
    pub fn inv_det(self) -> V<L> {
        let one = V::splat(1.0);
        let nz = self.ne(V::ZERO);
        let safe = V::select(nz, self, one);
        V::select(nz, one / safe, V::ZERO)
    }

    /// (sin, cos) per lane with the shared branch-free kernel (`crate::math::sin_cos_f32`).
    #[inline(always)]
    pub fn sin_cos(self) -> (V<L>, V<L>) {
        let mut s = self.0;
        let mut c = self.0;
        for i in 0..L {
            let (a, b) = crate::math::sin_cos_f32(self.0[i]);
            s[i] = a;
            c[i] = b;
        }
        (V(s), V(c))
    }
}

impl<const L: usize> std::ops::Not for M<L> {
    type Output = M<L>;
    #[inline(always)]
    fn not(self) -> M<L> {
        let mut r = self.0;
        for x in r.iter_mut() {
            *x = !*x;
        }
        M(r)
    }
}

impl<const L: usize> M<L> {
    pub const FALSE: M<L> = M([false; L]);
    pub const TRUE: M<L> = M([true; L]);

    #[inline(always)]
    pub fn and(self, o: M<L>) -> M<L> {
        let mut r = self.0;
        for i in 0..L {
            r[i] = self.0[i] & o.0[i];
        }
        M(r)
    }

    #[inline(always)]
    pub fn or(self, o: M<L>) -> M<L> {
        let mut r = self.0;
        for i in 0..L {
            r[i] = self.0[i] | o.0[i];
        }
        M(r)
    }

    #[inline(always)]
    pub fn all(self) -> bool {
        self.0.iter().all(|&b| b)
    }

    #[inline(always)]
    pub fn any(self) -> bool {
        self.0.iter().any(|&b| b)
    }
}

#[cfg(test)]
mod tests {
    use super::*;

    #[test]
    fn select_min_max_clamp_follow_box2d() {
        let a = V([1.0f32, -2.0, 3.0, 0.5]);
        let b = V([0.0f32, 0.0, 5.0, 0.5]);
        assert_eq!(a.min(b).0, [0.0, -2.0, 3.0, 0.5]);
        assert_eq!(a.max(b).0, [1.0, 0.0, 5.0, 0.5]);
        assert_eq!(
            a.clamp(V::splat(-1.0), V::splat(2.0)).0,
            [1.0, -1.0, 2.0, 0.5]
        );
        assert_eq!(V([0.0f32, 2.0]).recip_or_zero().0, [0.0, 0.5]);
        assert_eq!(V([0.0f32, -4.0]).inv_det().0, [0.0, -0.25]);
    }
}
