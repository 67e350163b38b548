//! The two revolute joints (hull = body A, leg = body B) in Box2D 2.3's formulation
//! (`b2RevoluteJoint.cpp`; envs.md §C.6, §C.7), over `L` lanes: 3×3 point+limit block with the
//! reduced 2×2 re-solve, torque-limited motor, warm starting, and the full-strength position
//! correction that snaps the legs into place on the reset step.

use super::lanes::{M, V};
use super::shapes::{ANGULAR_SLOP, LINEAR_SLOP, MAX_ANGULAR_CORRECTION};

/// What is constant about one joint (the `b2RevoluteJointDef` and the bodies' mass data).
#[derive(Clone, Copy, Debug)]
pub struct JointDef {
    /// `localAnchorA − localCenterA` (hull) and `localAnchorB − localCenterB` (leg).
    pub anchor_a: [f32; 2],
    pub anchor_b: [f32; 2],
    /// pybox2d's `referenceAngle = bodyB.angle − bodyA.angle` at creation (±0.05, §B.4).
    pub reference_angle: f32,
    pub lower: f32,
    pub upper: f32,
    pub motor_speed: f32,
    /// `dt · maxMotorTorque`, computed in f32 as Box2D does.
    pub max_motor_impulse: f32,
    pub m_a: f32,
    pub i_a: f32,
    pub m_b: f32,
    pub i_b: f32,
}

/// Per-lane joint state: warm-start impulses and limit state (persist between steps), and the
/// per-step constraint data.
#[derive(Clone, Copy, Debug)]
pub struct JointLanes<const L: usize> {
    pub ix: V<L>,
    pub iy: V<L>,
    pub iz: V<L>,
    pub motor: V<L>,
    pub at_lower: M<L>,
    pub at_upper: M<L>,
    rax: V<L>,
    ray: V<L>,
    rbx: V<L>,
    rby: V<L>,
    k11: V<L>,
    k12: V<L>,
    k13: V<L>,
    k22: V<L>,
    k23: V<L>,
    k33: V<L>,
    motor_mass: V<L>,
}

impl<const L: usize> Default for JointLanes<L> {
    fn default() -> Self {
        let z = V::ZERO;
        Self {
            ix: z,
            iy: z,
            iz: z,
            motor: z,
            at_lower: M::FALSE,
            at_upper: M::FALSE,
            rax: z,
            ray: z,
            rbx: z,
            rby: z,
            k11: z,
            k12: z,
            k13: z,
            k22: z,
            k23: z,
            k33: z,
            motor_mass: z,
        }
    }
}

/// Velocities of the two bodies a constraint touches.
#[derive(Clone, Copy, Debug)]
pub struct Vel<const L: usize> {
    pub vx: V<L>,
    pub vy: V<L>,
    pub w: V<L>,
}

/// Positions (centre of mass, angle).
#[derive(Clone, Copy, Debug)]
pub struct Pos<const L: usize> {
    pub cx: V<L>,
    pub cy: V<L>,
    pub a: V<L>,
}

/// `b2Mat33::Solve22` for the symmetric K (a12 = a21 = k12).
#[inline(always)]
fn solve22<const L: usize>(k11: V<L>, k12: V<L>, k22: V<L>, bx: V<L>, by: V<L>) -> (V<L>, V<L>) {
    let det = (k11 * k22 - k12 * k12).inv_det();
    (det * (k22 * bx - k12 * by), det * (k11 * by - k12 * bx))
}

impl<const L: usize> JointLanes<L> {
    /// `InitVelocityConstraints`: anchors, K, limit state, then the warm start (scaled by
    /// `dt_ratio`, which is 0 on a fresh world's first step).
    #[inline(always)]
    pub fn init(
        &mut self,
        d: &JointDef,
        a_a: V<L>,
        a_b: V<L>,
        va: &mut Vel<L>,
        vb: &mut Vel<L>,
        dt_ratio: V<L>,
    ) {
        let (sa, ca) = a_a.sin_cos();
        let (sb, cb) = a_b.sin_cos();
        self.rax = ca * d.anchor_a[0] - sa * d.anchor_a[1];
        self.ray = sa * d.anchor_a[0] + ca * d.anchor_a[1];
        self.rbx = cb * d.anchor_b[0] - sb * d.anchor_b[1];
        self.rby = sb * d.anchor_b[0] + cb * d.anchor_b[1];
        let (ma, mb, ia, ib) = (d.m_a, d.m_b, d.i_a, d.i_b);
        let (rax, ray, rbx, rby) = (self.rax, self.ray, self.rbx, self.rby);
        self.k11 = V::splat(ma + mb) + ray * ray * ia + rby * rby * ib;
        self.k12 = -ray * rax * ia - rby * rbx * ib;
        self.k13 = -ray * ia - rby * ib;
        self.k22 = V::splat(ma + mb) + rax * rax * ia + rbx * rbx * ib;
        self.k23 = rax * ia + rbx * ib;
        self.k33 = V::splat(ia + ib);
        self.motor_mass = V::splat(ia + ib).recip_or_zero();

        let angle = a_b - a_a - d.reference_angle;
        let lower = angle.le(V::splat(d.lower));
        let upper = (!lower).and(angle.ge(V::splat(d.upper)));
        // The z impulse survives only while the limit stays in the same state.
        let keep_z = lower.and(self.at_lower).or(upper.and(self.at_upper));
        self.iz = V::select(keep_z, self.iz, V::ZERO);
        self.at_lower = lower;
        self.at_upper = upper;

        self.ix = self.ix * dt_ratio;
        self.iy = self.iy * dt_ratio;
        self.iz = self.iz * dt_ratio;
        self.motor = self.motor * dt_ratio;
        let (px, py) = (self.ix, self.iy);
        va.vx -= ma * px;
        va.vy -= ma * py;
        va.w -= ia * ((rax * py - ray * px) + self.motor + self.iz);
        vb.vx += mb * px;
        vb.vy += mb * py;
        vb.w += ib * ((rbx * py - rby * px) + self.motor + self.iz);
    }

    /// `SolveVelocityConstraints`: motor, then the limit block or the point constraint.
    #[inline(always)]
    pub fn solve_velocity(&mut self, d: &JointDef, va: &mut Vel<L>, vb: &mut Vel<L>) {
        let (ma, mb, ia, ib) = (d.m_a, d.m_b, d.i_a, d.i_b);
        // Motor (§C.7 step 1): angular only, accumulated impulse clamped to ±dt·maxTorque.
        let cdot = vb.w - va.w - d.motor_speed;
        let impulse = -self.motor_mass * cdot;
        let old = self.motor;
        let max = V::splat(d.max_motor_impulse);
        self.motor = (self.motor + impulse).clamp(-max, max);
        let impulse = self.motor - old;
        va.w -= ia * impulse;
        vb.w += ib * impulse;

        let (rax, ray, rbx, rby) = (self.rax, self.ray, self.rbx, self.rby);
        // Cdot1 = vB + ω_B × rB − vA − ω_A × rA.
        let c1x = vb.vx + (-vb.w * rby) - va.vx - (-va.w * ray);
        let c1y = vb.vy + vb.w * rbx - va.vy - va.w * rax;
        let c2 = vb.w - va.w;

        // Limit active: the 3×3 block (`Solve33`), with the 2×2 re-solve when the accumulated
        // z would change sign.
        let (k11, k12, k13, k22, k23, k33) =
            (self.k11, self.k12, self.k13, self.k22, self.k23, self.k33);
        // cross(ey, ez) with ex = (k11,k12,k13), ey = (k12,k22,k23), ez = (k13,k23,k33).
        let cx = k22 * k33 - k23 * k23;
        let cy = k23 * k13 - k12 * k33;
        let cz = k12 * k23 - k22 * k13;
        let det = (k11 * cx + k12 * cy + k13 * cz).inv_det();
        let (bx, by, bz) = (c1x, c1y, c2);
        let x33 = det * (bx * cx + by * cy + bz * cz);
        // cross(b, ez)
        let bex = by * k33 - bz * k23;
        let bey = bz * k13 - bx * k33;
        let bez = bx * k23 - by * k13;
        let y33 = det * (k11 * bex + k12 * bey + k13 * bez);
        // cross(ey, b)
        let ebx = k22 * bz - k23 * by;
        let eby = k23 * bx - k12 * bz;
        let ebz = k12 * by - k22 * bx;
        let z33 = det * (k11 * ebx + k12 * eby + k13 * ebz);
        let (imp_x, imp_y, imp_z) = (-x33, -y33, -z33);
        let new_z = self.iz + imp_z;
        let reduce = self
            .at_lower
            .and(new_z.lt(V::ZERO))
            .or(self.at_upper.and(new_z.gt(V::ZERO)));
        let (rx, ry) = solve22(k11, k12, k22, -c1x + self.iz * k13, -c1y + self.iz * k23);
        let lim_x = V::select(reduce, rx, imp_x);
        let lim_y = V::select(reduce, ry, imp_y);
        let lim_z = V::select(reduce, -self.iz, imp_z);
        let lim_iz = V::select(reduce, V::ZERO, self.iz + imp_z);

        // Limit inactive: the plain 2×2 point constraint.
        let (px2, py2) = solve22(k11, k12, k22, -c1x, -c1y);

        let active = self.at_lower.or(self.at_upper);
        let px = V::select(active, lim_x, px2);
        let py = V::select(active, lim_y, py2);
        let pz = V::select(active, lim_z, V::ZERO);
        self.ix += px;
        self.iy += py;
        self.iz = V::select(active, lim_iz, self.iz);

        va.vx -= ma * px;
        va.vy -= ma * py;
        let wa_lim = va.w - ia * ((rax * py - ray * px) + pz);
        let wa_pt = va.w - ia * (rax * py - ray * px);
        va.w = V::select(active, wa_lim, wa_pt);
        vb.vx += mb * px;
        vb.vy += mb * py;
        let wb_lim = vb.w + ib * ((rbx * py - rby * px) + pz);
        let wb_pt = vb.w + ib * (rbx * py - rby * px);
        vb.w = V::select(active, wb_lim, wb_pt);
    }

    /// `SolvePositionConstraints`: the angular limit correction, then the point constraint at full
    /// strength (no Baumgarte, no clamp). Returns the lanes whose errors (measured before the
    /// correction) are within the slops.
    #[inline(always)]
    pub fn solve_position(&self, d: &JointDef, pa: &mut Pos<L>, pb: &mut Pos<L>) -> M<L> {
        let (ma, mb, ia, ib) = (d.m_a, d.m_b, d.i_a, d.i_b);
        let angle = pb.a - pa.a - d.reference_angle;
        let c_low = angle - d.lower;
        let c_up = angle - d.upper;
        let ang_err = V::select(
            self.at_lower,
            -c_low,
            V::select(self.at_upper, c_up, V::ZERO),
        );
        let corr_low = (c_low + ANGULAR_SLOP).clamp(V::splat(-MAX_ANGULAR_CORRECTION), V::ZERO);
        let corr_up = (c_up - ANGULAR_SLOP).clamp(V::ZERO, V::splat(MAX_ANGULAR_CORRECTION));
        let motor_mass = self.motor_mass;
        let limit_impulse = V::select(
            self.at_lower,
            -motor_mass * corr_low,
            V::select(self.at_upper, -motor_mass * corr_up, V::ZERO),
        );
        let active = self.at_lower.or(self.at_upper);
        pa.a = V::select(active, pa.a - ia * limit_impulse, pa.a);
        pb.a = V::select(active, pb.a + ib * limit_impulse, pb.a);

        let (sa, ca) = pa.a.sin_cos();
        let (sb, cb) = pb.a.sin_cos();
        let rax = ca * d.anchor_a[0] - sa * d.anchor_a[1];
        let ray = sa * d.anchor_a[0] + ca * d.anchor_a[1];
        let rbx = cb * d.anchor_b[0] - sb * d.anchor_b[1];
        let rby = sb * d.anchor_b[0] + cb * d.anchor_b[1];
        let cx = pb.cx + rbx - pa.cx - rax;
        let cy = pb.cy + rby - pa.cy - ray;
        let pos_err = (cx * cx + cy * cy).sqrt();
        let k11 = V::splat(ma + mb) + ia * ray * ray + ib * rby * rby;
        let k12 = -ia * rax * ray - ib * rbx * rby;
        let k22 = V::splat(ma + mb) + ia * rax * rax + ib * rbx * rbx;
        let (sx, sy) = solve22(k11, k12, k22, cx, cy);
        let (jx, jy) = (-sx, -sy);
        pa.cx -= ma * jx;
        pa.cy -= ma * jy;
        pa.a -= ia * (rax * jy - ray * jx);
        pb.cx += mb * jx;
        pb.cy += mb * jy;
        pb.a += ib * (rbx * jy - rby * jx);
        pos_err
            .le(V::splat(LINEAR_SLOP))
            .and(ang_err.le(V::splat(ANGULAR_SLOP)))
    }
}
