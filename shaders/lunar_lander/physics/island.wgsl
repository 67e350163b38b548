// Twin of src/envs/lunar_lander/physics/island.rs: the island solve of `b2Island::Solve` (envs.md
// §C.3 b–g): contact and joint initialisation with warm starting, the velocity iterations,
// position integration with Box2D's translation/rotation clamps, and the position iterations with
// the early exit. The Rust runs `L` worlds in lock step; here one invocation solves one world (the
// private `w`), so every lane value is a scalar and the padding-lane logic disappears.
//
// Order is Box2D's island order for this scene (§C.3): bodies legs[1], hull, legs[0]; joints
// legs[1]'s then legs[0]'s; contacts grouped by body in that order, newest first.
// (SLOTS_PER_BODY, NUM_SLOTS, CONTACT_BODY_ORDER, JOINT_ORDER and NO_EDGE are generated from the
// Rust constants.)

// naga 30's SPIR-V backend panics ("Expression … is not cached") on a pointer to an array element
// passed as a function argument, so such arguments go through whole local variables (copy in,
// call, copy back: the same values).

// Solver iteration counts (Gymnasium: 6·30 velocity, 2·30 position).
struct Iterations {
    velocity: u32,
    position: u32,
}

// One world in the solver's form (the Rust's structure of arrays with one lane).
struct IslandLanes {
    pos: array<Pos, NUM_BODIES>,
    vel: array<Vel, NUM_BODIES>,
    dt_ratio: f32,
    joints: array<JointLanes, 2>,
    contacts: array<ContactLanes, NUM_SLOTS>,
    edge_of: array<u32, NUM_SLOTS>,
    slot_used: array<bool, NUM_SLOTS>,
}

fn island_lanes_gather() -> IslandLanes {
    var g: IslandLanes;
    for (var s = 0u; s < NUM_SLOTS; s += 1u) {
        g.edge_of[s] = NO_EDGE;
        g.slot_used[s] = false;
    }
    for (var b = 0u; b < NUM_BODIES; b += 1u) {
        let body = w.bodies[b];
        g.pos[b].cx = body.c.x;
        g.pos[b].cy = body.c.y;
        g.pos[b].a = body.a;
        g.vel[b].vx = body.v.x;
        g.vel[b].vy = body.v.y;
        g.vel[b].w = body.w;
    }
    g.dt_ratio = world_dt_ratio();
    for (var j = 0u; j < 2u; j += 1u) {
        let js = w.joints[j];
        g.joints[j].ix = js.impulse[0];
        g.joints[j].iy = js.impulse[1];
        g.joints[j].iz = js.impulse[2];
        g.joints[j].motor = js.motor_impulse;
        g.joints[j].at_lower = js.at_lower != 0u;
        g.joints[j].at_upper = js.at_upper != 0u;
    }
    for (var k = 0u; k < NUM_BODIES; k += 1u) {
        let b = CONTACT_BODY_ORDER[k];
        // Touching contacts of body b, newest first (its contact list order).
        var touching_stamp: array<u32, NUM_EDGES>;
        var touching_edge: array<u32, NUM_EDGES>;
        var n = 0u;
        for (var e = 0u; e < NUM_EDGES; e += 1u) {
            let s = w.contacts[b][e];
            if (s.exists != 0u && s.touching != 0u) {
                touching_stamp[n] = s.stamp;
                touching_edge[n] = e;
                n += 1u;
            }
        }
        // `sort_unstable_by_key(Reverse(stamp))`: an insertion sort, largest stamp first; the
        // stamps of one body's contacts are unique, so the order is the same.
        for (var i = 1u; i < n; i += 1u) {
            let ks = touching_stamp[i];
            let ke = touching_edge[i];
            var j = i;
            loop {
                if (j == 0u) {
                    break;
                }
                if (!(touching_stamp[j - 1u] < ks)) {
                    break;
                }
                touching_stamp[j] = touching_stamp[j - 1u];
                touching_edge[j] = touching_edge[j - 1u];
                j -= 1u;
            }
            touching_stamp[j] = ks;
            touching_edge[j] = ke;
        }
        // `.take(SLOTS_PER_BODY)`.
        for (var i = 0u; i < n && i < SLOTS_PER_BODY; i += 1u) {
            let e = touching_edge[i];
            let slot = k * SLOTS_PER_BODY + i;
            let m = w.contacts[b][e].manifold;
            let friction = sqrt(w.terrain.friction[e] * BODY_FRICTION[b]);
            var input: ContactInput;
            input.count = m.count;
            input.face_b = m.face_b != 0u;
            input.friction = friction;
            input.local_normal = m.local_normal;
            input.local_point = m.local_point;
            input.local_points = array<vec2<f32>, 2>(m.points[0].local_point, m.points[1].local_point);
            input.normal_impulse = array<f32, 2>(m.points[0].normal_impulse, m.points[1].normal_impulse);
            input.tangent_impulse = array<f32, 2>(m.points[0].tangent_impulse, m.points[1].tangent_impulse);
            var c = g.contacts[slot];
            contact_lanes_set_lane(&c, input);
            g.contacts[slot] = c;
            g.slot_used[slot] = true;
            // (One lane: `l < worlds.len()` always holds.)
            g.edge_of[slot] = e;
        }
    }
    return g;
}

fn island_lanes_scatter(g: ptr<function, IslandLanes>, solved: bool) -> bool {
    for (var b = 0u; b < NUM_BODIES; b += 1u) {
        w.bodies[b].c = vec2<f32>((*g).pos[b].cx, (*g).pos[b].cy);
        w.bodies[b].a = (*g).pos[b].a;
        w.bodies[b].v = vec2<f32>((*g).vel[b].vx, (*g).vel[b].vy);
        w.bodies[b].w = (*g).vel[b].w;
    }
    for (var j = 0u; j < 2u; j += 1u) {
        let jl = (*g).joints[j];
        w.joints[j].impulse = array<f32, 3>(jl.ix, jl.iy, jl.iz);
        w.joints[j].motor_impulse = jl.motor;
        w.joints[j].at_lower = select(0u, 1u, jl.at_lower);
        w.joints[j].at_upper = select(0u, 1u, jl.at_upper);
    }
    for (var k = 0u; k < NUM_BODIES; k += 1u) {
        let b = CONTACT_BODY_ORDER[k];
        for (var i = 0u; i < SLOTS_PER_BODY; i += 1u) {
            let slot = k * SLOTS_PER_BODY + i;
            let e = (*g).edge_of[slot];
            if (e == NO_EDGE) {
                continue;
            }
            let li = contact_lanes_lane_impulses((*g).contacts[slot]);
            let m = &w.contacts[b][e].manifold;
            let used = select(1u, 2u, li.two);
            // `used.min(m.count)` (integers).
            let np = select((*m).count, used, used < (*m).count);
            for (var p = 0u; p < np; p += 1u) {
                (*m).points[p].normal_impulse = li.ni[p];
                (*m).points[p].tangent_impulse = li.ti[p];
            }
        }
    }
    return solved;
}

fn island_lanes_solve(g: ptr<function, IslandLanes>, it: Iterations) -> bool {
    // Contacts: initialise + warm start (§C.3 b), then joints (§C.3 c).
    for (var k = 0u; k < NUM_BODIES; k += 1u) {
        let b = CONTACT_BODY_ORDER[k];
        for (var i = 0u; i < SLOTS_PER_BODY; i += 1u) {
            let s = k * SLOTS_PER_BODY + i;
            if ((*g).slot_used[s]) {
                var c = (*g).contacts[s];
                var vb = (*g).vel[b];
                contact_lanes_init_and_warm_start(
                    &c,
                    (*g).pos[b],
                    MASS_LOCAL_CENTER[b],
                    MASS_INV_MASS[b],
                    MASS_INV_INERTIA[b],
                    &vb,
                    (*g).dt_ratio,
                );
                (*g).contacts[s] = c;
                (*g).vel[b] = vb;
            }
        }
    }
    for (var jj = 0u; jj < 2u; jj += 1u) {
        let j = JOINT_ORDER[jj];
        var va = (*g).vel[HULL];
        var vb = (*g).vel[j + 1u];
        let aa = (*g).pos[HULL].a;
        let ab = (*g).pos[j + 1u].a;
        var jl = (*g).joints[j];
        joint_lanes_init(&jl, JOINT_DEFS[j], aa, ab, &va, &vb, (*g).dt_ratio);
        (*g).joints[j] = jl;
        (*g).vel[HULL] = va;
        (*g).vel[j + 1u] = vb;
    }
    // Velocity iterations (§C.3 d): joints, then contacts.
    var active_slot: array<u32, NUM_SLOTS>;
    var active_body: array<u32, NUM_SLOTS>;
    var n_active = 0u;
    for (var k = 0u; k < NUM_BODIES; k += 1u) {
        let b = CONTACT_BODY_ORDER[k];
        for (var i = 0u; i < SLOTS_PER_BODY; i += 1u) {
            let s = k * SLOTS_PER_BODY + i;
            if ((*g).slot_used[s]) {
                active_slot[n_active] = s;
                active_body[n_active] = b;
                n_active += 1u;
            }
        }
    }
    for (var iter = 0u; iter < it.velocity; iter += 1u) {
        for (var jj = 0u; jj < 2u; jj += 1u) {
            let j = JOINT_ORDER[jj];
            var va = (*g).vel[HULL];
            var vb = (*g).vel[j + 1u];
            var jl = (*g).joints[j];
            joint_lanes_solve_velocity(&jl, JOINT_DEFS[j], &va, &vb);
            (*g).joints[j] = jl;
            (*g).vel[HULL] = va;
            (*g).vel[j + 1u] = vb;
        }
        for (var q = 0u; q < n_active; q += 1u) {
            let s = active_slot[q];
            let b = active_body[q];
            var vb = (*g).vel[b];
            var c = (*g).contacts[s];
            contact_lanes_solve_velocity(&c, MASS_INV_MASS[b], MASS_INV_INERTIA[b], &vb);
            (*g).contacts[s] = c;
            (*g).vel[b] = vb;
        }
    }
    // Integrate positions (§C.3 f) with the per-step translation/rotation limits.
    let max_t2 = MAX_TRANSLATION * MAX_TRANSLATION;
    let max_r2 = MAX_ROTATION * MAX_ROTATION;
    for (var b = 0u; b < NUM_BODIES; b += 1u) {
        var v = (*g).vel[b];
        let tx = DT * v.vx;
        let ty = DT * v.vy;
        let t2 = tx * tx + ty * ty;
        let big = t2 > max_t2;
        let ratio = select(1.0, MAX_TRANSLATION / sqrt(select(1.0, t2, big)), big);
        v.vx = select(v.vx, v.vx * ratio, big);
        v.vy = select(v.vy, v.vy * ratio, big);
        let r = DT * v.w;
        let big_r = (r * r) > max_r2;
        let safe_r = select(1.0, abs(r), big_r);
        v.w = select(v.w, v.w * (MAX_ROTATION / safe_r), big_r);
        (*g).vel[b] = v;
        var p = (*g).pos[b];
        p.cx = p.cx + DT * v.vx;
        p.cy = p.cy + DT * v.vy;
        p.a = p.a + DT * v.w;
        (*g).pos[b] = p;
    }
    // Position iterations (§C.3 g, §C.6): contacts, then joints; stop once converged.
    // (One lane: `done` is false in every iteration that runs, so the positions of the iteration
    // that converges are kept and the loop stops right after it.)
    var done = false;
    for (var iter = 0u; iter < it.position; iter += 1u) {
        let before = (*g).pos;
        var min_sep = 0.0;
        for (var q = 0u; q < n_active; q += 1u) {
            let s = active_slot[q];
            let b = active_body[q];
            var pb = (*g).pos[b];
            let sep = contact_lanes_solve_position(
                (*g).contacts[s],
                MASS_LOCAL_CENTER[b],
                MASS_INV_MASS[b],
                MASS_INV_INERTIA[b],
                BAUMGARTE,
                &pb,
            );
            (*g).pos[b] = pb;
            // `V::min` is Box2D's `b2Min`.
            min_sep = b2_min(min_sep, sep);
        }
        var joints_ok = true;
        for (var jj = 0u; jj < 2u; jj += 1u) {
            let j = JOINT_ORDER[jj];
            var pa = (*g).pos[HULL];
            var pb = (*g).pos[j + 1u];
            let ok = joint_lanes_solve_position((*g).joints[j], JOINT_DEFS[j], &pa, &pb);
            (*g).pos[HULL] = pa;
            (*g).pos[j + 1u] = pb;
            joints_ok = joints_ok && ok;
        }
        let ok = (min_sep >= -3.0 * LINEAR_SLOP) && joints_ok;
        for (var b = 0u; b < NUM_BODIES; b += 1u) {
            let o = before[b];
            var p = (*g).pos[b];
            p.cx = select(p.cx, o.cx, done);
            p.cy = select(p.cy, o.cy, done);
            p.a = select(p.a, o.a, done);
            (*g).pos[b] = p;
        }
        done = done || ok;
        if (done) {
            break;
        }
    }
    return done;
}

// Solve the island of the world (after `collide` and `integrate_velocities`); returns its
// `positionSolved`. (`solve_group` of the Rust with one world.)
fn solve_island(it: Iterations) -> bool {
    var g = island_lanes_gather();
    let solved = island_lanes_solve(&g, it);
    return island_lanes_scatter(&g, solved);
}
