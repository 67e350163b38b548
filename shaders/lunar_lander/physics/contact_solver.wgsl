// Twin of src/envs/lunar_lander/physics/contact_solver.rs: contact constraints between the static
// moon (body A: zero mass, at rest, identity transform) and one dynamic body B, Box2D 2.3's
// `b2ContactSolver` (envs.md §C.5, §C.6): friction first, then the normal impulse (one point, or
// the 2-point block solver), warm starting, and the non-linear Gauss–Seidel position correction.
// All A terms vanish exactly (mA = iA = 0, vA = ωA = 0), so they are left out.
//
// The Rust solves `L` lanes (`V<L>`, `M<L>`) at once; here one invocation is one lane, so every
// `V<L>` is an f32 and every `M<L>` a bool, with the Rust's branch-free selects kept
// (`V::select(m, t, f)` is `select(f, t, m)`). `&mut self` is `cl: ptr<function, ContactLanes>`
// (`cl`, not `c`: the Rust's `c` is the cosine); `&self` methods take the struct by value. Where
// the Rust re-binds a name in the same scope (`let lambda = …` twice), the earlier binding has a
// `_0` suffix here (WGSL has no same-scope shadowing).

// Inputs of one contact slot for one lane, gathered from the instance's manifold. (A
// zero-initialised `var` is the Rust `ContactInput::default()`.)
struct ContactInput {
    count: u32,
    face_b: bool,
    friction: f32,
    local_normal: vec2<f32>,
    local_point: vec2<f32>,
    local_points: array<vec2<f32>, 2>,
    normal_impulse: array<f32, 2>,
    tangent_impulse: array<f32, 2>,
}

// One contact slot (one instance's contact, or inactive).
struct ContactLanes {
    // Manifold has ≥ 1 point. (The Rust `active`: `active` is a reserved word in WGSL.)
    active_: bool,
    // Manifold has 2 points (position phase).
    pos_two: bool,
    // The velocity phase uses the block solver (2 points and K well conditioned).
    two: bool,
    face_b: bool,
    friction: f32,
    lnx: f32,
    lny: f32,
    lpx: f32,
    lpy: f32,
    ptx: array<f32, 2>,
    pty: array<f32, 2>,
    ni: array<f32, 2>,
    ti: array<f32, 2>,
    nx: f32,
    ny: f32,
    rbx: array<f32, 2>,
    rby: array<f32, 2>,
    normal_mass: array<f32, 2>,
    tangent_mass: array<f32, 2>,
    k11: f32,
    k12: f32,
    k22: f32,
    nm11: f32,
    nm12: f32,
    nm21: f32,
    nm22: f32,
}

// `ContactLanes::default()`: everything false / zero.
fn contact_lanes_default() -> ContactLanes {
    // Function-scope variables are zero-initialised.
    var z: ContactLanes;
    return z;
}

// The Rust `(point x, point y, normal x, normal y, separation, plane x, plane y)` result of
// `plane_point`.
struct PlanePoint {
    clx: f32,
    cly: f32,
    nx: f32,
    ny: f32,
    dist: f32,
    plx: f32,
    ply: f32,
}

// The Rust `([f32; 2], [f32; 2], bool)` result of `lane_impulses`: (normal, tangent, two).
struct LaneImpulses {
    ni: array<f32, 2>,
    ti: array<f32, 2>,
    two: bool,
}

// Load the lane from an instance's manifold (or clear it).
fn contact_lanes_set_lane(cl: ptr<function, ContactLanes>, c: ContactInput) {
    (*cl).active_ = c.count >= 1u;
    (*cl).pos_two = c.count == 2u;
    (*cl).face_b = c.face_b;
    (*cl).friction = c.friction;
    (*cl).lnx = c.local_normal.x;
    (*cl).lny = c.local_normal.y;
    (*cl).lpx = c.local_point.x;
    (*cl).lpy = c.local_point.y;
    for (var j = 0u; j < 2u; j += 1u) {
        let used = j < c.count;
        (*cl).ptx[j] = c.local_points[j].x;
        (*cl).pty[j] = c.local_points[j].y;
        if (used) {
            (*cl).ni[j] = c.normal_impulse[j];
        } else {
            (*cl).ni[j] = 0.0;
        }
        if (used) {
            (*cl).ti[j] = c.tangent_impulse[j];
        } else {
            (*cl).ti[j] = 0.0;
        }
    }
}

// The clip point `j` and the manifold normal in world coordinates for body B at (c, q);
// returns (point x, point y, normal x, normal y, separation) as in
// `b2PositionSolverManifold::Initialize` (faceA: edge plane; faceB: polygon face plane,
// normal negated so that it points from A to B).
fn contact_lanes_plane_point(
    cl: ContactLanes,
    j: u32,
    px: f32,
    py: f32,
    s: f32,
    c: f32,
) -> PlanePoint {
    // faceA: normal = localNormal, plane = localPoint, clip = xfB · localPoints[j].
    let clip_ax = (c * cl.ptx[j] - s * cl.pty[j]) + px;
    let clip_ay = (s * cl.ptx[j] + c * cl.pty[j]) + py;
    // faceB: normal = qB · localNormal, plane = xfB · localPoint, clip = localPoints[j].
    let nbx = c * cl.lnx - s * cl.lny;
    let nby = s * cl.lnx + c * cl.lny;
    let plane_bx = (c * cl.lpx - s * cl.lpy) + px;
    let plane_by = (s * cl.lpx + c * cl.lpy) + py;
    let fb = cl.face_b;
    let nx = select(cl.lnx, nbx, fb);
    let ny = select(cl.lny, nby, fb);
    let plx = select(cl.lpx, plane_bx, fb);
    let ply = select(cl.lpy, plane_by, fb);
    let clx = select(clip_ax, cl.ptx[j], fb);
    let cly = select(clip_ay, cl.pty[j], fb);
    let dist = (clx - plx) * nx + (cly - ply) * ny;
    return PlanePoint(clx, cly, nx, ny, dist, plx, ply);
}

// `InitializeVelocityConstraints` + the impulse scaling of the constructor; `WarmStart`.
fn contact_lanes_init_and_warm_start(
    cl: ptr<function, ContactLanes>,
    pos: Pos,
    local_center: vec2<f32>,
    m_b: f32,
    i_b: f32,
    vb: ptr<function, Vel>,
    dt_ratio: f32,
) {
    let sc = sin_cos_f32(pos.a);
    let s = sc.x;
    let c = sc.y;
    let px = pos.cx - (c * local_center.x - s * local_center.y);
    let py = pos.cy - (s * local_center.x + c * local_center.y);
    let ra = POLYGON_RADIUS;
    let rb = POLYGON_RADIUS;
    var rn = array<f32, 2>(0.0, 0.0);
    for (var j = 0u; j < 2u; j += 1u) {
        let pp = contact_lanes_plane_point(*cl, j, px, py, s, c);
        let clx = pp.clx;
        let cly = pp.cly;
        let nx_0 = pp.nx;
        let ny_0 = pp.ny;
        let dist = pp.dist;
        // `b2WorldManifold::Initialize`: the midpoint between the two skins.
        // faceA: cA = clip + (rA − dist)·n, cB = clip − rB·n.
        let fa_ax = clx + (ra - dist) * nx_0;
        let fa_ay = cly + (ra - dist) * ny_0;
        let fa_bx = clx - rb * nx_0;
        let fa_by = cly - rb * ny_0;
        // faceB: cB = clip + (rB − dist)·n, cA = clip − rA·n.
        let fb_bx = clx + (rb - dist) * nx_0;
        let fb_by = cly + (rb - dist) * ny_0;
        let fb_ax = clx - ra * nx_0;
        let fb_ay = cly - ra * ny_0;
        let fb = (*cl).face_b;
        let wx = select(0.5 * (fa_ax + fa_bx), 0.5 * (fb_ax + fb_bx), fb);
        let wy = select(0.5 * (fa_ay + fa_by), 0.5 * (fb_ay + fb_by), fb);
        if (j == 0u) {
            (*cl).nx = select(nx_0, -nx_0, (*cl).face_b);
            (*cl).ny = select(ny_0, -ny_0, (*cl).face_b);
        }
        (*cl).rbx[j] = wx - pos.cx;
        (*cl).rby[j] = wy - pos.cy;
        let nx = (*cl).nx;
        let ny = (*cl).ny;
        let rn_b = (*cl).rbx[j] * ny - (*cl).rby[j] * nx;
        rn[j] = rn_b;
        let k_normal = m_b + i_b * rn_b * rn_b;
        // Tangent = Cross(normal, 1) = (n.y, −n.x).
        let tx = ny;
        let ty = -nx;
        let rt_b = (*cl).rbx[j] * ty - (*cl).rby[j] * tx;
        let k_tangent = m_b + i_b * rt_b * rt_b;
        var used: bool;
        if (j == 0u) {
            used = (*cl).active_;
        } else {
            used = (*cl).pos_two;
        }
        (*cl).normal_mass[j] = select(0.0, recip_or_zero(k_normal), used);
        (*cl).tangent_mass[j] = select(0.0, recip_or_zero(k_tangent), used);
        // Restitution is 0, so the velocity bias is 0 (§C.5).
    }
    // Block solver set-up; an ill-conditioned K keeps only point 1 for this step.
    let k11 = m_b + i_b * rn[0] * rn[0];
    let k22 = m_b + i_b * rn[1] * rn[1];
    let k12 = m_b + i_b * rn[0] * rn[1];
    let ok = (k11 * k11) < 1000.0 * (k11 * k22 - k12 * k12);
    (*cl).two = (*cl).pos_two && ok;
    let det = inv_det(k11 * k22 - k12 * k12);
    (*cl).k11 = k11;
    (*cl).k12 = k12;
    (*cl).k22 = k22;
    (*cl).nm11 = det * k22;
    (*cl).nm12 = -det * k12;
    (*cl).nm21 = -det * k12;
    (*cl).nm22 = det * k11;
    // A reduced contact neither warm starts nor solves its second point.
    let single = !(*cl).two;
    (*cl).normal_mass[1] = select((*cl).normal_mass[1], 0.0, single);
    (*cl).tangent_mass[1] = select((*cl).tangent_mass[1], 0.0, single);
    for (var j = 0u; j < 2u; j += 1u) {
        (*cl).ni[j] = (*cl).ni[j] * dt_ratio;
        (*cl).ti[j] = (*cl).ti[j] * dt_ratio;
    }
    let ni1 = select((*cl).ni[1], 0.0, single);
    let ti1 = select((*cl).ti[1], 0.0, single);
    let nx = (*cl).nx;
    let ny = (*cl).ny;
    let tx = ny;
    let ty = -nx;
    // The Rust iterates `[(self.ni[0], self.ti[0]), (ni1, ti1)]`.
    var nis = array<f32, 2>((*cl).ni[0], ni1);
    var tis = array<f32, 2>((*cl).ti[0], ti1);
    for (var j = 0u; j < 2u; j += 1u) {
        let ni = nis[j];
        let ti = tis[j];
        var on: bool;
        if (j == 0u) {
            on = (*cl).active_;
        } else {
            on = (*cl).two;
        }
        let p_x = ni * nx + ti * tx;
        let p_y = ni * ny + ti * ty;
        let w = (*vb).w + i_b * ((*cl).rbx[j] * p_y - (*cl).rby[j] * p_x);
        let vx = (*vb).vx + m_b * p_x;
        let vy = (*vb).vy + m_b * p_y;
        (*vb).w = select((*vb).w, w, on);
        (*vb).vx = select((*vb).vx, vx, on);
        (*vb).vy = select((*vb).vy, vy, on);
    }
}

// One `SolveVelocityConstraints` pass over this contact.
fn contact_lanes_solve_velocity(
    cl: ptr<function, ContactLanes>,
    m_b: f32,
    i_b: f32,
    vb: ptr<function, Vel>,
) {
    let nx = (*cl).nx;
    let ny = (*cl).ny;
    let tx = ny;
    let ty = -nx;
    // Friction first (non-penetration matters more), clamped by the current normal impulse.
    for (var j = 0u; j < 2u; j += 1u) {
        let dvx = (*vb).vx + (-(*vb).w * (*cl).rby[j]);
        let dvy = (*vb).vy + (*vb).w * (*cl).rbx[j];
        let vt = dvx * tx + dvy * ty;
        let lambda_0 = (*cl).tangent_mass[j] * (-vt);
        let max_f = (*cl).friction * (*cl).ni[j];
        let new_i = b2_clamp((*cl).ti[j] + lambda_0, -max_f, max_f);
        let lambda = new_i - (*cl).ti[j];
        var on: bool;
        if (j == 0u) {
            on = (*cl).active_;
        } else {
            on = (*cl).two;
        }
        (*cl).ti[j] = select((*cl).ti[j], new_i, on);
        let p_x = lambda * tx;
        let p_y = lambda * ty;
        let vx = (*vb).vx + m_b * p_x;
        let vy = (*vb).vy + m_b * p_y;
        let w = (*vb).w + i_b * ((*cl).rbx[j] * p_y - (*cl).rby[j] * p_x);
        (*vb).vx = select((*vb).vx, vx, on);
        (*vb).vy = select((*vb).vy, vy, on);
        (*vb).w = select((*vb).w, w, on);
    }

    // One point.
    let dvx = (*vb).vx + (-(*vb).w * (*cl).rby[0]);
    let dvy = (*vb).vy + (*vb).w * (*cl).rbx[0];
    let vn = dvx * nx + dvy * ny;
    let lambda_0 = -(*cl).normal_mass[0] * vn;
    let new_i = b2_max((*cl).ni[0] + lambda_0, 0.0);
    let lambda = new_i - (*cl).ni[0];
    let p_x = lambda * nx;
    let p_y = lambda * ny;
    let s_vx = (*vb).vx + m_b * p_x;
    let s_vy = (*vb).vy + m_b * p_y;
    let s_w = (*vb).w + i_b * ((*cl).rbx[0] * p_y - (*cl).rby[0] * p_x);
    let s_ni0 = new_i;

    // Two points: the block solver's four cases, tried in order (§C.5).
    let ax = (*cl).ni[0];
    let ay = (*cl).ni[1];
    let dv1x = (*vb).vx + (-(*vb).w * (*cl).rby[0]);
    let dv1y = (*vb).vy + (*vb).w * (*cl).rbx[0];
    let dv2x = (*vb).vx + (-(*vb).w * (*cl).rby[1]);
    let dv2y = (*vb).vy + (*vb).w * (*cl).rbx[1];
    let vn1 = dv1x * nx + dv1y * ny;
    let vn2 = dv2x * nx + dv2y * ny;
    let bx = vn1 - ((*cl).k11 * ax + (*cl).k12 * ay);
    let by = vn2 - ((*cl).k12 * ax + (*cl).k22 * ay);
    // Case 1: both points active.
    let x1x = -((*cl).nm11 * bx + (*cl).nm21 * by);
    let x1y = -((*cl).nm12 * bx + (*cl).nm22 * by);
    let ok1 = x1x >= 0.0 && x1y >= 0.0;
    // Case 2: point 1 only.
    let x2x = -(*cl).normal_mass[0] * bx;
    let vn2_2 = (*cl).k12 * x2x + by;
    let ok2 = x2x >= 0.0 && vn2_2 >= 0.0;
    // Case 3: point 2 only (its own 1/k22, which `normal_mass[1]` holds for block lanes).
    let x3y = -(*cl).normal_mass[1] * by;
    let vn1_3 = (*cl).k12 * x3y + bx;
    let ok3 = x3y >= 0.0 && vn1_3 >= 0.0;
    // Case 4: neither.
    let ok4 = bx >= 0.0 && by >= 0.0;
    let xx = select(select(select(select(ax, 0.0, ok4), 0.0, ok3), x2x, ok2), x1x, ok1);
    let xy = select(select(select(select(ay, 0.0, ok4), x3y, ok3), 0.0, ok2), x1y, ok1);
    let any = ok1 || ok2 || ok3 || ok4;
    let dx = xx - ax;
    let dy = xy - ay;
    let p1x = dx * nx;
    let p1y = dx * ny;
    let p2x = dy * nx;
    let p2y = dy * ny;
    let b_vx = (*vb).vx + m_b * (p1x + p2x);
    let b_vy = (*vb).vy + m_b * (p1y + p2y);
    let b_w = (*vb).w
        + i_b
            * (((*cl).rbx[0] * p1y - (*cl).rby[0] * p1x)
                + ((*cl).rbx[1] * p2y - (*cl).rby[1] * p2x));
    let block = (*cl).two && any;

    let single = (!(*cl).two) && (*cl).active_;
    (*vb).vx = select(select((*vb).vx, s_vx, single), b_vx, block);
    (*vb).vy = select(select((*vb).vy, s_vy, single), b_vy, block);
    (*vb).w = select(select((*vb).w, s_w, single), b_w, block);
    (*cl).ni[0] = select(select((*cl).ni[0], s_ni0, single), xx, block);
    (*cl).ni[1] = select((*cl).ni[1], xy, block);
}

// One `SolvePositionConstraints` pass over this contact for body B; returns the lane's
// minimum separation contribution (0 where inactive).
fn contact_lanes_solve_position(
    cl: ContactLanes,
    local_center: vec2<f32>,
    m_b: f32,
    i_b: f32,
    baumgarte: f32,
    pb: ptr<function, Pos>,
) -> f32 {
    var min_sep = 0.0;
    for (var j = 0u; j < 2u; j += 1u) {
        var on: bool;
        if (j == 0u) {
            on = cl.active_;
        } else {
            on = cl.pos_two;
        }
        let sc = sin_cos_f32((*pb).a);
        let s = sc.x;
        let c = sc.y;
        let px = (*pb).cx - (c * local_center.x - s * local_center.y);
        let py = (*pb).cy - (s * local_center.x + c * local_center.y);
        let pp = contact_lanes_plane_point(cl, j, px, py, s, c);
        let clx = pp.clx;
        let cly = pp.cly;
        let nx_0 = pp.nx;
        let ny_0 = pp.ny;
        let dist = pp.dist;
        let fb = cl.face_b;
        let nx = select(nx_0, -nx_0, fb);
        let ny = select(ny_0, -ny_0, fb);
        let sep = dist - POLYGON_RADIUS - POLYGON_RADIUS;
        let rbx = clx - (*pb).cx;
        let rby = cly - (*pb).cy;
        min_sep = select(min_sep, b2_min(min_sep, sep), on);
        let cc = b2_clamp(baumgarte * (sep + LINEAR_SLOP), -MAX_LINEAR_CORRECTION, 0.0);
        let rn_b = rbx * ny - rby * nx;
        let k = m_b + i_b * rn_b * rn_b;
        let safe_k = select(1.0, k, k > 0.0);
        let impulse = select(0.0, -cc / safe_k, k > 0.0 && on);
        let p_x = impulse * nx;
        let p_y = impulse * ny;
        (*pb).cx = select((*pb).cx, (*pb).cx + m_b * p_x, on);
        (*pb).cy = select((*pb).cy, (*pb).cy + m_b * p_y, on);
        (*pb).a = select((*pb).a, (*pb).a + i_b * (rbx * p_y - rby * p_x), on);
    }
    return min_sep;
}

// `StoreImpulses` for the lane: (normal, tangent) impulses of the points the velocity phase
// used (a reduced contact keeps its second point's old values).
fn contact_lanes_lane_impulses(cl: ContactLanes) -> LaneImpulses {
    return LaneImpulses(
        array<f32, 2>(cl.ni[0], cl.ni[1]),
        array<f32, 2>(cl.ti[0], cl.ti[1]),
        cl.two,
    );
}
