//! One LunarLander world: fixed-size state (no heap), and the scalar parts of Box2D 2.3's
//! `b2World::Step` (envs.md §C.3): Collide (manifolds, warm-start matching, begin/end events),
//! velocity integration, sleep bookkeeping, fixture synchronisation and new-pair finding. The
//! iterative solve in between runs in lanes (`island.rs`).

use super::b2::{Transform, Vec2};
use super::collide::{collide_edge_polygon, Manifold};
use super::joint::JointDef;
use super::shapes::{
    LanderShapes, AABB_EXTENSION, AABB_MULTIPLIER, ANGULAR_SLEEP_TOLERANCE, LINEAR_SLEEP_TOLERANCE,
    POLYGON_RADIUS, TIME_TO_SLEEP,
};
use crate::envs::lunar_lander::consts::{
    CHUNKS, GRAVITY, H, HELIPAD_Y, LEG_AWAY, LEG_SPRING_TORQUE, SCALE, W,
};

/// Body indices: the hull and `legs[0]` (i = −1, the +x leg), `legs[1]` (i = +1).
pub const HULL: usize = 0;
pub const NUM_BODIES: usize = 3;
/// Moon fixtures in creation order (= broad-phase proxy order): 0 the bottom edge (0,0)–(W,0),
/// 1..=10 the terrain edges.
pub const NUM_EDGES: usize = CHUNKS;
/// The time step Box2D is given (`1.0 / FPS` rounded to f32).
pub const DT: f32 = 0.02;

/// An axis-aligned box.
#[derive(Clone, Copy, Debug, Default, PartialEq)]
pub struct Aabb {
    pub lo: Vec2,
    pub hi: Vec2,
}

impl Aabb {
    /// `b2TestOverlap`.
    pub fn overlaps(&self, o: &Aabb) -> bool {
        !(o.lo[0] - self.hi[0] > 0.0
            || o.lo[1] - self.hi[1] > 0.0
            || self.lo[0] - o.hi[0] > 0.0
            || self.lo[1] - o.hi[1] > 0.0)
    }

    /// `b2AABB::Contains`.
    pub fn contains(&self, o: &Aabb) -> bool {
        self.lo[0] <= o.lo[0]
            && self.lo[1] <= o.lo[1]
            && o.hi[0] <= self.hi[0]
            && o.hi[1] <= self.hi[1]
    }

    fn union(&self, o: &Aabb) -> Aabb {
        Aabb {
            lo: [self.lo[0].min(o.lo[0]), self.lo[1].min(o.lo[1])],
            hi: [self.hi[0].max(o.hi[0]), self.hi[1].max(o.hi[1])],
        }
    }

    fn fattened(&self) -> Aabb {
        let r = AABB_EXTENSION;
        Aabb {
            lo: [self.lo[0] - r, self.lo[1] - r],
            hi: [self.hi[0] + r, self.hi[1] + r],
        }
    }
}

/// A dynamic body: Box2D's sweep (centre of mass `c`, angle `a`, and their values at the start
/// of the step) and COM velocity.
#[derive(Clone, Copy, Debug, Default, PartialEq)]
pub struct Body {
    pub c: Vec2,
    pub a: f32,
    pub v: Vec2,
    pub w: f32,
    pub c0: Vec2,
    pub a0: f32,
    pub sleep_time: f32,
    /// The broad-phase proxy's fat AABB.
    pub fat: Aabb,
}

/// Warm-start state of a revolute joint.
#[derive(Clone, Copy, Debug, Default, PartialEq)]
pub struct JointState {
    pub impulse: [f32; 3],
    pub motor_impulse: f32,
    pub at_lower: bool,
    pub at_upper: bool,
}

/// The contact object of one (body, edge) pair: exists while the fat AABBs overlap.
#[derive(Clone, Copy, Debug, Default, PartialEq)]
pub struct ContactSlot {
    pub exists: bool,
    pub touching: bool,
    /// Creation order; Box2D walks its contact list newest first (§C.9).
    pub stamp: u32,
    pub manifold: Manifold,
}

/// Everything constant: shapes, masses, joints, terrain-independent frictions.
#[derive(Clone, Copy, Debug)]
pub struct Model {
    pub shapes: LanderShapes,
    pub joints: [JointDef; 2],
    /// Fixture frictions: hull 0.1, legs the default 0.2 (§B.4).
    pub body_friction: [f32; NUM_BODIES],
}

impl Model {
    pub fn new() -> Model {
        let shapes = LanderShapes::new();
        let hull = shapes.mass[HULL];
        let leg = shapes.mass[1];
        let joint = |k: usize| {
            let i = if k == 0 { -1.0f64 } else { 1.0 };
            // pybox2d sets referenceAngle = bodyB.angle − bodyA.angle (§B.4).
            let leg_angle = (i * 0.05) as f32;
            let (lower, upper) = if k == 0 {
                (0.9 - 0.5, 0.9)
            } else {
                (-0.9, -0.9 + 0.5)
            };
            JointDef {
                anchor_a: [0.0 - hull.local_center[0], 0.0 - hull.local_center[1]],
                anchor_b: [
                    shapes.anchor_b[k][0] - leg.local_center[0],
                    shapes.anchor_b[k][1] - leg.local_center[1],
                ],
                reference_angle: leg_angle - 0.0,
                lower: lower as f32,
                upper: upper as f32,
                motor_speed: (0.3 * i) as f32,
                max_motor_impulse: DT * LEG_SPRING_TORQUE as f32,
                m_a: hull.inv_mass,
                i_a: hull.inv_inertia,
                m_b: leg.inv_mass,
                i_b: leg.inv_inertia,
            }
        };
        Model {
            shapes,
            joints: [joint(0), joint(1)],
            body_friction: [0.1, 0.2, 0.2],
        }
    }

    /// Origin transform of body `b` in state `body`.
    pub fn transform(&self, b: usize, body: &Body) -> Transform {
        Transform::from_center(body.c, body.a, self.shapes.mass[b].local_center)
    }

    /// `b2PolygonShape::ComputeAABB` of body `b` at `xf` (skin included).
    fn shape_aabb(&self, b: usize, xf: Transform) -> Aabb {
        fn aabb<const N: usize>(vs: &[Vec2; N], xf: Transform) -> Aabb {
            let mut lo = xf.apply(vs[0]);
            let mut hi = lo;
            for v in vs.iter().skip(1) {
                let p = xf.apply(*v);
                lo = [lo[0].min(p[0]), lo[1].min(p[1])];
                hi = [hi[0].max(p[0]), hi[1].max(p[1])];
            }
            let r = POLYGON_RADIUS;
            Aabb {
                lo: [lo[0] - r, lo[1] - r],
                hi: [hi[0] + r, hi[1] + r],
            }
        }
        if b == HULL {
            aabb(&self.shapes.hull.vertices, xf)
        } else {
            aabb(&self.shapes.leg.vertices, xf)
        }
    }

    fn collide(&self, b: usize, v1: Vec2, v2: Vec2, xf: Transform) -> Manifold {
        if b == HULL {
            collide_edge_polygon(v1, v2, &self.shapes.hull, xf)
        } else {
            collide_edge_polygon(v1, v2, &self.shapes.leg, xf)
        }
    }
}

impl Default for Model {
    fn default() -> Self {
        Self::new()
    }
}

/// The moon: edge endpoints and frictions (§B.4 steps 2–3).
#[derive(Clone, Copy, Debug, Default, PartialEq)]
pub struct Terrain {
    pub edges: [[Vec2; 2]; NUM_EDGES],
    pub friction: [f32; NUM_EDGES],
    pub fat: [Aabb; NUM_EDGES],
}

/// Why 12 terrain heights are unusable.
#[derive(Debug, Clone, PartialEq, thiserror::Error)]
#[error("terrain height {index} is {value}, expected a finite number in [0, H/2 = {max}]")]
pub struct TerrainError {
    pub index: usize,
    pub value: f64,
    pub max: f64,
}

impl Terrain {
    /// From the 12 raw `uniform(0, H/2)` draws: the helipad overwrite, the 0.33 smoothing with
    /// Python's wrap-around at index −1, and the chunk x positions, in f64 as Gymnasium computes
    /// them, then rounded to f32 by Box2D.
    pub fn from_heights(heights: &[f64; CHUNKS + 1]) -> Result<Terrain, TerrainError> {
        let max = H / 2.0;
        for (index, &value) in heights.iter().enumerate() {
            if !value.is_finite() || !(0.0..=max).contains(&value) {
                return Err(TerrainError { index, value, max });
            }
        }
        let mut height = *heights;
        for h in &mut height[CHUNKS / 2 - 2..=CHUNKS / 2 + 2] {
            *h = HELIPAD_Y;
        }
        let n = CHUNKS + 1;
        let smooth: [f64; CHUNKS] =
            std::array::from_fn(|i| 0.33 * (height[(i + n - 1) % n] + height[i] + height[i + 1]));
        let chunk_x: [f64; CHUNKS] = std::array::from_fn(|i| W / (CHUNKS as f64 - 1.0) * i as f64);
        let mut t = Terrain::default();
        t.edges[0] = [[0.0, 0.0], [W as f32, 0.0]];
        t.friction[0] = 0.2;
        for i in 0..CHUNKS - 1 {
            t.edges[i + 1] = [
                [chunk_x[i] as f32, smooth[i] as f32],
                [chunk_x[i + 1] as f32, smooth[i + 1] as f32],
            ];
            t.friction[i + 1] = 0.1;
        }
        for e in 0..NUM_EDGES {
            let [v1, v2] = t.edges[e];
            let r = POLYGON_RADIUS;
            let tight = Aabb {
                lo: [v1[0].min(v2[0]) - r, v1[1].min(v2[1]) - r],
                hi: [v1[0].max(v2[0]) + r, v1[1].max(v2[1]) + r],
            };
            t.fat[e] = tight.fattened();
        }
        Ok(t)
    }

    /// The smoothed pad height (3.3 with 0.33 smoothing).
    pub fn helipad_y(&self) -> f32 {
        self.edges[5][0][1]
    }
}

/// One world's complete state. Plain old data: it maps onto a WGSL storage-buffer struct.
#[derive(Clone, Copy, Debug, PartialEq)]
pub struct World {
    pub bodies: [Body; NUM_BODIES],
    pub joints: [JointState; 2],
    pub contacts: [[ContactSlot; NUM_EDGES]; NUM_BODIES],
    pub terrain: Terrain,
    /// Force and torque accumulated on the hull for the next step.
    pub force: Vec2,
    pub torque: f32,
    /// `m_inv_dt0` (0 in a fresh world, so the first step does not warm start).
    pub inv_dt0: f32,
    pub awake: bool,
    /// Box2D steps taken (orders contact creation).
    pub steps: u32,
    /// Set by the contact listener when the hull begins touching (§B.10).
    pub game_over: bool,
    /// The legs' toggled `ground_contact` flags (§B.11).
    pub ground_contact: [bool; 2],
}

crate::snapshot_struct!(Aabb { lo, hi });
crate::snapshot_struct!(Body {
    c,
    a,
    v,
    w,
    c0,
    a0,
    sleep_time,
    fat
});
crate::snapshot_struct!(JointState {
    impulse,
    motor_impulse,
    at_lower,
    at_upper
});
crate::snapshot_struct!(ContactSlot {
    exists,
    touching,
    stamp,
    manifold
});
crate::snapshot_struct!(Terrain {
    edges,
    friction,
    fat
});
crate::snapshot_struct!(World {
    bodies,
    joints,
    contacts,
    terrain,
    force,
    torque,
    inv_dt0,
    awake,
    steps,
    game_over,
    ground_contact
});

impl World {
    /// §B.4 steps 3–7: moon, lander at (W/2, H) with `initial_force` accumulated, legs 0.6 m above
    /// where the joints want them, joints with pybox2d's reference angles.
    pub fn new(model: &Model, terrain: Terrain, initial_force: [f64; 2]) -> World {
        let init_x = (W / 2.0) as f32;
        let init_y = H as f32;
        let mut bodies = [Body::default(); NUM_BODIES];
        for (b, body) in bodies.iter_mut().enumerate() {
            let (x, angle) = if b == HULL {
                (init_x, 0.0f32)
            } else {
                let i = if b == 1 { -1.0f64 } else { 1.0 };
                ((W / 2.0 - i * LEG_AWAY / SCALE) as f32, (i * 0.05) as f32)
            };
            let xf = Transform {
                p: [x, init_y],
                q: super::b2::Rot::new(angle),
            };
            body.c = xf.apply(model.shapes.mass[b].local_center);
            body.a = angle;
            body.c0 = body.c;
            body.a0 = angle;
            body.fat = model.shape_aabb(b, xf).fattened();
        }
        let mut world = World {
            bodies,
            joints: [JointState::default(); 2],
            contacts: [[ContactSlot::default(); NUM_EDGES]; NUM_BODIES],
            terrain,
            force: [initial_force[0] as f32, initial_force[1] as f32],
            torque: 0.0,
            inv_dt0: 0.0,
            awake: true,
            steps: 0,
            game_over: false,
            ground_contact: [false; 2],
        };
        // The first Step finds the pairs of the new fixtures before colliding.
        world.find_new_contacts();
        world
    }

    /// `ApplyLinearImpulse(J, P, wake = true)` on the hull: v += J/m, ω += (P − c) × J / I.
    pub fn apply_hull_impulse(&mut self, model: &Model, impulse: Vec2, point: Vec2) {
        let m = model.shapes.mass[HULL];
        let b = &mut self.bodies[HULL];
        b.v = [
            b.v[0] + m.inv_mass * impulse[0],
            b.v[1] + m.inv_mass * impulse[1],
        ];
        let r = [point[0] - b.c[0], point[1] - b.c[1]];
        b.w += m.inv_inertia * (r[0] * impulse[1] - r[1] * impulse[0]);
    }

    /// The hull's origin and angle (what `lander.position` / `lander.angle` report).
    pub fn hull_origin(&self, model: &Model) -> (Vec2, f32) {
        let xf = model.transform(HULL, &self.bodies[HULL]);
        (xf.p, self.bodies[HULL].a)
    }

    /// Contact events: `BeginContact` sets game_over (hull) or the leg's flag; `EndContact`
    /// clears the leg's flag. A toggle, not a count (§B.11).
    fn event(&mut self, b: usize, begin: bool) {
        if b == HULL {
            if begin {
                self.game_over = true;
            }
        } else {
            self.ground_contact[b - 1] = begin;
        }
    }

    /// `b2ContactManager::Collide` (§C.3 step 2): per body, youngest contact first, destroy
    /// contacts whose fat AABBs stopped overlapping, rebuild the rest from the current transforms,
    /// carry warm-start impulses over by feature id, fire begin/end on touching changes.
    pub fn collide(&mut self, model: &Model) {
        for b in 0..NUM_BODIES {
            let mut order = [0usize; NUM_EDGES];
            let mut n = 0;
            for e in 0..NUM_EDGES {
                if self.contacts[b][e].exists {
                    order[n] = e;
                    n += 1;
                }
            }
            let order = &mut order[..n];
            order.sort_unstable_by(|&x, &y| {
                self.contacts[b][y].stamp.cmp(&self.contacts[b][x].stamp)
            });
            let xf = model.transform(b, &self.bodies[b]);
            for &e in order.iter() {
                if !self.bodies[b].fat.overlaps(&self.terrain.fat[e]) {
                    let touching = self.contacts[b][e].touching;
                    self.contacts[b][e] = ContactSlot::default();
                    if touching {
                        self.event(b, false);
                    }
                    continue;
                }
                self.update_contact(model, b, e, xf);
            }
        }
    }

    /// `b2Contact::Update`: a new manifold at body transform `xf`, warm-start impulses carried
    /// over by feature id, begin/end events on touching changes. Returns whether it touches.
    pub fn update_contact(&mut self, model: &Model, b: usize, e: usize, xf: Transform) -> bool {
        let slot = self.contacts[b][e];
        let [v1, v2] = self.terrain.edges[e];
        let mut m = model.collide(b, v1, v2, xf);
        for p in m.points.iter_mut().take(m.count as usize) {
            if let Some(old) = slot
                .manifold
                .points
                .iter()
                .take(slot.manifold.count as usize)
                .find(|o| o.id == p.id)
            {
                p.normal_impulse = old.normal_impulse;
                p.tangent_impulse = old.tangent_impulse;
            }
        }
        let touching = m.count > 0;
        let s = &mut self.contacts[b][e];
        s.manifold = m;
        s.touching = touching;
        if touching != slot.touching {
            // Waking the bodies only matters while asleep, which ends the episode.
            self.event(b, touching);
        }
        touching
    }

    /// §C.3 a: v += h·(g + F/m), ω += h·T/I, and the sweep's start-of-step pose.
    pub fn integrate_velocities(&mut self, model: &Model) {
        for b in 0..NUM_BODIES {
            let m = model.shapes.mass[b];
            let (f, t) = if b == HULL {
                (self.force, self.torque)
            } else {
                ([0.0, 0.0], 0.0)
            };
            let body = &mut self.bodies[b];
            body.c0 = body.c;
            body.a0 = body.a;
            let ax = 0.0 + m.inv_mass * f[0];
            let ay = GRAVITY + m.inv_mass * f[1];
            body.v = [body.v[0] + DT * ax, body.v[1] + DT * ay];
            body.w += DT * m.inv_inertia * t;
        }
    }

    /// `dtRatio` for this step's warm start.
    pub fn dt_ratio(&self) -> f32 {
        self.inv_dt0 * DT
    }

    /// After the solve (§C.8, §C.3 steps 4 and 6): sleep, fixture sync + new pairs, clear forces.
    pub fn finish_step(&mut self, model: &Model, position_solved: bool, it_velocity: u32) {
        let lin_tol = LINEAR_SLEEP_TOLERANCE * LINEAR_SLEEP_TOLERANCE;
        let ang_tol = ANGULAR_SLEEP_TOLERANCE * ANGULAR_SLEEP_TOLERANCE;
        let mut min_sleep = f32::MAX;
        for body in self.bodies.iter_mut() {
            if body.w * body.w > ang_tol || body.v[0] * body.v[0] + body.v[1] * body.v[1] > lin_tol
            {
                body.sleep_time = 0.0;
                min_sleep = 0.0;
            } else {
                body.sleep_time += DT;
                min_sleep = min_sleep.min(body.sleep_time);
            }
        }
        if min_sleep >= TIME_TO_SLEEP && position_solved {
            // SetAwake(false): velocities, forces and sleep times are zeroed.
            self.awake = false;
            for body in self.bodies.iter_mut() {
                body.v = [0.0, 0.0];
                body.w = 0.0;
                body.sleep_time = 0.0;
            }
        }
        for b in 0..NUM_BODIES {
            self.synchronize_fixtures(model, b);
        }
        self.steps = self.steps.wrapping_add(1);
        self.find_new_contacts();
        // Continuous collision of fast bodies against the moon (§C.10).
        if self.awake {
            super::toi::solve_toi(self, model, it_velocity);
        }
        self.force = [0.0, 0.0];
        self.torque = 0.0;
        self.inv_dt0 = 1.0 / DT;
    }

    /// `b2Body::SynchronizeFixtures`: the AABB swept from (c0, a0) to (c, a); re-fatten (with
    /// the displacement ×2) when it leaves the fat box.
    pub fn synchronize_fixtures(&mut self, model: &Model, b: usize) {
        {
            let body = self.bodies[b];
            let xf1 = Transform::from_center(body.c0, body.a0, model.shapes.mass[b].local_center);
            let xf2 = model.transform(b, &body);
            let swept = model.shape_aabb(b, xf1).union(&model.shape_aabb(b, xf2));
            if !body.fat.contains(&swept) {
                let mut fat = swept.fattened();
                let d = [
                    AABB_MULTIPLIER * (xf2.p[0] - xf1.p[0]),
                    AABB_MULTIPLIER * (xf2.p[1] - xf1.p[1]),
                ];
                if d[0] < 0.0 {
                    fat.lo[0] += d[0];
                } else {
                    fat.hi[0] += d[0];
                }
                if d[1] < 0.0 {
                    fat.lo[1] += d[1];
                } else {
                    fat.hi[1] += d[1];
                }
                self.bodies[b].fat = fat;
            }
        }
    }

    /// `FindNewContacts`: a contact object for every newly overlapping (body, edge) pair. Pairs
    /// found together are created in (edge, body) proxy order, each prepended, so the stamp
    /// orders them newest first.
    pub fn find_new_contacts(&mut self) {
        for b in 0..NUM_BODIES {
            for e in 0..NUM_EDGES {
                let slot = &mut self.contacts[b][e];
                if !slot.exists && self.bodies[b].fat.overlaps(&self.terrain.fat[e]) {
                    *slot = ContactSlot {
                        exists: true,
                        touching: false,
                        stamp: (self.steps << 6) | ((e as u32) << 2) | b as u32,
                        manifold: Manifold::default(),
                    };
                }
            }
        }
    }
}

#[cfg(test)]
mod tests {
    use super::*;

    /// §B.4 step 2: 0.33 smoothing puts the pad at 3.3, edges 2 m wide, bottom edge at y = 0.
    #[test]
    fn terrain_pad_is_at_3_3() {
        let t = Terrain::from_heights(&[1.0; 12]).unwrap();
        for e in 5..=6 {
            assert!((t.edges[e][0][1] - 3.3).abs() < 1e-6, "{:?}", t.edges[e]);
        }
        assert_eq!(t.edges[0], [[0.0, 0.0], [20.0, 0.0]]);
        assert_eq!(t.edges[1][1][0], 2.0);
        // Wrap-around: smooth_y[0] = 0.33·(h[11] + h[0] + h[1]).
        assert!((t.edges[1][0][1] - 0.99).abs() < 1e-6);
    }

    #[test]
    fn malformed_terrain_is_an_error() {
        let mut h = [1.0; 12];
        h[3] = f64::NAN;
        assert_eq!(Terrain::from_heights(&h).unwrap_err().index, 3);
        h[3] = 7.0;
        assert!(Terrain::from_heights(&h).is_err());
    }
}
