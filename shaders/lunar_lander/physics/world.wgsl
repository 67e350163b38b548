// Twin of src/envs/lunar_lander/physics/world.rs: one LunarLander world's fixed-size state and the
// scalar parts of Box2D 2.3's `b2World::Step` (envs.md §C.3): Collide (manifolds, warm-start
// matching, begin/end events), velocity integration, sleep bookkeeping, fixture synchronisation
// and new-pair finding. The host twin of these structs is `src/backend/wgpu/lunar_layout.rs`
// (same fields, same order; booleans as u32 0/1). The world being stepped is the invocation's
// private `w` (one instance per invocation).

// An axis-aligned box.
struct Aabb {
    lo: vec2<f32>,
    hi: vec2<f32>,
}

// A dynamic body: Box2D's sweep (centre of mass `c`, angle `a`, and their values at the start of
// the step) and COM velocity; `fat` is the broad-phase proxy's fat AABB. (The vec2 fields come
// first so the struct has no padding.)
struct Body {
    c: vec2<f32>,
    v: vec2<f32>,
    c0: vec2<f32>,
    a: f32,
    w: f32,
    a0: f32,
    sleep_time: f32,
    fat: Aabb,
}

// Warm-start state of a revolute joint.
struct JointState {
    impulse: array<f32, 3>,
    motor_impulse: f32,
    at_lower: u32,
    at_upper: u32,
}

// The contact object of one (body, edge) pair: exists while the fat AABBs overlap.
struct ContactSlot {
    exists: u32,
    touching: u32,
    // Creation order; Box2D walks its contact list newest first (§C.9).
    stamp: u32,
    pad: u32,
    manifold: Manifold,
}

// The moon: edge endpoints, frictions and fat AABBs (§B.4 steps 2–3).
struct Terrain {
    edges: array<array<vec2<f32>, 2>, NUM_EDGES>,
    fat: array<Aabb, NUM_EDGES>,
    friction: array<f32, NUM_EDGES>,
    pad: u32,
}

// One world's complete state.
struct World {
    bodies: array<Body, NUM_BODIES>,
    joints: array<JointState, 2>,
    contacts: array<array<ContactSlot, NUM_EDGES>, NUM_BODIES>,
    terrain: Terrain,
    // Force and torque accumulated on the hull for the next step.
    force: vec2<f32>,
    torque: f32,
    // `m_inv_dt0` (0 in a fresh world, so the first step does not warm start).
    inv_dt0: f32,
    awake: u32,
    // Box2D steps taken (orders contact creation).
    steps: u32,
    // Set by the contact listener when the hull begins touching (§B.10).
    game_over: u32,
    // The legs' toggled `ground_contact` flags (§B.11).
    ground_contact: array<u32, 2>,
    pad: u32,
}

// The world this invocation steps.
var<private> w: World;

// Rust's `f32::min` / `f32::max` are written below as `select` with the comparison
// (`f32::min(a, b)` → `select(a, b, b < a)`, `f32::max(a, b)` → `select(a, b, b > a)`): for
// non-NaN inputs this returns the same value (Rust leaves the sign of a ±0 tie unspecified; this is
// LLVM's x86 lowering, which keeps the first operand on a tie).

// `b2TestOverlap`.
fn aabb_overlaps(a: Aabb, o: Aabb) -> bool {
    return !(o.lo.x - a.hi.x > 0.0
        || o.lo.y - a.hi.y > 0.0
        || a.lo.x - o.hi.x > 0.0
        || a.lo.y - o.hi.y > 0.0);
}

// `b2AABB::Contains`.
fn aabb_contains(a: Aabb, o: Aabb) -> bool {
    return a.lo.x <= o.lo.x
        && a.lo.y <= o.lo.y
        && o.hi.x <= a.hi.x
        && o.hi.y <= a.hi.y;
}

fn aabb_union(a: Aabb, o: Aabb) -> Aabb {
    // f32::min / f32::max (non-NaN inputs).
    return Aabb(
        vec2<f32>(select(a.lo.x, o.lo.x, o.lo.x < a.lo.x), select(a.lo.y, o.lo.y, o.lo.y < a.lo.y)),
        vec2<f32>(select(a.hi.x, o.hi.x, o.hi.x > a.hi.x), select(a.hi.y, o.hi.y, o.hi.y > a.hi.y)),
    );
}

fn aabb_fattened(a: Aabb) -> Aabb {
    let r = AABB_EXTENSION;
    return Aabb(
        vec2<f32>(a.lo.x - r, a.lo.y - r),
        vec2<f32>(a.hi.x + r, a.hi.y + r),
    );
}

// The Rust `Model` (shapes, masses, joints, frictions) is the generated constants here:
// MASS_INV_MASS, MASS_INV_INERTIA, MASS_LOCAL_CENTER, MAX_RADIUS, BODY_FRICTION, JOINT_DEFS and
// the polygons of shapes.wgsl. `Model::new` is not translated.

// Origin transform of body `b` in state `body`.
fn model_transform(b: u32, body: Body) -> Transform {
    return transform_from_center(body.c, body.a, MASS_LOCAL_CENTER[b]);
}

// `b2PolygonShape::ComputeAABB` of body `b` at `xf` (skin included).
fn model_shape_aabb(b: u32, xf: Transform) -> Aabb {
    var lo = transform_apply(xf, polygon_vertex(b, 0u));
    var hi = lo;
    for (var i = 1u; i < polygon_count(b); i += 1u) {
        let p = transform_apply(xf, polygon_vertex(b, i));
        // f32::min / f32::max (non-NaN inputs).
        lo = vec2<f32>(select(lo.x, p.x, p.x < lo.x), select(lo.y, p.y, p.y < lo.y));
        hi = vec2<f32>(select(hi.x, p.x, p.x > hi.x), select(hi.y, p.y, p.y > hi.y));
    }
    let r = POLYGON_RADIUS;
    return Aabb(
        vec2<f32>(lo.x - r, lo.y - r),
        vec2<f32>(hi.x + r, hi.y + r),
    );
}

// (The Rust picks the hull or the leg polygon here; collide_edge_polygon takes the body index.)
fn model_collide(b: u32, v1: vec2<f32>, v2: vec2<f32>, xf: Transform) -> Manifold {
    return collide_edge_polygon(v1, v2, b, xf);
}

// `Terrain::from_heights` and `Terrain::helipad_y` are not translated (the host builds the
// terrain).

// `(Vec2, f32)` of `World::hull_origin`.
struct HullOrigin {
    p: vec2<f32>,
    angle: f32,
}

// §B.4 steps 3–7: moon, lander at (W/2, H) with `initial_force` accumulated, legs 0.6 m above
// where the joints want them, joints with pybox2d's reference angles.
// (The initial force arrives already rounded to f32. The positions are the Rust's f64 expressions
// with consts.rs's values W = VIEWPORT_W / SCALE = 600 / 30, H = 400 / 30, LEG_AWAY = 20,
// SCALE = 30, written as WGSL abstract-float (f64) constant expressions and rounded to f32 like
// the Rust `as f32`.)
fn world_new(terrain: Terrain, initial_force: vec2<f32>) {
    let init_x: f32 = (600.0 / 30.0) / 2.0;
    let init_y: f32 = 400.0 / 30.0;
    var bodies: array<Body, NUM_BODIES>;
    for (var b = 0u; b < NUM_BODIES; b += 1u) {
        var x: f32;
        var angle: f32;
        if (b == HULL) {
            x = init_x;
            angle = 0.0;
        } else if (b == 1u) {
            // i = −1.
            x = (600.0 / 30.0) / 2.0 - -1.0 * 20.0 / 30.0;
            angle = -1.0 * 0.05;
        } else {
            // i = +1.
            x = (600.0 / 30.0) / 2.0 - 1.0 * 20.0 / 30.0;
            angle = 1.0 * 0.05;
        }
        let xf = Transform(vec2<f32>(x, init_y), rot_new(angle));
        bodies[b].c = transform_apply(xf, MASS_LOCAL_CENTER[b]);
        bodies[b].a = angle;
        bodies[b].c0 = bodies[b].c;
        bodies[b].a0 = angle;
        bodies[b].fat = aabb_fattened(model_shape_aabb(b, xf));
    }
    w = World();
    w.bodies = bodies;
    w.terrain = terrain;
    w.force = initial_force;
    w.torque = 0.0;
    w.inv_dt0 = 0.0;
    w.awake = 1u;
    w.steps = 0u;
    w.game_over = 0u;
    w.ground_contact = array<u32, 2>(0u, 0u);
    // The first Step finds the pairs of the new fixtures before colliding.
    world_find_new_contacts();
}

// `ApplyLinearImpulse(J, P, wake = true)` on the hull: v += J/m, ω += (P − c) × J / I.
fn world_apply_hull_impulse(impulse: vec2<f32>, point: vec2<f32>) {
    let inv_mass = MASS_INV_MASS[HULL];
    let inv_inertia = MASS_INV_INERTIA[HULL];
    let b = &w.bodies[HULL];
    (*b).v = vec2<f32>(
        (*b).v.x + inv_mass * impulse.x,
        (*b).v.y + inv_mass * impulse.y,
    );
    let r = vec2<f32>(point.x - (*b).c.x, point.y - (*b).c.y);
    (*b).w = (*b).w + inv_inertia * (r.x * impulse.y - r.y * impulse.x);
}

// The hull's origin and angle (what `lander.position` / `lander.angle` report).
fn world_hull_origin() -> HullOrigin {
    let xf = model_transform(HULL, w.bodies[HULL]);
    return HullOrigin(xf.p, w.bodies[HULL].a);
}

// Contact events: `BeginContact` sets game_over (hull) or the leg's flag; `EndContact` clears the
// leg's flag. A toggle, not a count (§B.11).
fn world_event(b: u32, begin: bool) {
    if (b == HULL) {
        if (begin) {
            w.game_over = 1u;
        }
    } else {
        w.ground_contact[b - 1u] = select(0u, 1u, begin);
    }
}

// `b2ContactManager::Collide` (§C.3 step 2): per body, youngest contact first, destroy contacts
// whose fat AABBs stopped overlapping, rebuild the rest from the current transforms, carry
// warm-start impulses over by feature id, fire begin/end on touching changes.
fn world_collide() {
    for (var b = 0u; b < NUM_BODIES; b += 1u) {
        var order: array<u32, NUM_EDGES>;
        var n = 0u;
        for (var e = 0u; e < NUM_EDGES; e += 1u) {
            if (w.contacts[b][e].exists != 0u) {
                order[n] = e;
                n += 1u;
            }
        }
        // `sort_unstable_by` newest (largest stamp) first: an insertion sort; the stamps of one
        // body's contacts are unique, so the order is the same.
        for (var i = 1u; i < n; i += 1u) {
            let key = order[i];
            var j = i;
            loop {
                if (j == 0u) {
                    break;
                }
                if (!(w.contacts[b][order[j - 1u]].stamp < w.contacts[b][key].stamp)) {
                    break;
                }
                order[j] = order[j - 1u];
                j -= 1u;
            }
            order[j] = key;
        }
        let xf = model_transform(b, w.bodies[b]);
        for (var k = 0u; k < n; k += 1u) {
            let e = order[k];
            if (!aabb_overlaps(w.bodies[b].fat, w.terrain.fat[e])) {
                let touching = w.contacts[b][e].touching != 0u;
                w.contacts[b][e] = ContactSlot();
                if (touching) {
                    world_event(b, false);
                }
                continue;
            }
            world_update_contact(b, e, xf);
        }
    }
}

// `b2Contact::Update`: a new manifold at body transform `xf`, warm-start impulses carried over by
// feature id, begin/end events on touching changes. Returns whether it touches.
fn world_update_contact(b: u32, e: u32, xf: Transform) -> bool {
    let slot = w.contacts[b][e];
    let v1 = w.terrain.edges[e][0];
    let v2 = w.terrain.edges[e][1];
    var m = model_collide(b, v1, v2, xf);
    // (`.take(count)` of the two points.)
    for (var i = 0u; i < m.count && i < 2u; i += 1u) {
        // `find`: the first old point with the same feature id.
        for (var k = 0u; k < slot.manifold.count && k < 2u; k += 1u) {
            let old = slot.manifold.points[k];
            if (old.id == m.points[i].id) {
                m.points[i].normal_impulse = old.normal_impulse;
                m.points[i].tangent_impulse = old.tangent_impulse;
                break;
            }
        }
    }
    let touching = m.count > 0u;
    w.contacts[b][e].manifold = m;
    w.contacts[b][e].touching = select(0u, 1u, touching);
    if (touching != (slot.touching != 0u)) {
        // Waking the bodies only matters while asleep, which ends the episode.
        world_event(b, touching);
    }
    return touching;
}

// §C.3 a: v += h·(g + F/m), ω += h·T/I, and the sweep's start-of-step pose.
fn world_integrate_velocities() {
    for (var b = 0u; b < NUM_BODIES; b += 1u) {
        let inv_mass = MASS_INV_MASS[b];
        let inv_inertia = MASS_INV_INERTIA[b];
        var f = vec2<f32>(0.0, 0.0);
        var t = 0.0;
        if (b == HULL) {
            f = w.force;
            t = w.torque;
        }
        let body = &w.bodies[b];
        (*body).c0 = (*body).c;
        (*body).a0 = (*body).a;
        let ax = 0.0 + inv_mass * f.x;
        let ay = GRAVITY + inv_mass * f.y;
        (*body).v = vec2<f32>((*body).v.x + DT * ax, (*body).v.y + DT * ay);
        (*body).w = (*body).w + DT * inv_inertia * t;
    }
}

// `dtRatio` for this step's warm start.
fn world_dt_ratio() -> f32 {
    return w.inv_dt0 * DT;
}

// After the solve (§C.8, §C.3 steps 4 and 6): sleep, fixture sync + new pairs; the TOI and the
// clearing of forces follow in `world_finish_step_toi`.
fn world_finish_step(position_solved: bool) {
    let lin_tol = LINEAR_SLEEP_TOLERANCE * LINEAR_SLEEP_TOLERANCE;
    let ang_tol = ANGULAR_SLEEP_TOLERANCE * ANGULAR_SLEEP_TOLERANCE;
    var min_sleep = F32_MAX;
    for (var b = 0u; b < NUM_BODIES; b += 1u) {
        let body = &w.bodies[b];
        if ((*body).w * (*body).w > ang_tol
            || (*body).v.x * (*body).v.x + (*body).v.y * (*body).v.y > lin_tol) {
            (*body).sleep_time = 0.0;
            min_sleep = 0.0;
        } else {
            (*body).sleep_time = (*body).sleep_time + DT;
            // f32::min (non-NaN inputs).
            min_sleep = select(min_sleep, (*body).sleep_time, (*body).sleep_time < min_sleep);
        }
    }
    if (min_sleep >= TIME_TO_SLEEP && position_solved) {
        // SetAwake(false): velocities, forces and sleep times are zeroed.
        w.awake = 0u;
        for (var b = 0u; b < NUM_BODIES; b += 1u) {
            w.bodies[b].v = vec2<f32>(0.0, 0.0);
            w.bodies[b].w = 0.0;
            w.bodies[b].sleep_time = 0.0;
        }
    }
    for (var b = 0u; b < NUM_BODIES; b += 1u) {
        world_synchronize_fixtures(b);
    }
    // `wrapping_add(1)`: u32 addition wraps in WGSL.
    w.steps = w.steps + 1u;
    world_find_new_contacts();
}

// The rest of `finish_step`, in its own kernel pass (shaders/lunar_lander/kernel.wgsl): llvmpipe
// compiles the island solve and the TOI together in one shader thirty times slower than apart.
fn world_finish_step_toi(it_velocity: u32) {
    // Continuous collision of fast bodies against the moon (§C.10).
    if (w.awake != 0u) {
        solve_toi(it_velocity);
    }
    w.force = vec2<f32>(0.0, 0.0);
    w.torque = 0.0;
    w.inv_dt0 = 1.0 / DT;
}

// `b2Body::SynchronizeFixtures`: the AABB swept from (c0, a0) to (c, a); re-fatten (with the
// displacement ×2) when it leaves the fat box.
fn world_synchronize_fixtures(b: u32) {
    let body = w.bodies[b];
    let xf1 = transform_from_center(body.c0, body.a0, MASS_LOCAL_CENTER[b]);
    let xf2 = model_transform(b, body);
    let swept = aabb_union(model_shape_aabb(b, xf1), model_shape_aabb(b, xf2));
    if (!aabb_contains(body.fat, swept)) {
        var fat = aabb_fattened(swept);
        let d = vec2<f32>(
            AABB_MULTIPLIER * (xf2.p.x - xf1.p.x),
            AABB_MULTIPLIER * (xf2.p.y - xf1.p.y),
        );
        if (d.x < 0.0) {
            fat.lo.x = fat.lo.x + d.x;
        } else {
            fat.hi.x = fat.hi.x + d.x;
        }
        if (d.y < 0.0) {
            fat.lo.y = fat.lo.y + d.y;
        } else {
            fat.hi.y = fat.hi.y + d.y;
        }
        w.bodies[b].fat = fat;
    }
}

// `FindNewContacts`: a contact object for every newly overlapping (body, edge) pair. Pairs found
// together are created in (edge, body) proxy order, each prepended, so the stamp orders them
// newest first.
fn world_find_new_contacts() {
    for (var b = 0u; b < NUM_BODIES; b += 1u) {
        for (var e = 0u; e < NUM_EDGES; e += 1u) {
            if (w.contacts[b][e].exists == 0u && aabb_overlaps(w.bodies[b].fat, w.terrain.fat[e])) {
                w.contacts[b][e] = ContactSlot(
                    1u,
                    0u,
                    (w.steps << 6u) | (e << 2u) | b,
                    0u,
                    Manifold(),
                );
            }
        }
    }
}
