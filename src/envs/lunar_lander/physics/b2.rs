//! Scalar 2-D vector helpers with Box2D 2.3's exact operation order (`b2Math.h`), f32.

pub type Vec2 = [f32; 2];

#[inline(always)]
pub fn add(a: Vec2, b: Vec2) -> Vec2 {
    [a[0] + b[0], a[1] + b[1]]
}

#[inline(always)]
pub fn sub(a: Vec2, b: Vec2) -> Vec2 {
    [a[0] - b[0], a[1] - b[1]]
}

#[inline(always)]
pub fn scale(s: f32, a: Vec2) -> Vec2 {
    [s * a[0], s * a[1]]
}

#[inline(always)]
pub fn dot(a: Vec2, b: Vec2) -> f32 {
    a[0] * b[0] + a[1] * b[1]
}

#[inline(always)]
pub fn cross(a: Vec2, b: Vec2) -> f32 {
    a[0] * b[1] - a[1] * b[0]
}

/// `b2Vec2::Normalize` (zero vector for a length below `b2_epsilon`).
#[inline(always)]
pub fn normalize(a: Vec2) -> Vec2 {
    let len = (a[0] * a[0] + a[1] * a[1]).sqrt();
    if len < f32::EPSILON {
        return [0.0, 0.0];
    }
    let inv = 1.0 / len;
    [a[0] * inv, a[1] * inv]
}

/// A rotation as (sin, cos), `b2Rot`.
#[derive(Clone, Copy, Debug, PartialEq)]
pub struct Rot {
    pub s: f32,
    pub c: f32,
}

impl Rot {
    /// `b2Rot::Set(angle)`, with the project's shared sin/cos kernel (vectorised lanes use it too).
    #[inline(always)]
    pub fn new(angle: f32) -> Rot {
        let (s, c) = crate::math::sin_cos_f32(angle);
        Rot { s, c }
    }

    /// `b2Mul(q, v)`.
    #[inline(always)]
    pub fn apply(self, v: Vec2) -> Vec2 {
        [self.c * v[0] - self.s * v[1], self.s * v[0] + self.c * v[1]]
    }

    /// `b2MulT(q, v)`.
    #[inline(always)]
    pub fn apply_t(self, v: Vec2) -> Vec2 {
        [
            self.c * v[0] + self.s * v[1],
            -self.s * v[0] + self.c * v[1],
        ]
    }
}

/// A body transform, `b2Transform`.
#[derive(Clone, Copy, Debug, PartialEq)]
pub struct Transform {
    pub p: Vec2,
    pub q: Rot,
}

impl Transform {
    /// The origin transform of a body whose centre of mass is `c` at angle `a`
    /// (`xf.p = c − b2Mul(xf.q, localCenter)`).
    #[inline(always)]
    pub fn from_center(c: Vec2, a: f32, local_center: Vec2) -> Transform {
        let q = Rot::new(a);
        Transform {
            p: sub(c, q.apply(local_center)),
            q,
        }
    }

    /// `b2Mul(xf, v)`.
    #[inline(always)]
    pub fn apply(self, v: Vec2) -> Vec2 {
        add(self.q.apply(v), self.p)
    }

    /// `b2MulT(xf, v)`.
    #[inline(always)]
    pub fn apply_t(self, v: Vec2) -> Vec2 {
        self.q.apply_t(sub(v, self.p))
    }
}
