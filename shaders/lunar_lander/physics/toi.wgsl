// Twin of src/envs/lunar_lander/physics/toi.rs: continuous collision, `b2World::SolveTOI` of
// Box2D 2.3 for this scene (envs.md §C.10), on the invocation's private world `w`.
//
// After the discrete step, the earliest time of impact of any (body, edge) contact is found, the
// body is moved back to it, and it is sub-stepped over the rest of the step with only its ground
// contacts (no joints, no warm start: Box2D's `b2Island::SolveTOI`). This is what stops a leg that
// would otherwise sink ~0.2 m into the ground in one 0.02 s step at impact.
//
// Box2D finds the time of impact with GJK and separating-axis root finding (`b2TimeOfImpact`);
// here the exact core-shape distance of the swept polygon to the edge is bracketed and bisected
// to the same target (core distance 0.005 ± 0.00125), so the time agrees within Box2D's own
// tolerance.
//
// The constants toi.rs defines (`TARGET`, `TOLERANCE`, `SAMPLES`, `TOI_POSITION_ITERATIONS`,
// `MAX_TOI_CONTACTS`) are generated as TOI_TARGET, TOI_TOLERANCE, TOI_SAMPLES,
// TOI_POSITION_ITERATIONS and MAX_TOI_CONTACTS.
// Rust's `f32::min` / `f32::max` are written as `select(a, b, b < a)` / `select(a, b, b > a)`,
// the same value for non-NaN inputs (see world.wgsl).

// naga 30's SPIR-V backend panics ("Expression … is not cached") on a pointer to an array element
// passed as a function argument, so such arguments go through whole local variables (copy in,
// call, copy back: the same values).

// `b2Sweep`: pose at `alpha0` (c0, a0) and at the end of the step (c, a).
struct Sweep {
    c0: vec2<f32>,
    a0: f32,
    c: vec2<f32>,
    a: f32,
    alpha0: f32,
}

fn sweep_transform(s: Sweep, b: u32, beta: f32) -> Transform {
    let c = vec2<f32>(
        (1.0 - beta) * s.c0.x + beta * s.c.x,
        (1.0 - beta) * s.c0.y + beta * s.c.y,
    );
    let a = (1.0 - beta) * s.a0 + beta * s.a;
    return transform_from_center(c, a, MASS_LOCAL_CENTER[b]);
}

// `b2Sweep::Advance(alpha)`.
fn sweep_advance(s: ptr<function, Sweep>, alpha: f32) {
    let beta = (alpha - (*s).alpha0) / (1.0 - (*s).alpha0);
    (*s).c0 = vec2<f32>(
        (*s).c0.x + beta * ((*s).c.x - (*s).c0.x),
        (*s).c0.y + beta * ((*s).c.y - (*s).c0.y),
    );
    (*s).a0 = (*s).a0 + beta * ((*s).a - (*s).a0);
    (*s).alpha0 = alpha;
}

fn point_segment_distance(p: vec2<f32>, a: vec2<f32>, b: vec2<f32>) -> f32 {
    let ab = b - a;
    let len2 = b2_dot(ab, ab);
    var t = 0.0;
    if (len2 > 0.0) {
        // Rust's `f32::clamp(0.0, 1.0)`: `if x < min { min }`, then `if x > max { max }`.
        t = b2_dot(p - a, ab) / len2;
        t = select(t, 0.0, t < 0.0);
        t = select(t, 1.0, t > 1.0);
    }
    let q = vec2<f32>(a.x + t * ab.x, a.y + t * ab.y);
    let d = p - q;
    return sqrt(b2_dot(d, d));
}

// Distance between the core (skin-less) polygon of body `b` at `xf` and the edge (0 if they
// overlap).
fn core_distance(b: u32, xf: Transform, v1: vec2<f32>, v2: vec2<f32>) -> f32 {
    let n_verts = polygon_count(b);
    var verts: array<vec2<f32>, 6>;
    for (var i = 0u; i < n_verts; i += 1u) {
        verts[i] = transform_apply(xf, polygon_vertex(b, i));
    }
    // Separating axis test: polygon normals, then the edge normal (both sides).
    var separated = false;
    for (var i = 0u; i < n_verts; i += 1u) {
        let n = rot_apply(xf.q, polygon_normal(b, i));
        let s1 = b2_dot(n, v1 - verts[i]);
        let s2 = b2_dot(n, v2 - verts[i]);
        // f32::min.
        let s = select(s1, s2, s2 < s1);
        if (s > 0.0) {
            separated = true;
        }
    }
    let e = v2 - v1;
    let n = vec2<f32>(e.y, -e.x);
    // (f32::MAX, f32::MIN).
    var lo = F32_MAX;
    var hi = -F32_MAX;
    for (var i = 0u; i < n_verts; i += 1u) {
        let s = b2_dot(n, verts[i] - v1);
        // f32::min / f32::max.
        lo = select(lo, s, s < lo);
        hi = select(hi, s, s > hi);
    }
    if (lo > 0.0 || hi < 0.0) {
        separated = true;
    }
    if (!separated) {
        return 0.0;
    }
    var d = F32_MAX;
    for (var i = 0u; i < n_verts; i += 1u) {
        // f32::min.
        let d1 = point_segment_distance(verts[i], v1, v2);
        d = select(d, d1, d1 < d);
        let a = verts[i];
        let bb = verts[(i + 1u) % n_verts];
        let d2 = point_segment_distance(v1, a, bb);
        d = select(d, d2, d2 < d);
        let d3 = point_segment_distance(v2, a, bb);
        d = select(d, d3, d3 < d);
    }
    return d;
}

// `Option<f32>` of `time_of_impact`: `hit` false is None, otherwise Some(t).
struct ToiResult {
    hit: bool,
    t: f32,
}

// The distance closure `dist(beta)` of `time_of_impact`.
fn toi_dist(b: u32, sweep: Sweep, v1: vec2<f32>, v2: vec2<f32>, beta: f32) -> f32 {
    return core_distance(b, sweep_transform(sweep, b, beta), v1, v2);
}

// The sweep fraction β ∈ [0, 1] at which body `b` first comes within the target distance of the
// edge, or None (separated all along, or already overlapping: Box2D gives up then).
fn time_of_impact(b: u32, sweep: Sweep, v1: vec2<f32>, v2: vec2<f32>) -> ToiResult {
    let d0 = toi_dist(b, sweep, v1, v2, 0.0);
    if (d0 <= 0.0) {
        return ToiResult(false, 0.0);
    }
    if (d0 < TOI_TARGET + TOI_TOLERANCE) {
        return ToiResult(true, 0.0);
    }
    // No point of the body moves further than |Δc| + |Δa|·r_max during the sweep, so a body that
    // starts further away than that cannot reach the target (cheap exit for most contacts).
    let dc = sweep.c - sweep.c0;
    let motion = sqrt(b2_dot(dc, dc)) + abs(sweep.a - sweep.a0) * MAX_RADIUS[b];
    if (d0 - motion > TOI_TARGET + TOI_TOLERANCE) {
        return ToiResult(false, 0.0);
    }
    // Box2D stops advancing once the separation at the end of the sweep is within the tolerance
    // band (touching at t = 1, which is no event), so an impact needs a pose strictly inside
    // `TARGET − TOLERANCE` (or overlapping, which also catches tunnelling through the edge).
    var lo = 0.0;
    for (var k = 1u; k <= TOI_SAMPLES; k += 1u) {
        let hi = f32(k) / f32(TOI_SAMPLES);
        if (toi_dist(b, sweep, v1, v2, hi) >= TOI_TARGET - TOI_TOLERANCE) {
            lo = hi;
            continue;
        }
        // Bisect for distance = target within the tolerance.
        var a = lo;
        var c = hi;
        for (var i = 0u; i < 40u; i += 1u) {
            let m = 0.5 * (a + c);
            let d = toi_dist(b, sweep, v1, v2, m);
            if (abs(d - TOI_TARGET) < TOI_TOLERANCE) {
                return ToiResult(true, m);
            }
            if (d > TOI_TARGET) {
                a = m;
            } else {
                c = m;
            }
        }
        return ToiResult(true, a);
    }
    return ToiResult(false, 0.0);
}

// Run Box2D's TOI loop on the world `w` after its discrete step.
fn solve_toi(velocity_iterations: u32) {
    var sweeps: array<Sweep, NUM_BODIES>;
    for (var b = 0u; b < NUM_BODIES; b += 1u) {
        let body = w.bodies[b];
        sweeps[b] = Sweep(body.c0, body.a0, body.c, body.a, 0.0);
    }
    var count: array<array<u32, NUM_EDGES>, NUM_BODIES>;
    // `cached: [[Option<f32>; NUM_EDGES]; NUM_BODIES]` as a flag and a value.
    var cached_some: array<array<bool, NUM_EDGES>, NUM_BODIES>;
    var cached: array<array<f32, NUM_EDGES>, NUM_BODIES>;
    var disabled: array<array<bool, NUM_EDGES>, NUM_BODIES>;
    loop {
        var min_alpha = 1.0;
        // `min_contact: Option<(usize, usize)>`.
        var found = false;
        var b = 0u;
        var e = 0u;
        for (var bi = 0u; bi < NUM_BODIES; bi += 1u) {
            for (var ei = 0u; ei < NUM_EDGES; ei += 1u) {
                if (w.contacts[bi][ei].exists == 0u || disabled[bi][ei]
                    || count[bi][ei] > MAX_SUB_STEPS) {
                    continue;
                }
                var alpha: f32;
                if (cached_some[bi][ei]) {
                    alpha = cached[bi][ei];
                } else {
                    let v1 = w.terrain.edges[ei][0];
                    let v2 = w.terrain.edges[ei][1];
                    let s = sweeps[bi];
                    let toi = time_of_impact(bi, s, v1, v2);
                    if (toi.hit) {
                        // f32::min.
                        let a = s.alpha0 + (1.0 - s.alpha0) * toi.t;
                        alpha = select(a, 1.0, 1.0 < a);
                    } else {
                        alpha = 1.0;
                    }
                    cached_some[bi][ei] = true;
                    cached[bi][ei] = alpha;
                }
                if (alpha < min_alpha) {
                    min_alpha = alpha;
                    found = true;
                    b = bi;
                    e = ei;
                }
            }
        }
        if (!found) {
            break;
        }
        if (1.0 - 10.0 * F32_EPSILON < min_alpha) {
            break;
        }
        // Advance the body to the time of impact and rebuild the contact there.
        let backup_sweep = sweeps[b];
        let backup_body = w.bodies[b];
        var sw = sweeps[b];
        sweep_advance(&sw, min_alpha);
        sweeps[b] = sw;
        sweeps[b].c = sweeps[b].c0;
        sweeps[b].a = sweeps[b].a0;
        w.bodies[b].c = sweeps[b].c0;
        w.bodies[b].a = sweeps[b].a0;
        let xf = model_transform(b, w.bodies[b]);
        let touching = world_update_contact(b, e, xf);
        cached_some[b][e] = false;
        count[b][e] += 1u;
        if (!touching) {
            disabled[b][e] = true;
            sweeps[b] = backup_sweep;
            w.bodies[b] = backup_body;
            continue;
        }
        // The island: this contact, then the body's other touching ground contacts (newest first).
        var island: array<u32, MAX_TOI_CONTACTS>;
        for (var i = 0u; i < MAX_TOI_CONTACTS; i += 1u) {
            island[i] = e;
        }
        var n = 1u;
        var others_stamp: array<u32, NUM_EDGES>;
        var others_edge: array<u32, NUM_EDGES>;
        var k = 0u;
        for (var e2 = 0u; e2 < NUM_EDGES; e2 += 1u) {
            if (e2 != e && w.contacts[b][e2].exists != 0u && !disabled[b][e2]) {
                others_stamp[k] = w.contacts[b][e2].stamp;
                others_edge[k] = e2;
                k += 1u;
            }
        }
        // `sort_unstable_by_key(Reverse(stamp))`: an insertion sort, largest stamp first; one
        // body's stamps are unique, so the order is the same.
        for (var i = 1u; i < k; i += 1u) {
            let ks = others_stamp[i];
            let ke = others_edge[i];
            var j = i;
            loop {
                if (j == 0u) {
                    break;
                }
                if (!(others_stamp[j - 1u] < ks)) {
                    break;
                }
                others_stamp[j] = others_stamp[j - 1u];
                others_edge[j] = others_edge[j - 1u];
                j -= 1u;
            }
            others_stamp[j] = ks;
            others_edge[j] = ke;
        }
        for (var i = 0u; i < k; i += 1u) {
            let e2 = others_edge[i];
            // `update_contact` runs for every other contact (the left operand of `&&`).
            let t = world_update_contact(b, e2, xf);
            if (t && n < MAX_TOI_CONTACTS) {
                island[n] = e2;
                n += 1u;
            }
        }
        var sb = sweeps[b];
        sub_step(b, island, n, &sb, min_alpha, velocity_iterations);
        sweeps[b] = sb;
        // Re-synchronise the body's proxy (swept from the TOI pose) and look for new pairs.
        w.bodies[b].c0 = sweeps[b].c0;
        w.bodies[b].a0 = sweeps[b].a0;
        world_synchronize_fixtures(b);
        for (var ei = 0u; ei < NUM_EDGES; ei += 1u) {
            cached_some[b][ei] = false;
        }
        world_find_new_contacts();
    }
}

// `b2Island::SolveTOI` for body `b` and its ground contacts `edges` (the first `n_edges`):
// position correction with the TOI Baumgarte factor, the "leap of faith" to the corrected pose, a
// cold velocity solve and the integration over the rest of the step.
fn sub_step(
    b: u32,
    edges: array<u32, MAX_TOI_CONTACTS>,
    n_edges: u32,
    sweep: ptr<function, Sweep>,
    alpha: f32,
    velocity_iterations: u32,
) {
    let local_center = MASS_LOCAL_CENTER[b];
    let inv_mass = MASS_INV_MASS[b];
    let inv_inertia = MASS_INV_INERTIA[b];
    var contacts: array<ContactLanes, MAX_TOI_CONTACTS>;
    for (var slot = 0u; slot < n_edges; slot += 1u) {
        let e = edges[slot];
        let man = w.contacts[b][e].manifold;
        var input: ContactInput;
        input.count = man.count;
        input.face_b = man.face_b != 0u;
        input.friction = sqrt(w.terrain.friction[e] * BODY_FRICTION[b]);
        input.local_normal = man.local_normal;
        input.local_point = man.local_point;
        input.local_points = array<vec2<f32>, 2>(man.points[0].local_point, man.points[1].local_point);
        // No warm starting in the TOI solve.
        input.normal_impulse = array<f32, 2>(0.0, 0.0);
        input.tangent_impulse = array<f32, 2>(0.0, 0.0);
        var cs = contacts[slot];
        contact_lanes_set_lane(&cs, input);
        contacts[slot] = cs;
    }
    let body = w.bodies[b];
    var pos = Pos((*sweep).c.x, (*sweep).c.y, (*sweep).a);
    var vel = Vel(body.v.x, body.v.y, body.w);
    for (var iter = 0u; iter < TOI_POSITION_ITERATIONS; iter += 1u) {
        var min_sep = 0.0;
        for (var i = 0u; i < n_edges; i += 1u) {
            let s = contact_lanes_solve_position(
                contacts[i],
                local_center,
                inv_mass,
                inv_inertia,
                TOI_BAUMGARTE,
                &pos,
            );
            // f32::min (a scalar here, not `V::min`).
            min_sep = select(min_sep, s, s < min_sep);
        }
        if (min_sep >= -1.5 * LINEAR_SLOP) {
            break;
        }
    }
    // Leap of faith to the new safe state.
    (*sweep).c0 = vec2<f32>(pos.cx, pos.cy);
    (*sweep).a0 = pos.a;
    for (var i = 0u; i < n_edges; i += 1u) {
        var ci = contacts[i];
        contact_lanes_init_and_warm_start(
            &ci,
            pos,
            local_center,
            inv_mass,
            inv_inertia,
            &vel,
            0.0,
        );
        contacts[i] = ci;
    }
    for (var iter = 0u; iter < velocity_iterations; iter += 1u) {
        for (var i = 0u; i < n_edges; i += 1u) {
            var ci = contacts[i];
            contact_lanes_solve_velocity(&ci, inv_mass, inv_inertia, &vel);
            contacts[i] = ci;
        }
    }
    let h = (1.0 - alpha) * DT;
    // (The Rust's local `w` is `omega`: `w` is the world here.)
    var vx = vel.vx;
    var vy = vel.vy;
    var omega = vel.w;
    let tx = h * vx;
    let ty = h * vy;
    let t2 = tx * tx + ty * ty;
    if (t2 > MAX_TRANSLATION * MAX_TRANSLATION) {
        let ratio = MAX_TRANSLATION / sqrt(t2);
        vx = vx * ratio;
        vy = vy * ratio;
    }
    let r = h * omega;
    if (r * r > MAX_ROTATION * MAX_ROTATION) {
        omega = omega * (MAX_ROTATION / abs(r));
    }
    let c = vec2<f32>(pos.cx + h * vx, pos.cy + h * vy);
    let a = pos.a + h * omega;
    (*sweep).c = c;
    (*sweep).a = a;
    w.bodies[b].c = c;
    w.bodies[b].a = a;
    w.bodies[b].v = vec2<f32>(vx, vy);
    w.bodies[b].w = omega;
}
