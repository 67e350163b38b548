//! Continuous collision: `b2World::SolveTOI` of Box2D 2.3 for this scene (envs.md §C.10).
//!
//! After the discrete step, the earliest time of impact of any (body, edge) contact is found,
//! the body is moved back to it, and it is sub-stepped over the rest of the step with only its
//! ground contacts (no joints, no warm start: Box2D's `b2Island::SolveTOI`). This is what stops a
//! leg that would otherwise sink ~0.2 m into the ground in one 0.02 s step at impact.
//!
//! Box2D finds the time of impact with GJK and separating-axis root finding
//! (`b2TimeOfImpact`); here the exact core-shape distance of the swept polygon to the edge is
//! bracketed and bisected to the same target (core distance 0.005 ± 0.00125), so the time
//! agrees within Box2D's own tolerance.

use super::b2::{dot, sub, Transform, Vec2};
use super::contact_solver::{ContactInput, ContactLanes};
use super::joint::{Pos, Vel};
use super::lanes::V;
use super::shapes::{
    LINEAR_SLOP, MAX_ROTATION, MAX_SUB_STEPS, MAX_TRANSLATION, POLYGON_RADIUS, TOI_BAUMGARTE,
};
use super::world::{Model, World, DT, HULL, NUM_BODIES, NUM_EDGES};

/// `b2TimeOfImpact`'s target core distance and tolerance.
pub const TARGET: f32 = if LINEAR_SLOP > 2.0 * POLYGON_RADIUS - 3.0 * LINEAR_SLOP {
    LINEAR_SLOP
} else {
    2.0 * POLYGON_RADIUS - 3.0 * LINEAR_SLOP
};
pub const TOLERANCE: f32 = 0.25 * LINEAR_SLOP;
/// Brackets searched along the sweep before bisecting.
pub const SAMPLES: u32 = 32;
/// Position iterations of the TOI sub-step (Box2D: 20).
pub const TOI_POSITION_ITERATIONS: u32 = 20;
/// Touching contacts of one body in a TOI island.
pub const MAX_TOI_CONTACTS: usize = 3;

/// `b2Sweep`: pose at `alpha0` (c0, a0) and at the end of the step (c, a).
#[derive(Clone, Copy, Debug)]
struct Sweep {
    c0: Vec2,
    a0: f32,
    c: Vec2,
    a: f32,
    alpha0: f32,
}

impl Sweep {
    fn transform(&self, model: &Model, b: usize, beta: f32) -> Transform {
        let c = [
            (1.0 - beta) * self.c0[0] + beta * self.c[0],
            (1.0 - beta) * self.c0[1] + beta * self.c[1],
        ];
        let a = (1.0 - beta) * self.a0 + beta * self.a;
        Transform::from_center(c, a, model.shapes.mass[b].local_center)
    }

    /// `b2Sweep::Advance(alpha)`.
    fn advance(&mut self, alpha: f32) {
        let beta = (alpha - self.alpha0) / (1.0 - self.alpha0);
        self.c0 = [
            self.c0[0] + beta * (self.c[0] - self.c0[0]),
            self.c0[1] + beta * (self.c[1] - self.c0[1]),
        ];
        self.a0 += beta * (self.a - self.a0);
        self.alpha0 = alpha;
    }
}

fn point_segment_distance(p: Vec2, a: Vec2, b: Vec2) -> f32 {
    let ab = sub(b, a);
    let len2 = dot(ab, ab);
    let t = if len2 > 0.0 {
        (dot(sub(p, a), ab) / len2).clamp(0.0, 1.0)
    } else {
        0.0
    };
    let q = [a[0] + t * ab[0], a[1] + t * ab[1]];
    let d = sub(p, q);
    dot(d, d).sqrt()
}

/// Distance between the core (skin-less) polygon of body `b` at `xf` and the edge (0 if they
/// overlap).
fn core_distance(model: &Model, b: usize, xf: Transform, v1: Vec2, v2: Vec2) -> f32 {
    fn go<const N: usize>(
        poly: &super::shapes::Polygon<N>,
        xf: Transform,
        v1: Vec2,
        v2: Vec2,
    ) -> f32 {
        let verts: [Vec2; N] = std::array::from_fn(|i| xf.apply(poly.vertices[i]));
        // Separating axis test: polygon normals, then the edge normal (both sides).
        let mut separated = false;
        for i in 0..N {
            let n = xf.q.apply(poly.normals[i]);
            let s = dot(n, sub(v1, verts[i])).min(dot(n, sub(v2, verts[i])));
            if s > 0.0 {
                separated = true;
            }
        }
        let e = sub(v2, v1);
        let n = [e[1], -e[0]];
        let (mut lo, mut hi) = (f32::MAX, f32::MIN);
        for v in &verts {
            let s = dot(n, sub(*v, v1));
            lo = lo.min(s);
            hi = hi.max(s);
        }
        if lo > 0.0 || hi < 0.0 {
            separated = true;
        }
        if !separated {
            return 0.0;
        }
        let mut d = f32::MAX;
        for i in 0..N {
            d = d.min(point_segment_distance(verts[i], v1, v2));
            let (a, b) = (verts[i], verts[(i + 1) % N]);
            d = d.min(point_segment_distance(v1, a, b));
            d = d.min(point_segment_distance(v2, a, b));
        }
        d
    }
    if b == HULL {
        go(&model.shapes.hull, xf, v1, v2)
    } else {
        go(&model.shapes.leg, xf, v1, v2)
    }
}

/// The sweep fraction β ∈ [0, 1] at which body `b` first comes within the target distance of the
/// edge, or None (separated all along, or already overlapping: Box2D gives up then).
fn time_of_impact(model: &Model, b: usize, sweep: &Sweep, v1: Vec2, v2: Vec2) -> Option<f32> {
    let dist = |beta: f32| core_distance(model, b, sweep.transform(model, b, beta), v1, v2);
    let d0 = dist(0.0);
    if d0 <= 0.0 {
        return None;
    }
    if d0 < TARGET + TOLERANCE {
        return Some(0.0);
    }
    // No point of the body moves further than |Δc| + |Δa|·r_max during the sweep, so a body that
    // starts further away than that cannot reach the target (cheap exit for most contacts).
    let dc = sub(sweep.c, sweep.c0);
    let motion = dot(dc, dc).sqrt() + (sweep.a - sweep.a0).abs() * model.shapes.max_radius[b];
    if d0 - motion > TARGET + TOLERANCE {
        return None;
    }
    // Box2D stops advancing once the separation at the end of the sweep is within the tolerance
    // band (touching at t = 1, which is no event), so an impact needs a pose strictly inside
    // `TARGET − TOLERANCE` (or overlapping, which also catches tunnelling through the edge).
    let mut lo = 0.0f32;
    for k in 1..=SAMPLES {
        let hi = k as f32 / SAMPLES as f32;
        if dist(hi) >= TARGET - TOLERANCE {
            lo = hi;
            continue;
        }
        // Bisect for distance = target within the tolerance.
        let (mut a, mut c) = (lo, hi);
        for _ in 0..40 {
            let m = 0.5 * (a + c);
            let d = dist(m);
            if (d - TARGET).abs() < TOLERANCE {
                return Some(m);
            }
            if d > TARGET {
                a = m;
            } else {
                c = m;
            }
        }
        return Some(a);
    }
    None
}

/// Run Box2D's TOI loop on `world` after its discrete step.
pub fn solve_toi(world: &mut World, model: &Model, velocity_iterations: u32) {
    let mut sweeps: [Sweep; NUM_BODIES] = std::array::from_fn(|b| {
        let body = &world.bodies[b];
        Sweep {
            c0: body.c0,
            a0: body.a0,
            c: body.c,
            a: body.a,
            alpha0: 0.0,
        }
    });
    let mut count = [[0u32; NUM_EDGES]; NUM_BODIES];
    let mut cached: [[Option<f32>; NUM_EDGES]; NUM_BODIES] = [[None; NUM_EDGES]; NUM_BODIES];
    let mut disabled = [[false; NUM_EDGES]; NUM_BODIES];
    loop {
        let mut min_alpha = 1.0f32;
        let mut min_contact = None;
        for b in 0..NUM_BODIES {
            for e in 0..NUM_EDGES {
                if !world.contacts[b][e].exists || disabled[b][e] || count[b][e] > MAX_SUB_STEPS {
                    continue;
                }
                let alpha = match cached[b][e] {
                    Some(a) => a,
                    None => {
                        let [v1, v2] = world.terrain.edges[e];
                        let s = &sweeps[b];
                        let a = match time_of_impact(model, b, s, v1, v2) {
                            Some(beta) => (s.alpha0 + (1.0 - s.alpha0) * beta).min(1.0),
                            None => 1.0,
                        };
                        cached[b][e] = Some(a);
                        a
                    }
                };
                if alpha < min_alpha {
                    min_alpha = alpha;
                    min_contact = Some((b, e));
                }
            }
        }
        let Some((b, e)) = min_contact else { break };
        if 1.0 - 10.0 * f32::EPSILON < min_alpha {
            break;
        }
        // Advance the body to the time of impact and rebuild the contact there.
        let backup = (sweeps[b], world.bodies[b]);
        sweeps[b].advance(min_alpha);
        sweeps[b].c = sweeps[b].c0;
        sweeps[b].a = sweeps[b].a0;
        world.bodies[b].c = sweeps[b].c0;
        world.bodies[b].a = sweeps[b].a0;
        let xf = model.transform(b, &world.bodies[b]);
        let touching = world.update_contact(model, b, e, xf);
        cached[b][e] = None;
        count[b][e] += 1;
        if !touching {
            disabled[b][e] = true;
            sweeps[b] = backup.0;
            world.bodies[b] = backup.1;
            continue;
        }
        // The island: this contact, then the body's other touching ground contacts (newest first).
        let mut island = [e; MAX_TOI_CONTACTS];
        let mut n = 1;
        let mut others = [(0u32, 0usize); NUM_EDGES];
        let mut k = 0;
        for e2 in 0..NUM_EDGES {
            if e2 != e && world.contacts[b][e2].exists && !disabled[b][e2] {
                others[k] = (world.contacts[b][e2].stamp, e2);
                k += 1;
            }
        }
        let others = &mut others[..k];
        others.sort_unstable_by_key(|x| std::cmp::Reverse(x.0));
        for &(_, e2) in others.iter() {
            if world.update_contact(model, b, e2, xf) && n < MAX_TOI_CONTACTS {
                island[n] = e2;
                n += 1;
            }
        }
        sub_step(
            world,
            model,
            b,
            &island[..n],
            &mut sweeps[b],
            min_alpha,
            velocity_iterations,
        );
        // Re-synchronise the body's proxy (swept from the TOI pose) and look for new pairs.
        let body = &mut world.bodies[b];
        body.c0 = sweeps[b].c0;
        body.a0 = sweeps[b].a0;
        world.synchronize_fixtures(model, b);
        for c in cached[b].iter_mut() {
            *c = None;
        }
        world.find_new_contacts();
    }
}

/// `b2Island::SolveTOI` for body `b` and its ground contacts `edges`: position correction with the
/// TOI Baumgarte factor, the "leap of faith" to the corrected pose, a cold velocity solve and the
/// integration over the rest of the step.
fn sub_step(
    world: &mut World,
    model: &Model,
    b: usize,
    edges: &[usize],
    sweep: &mut Sweep,
    alpha: f32,
    velocity_iterations: u32,
) {
    let m = model.shapes.mass[b];
    let mut contacts = [ContactLanes::<1>::default(); MAX_TOI_CONTACTS];
    for (slot, &e) in contacts.iter_mut().zip(edges.iter()) {
        let man = &world.contacts[b][e].manifold;
        slot.set_lane(
            0,
            &ContactInput {
                count: man.count,
                face_b: man.face_b,
                friction: (world.terrain.friction[e] * model.body_friction[b]).sqrt(),
                local_normal: man.local_normal,
                local_point: man.local_point,
                local_points: [man.points[0].local_point, man.points[1].local_point],
                // No warm starting in the TOI solve.
                normal_impulse: [0.0; 2],
                tangent_impulse: [0.0; 2],
            },
        );
    }
    let contacts = &mut contacts[..edges.len()];
    let body = world.bodies[b];
    let mut pos = Pos {
        cx: V([sweep.c[0]]),
        cy: V([sweep.c[1]]),
        a: V([sweep.a]),
    };
    let mut vel = Vel {
        vx: V([body.v[0]]),
        vy: V([body.v[1]]),
        w: V([body.w]),
    };
    for _ in 0..TOI_POSITION_ITERATIONS {
        let mut min_sep = 0.0f32;
        for c in contacts.iter() {
            let s = c.solve_position(
                m.local_center,
                m.inv_mass,
                m.inv_inertia,
                TOI_BAUMGARTE,
                &mut pos,
            );
            min_sep = min_sep.min(s.0[0]);
        }
        if min_sep >= -1.5 * LINEAR_SLOP {
            break;
        }
    }
    // Leap of faith to the new safe state.
    sweep.c0 = [pos.cx.0[0], pos.cy.0[0]];
    sweep.a0 = pos.a.0[0];
    for c in contacts.iter_mut() {
        c.init_and_warm_start(
            &pos,
            m.local_center,
            m.inv_mass,
            m.inv_inertia,
            &mut vel,
            V([0.0]),
        );
    }
    for _ in 0..velocity_iterations {
        for c in contacts.iter_mut() {
            c.solve_velocity(m.inv_mass, m.inv_inertia, &mut vel);
        }
    }
    let h = (1.0 - alpha) * DT;
    let (mut vx, mut vy, mut w) = (vel.vx.0[0], vel.vy.0[0], vel.w.0[0]);
    let (tx, ty) = (h * vx, h * vy);
    let t2 = tx * tx + ty * ty;
    if t2 > MAX_TRANSLATION * MAX_TRANSLATION {
        let ratio = MAX_TRANSLATION / t2.sqrt();
        vx *= ratio;
        vy *= ratio;
    }
    let r = h * w;
    if r * r > MAX_ROTATION * MAX_ROTATION {
        w *= MAX_ROTATION / r.abs();
    }
    let c = [pos.cx.0[0] + h * vx, pos.cy.0[0] + h * vy];
    let a = pos.a.0[0] + h * w;
    sweep.c = c;
    sweep.a = a;
    let body = &mut world.bodies[b];
    body.c = c;
    body.a = a;
    body.v = [vx, vy];
    body.w = w;
}
