// Twin of src/envs/lunar_lander/physics/toi.rs: continuous collision, `b2World::SolveTOI` of
// Box2D 2.3 for this scene (envs.md §C.10), on the invocation's private world `w`.
//
// After the discrete step, the earliest time of impact of any (body, edge) contact is found, the
// body is moved back to it, and it is sub-stepped over the rest of the step with only its ground
// contacts (no joints, no warm start: Box2D's `b2Island::SolveTOI`). This is what stops a leg that
// would otherwise sink ~0.2 m into the ground in one 0.02 s step at impact.
//
// The time of impact is Box2D's own `b2TimeOfImpact`: GJK distances (distance.wgsl) and
// separating-axis root finding.
//
// The constants toi.rs defines (`TARGET`, `TOLERANCE`, `TOI_ITERATIONS`, `ROOT_ITERATIONS`,
// `TOI_POSITION_ITERATIONS`, `MAX_TOI_CONTACTS`) are generated as TOI_TARGET, TOI_TOLERANCE,
// TOI_ITERATIONS, ROOT_ITERATIONS, TOI_POSITION_ITERATIONS and MAX_TOI_CONTACTS.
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

// `b2Sweep::GetTransform(beta)` of a body whose centre of mass is at `local_center`
// (`Sweep::transform_at`).
fn sweep_transform_at(s: Sweep, local_center: vec2<f32>, beta: f32) -> Transform {
    let c = vec2<f32>(
        (1.0 - beta) * s.c0.x + beta * s.c.x,
        (1.0 - beta) * s.c0.y + beta * s.c.y,
    );
    let a = (1.0 - beta) * s.a0 + beta * s.a;
    return transform_from_center(c, a, local_center);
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

// `b2Sweep::Normalize`: the angles shifted by a whole number of turns so that a0 ∈ [0, 2π) (Box2D
// does this on its copies of the sweeps, because large angles make the root finder fail).
fn sweep_normalize(s: ptr<function, Sweep>) {
    let two_pi = 2.0 * PI_F32;
    let d = two_pi * floor((*s).a0 / two_pi);
    (*s).a0 = (*s).a0 - d;
    (*s).a = (*s).a - d;
}

// Which features the separating axis comes from (`SeparationKind`, `b2SeparationFunction::Type`):
// one vertex on each shape, a face of the edge (proxy A), a face of the body (proxy B).
const SEPARATION_POINTS: u32 = 0u;
const SEPARATION_FACE_A: u32 = 1u;
const SEPARATION_FACE_B: u32 = 2u;

// `b2SeparationFunction`: the separation of the ground edge (A, at the identity) and body B along
// an axis fixed by the closest features at `t1`, as a function of the sweep time.
struct SeparationFunction {
    proxy_a: Proxy,
    proxy_b: Proxy,
    sweep_b: Sweep,
    local_center: vec2<f32>,
    kind: u32,
    local_point: vec2<f32>,
    axis: vec2<f32>,
}

// `b2SeparationFunction::Initialize` from the simplex GJK left in `cache` at `t1`
// (`SeparationFunction::new`).
fn separation_function_new(
    cache: SimplexCache,
    proxy_a: Proxy,
    proxy_b: Proxy,
    sweep_b: Sweep,
    local_center: vec2<f32>,
    t1: f32,
) -> SeparationFunction {
    let xf_b = sweep_transform_at(sweep_b, local_center, t1);
    var f = SeparationFunction(
        proxy_a,
        proxy_b,
        sweep_b,
        local_center,
        SEPARATION_POINTS,
        vec2<f32>(0.0, 0.0),
        vec2<f32>(0.0, 0.0),
    );
    if (cache.count == 1u) {
        let point_a = proxy_vertex(proxy_a, cache.index_a[0]);
        let point_b = transform_apply(xf_b, proxy_vertex(proxy_b, cache.index_b[0]));
        f.axis = b2_normalize(point_b - point_a);
    } else if (cache.index_a[0] == cache.index_a[1]) {
        // Two points on B and one on A.
        f.kind = SEPARATION_FACE_B;
        let b1 = proxy_vertex(proxy_b, cache.index_b[0]);
        let b2 = proxy_vertex(proxy_b, cache.index_b[1]);
        let e = b2 - b1;
        f.axis = b2_normalize(vec2<f32>(e.y, -e.x));
        let normal = rot_apply(xf_b.q, f.axis);
        f.local_point = vec2<f32>(0.5 * (b1.x + b2.x), 0.5 * (b1.y + b2.y));
        let point_b = transform_apply(xf_b, f.local_point);
        let point_a = proxy_vertex(proxy_a, cache.index_a[0]);
        if (b2_dot(point_a - point_b, normal) < 0.0) {
            f.axis = vec2<f32>(-f.axis.x, -f.axis.y);
        }
    } else {
        // Two points on A and one or two on B.
        f.kind = SEPARATION_FACE_A;
        let a1 = proxy_vertex(proxy_a, cache.index_a[0]);
        let a2 = proxy_vertex(proxy_a, cache.index_a[1]);
        let e = a2 - a1;
        f.axis = b2_normalize(vec2<f32>(e.y, -e.x));
        let normal = f.axis;
        f.local_point = vec2<f32>(0.5 * (a1.x + a2.x), 0.5 * (a1.y + a2.y));
        let point_a = f.local_point;
        let point_b = transform_apply(xf_b, proxy_vertex(proxy_b, cache.index_b[0]));
        if (b2_dot(point_b - point_a, normal) < 0.0) {
            f.axis = vec2<f32>(-f.axis.x, -f.axis.y);
        }
    }
    return f;
}

// `(separation, index_a, index_b)` of `find_min_separation`.
struct MinSeparation {
    s: f32,
    index_a: u32,
    index_b: u32,
}

// `FindMinSeparation`: the deepest points along the axis at `t` (their indices; the index on a
// face's own shape is unused) and their separation.
fn separation_find_min(f: SeparationFunction, t: f32) -> MinSeparation {
    let xf_b = sweep_transform_at(f.sweep_b, f.local_center, t);
    let axis = f.axis;
    if (f.kind == SEPARATION_POINTS) {
        let index_a = proxy_support(f.proxy_a, axis);
        let index_b = proxy_support(f.proxy_b, rot_apply_t(xf_b.q, vec2<f32>(-axis.x, -axis.y)));
        let point_a = proxy_vertex(f.proxy_a, index_a);
        let point_b = transform_apply(xf_b, proxy_vertex(f.proxy_b, index_b));
        return MinSeparation(b2_dot(point_b - point_a, axis), index_a, index_b);
    }
    if (f.kind == SEPARATION_FACE_A) {
        let normal = axis;
        let point_a = f.local_point;
        let index_b =
            proxy_support(f.proxy_b, rot_apply_t(xf_b.q, vec2<f32>(-normal.x, -normal.y)));
        let point_b = transform_apply(xf_b, proxy_vertex(f.proxy_b, index_b));
        return MinSeparation(b2_dot(point_b - point_a, normal), 0u, index_b);
    }
    let normal = rot_apply(xf_b.q, axis);
    let point_b = transform_apply(xf_b, f.local_point);
    let index_a = proxy_support(f.proxy_a, vec2<f32>(-normal.x, -normal.y));
    let point_a = proxy_vertex(f.proxy_a, index_a);
    return MinSeparation(b2_dot(point_a - point_b, normal), index_a, 0u);
}

// `Evaluate`: the separation of the given points along the axis at `t`.
fn separation_evaluate(f: SeparationFunction, index_a: u32, index_b: u32, t: f32) -> f32 {
    let xf_b = sweep_transform_at(f.sweep_b, f.local_center, t);
    let axis = f.axis;
    if (f.kind == SEPARATION_POINTS) {
        let point_a = proxy_vertex(f.proxy_a, index_a);
        let point_b = transform_apply(xf_b, proxy_vertex(f.proxy_b, index_b));
        return b2_dot(point_b - point_a, axis);
    }
    if (f.kind == SEPARATION_FACE_A) {
        let point_b = transform_apply(xf_b, proxy_vertex(f.proxy_b, index_b));
        return b2_dot(point_b - f.local_point, axis);
    }
    let normal = rot_apply(xf_b.q, axis);
    let point_b = transform_apply(xf_b, f.local_point);
    let point_a = proxy_vertex(f.proxy_a, index_a);
    return b2_dot(point_a - point_b, normal);
}

// `Option<f32>` of `time_of_impact`: `hit` false is None, otherwise Some(t).
struct ToiResult {
    hit: bool,
    t: f32,
}

// `b2TimeOfImpact` for body `b` against the edge `v1`–`v2`: the sweep fraction β ∈ [0, 1] at which
// the core shapes come within `TARGET ± TOLERANCE`, or None where Box2D's state is not
// `e_touching` (separated all along, overlapping at the start, or the root finder failed).
//
// Conservative advancement: GJK gives the closest features at t1, the separating axis they define
// is followed to the time its deepest points reach the target (bisection alternating with the
// secant rule), t1 moves there, and the loop repeats until GJK's distance is within the band.
fn time_of_impact(b: u32, sweep: Sweep, v1: vec2<f32>, v2: vec2<f32>) -> ToiResult {
    let proxy_a = proxy_edge(v1, v2);
    let proxy_b = proxy_polygon(b);
    let local_center = MASS_LOCAL_CENTER[b];
    var sweep_b = sweep;
    sweep_normalize(&sweep_b);
    var cache: SimplexCache;
    var t1 = 0.0;
    for (var iter = 0u; iter < TOI_ITERATIONS; iter += 1u) {
        let d = distance(&cache, proxy_a, proxy_b, sweep_transform_at(sweep_b, local_center, t1));
        if (d <= 0.0) {
            // Overlapping: Box2D gives up on continuous collision.
            return ToiResult(false, 0.0);
        }
        if (d < TOI_TARGET + TOI_TOLERANCE) {
            return ToiResult(true, t1);
        }
        if (iter == 0u) {
            // No point of the body moves further than |Δc| + |Δa|·r_max during the sweep, so a
            // body that starts further away than that never comes within the band (a shortcut
            // with Box2D's answer, "separated", for most contacts).
            let dc = sweep_b.c - sweep_b.c0;
            let motion = sqrt(b2_dot(dc, dc)) + abs(sweep_b.a - sweep_b.a0) * MAX_RADIUS[b];
            if (d - motion > TOI_TARGET + TOI_TOLERANCE) {
                return ToiResult(false, 0.0);
            }
        }
        let fcn = separation_function_new(cache, proxy_a, proxy_b, sweep_b, local_center, t1);
        // Resolve the deepest point at t2, at most once per polygon vertex.
        var t2 = 1.0;
        for (var push_back = 0u; push_back < MAX_POLYGON_VERTICES; push_back += 1u) {
            let min_sep = separation_find_min(fcn, t2);
            var s2 = min_sep.s;
            let index_a = min_sep.index_a;
            let index_b = min_sep.index_b;
            if (s2 > TOI_TARGET + TOI_TOLERANCE) {
                // Separated at the end of the sweep.
                return ToiResult(false, 0.0);
            }
            if (s2 > TOI_TARGET - TOI_TOLERANCE) {
                // Advance the sweep to t2 and look for a new axis there.
                t1 = t2;
                break;
            }
            var s1 = separation_evaluate(fcn, index_a, index_b, t1);
            if (s1 < TOI_TARGET - TOI_TOLERANCE) {
                // Box2D's `e_failed`: the root finder ran out of iterations earlier.
                return ToiResult(false, 0.0);
            }
            if (s1 <= TOI_TARGET + TOI_TOLERANCE) {
                // Touching at t1.
                return ToiResult(true, t1);
            }
            // The root of s(t) = target on [t1, t2].
            var a1 = t1;
            var a2 = t2;
            for (var root_iter = 0u; root_iter < ROOT_ITERATIONS; root_iter += 1u) {
                var t: f32;
                if ((root_iter & 1u) == 1u) {
                    // Secant rule, for convergence.
                    t = a1 + (TOI_TARGET - s1) * (a2 - a1) / (s2 - s1);
                } else {
                    // Bisection, for progress.
                    t = 0.5 * (a1 + a2);
                }
                let s = separation_evaluate(fcn, index_a, index_b, t);
                if (abs(s - TOI_TARGET) < TOI_TOLERANCE) {
                    t2 = t;
                    break;
                }
                if (s > TOI_TARGET) {
                    a1 = t;
                    s1 = s;
                } else {
                    a2 = t;
                    s2 = s;
                }
            }
        }
    }
    // The root finder got stuck (`e_failed`).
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
