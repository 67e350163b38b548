//! Contact constraints between the static moon (body A: zero mass, at rest, identity transform)
//! and one dynamic body B, over `L` lanes: Box2D 2.3's `b2ContactSolver` (envs.md §C.5, §C.6):
//! friction first, then the normal impulse (one point, or the 2-point block solver), warm
//! starting, and the non-linear Gauss–Seidel position correction. All A terms vanish exactly
//! (mA = iA = 0, vA = ωA = 0), so they are left out.

use super::joint::{Pos, Vel};
use super::lanes::{M, V};
use super::shapes::{LINEAR_SLOP, MAX_LINEAR_CORRECTION, POLYGON_RADIUS};

/// Inputs of one contact slot for one lane, gathered from the instance's manifold.
#[derive(Clone, Copy, Debug, Default)]
pub struct ContactInput {
    pub count: u32,
    pub face_b: bool,
    pub friction: f32,
    pub local_normal: [f32; 2],
    pub local_point: [f32; 2],
    pub local_points: [[f32; 2]; 2],
    pub normal_impulse: [f32; 2],
    pub tangent_impulse: [f32; 2],
}

/// One contact slot across `L` lanes (each lane: one instance's contact, or inactive).
#[derive(Clone, Copy, Debug)]
pub struct ContactLanes<const L: usize> {
    /// Manifold has ≥ 1 point.
    pub active: M<L>,
    /// Manifold has 2 points (position phase).
    pub pos_two: M<L>,
    /// The velocity phase uses the block solver (2 points and K well conditioned).
    pub two: M<L>,
    pub face_b: M<L>,
    pub friction: V<L>,
    pub lnx: V<L>,
    pub lny: V<L>,
    pub lpx: V<L>,
    pub lpy: V<L>,
    pub ptx: [V<L>; 2],
    pub pty: [V<L>; 2],
    pub ni: [V<L>; 2],
    pub ti: [V<L>; 2],
    nx: V<L>,
    ny: V<L>,
    rbx: [V<L>; 2],
    rby: [V<L>; 2],
    normal_mass: [V<L>; 2],
    tangent_mass: [V<L>; 2],
    k11: V<L>,
    k12: V<L>,
    k22: V<L>,
    nm11: V<L>,
    nm12: V<L>,
    nm21: V<L>,
    nm22: V<L>,
}

impl<const L: usize> Default for ContactLanes<L> {
    fn default() -> Self {
        let z = V::ZERO;
        Self {
            active: M::FALSE,
            pos_two: M::FALSE,
            two: M::FALSE,
            face_b: M::FALSE,
            friction: z,
            lnx: z,
            lny: z,
            lpx: z,
            lpy: z,
            ptx: [z; 2],
            pty: [z; 2],
            ni: [z; 2],
            ti: [z; 2],
            nx: z,
            ny: z,
            rbx: [z; 2],
            rby: [z; 2],
            normal_mass: [z; 2],
            tangent_mass: [z; 2],
            k11: z,
            k12: z,
            k22: z,
            nm11: z,
            nm12: z,
            nm21: z,
            nm22: z,
        }
    }
}

impl<const L: usize> ContactLanes<L> {
    /// Load lane `l` from an instance's manifold (or clear it).
    pub fn set_lane(&mut self, l: usize, c: &ContactInput) {
        self.active.0[l] = c.count >= 1;
        self.pos_two.0[l] = c.count == 2;
        self.face_b.0[l] = c.face_b;
        self.friction.0[l] = c.friction;
        self.lnx.0[l] = c.local_normal[0];
        self.lny.0[l] = c.local_normal[1];
        self.lpx.0[l] = c.local_point[0];
        self.lpy.0[l] = c.local_point[1];
        for j in 0..2 {
            let used = (j as u32) < c.count;
            self.ptx[j].0[l] = c.local_points[j][0];
            self.pty[j].0[l] = c.local_points[j][1];
            self.ni[j].0[l] = if used { c.normal_impulse[j] } else { 0.0 };
            self.ti[j].0[l] = if used { c.tangent_impulse[j] } else { 0.0 };
        }
    }

    /// The clip point `j` and the manifold normal in world coordinates for body B at (c, q);
    /// returns (point x, point y, normal x, normal y, separation) as in
    /// `b2PositionSolverManifold::Initialize` (faceA: edge plane; faceB: polygon face plane,
    /// normal negated so that it points from A to B).
    #[inline(always)]
    #[allow(clippy::type_complexity)]
    fn plane_point(
        &self,
        j: usize,
        px: V<L>,
        py: V<L>,
        s: V<L>,
        c: V<L>,
    ) -> (V<L>, V<L>, V<L>, V<L>, V<L>, V<L>, V<L>) {
        // faceA: normal = localNormal, plane = localPoint, clip = xfB · localPoints[j].
        let clip_ax = (c * self.ptx[j] - s * self.pty[j]) + px;
        let clip_ay = (s * self.ptx[j] + c * self.pty[j]) + py;
        // faceB: normal = qB · localNormal, plane = xfB · localPoint, clip = localPoints[j].
        let nbx = c * self.lnx - s * self.lny;
        let nby = s * self.lnx + c * self.lny;
        let plane_bx = (c * self.lpx - s * self.lpy) + px;
        let plane_by = (s * self.lpx + c * self.lpy) + py;
        let fb = self.face_b;
        let nx = V::select(fb, nbx, self.lnx);
        let ny = V::select(fb, nby, self.lny);
        let plx = V::select(fb, plane_bx, self.lpx);
        let ply = V::select(fb, plane_by, self.lpy);
        let clx = V::select(fb, self.ptx[j], clip_ax);
        let cly = V::select(fb, self.pty[j], clip_ay);
        let dist = (clx - plx) * nx + (cly - ply) * ny;
        (clx, cly, nx, ny, dist, plx, ply)
    }

    /// `InitializeVelocityConstraints` + the impulse scaling of the constructor; `WarmStart`.
    #[inline(always)]
    pub fn init_and_warm_start(
        &mut self,
        pos: &Pos<L>,
        local_center: [f32; 2],
        m_b: f32,
        i_b: f32,
        vb: &mut Vel<L>,
        dt_ratio: V<L>,
    ) {
        let (s, c) = pos.a.sin_cos();
        let px = pos.cx - (c * local_center[0] - s * local_center[1]);
        let py = pos.cy - (s * local_center[0] + c * local_center[1]);
        let (ra, rb) = (POLYGON_RADIUS, POLYGON_RADIUS);
        let mut rn = [V::ZERO; 2];
        for j in 0..2 {
            let (clx, cly, nx, ny, dist, _, _) = self.plane_point(j, px, py, s, c);
            // `b2WorldManifold::Initialize`: the midpoint between the two skins.
            let (wx, wy) = {
                // faceA: cA = clip + (rA − dist)·n, cB = clip − rB·n.
                let fa_ax = clx + (ra - dist) * nx;
                let fa_ay = cly + (ra - dist) * ny;
                let fa_bx = clx - rb * nx;
                let fa_by = cly - rb * ny;
                // faceB: cB = clip + (rB − dist)·n, cA = clip − rA·n.
                let fb_bx = clx + (rb - dist) * nx;
                let fb_by = cly + (rb - dist) * ny;
                let fb_ax = clx - ra * nx;
                let fb_ay = cly - ra * ny;
                let fb = self.face_b;
                (
                    V::select(fb, 0.5 * (fb_ax + fb_bx), 0.5 * (fa_ax + fa_bx)),
                    V::select(fb, 0.5 * (fb_ay + fb_by), 0.5 * (fa_ay + fa_by)),
                )
            };
            if j == 0 {
                self.nx = V::select(self.face_b, -nx, nx);
                self.ny = V::select(self.face_b, -ny, ny);
            }
            self.rbx[j] = wx - pos.cx;
            self.rby[j] = wy - pos.cy;
            let (nx, ny) = (self.nx, self.ny);
            let rn_b = self.rbx[j] * ny - self.rby[j] * nx;
            rn[j] = rn_b;
            let k_normal = V::splat(m_b) + i_b * rn_b * rn_b;
            // Tangent = Cross(normal, 1) = (n.y, −n.x).
            let (tx, ty) = (ny, -nx);
            let rt_b = self.rbx[j] * ty - self.rby[j] * tx;
            let k_tangent = V::splat(m_b) + i_b * rt_b * rt_b;
            let used = if j == 0 { self.active } else { self.pos_two };
            self.normal_mass[j] = V::select(used, k_normal.recip_or_zero(), V::ZERO);
            self.tangent_mass[j] = V::select(used, k_tangent.recip_or_zero(), V::ZERO);
            // Restitution is 0, so the velocity bias is 0 (§C.5).
        }
        // Block solver set-up; an ill-conditioned K keeps only point 1 for this step.
        let k11 = V::splat(m_b) + i_b * rn[0] * rn[0];
        let k22 = V::splat(m_b) + i_b * rn[1] * rn[1];
        let k12 = V::splat(m_b) + i_b * rn[0] * rn[1];
        let ok = (k11 * k11).lt(1000.0 * (k11 * k22 - k12 * k12));
        self.two = self.pos_two.and(ok);
        let det = (k11 * k22 - k12 * k12).inv_det();
        self.k11 = k11;
        self.k12 = k12;
        self.k22 = k22;
        self.nm11 = det * k22;
        self.nm12 = -det * k12;
        self.nm21 = -det * k12;
        self.nm22 = det * k11;
        // A reduced contact neither warm starts nor solves its second point.
        let single = !self.two;
        self.normal_mass[1] = V::select(single, V::ZERO, self.normal_mass[1]);
        self.tangent_mass[1] = V::select(single, V::ZERO, self.tangent_mass[1]);
        for j in 0..2 {
            self.ni[j] = self.ni[j] * dt_ratio;
            self.ti[j] = self.ti[j] * dt_ratio;
        }
        let ni1 = V::select(single, V::ZERO, self.ni[1]);
        let ti1 = V::select(single, V::ZERO, self.ti[1]);
        let (nx, ny) = (self.nx, self.ny);
        let (tx, ty) = (ny, -nx);
        for (j, (ni, ti)) in [(self.ni[0], self.ti[0]), (ni1, ti1)]
            .into_iter()
            .enumerate()
        {
            let on = if j == 0 { self.active } else { self.two };
            let p_x = ni * nx + ti * tx;
            let p_y = ni * ny + ti * ty;
            let w = vb.w + i_b * (self.rbx[j] * p_y - self.rby[j] * p_x);
            let vx = vb.vx + m_b * p_x;
            let vy = vb.vy + m_b * p_y;
            vb.w = V::select(on, w, vb.w);
            vb.vx = V::select(on, vx, vb.vx);
            vb.vy = V::select(on, vy, vb.vy);
        }
    }

    /// One `SolveVelocityConstraints` pass over this contact.
    #[inline(always)]
    pub fn solve_velocity(&mut self, m_b: f32, i_b: f32, vb: &mut Vel<L>) {
        let (nx, ny) = (self.nx, self.ny);
        let (tx, ty) = (ny, -nx);
        // Friction first (non-penetration matters more), clamped by the current normal impulse.
        for j in 0..2 {
            let dvx = vb.vx + (-vb.w * self.rby[j]);
            let dvy = vb.vy + vb.w * self.rbx[j];
            let vt = dvx * tx + dvy * ty;
            let lambda = self.tangent_mass[j] * (-vt);
            let max_f = self.friction * self.ni[j];
            let new_i = (self.ti[j] + lambda).clamp(-max_f, max_f);
            let lambda = new_i - self.ti[j];
            let on = if j == 0 { self.active } else { self.two };
            self.ti[j] = V::select(on, new_i, self.ti[j]);
            let (p_x, p_y) = (lambda * tx, lambda * ty);
            let vx = vb.vx + m_b * p_x;
            let vy = vb.vy + m_b * p_y;
            let w = vb.w + i_b * (self.rbx[j] * p_y - self.rby[j] * p_x);
            vb.vx = V::select(on, vx, vb.vx);
            vb.vy = V::select(on, vy, vb.vy);
            vb.w = V::select(on, w, vb.w);
        }

        // One point.
        let dvx = vb.vx + (-vb.w * self.rby[0]);
        let dvy = vb.vy + vb.w * self.rbx[0];
        let vn = dvx * nx + dvy * ny;
        let lambda = -self.normal_mass[0] * vn;
        let new_i = (self.ni[0] + lambda).max(V::ZERO);
        let lambda = new_i - self.ni[0];
        let (p_x, p_y) = (lambda * nx, lambda * ny);
        let s_vx = vb.vx + m_b * p_x;
        let s_vy = vb.vy + m_b * p_y;
        let s_w = vb.w + i_b * (self.rbx[0] * p_y - self.rby[0] * p_x);
        let s_ni0 = new_i;

        // Two points: the block solver's four cases, tried in order (§C.5).
        let (ax, ay) = (self.ni[0], self.ni[1]);
        let dv1x = vb.vx + (-vb.w * self.rby[0]);
        let dv1y = vb.vy + vb.w * self.rbx[0];
        let dv2x = vb.vx + (-vb.w * self.rby[1]);
        let dv2y = vb.vy + vb.w * self.rbx[1];
        let vn1 = dv1x * nx + dv1y * ny;
        let vn2 = dv2x * nx + dv2y * ny;
        let bx = vn1 - (self.k11 * ax + self.k12 * ay);
        let by = vn2 - (self.k12 * ax + self.k22 * ay);
        // Case 1: both points active.
        let x1x = -(self.nm11 * bx + self.nm21 * by);
        let x1y = -(self.nm12 * bx + self.nm22 * by);
        let ok1 = x1x.ge(V::ZERO).and(x1y.ge(V::ZERO));
        // Case 2: point 1 only.
        let x2x = -self.normal_mass[0] * bx;
        let vn2_2 = self.k12 * x2x + by;
        let ok2 = x2x.ge(V::ZERO).and(vn2_2.ge(V::ZERO));
        // Case 3: point 2 only (its own 1/k22, which `normal_mass[1]` holds for block lanes).
        let x3y = -self.normal_mass[1] * by;
        let vn1_3 = self.k12 * x3y + bx;
        let ok3 = x3y.ge(V::ZERO).and(vn1_3.ge(V::ZERO));
        // Case 4: neither.
        let ok4 = bx.ge(V::ZERO).and(by.ge(V::ZERO));
        let xx = V::select(
            ok1,
            x1x,
            V::select(
                ok2,
                x2x,
                V::select(ok3, V::ZERO, V::select(ok4, V::ZERO, ax)),
            ),
        );
        let xy = V::select(
            ok1,
            x1y,
            V::select(
                ok2,
                V::ZERO,
                V::select(ok3, x3y, V::select(ok4, V::ZERO, ay)),
            ),
        );
        let any = ok1.or(ok2).or(ok3).or(ok4);
        let dx = xx - ax;
        let dy = xy - ay;
        let (p1x, p1y) = (dx * nx, dx * ny);
        let (p2x, p2y) = (dy * nx, dy * ny);
        let b_vx = vb.vx + m_b * (p1x + p2x);
        let b_vy = vb.vy + m_b * (p1y + p2y);
        let b_w = vb.w
            + i_b
                * ((self.rbx[0] * p1y - self.rby[0] * p1x)
                    + (self.rbx[1] * p2y - self.rby[1] * p2x));
        let block = self.two.and(any);

        let single = (!self.two).and(self.active);
        vb.vx = V::select(block, b_vx, V::select(single, s_vx, vb.vx));
        vb.vy = V::select(block, b_vy, V::select(single, s_vy, vb.vy));
        vb.w = V::select(block, b_w, V::select(single, s_w, vb.w));
        self.ni[0] = V::select(block, xx, V::select(single, s_ni0, self.ni[0]));
        self.ni[1] = V::select(block, xy, self.ni[1]);
    }

    /// One `SolvePositionConstraints` pass over this contact for body B; returns the lanes'
    /// minimum separation contribution (0 where inactive).
    #[inline(always)]
    pub fn solve_position(
        &self,
        local_center: [f32; 2],
        m_b: f32,
        i_b: f32,
        baumgarte: f32,
        pb: &mut Pos<L>,
    ) -> V<L> {
        let mut min_sep = V::ZERO;
        for j in 0..2 {
            let on = if j == 0 { self.active } else { self.pos_two };
            let (s, c) = pb.a.sin_cos();
            let px = pb.cx - (c * local_center[0] - s * local_center[1]);
            let py = pb.cy - (s * local_center[0] + c * local_center[1]);
            let (clx, cly, nx, ny, dist, _, _) = self.plane_point(j, px, py, s, c);
            let fb = self.face_b;
            let (nx, ny) = (V::select(fb, -nx, nx), V::select(fb, -ny, ny));
            let sep = dist - POLYGON_RADIUS - POLYGON_RADIUS;
            let rbx = clx - pb.cx;
            let rby = cly - pb.cy;
            min_sep = V::select(on, min_sep.min(sep), min_sep);
            let cc =
                (baumgarte * (sep + LINEAR_SLOP)).clamp(V::splat(-MAX_LINEAR_CORRECTION), V::ZERO);
            let rn_b = rbx * ny - rby * nx;
            let k = V::splat(m_b) + i_b * rn_b * rn_b;
            let safe_k = V::select(k.gt(V::ZERO), k, V::splat(1.0));
            let impulse = V::select(k.gt(V::ZERO).and(on), -cc / safe_k, V::ZERO);
            let (p_x, p_y) = (impulse * nx, impulse * ny);
            pb.cx = V::select(on, pb.cx + m_b * p_x, pb.cx);
            pb.cy = V::select(on, pb.cy + m_b * p_y, pb.cy);
            pb.a = V::select(on, pb.a + i_b * (rbx * p_y - rby * p_x), pb.a);
        }
        min_sep
    }

    /// `StoreImpulses` for lane `l`: (normal, tangent) impulses of the points the velocity phase
    /// used (a reduced contact keeps its second point's old values).
    pub fn lane_impulses(&self, l: usize) -> ([f32; 2], [f32; 2], bool) {
        (
            [self.ni[0].0[l], self.ni[1].0[l]],
            [self.ti[0].0[l], self.ti[1].0[l]],
            self.two.0[l],
        )
    }
}
