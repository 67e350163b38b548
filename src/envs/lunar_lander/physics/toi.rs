//! Continuous collision: `b2World::SolveTOI` of Box2D 2.3 for this scene (envs.md §C.10).
//!
//! After the discrete step, the earliest time of impact of any (body, edge) contact is found,
//! the body is moved back to it, and it is sub-stepped over the rest of the step with only its
//! ground contacts (no joints, no warm start: Box2D's `b2Island::SolveTOI`). This is what stops a
//! leg that would otherwise sink ~0.2 m into the ground in one 0.02 s step at impact.
//!
//! The time of impact is Box2D's own `b2TimeOfImpact`: GJK distances ([`super::distance`]) and
//! separating-axis root finding. Any time whose separation is within the target's tolerance band
//! would do, and where in the band the search stops decides the first contact impulse, so the
//! search itself is Box2D's, step for step (docs/envs.md §C.10).

use super::b2::{dot, normalize, sub, Transform, Vec2};
use super::contact_solver::{ContactInput, ContactLanes};
use super::distance::{distance, Proxy, SimplexCache, MAX_POLYGON_VERTICES};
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
/// `b2TimeOfImpact`'s iteration limits: separating axes (`k_maxIterations`) and root-finder
/// steps per axis.
pub const TOI_ITERATIONS: u32 = 20;
pub const ROOT_ITERATIONS: u32 = 50;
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
    /// `b2Sweep::GetTransform(beta)` of a body whose centre of mass is at `local_center`.
    fn transform_at(&self, local_center: Vec2, beta: f32) -> Transform {
        let c = [
            (1.0 - beta) * self.c0[0] + beta * self.c[0],
            (1.0 - beta) * self.c0[1] + beta * self.c[1],
        ];
        let a = (1.0 - beta) * self.a0 + beta * self.a;
        Transform::from_center(c, a, local_center)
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

    /// `b2Sweep::Normalize`: the angles shifted by a whole number of turns so that a0 ∈ [0, 2π)
    /// (Box2D does this on its copies of the sweeps, because large angles make the root finder
    /// fail).
    fn normalize(&mut self) {
        let two_pi = 2.0 * std::f32::consts::PI;
        let d = two_pi * (self.a0 / two_pi).floor();
        self.a0 -= d;
        self.a -= d;
    }
}

/// Which features the separating axis comes from (`b2SeparationFunction::Type`).
#[derive(Clone, Copy, Debug, PartialEq)]
enum SeparationKind {
    /// One vertex on each shape: the axis joins them.
    Points,
    /// A face of the edge (proxy A) against a vertex of the body.
    FaceA,
    /// A face of the body (proxy B) against a vertex of the edge.
    FaceB,
}

/// `b2SeparationFunction`: the separation of the ground edge (A, at the identity) and body B
/// along an axis fixed by the closest features at `t1`, as a function of the sweep time.
struct SeparationFunction<'a> {
    proxy_a: &'a Proxy,
    proxy_b: &'a Proxy,
    sweep_b: Sweep,
    local_center: Vec2,
    kind: SeparationKind,
    local_point: Vec2,
    axis: Vec2,
}

impl<'a> SeparationFunction<'a> {
    /// `b2SeparationFunction::Initialize` from the simplex GJK left in `cache` at `t1`.
    fn new(
        cache: &SimplexCache,
        proxy_a: &'a Proxy,
        proxy_b: &'a Proxy,
        sweep_b: Sweep,
        local_center: Vec2,
        t1: f32,
    ) -> Self {
        let xf_b = sweep_b.transform_at(local_center, t1);
        let mut f = SeparationFunction {
            proxy_a,
            proxy_b,
            sweep_b,
            local_center,
            kind: SeparationKind::Points,
            local_point: [0.0, 0.0],
            axis: [0.0, 0.0],
        };
        if cache.count == 1 {
            let point_a = proxy_a.vertex(cache.index_a[0]);
            let point_b = xf_b.apply(proxy_b.vertex(cache.index_b[0]));
            f.axis = normalize(sub(point_b, point_a));
        } else if cache.index_a[0] == cache.index_a[1] {
            // Two points on B and one on A.
            f.kind = SeparationKind::FaceB;
            let b1 = proxy_b.vertex(cache.index_b[0]);
            let b2 = proxy_b.vertex(cache.index_b[1]);
            let e = sub(b2, b1);
            f.axis = normalize([e[1], -e[0]]);
            let normal = xf_b.q.apply(f.axis);
            f.local_point = [0.5 * (b1[0] + b2[0]), 0.5 * (b1[1] + b2[1])];
            let point_b = xf_b.apply(f.local_point);
            let point_a = proxy_a.vertex(cache.index_a[0]);
            if dot(sub(point_a, point_b), normal) < 0.0 {
                f.axis = [-f.axis[0], -f.axis[1]];
            }
        } else {
            // Two points on A and one or two on B.
            f.kind = SeparationKind::FaceA;
            let a1 = proxy_a.vertex(cache.index_a[0]);
            let a2 = proxy_a.vertex(cache.index_a[1]);
            let e = sub(a2, a1);
            f.axis = normalize([e[1], -e[0]]);
            let normal = f.axis;
            f.local_point = [0.5 * (a1[0] + a2[0]), 0.5 * (a1[1] + a2[1])];
            let point_a = f.local_point;
            let point_b = xf_b.apply(proxy_b.vertex(cache.index_b[0]));
            if dot(sub(point_b, point_a), normal) < 0.0 {
                f.axis = [-f.axis[0], -f.axis[1]];
            }
        }
        f
    }

    /// `FindMinSeparation`: the deepest points along the axis at `t` (their indices; the index on
    /// a face's own shape is unused) and their separation.
    fn find_min_separation(&self, t: f32) -> (f32, usize, usize) {
        let xf_b = self.sweep_b.transform_at(self.local_center, t);
        let axis = self.axis;
        match self.kind {
            SeparationKind::Points => {
                let index_a = self.proxy_a.support(axis);
                let index_b = self.proxy_b.support(xf_b.q.apply_t([-axis[0], -axis[1]]));
                let point_a = self.proxy_a.vertex(index_a);
                let point_b = xf_b.apply(self.proxy_b.vertex(index_b));
                (dot(sub(point_b, point_a), axis), index_a, index_b)
            }
            SeparationKind::FaceA => {
                let normal = axis;
                let point_a = self.local_point;
                let index_b = self
                    .proxy_b
                    .support(xf_b.q.apply_t([-normal[0], -normal[1]]));
                let point_b = xf_b.apply(self.proxy_b.vertex(index_b));
                (dot(sub(point_b, point_a), normal), 0, index_b)
            }
            SeparationKind::FaceB => {
                let normal = xf_b.q.apply(axis);
                let point_b = xf_b.apply(self.local_point);
                let index_a = self.proxy_a.support([-normal[0], -normal[1]]);
                let point_a = self.proxy_a.vertex(index_a);
                (dot(sub(point_a, point_b), normal), index_a, 0)
            }
        }
    }

    /// `Evaluate`: the separation of the given points along the axis at `t`.
    fn evaluate(&self, index_a: usize, index_b: usize, t: f32) -> f32 {
        let xf_b = self.sweep_b.transform_at(self.local_center, t);
        let axis = self.axis;
        match self.kind {
            SeparationKind::Points => {
                let point_a = self.proxy_a.vertex(index_a);
                let point_b = xf_b.apply(self.proxy_b.vertex(index_b));
                dot(sub(point_b, point_a), axis)
            }
            SeparationKind::FaceA => {
                let point_b = xf_b.apply(self.proxy_b.vertex(index_b));
                dot(sub(point_b, self.local_point), axis)
            }
            SeparationKind::FaceB => {
                let normal = xf_b.q.apply(axis);
                let point_b = xf_b.apply(self.local_point);
                let point_a = self.proxy_a.vertex(index_a);
                dot(sub(point_a, point_b), normal)
            }
        }
    }
}

/// `b2TimeOfImpact` for body `b` against the edge `v1`–`v2`: the sweep fraction β ∈ [0, 1] at
/// which the core shapes come within `TARGET ± TOLERANCE`, or None where Box2D's state is not
/// `e_touching` (separated all along, overlapping at the start, or the root finder failed).
///
/// Conservative advancement: GJK gives the closest features at t1, the separating axis they
/// define is followed to the time its deepest points reach the target (bisection alternating with
/// the secant rule), t1 moves there, and the loop repeats until GJK's distance is within the band.
fn time_of_impact(model: &Model, b: usize, sweep: &Sweep, v1: Vec2, v2: Vec2) -> Option<f32> {
    let proxy_a = Proxy::edge(v1, v2);
    let proxy_b = if b == HULL {
        Proxy::polygon(&model.shapes.hull.vertices)
    } else {
        Proxy::polygon(&model.shapes.leg.vertices)
    };
    let local_center = model.shapes.mass[b].local_center;
    let mut sweep_b = *sweep;
    sweep_b.normalize();
    let mut cache = SimplexCache::default();
    let mut t1 = 0.0f32;
    for iter in 0..TOI_ITERATIONS {
        let d = distance(
            &mut cache,
            &proxy_a,
            &proxy_b,
            sweep_b.transform_at(local_center, t1),
        );
        if d <= 0.0 {
            // Overlapping: Box2D gives up on continuous collision.
            return None;
        }
        if d < TARGET + TOLERANCE {
            return Some(t1);
        }
        if iter == 0 {
            // No point of the body moves further than |Δc| + |Δa|·r_max during the sweep, so a
            // body that starts further away than that never comes within the band (a shortcut
            // with Box2D's answer, "separated", for most contacts).
            let dc = sub(sweep_b.c, sweep_b.c0);
            let motion =
                dot(dc, dc).sqrt() + (sweep_b.a - sweep_b.a0).abs() * model.shapes.max_radius[b];
            if d - motion > TARGET + TOLERANCE {
                return None;
            }
        }
        let fcn = SeparationFunction::new(&cache, &proxy_a, &proxy_b, sweep_b, local_center, t1);
        // Resolve the deepest point at t2, at most once per polygon vertex.
        let mut t2 = 1.0f32;
        for _ in 0..MAX_POLYGON_VERTICES {
            let (mut s2, index_a, index_b) = fcn.find_min_separation(t2);
            if s2 > TARGET + TOLERANCE {
                // Separated at the end of the sweep.
                return None;
            }
            if s2 > TARGET - TOLERANCE {
                // Advance the sweep to t2 and look for a new axis there.
                t1 = t2;
                break;
            }
            let mut s1 = fcn.evaluate(index_a, index_b, t1);
            if s1 < TARGET - TOLERANCE {
                // Box2D's `e_failed`: the root finder ran out of iterations earlier.
                return None;
            }
            if s1 <= TARGET + TOLERANCE {
                // Touching at t1.
                return Some(t1);
            }
            // The root of s(t) = target on [t1, t2].
            let (mut a1, mut a2) = (t1, t2);
            for root_iter in 0..ROOT_ITERATIONS {
                let t = if root_iter & 1 == 1 {
                    // Secant rule, for convergence.
                    a1 + (TARGET - s1) * (a2 - a1) / (s2 - s1)
                } else {
                    // Bisection, for progress.
                    0.5 * (a1 + a2)
                };
                let s = fcn.evaluate(index_a, index_b, t);
                if (s - TARGET).abs() < TOLERANCE {
                    t2 = t;
                    break;
                }
                if s > TARGET {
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
