// Twin of src/envs/lunar_lander/physics/joint.rs: the two revolute joints (hull = body A, leg =
// body B) in Box2D 2.3's formulation (`b2RevoluteJoint.cpp`; envs.md §C.6, §C.7), one instance per
// invocation where the Rust solves `L` lanes: 3×3 point+limit block with the reduced 2×2 re-solve,
// torque-limited motor, warm starting, and the full-strength position correction.

// What is constant about one joint (the `b2RevoluteJointDef` and the bodies' mass data); the two
// values are the generated `JOINT_DEFS`.
struct JointDef {
    // `localAnchorA − localCenterA` (hull) and `localAnchorB − localCenterB` (leg).
    anchor_a: vec2<f32>,
    anchor_b: vec2<f32>,
    reference_angle: f32,
    lower: f32,
    upper: f32,
    motor_speed: f32,
    // `dt · maxMotorTorque`, computed in f32 as Box2D does.
    max_motor_impulse: f32,
    m_a: f32,
    i_a: f32,
    m_b: f32,
    i_b: f32,
}

// Velocities of a body a constraint touches.
struct Vel {
    vx: f32,
    vy: f32,
    w: f32,
}

// Positions (centre of mass, angle).
struct Pos {
    cx: f32,
    cy: f32,
    a: f32,
}

// Per-lane joint state: warm-start impulses and limit state (persist between steps), and the
// per-step constraint data. (One lane: one invocation's instance.)
struct JointLanes {
    ix: f32,
    iy: f32,
    iz: f32,
    motor: f32,
    at_lower: bool,
    at_upper: bool,
    rax: f32,
    ray: f32,
    rbx: f32,
    rby: f32,
    k11: f32,
    k12: f32,
    k13: f32,
    k22: f32,
    k23: f32,
    k33: f32,
    motor_mass: f32,
}

// `JointLanes::default()`: everything false / zero.
fn joint_lanes_default() -> JointLanes {
    // Function-scope variables are zero-initialised.
    var z: JointLanes;
    return z;
}

// `b2Mat33::Solve22` for the symmetric K (a12 = a21 = k12).
fn solve22(k11: f32, k12: f32, k22: f32, bx: f32, by: f32) -> vec2<f32> {
    let det = inv_det(k11 * k22 - k12 * k12);
    return vec2<f32>(det * (k22 * bx - k12 * by), det * (k11 * by - k12 * bx));
}

// `InitVelocityConstraints`: anchors, K, limit state, then the warm start (scaled by
// `dt_ratio`, which is 0 on a fresh world's first step).
fn joint_lanes_init(
    j: ptr<function, JointLanes>,
    d: JointDef,
    a_a: f32,
    a_b: f32,
    va: ptr<function, Vel>,
    vb: ptr<function, Vel>,
    dt_ratio: f32,
) {
    let sca = sin_cos_f32(a_a);
    let sa = sca.x;
    let ca = sca.y;
    let scb = sin_cos_f32(a_b);
    let sb = scb.x;
    let cb = scb.y;
    (*j).rax = ca * d.anchor_a.x - sa * d.anchor_a.y;
    (*j).ray = sa * d.anchor_a.x + ca * d.anchor_a.y;
    (*j).rbx = cb * d.anchor_b.x - sb * d.anchor_b.y;
    (*j).rby = sb * d.anchor_b.x + cb * d.anchor_b.y;
    let ma = d.m_a;
    let mb = d.m_b;
    let ia = d.i_a;
    let ib = d.i_b;
    let rax = (*j).rax;
    let ray = (*j).ray;
    let rbx = (*j).rbx;
    let rby = (*j).rby;
    (*j).k11 = (ma + mb) + ray * ray * ia + rby * rby * ib;
    (*j).k12 = -ray * rax * ia - rby * rbx * ib;
    (*j).k13 = -ray * ia - rby * ib;
    (*j).k22 = (ma + mb) + rax * rax * ia + rbx * rbx * ib;
    (*j).k23 = rax * ia + rbx * ib;
    (*j).k33 = ia + ib;
    (*j).motor_mass = recip_or_zero(ia + ib);

    let angle = a_b - a_a - d.reference_angle;
    let lower = angle <= d.lower;
    let upper = (!lower) && (angle >= d.upper);
    // The z impulse survives only while the limit stays in the same state.
    let keep_z = (lower && (*j).at_lower) || (upper && (*j).at_upper);
    (*j).iz = select(0.0, (*j).iz, keep_z);
    (*j).at_lower = lower;
    (*j).at_upper = upper;

    (*j).ix = (*j).ix * dt_ratio;
    (*j).iy = (*j).iy * dt_ratio;
    (*j).iz = (*j).iz * dt_ratio;
    (*j).motor = (*j).motor * dt_ratio;
    let px = (*j).ix;
    let py = (*j).iy;
    (*va).vx -= ma * px;
    (*va).vy -= ma * py;
    (*va).w -= ia * ((rax * py - ray * px) + (*j).motor + (*j).iz);
    (*vb).vx += mb * px;
    (*vb).vy += mb * py;
    (*vb).w += ib * ((rbx * py - rby * px) + (*j).motor + (*j).iz);
}

// `SolveVelocityConstraints`: motor, then the limit block or the point constraint.
fn joint_lanes_solve_velocity(
    j: ptr<function, JointLanes>,
    d: JointDef,
    va: ptr<function, Vel>,
    vb: ptr<function, Vel>,
) {
    let ma = d.m_a;
    let mb = d.m_b;
    let ia = d.i_a;
    let ib = d.i_b;
    // Motor (§C.7 step 1): angular only, accumulated impulse clamped to ±dt·maxTorque.
    // (`impulse_0` is the Rust's first `impulse`, re-bound below.)
    let cdot = (*vb).w - (*va).w - d.motor_speed;
    let impulse_0 = -(*j).motor_mass * cdot;
    let old = (*j).motor;
    let max = d.max_motor_impulse;
    (*j).motor = b2_clamp((*j).motor + impulse_0, -max, max);
    let impulse = (*j).motor - old;
    (*va).w -= ia * impulse;
    (*vb).w += ib * impulse;

    let rax = (*j).rax;
    let ray = (*j).ray;
    let rbx = (*j).rbx;
    let rby = (*j).rby;
    // Cdot1 = vB + ω_B × rB − vA − ω_A × rA.
    let c1x = (*vb).vx + (-(*vb).w * rby) - (*va).vx - (-(*va).w * ray);
    let c1y = (*vb).vy + (*vb).w * rbx - (*va).vy - (*va).w * rax;
    let c2 = (*vb).w - (*va).w;

    // Limit active: the 3×3 block (`Solve33`), with the 2×2 re-solve when the accumulated
    // z would change sign.
    let k11 = (*j).k11;
    let k12 = (*j).k12;
    let k13 = (*j).k13;
    let k22 = (*j).k22;
    let k23 = (*j).k23;
    let k33 = (*j).k33;
    // cross(ey, ez) with ex = (k11,k12,k13), ey = (k12,k22,k23), ez = (k13,k23,k33).
    let cx = k22 * k33 - k23 * k23;
    let cy = k23 * k13 - k12 * k33;
    let cz = k12 * k23 - k22 * k13;
    let det = inv_det(k11 * cx + k12 * cy + k13 * cz);
    let bx = c1x;
    let by = c1y;
    let bz = c2;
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
    let imp_x = -x33;
    let imp_y = -y33;
    let imp_z = -z33;
    let new_z = (*j).iz + imp_z;
    let reduce = ((*j).at_lower && (new_z < 0.0)) || ((*j).at_upper && (new_z > 0.0));
    let r = solve22(k11, k12, k22, -c1x + (*j).iz * k13, -c1y + (*j).iz * k23);
    let rx = r.x;
    let ry = r.y;
    let lim_x = select(imp_x, rx, reduce);
    let lim_y = select(imp_y, ry, reduce);
    let lim_z = select(imp_z, -(*j).iz, reduce);
    let lim_iz = select((*j).iz + imp_z, 0.0, reduce);

    // Limit inactive: the plain 2×2 point constraint.
    let p2 = solve22(k11, k12, k22, -c1x, -c1y);
    let px2 = p2.x;
    let py2 = p2.y;

    // (`active_`: `active` is a reserved word in WGSL.)
    let active_ = (*j).at_lower || (*j).at_upper;
    let px = select(px2, lim_x, active_);
    let py = select(py2, lim_y, active_);
    let pz = select(0.0, lim_z, active_);
    (*j).ix += px;
    (*j).iy += py;
    (*j).iz = select((*j).iz, lim_iz, active_);

    (*va).vx -= ma * px;
    (*va).vy -= ma * py;
    let wa_lim = (*va).w - ia * ((rax * py - ray * px) + pz);
    let wa_pt = (*va).w - ia * (rax * py - ray * px);
    (*va).w = select(wa_pt, wa_lim, active_);
    (*vb).vx += mb * px;
    (*vb).vy += mb * py;
    let wb_lim = (*vb).w + ib * ((rbx * py - rby * px) + pz);
    let wb_pt = (*vb).w + ib * (rbx * py - rby * px);
    (*vb).w = select(wb_pt, wb_lim, active_);
}

// `SolvePositionConstraints`: the angular limit correction, then the point constraint at full
// strength (no Baumgarte, no clamp). Returns whether the lane's errors (measured before the
// correction) are within the slops.
fn joint_lanes_solve_position(
    j: JointLanes,
    d: JointDef,
    pa: ptr<function, Pos>,
    pb: ptr<function, Pos>,
) -> bool {
    let ma = d.m_a;
    let mb = d.m_b;
    let ia = d.i_a;
    let ib = d.i_b;
    let angle = (*pb).a - (*pa).a - d.reference_angle;
    let c_low = angle - d.lower;
    let c_up = angle - d.upper;
    let ang_err = select(select(0.0, c_up, j.at_upper), -c_low, j.at_lower);
    let corr_low = b2_clamp(c_low + ANGULAR_SLOP, -MAX_ANGULAR_CORRECTION, 0.0);
    let corr_up = b2_clamp(c_up - ANGULAR_SLOP, 0.0, MAX_ANGULAR_CORRECTION);
    let motor_mass = j.motor_mass;
    let limit_impulse = select(
        select(0.0, -motor_mass * corr_up, j.at_upper),
        -motor_mass * corr_low,
        j.at_lower,
    );
    // (`active_`: `active` is a reserved word in WGSL.)
    let active_ = j.at_lower || j.at_upper;
    (*pa).a = select((*pa).a, (*pa).a - ia * limit_impulse, active_);
    (*pb).a = select((*pb).a, (*pb).a + ib * limit_impulse, active_);

    let sca = sin_cos_f32((*pa).a);
    let sa = sca.x;
    let ca = sca.y;
    let scb = sin_cos_f32((*pb).a);
    let sb = scb.x;
    let cb = scb.y;
    let rax = ca * d.anchor_a.x - sa * d.anchor_a.y;
    let ray = sa * d.anchor_a.x + ca * d.anchor_a.y;
    let rbx = cb * d.anchor_b.x - sb * d.anchor_b.y;
    let rby = sb * d.anchor_b.x + cb * d.anchor_b.y;
    let cx = (*pb).cx + rbx - (*pa).cx - rax;
    let cy = (*pb).cy + rby - (*pa).cy - ray;
    let pos_err = sqrt(cx * cx + cy * cy);
    let k11 = (ma + mb) + ia * ray * ray + ib * rby * rby;
    let k12 = -ia * rax * ray - ib * rbx * rby;
    let k22 = (ma + mb) + ia * rax * rax + ib * rbx * rbx;
    let sxy = solve22(k11, k12, k22, cx, cy);
    let jx = -sxy.x;
    let jy = -sxy.y;
    (*pa).cx -= ma * jx;
    (*pa).cy -= ma * jy;
    (*pa).a -= ia * (rax * jy - ray * jx);
    (*pb).cx += mb * jx;
    (*pb).cy += mb * jy;
    (*pb).a += ib * (rbx * jy - rby * jx);
    return (pos_err <= LINEAR_SLOP) && (ang_err <= ANGULAR_SLOP);
}
