//! The island solve of `b2Island::Solve` (envs.md §C.3 b–g) for `L` worlds in lock step:
//! contact and joint initialisation with warm starting, the velocity iterations, position
//! integration with Box2D's translation/rotation clamps, and the position iterations with the
//! early exit (per lane: a lane that has converged keeps its positions while the others go on).
//!
//! Order is Box2D's island order for this scene (§C.3): bodies legs[1], hull, legs[0]; joints
//! legs[1]'s then legs[0]'s; contacts grouped by body in that order, newest first.

use super::contact_solver::{ContactInput, ContactLanes};
use super::joint::{JointLanes, Pos, Vel};
use super::lanes::{M, V};
use super::shapes::{BAUMGARTE, LINEAR_SLOP, MAX_ROTATION, MAX_TRANSLATION};
use super::world::{Model, World, DT, HULL, NUM_BODIES, NUM_EDGES};

/// Touching contacts solved per body; a body can straddle at most two terrain edges and the
/// bottom edge.
pub const SLOTS_PER_BODY: usize = 3;
pub const NUM_SLOTS: usize = NUM_BODIES * SLOTS_PER_BODY;
pub const CONTACT_BODY_ORDER: [usize; NUM_BODIES] = [2, HULL, 1];
pub const JOINT_ORDER: [usize; 2] = [1, 0];
pub const NO_EDGE: u8 = u8::MAX;

/// Solver iteration counts (Gymnasium: 6·30 velocity, 2·30 position).
#[derive(Clone, Copy, Debug, PartialEq, Eq)]
pub struct Iterations {
    pub velocity: u32,
    pub position: u32,
}

/// One group of `L` worlds in structure-of-arrays form for the solve.
struct IslandLanes<const L: usize> {
    pos: [Pos<L>; NUM_BODIES],
    vel: [Vel<L>; NUM_BODIES],
    dt_ratio: V<L>,
    joints: [JointLanes<L>; 2],
    contacts: [ContactLanes<L>; NUM_SLOTS],
    edge_of: [[u8; L]; NUM_SLOTS],
    slot_used: [bool; NUM_SLOTS],
}

impl<const L: usize> IslandLanes<L> {
    #[inline(always)]
    fn gather(model: &Model, worlds: &[World]) -> Self {
        let z = V::<L>::ZERO;
        let mut g = IslandLanes {
            pos: [Pos { cx: z, cy: z, a: z }; NUM_BODIES],
            vel: [Vel { vx: z, vy: z, w: z }; NUM_BODIES],
            dt_ratio: z,
            joints: [JointLanes::default(); 2],
            contacts: [ContactLanes::default(); NUM_SLOTS],
            edge_of: [[NO_EDGE; L]; NUM_SLOTS],
            slot_used: [false; NUM_SLOTS],
        };
        for l in 0..L {
            // Padding lanes repeat world 0 and are never written back.
            let w = &worlds[if l < worlds.len() { l } else { 0 }];
            for b in 0..NUM_BODIES {
                let body = &w.bodies[b];
                g.pos[b].cx.0[l] = body.c[0];
                g.pos[b].cy.0[l] = body.c[1];
                g.pos[b].a.0[l] = body.a;
                g.vel[b].vx.0[l] = body.v[0];
                g.vel[b].vy.0[l] = body.v[1];
                g.vel[b].w.0[l] = body.w;
            }
            g.dt_ratio.0[l] = w.dt_ratio();
            for (j, js) in w.joints.iter().enumerate() {
                let jl = &mut g.joints[j];
                jl.ix.0[l] = js.impulse[0];
                jl.iy.0[l] = js.impulse[1];
                jl.iz.0[l] = js.impulse[2];
                jl.motor.0[l] = js.motor_impulse;
                jl.at_lower.0[l] = js.at_lower;
                jl.at_upper.0[l] = js.at_upper;
            }
            for (k, &b) in CONTACT_BODY_ORDER.iter().enumerate() {
                // Touching contacts of body b, newest first (its contact list order).
                let mut touching = [(0u32, 0usize); NUM_EDGES];
                let mut n = 0;
                for e in 0..NUM_EDGES {
                    let s = &w.contacts[b][e];
                    if s.exists && s.touching {
                        touching[n] = (s.stamp, e);
                        n += 1;
                    }
                }
                let touching = &mut touching[..n];
                touching.sort_unstable_by_key(|x| std::cmp::Reverse(x.0));
                for (i, &(_, e)) in touching.iter().take(SLOTS_PER_BODY).enumerate() {
                    let slot = k * SLOTS_PER_BODY + i;
                    let m = &w.contacts[b][e].manifold;
                    let friction = (w.terrain.friction[e] * model.body_friction[b]).sqrt();
                    g.contacts[slot].set_lane(
                        l,
                        &ContactInput {
                            count: m.count,
                            face_b: m.face_b,
                            friction,
                            local_normal: m.local_normal,
                            local_point: m.local_point,
                            local_points: [m.points[0].local_point, m.points[1].local_point],
                            normal_impulse: [
                                m.points[0].normal_impulse,
                                m.points[1].normal_impulse,
                            ],
                            tangent_impulse: [
                                m.points[0].tangent_impulse,
                                m.points[1].tangent_impulse,
                            ],
                        },
                    );
                    g.slot_used[slot] = true;
                    if l < worlds.len() {
                        g.edge_of[slot][l] = e as u8;
                    }
                }
            }
        }
        g
    }

    #[inline(always)]
    fn scatter(&self, worlds: &mut [World], solved: M<L>) -> [bool; L] {
        let mut out = [false; L];
        for (l, w) in worlds.iter_mut().enumerate().take(L) {
            for b in 0..NUM_BODIES {
                let body = &mut w.bodies[b];
                body.c = [self.pos[b].cx.0[l], self.pos[b].cy.0[l]];
                body.a = self.pos[b].a.0[l];
                body.v = [self.vel[b].vx.0[l], self.vel[b].vy.0[l]];
                body.w = self.vel[b].w.0[l];
            }
            for (j, js) in w.joints.iter_mut().enumerate() {
                let jl = &self.joints[j];
                js.impulse = [jl.ix.0[l], jl.iy.0[l], jl.iz.0[l]];
                js.motor_impulse = jl.motor.0[l];
                js.at_lower = jl.at_lower.0[l];
                js.at_upper = jl.at_upper.0[l];
            }
            for (k, &b) in CONTACT_BODY_ORDER.iter().enumerate() {
                for i in 0..SLOTS_PER_BODY {
                    let slot = k * SLOTS_PER_BODY + i;
                    let e = self.edge_of[slot][l];
                    if e == NO_EDGE {
                        continue;
                    }
                    let (ni, ti, two) = self.contacts[slot].lane_impulses(l);
                    let m = &mut w.contacts[b][e as usize].manifold;
                    let used = if two { 2 } else { 1 };
                    for p in 0..used.min(m.count as usize) {
                        m.points[p].normal_impulse = ni[p];
                        m.points[p].tangent_impulse = ti[p];
                    }
                }
            }
            out[l] = solved.0[l];
        }
        out
    }

    #[inline(always)]
    fn solve(&mut self, model: &Model, it: Iterations) -> M<L> {
        let mass = |b: usize| model.shapes.mass[b];
        // Contacts: initialise + warm start (§C.3 b), then joints (§C.3 c).
        for (k, &b) in CONTACT_BODY_ORDER.iter().enumerate() {
            for i in 0..SLOTS_PER_BODY {
                let s = k * SLOTS_PER_BODY + i;
                if self.slot_used[s] {
                    let m = mass(b);
                    self.contacts[s].init_and_warm_start(
                        &self.pos[b],
                        m.local_center,
                        m.inv_mass,
                        m.inv_inertia,
                        &mut self.vel[b],
                        self.dt_ratio,
                    );
                }
            }
        }
        for &j in JOINT_ORDER.iter() {
            let (mut va, mut vb) = (self.vel[HULL], self.vel[j + 1]);
            let (aa, ab) = (self.pos[HULL].a, self.pos[j + 1].a);
            self.joints[j].init(&model.joints[j], aa, ab, &mut va, &mut vb, self.dt_ratio);
            self.vel[HULL] = va;
            self.vel[j + 1] = vb;
        }
        // Velocity iterations (§C.3 d): joints, then contacts.
        let mut active = [(0usize, 0usize); NUM_SLOTS];
        let mut n_active = 0;
        for (k, &b) in CONTACT_BODY_ORDER.iter().enumerate() {
            for i in 0..SLOTS_PER_BODY {
                let s = k * SLOTS_PER_BODY + i;
                if self.slot_used[s] {
                    active[n_active] = (s, b);
                    n_active += 1;
                }
            }
        }
        let active = &active[..n_active];
        for _ in 0..it.velocity {
            for &j in JOINT_ORDER.iter() {
                let (mut va, mut vb) = (self.vel[HULL], self.vel[j + 1]);
                self.joints[j].solve_velocity(&model.joints[j], &mut va, &mut vb);
                self.vel[HULL] = va;
                self.vel[j + 1] = vb;
            }
            for &(s, b) in active {
                let m = mass(b);
                self.contacts[s].solve_velocity(m.inv_mass, m.inv_inertia, &mut self.vel[b]);
            }
        }
        // Integrate positions (§C.3 f) with the per-step translation/rotation limits.
        let max_t2 = MAX_TRANSLATION * MAX_TRANSLATION;
        let max_r2 = MAX_ROTATION * MAX_ROTATION;
        for b in 0..NUM_BODIES {
            let v = &mut self.vel[b];
            let tx = DT * v.vx;
            let ty = DT * v.vy;
            let t2 = tx * tx + ty * ty;
            let big = t2.gt(V::splat(max_t2));
            let ratio = V::select(
                big,
                MAX_TRANSLATION / V::select(big, t2, V::splat(1.0)).sqrt(),
                V::splat(1.0),
            );
            v.vx = V::select(big, v.vx * ratio, v.vx);
            v.vy = V::select(big, v.vy * ratio, v.vy);
            let r = DT * v.w;
            let big_r = (r * r).gt(V::splat(max_r2));
            let safe_r = V::select(big_r, r.abs(), V::splat(1.0));
            v.w = V::select(big_r, v.w * (MAX_ROTATION / safe_r), v.w);
            let p = &mut self.pos[b];
            p.cx += DT * v.vx;
            p.cy += DT * v.vy;
            p.a += DT * v.w;
        }
        // Position iterations (§C.3 g, §C.6): contacts, then joints; stop once converged.
        let mut done = M::<L>::FALSE;
        for _ in 0..it.position {
            let before = self.pos;
            let mut min_sep = V::<L>::ZERO;
            for &(s, b) in active {
                let m = mass(b);
                let sep = self.contacts[s].solve_position(
                    m.local_center,
                    m.inv_mass,
                    m.inv_inertia,
                    BAUMGARTE,
                    &mut self.pos[b],
                );
                min_sep = min_sep.min(sep);
            }
            let mut joints_ok = M::<L>::TRUE;
            for &j in JOINT_ORDER.iter() {
                let (mut pa, mut pb) = (self.pos[HULL], self.pos[j + 1]);
                let ok = self.joints[j].solve_position(&model.joints[j], &mut pa, &mut pb);
                self.pos[HULL] = pa;
                self.pos[j + 1] = pb;
                joints_ok = joints_ok.and(ok);
            }
            let ok = min_sep.ge(V::splat(-3.0 * LINEAR_SLOP)).and(joints_ok);
            for b in 0..NUM_BODIES {
                let (o, p) = (before[b], &mut self.pos[b]);
                p.cx = V::select(done, o.cx, p.cx);
                p.cy = V::select(done, o.cy, p.cy);
                p.a = V::select(done, o.a, p.a);
            }
            done = done.or(ok);
            if done.all() {
                break;
            }
        }
        done
    }
}

/// Solve the islands of up to `L` worlds (after `collide` and `integrate_velocities`) in lock
/// step; returns each world's `positionSolved`.
#[inline(always)]
pub fn solve_group<const L: usize>(
    model: &Model,
    worlds: &mut [World],
    it: Iterations,
) -> [bool; L] {
    debug_assert!(!worlds.is_empty() && worlds.len() <= L);
    let mut g = IslandLanes::<L>::gather(model, worlds);
    let solved = g.solve(model, it);
    g.scatter(worlds, solved)
}
