//! The three dynamic shapes and their mass properties, computed the way Box2D 2.3 does
//! (`b2PolygonShape::Set` / `SetAsBox` / `ComputeMass`, `b2Body::ResetMassData`), in f32
//! (envs.md §B.3, §C.2).

use super::super::consts::{LANDER_POLY, LEG_AWAY, LEG_DOWN, LEG_H, LEG_W, SCALE};
use super::b2::{cross, normalize, sub, Vec2};

/// `b2_linearSlop`, `b2_polygonRadius` (the skin of polygons *and* edges), and the other
/// `b2Settings.h` values the solver uses (§C.1).
pub const LINEAR_SLOP: f32 = 0.005;
pub const POLYGON_RADIUS: f32 = 2.0 * LINEAR_SLOP;
pub const ANGULAR_SLOP: f32 = 2.0 / 180.0 * std::f32::consts::PI;
pub const MAX_LINEAR_CORRECTION: f32 = 0.2;
pub const MAX_ANGULAR_CORRECTION: f32 = 8.0 / 180.0 * std::f32::consts::PI;
pub const MAX_TRANSLATION: f32 = 2.0;
pub const MAX_ROTATION: f32 = 0.5 * std::f32::consts::PI;
pub const BAUMGARTE: f32 = 0.2;
pub const TOI_BAUMGARTE: f32 = 0.75;
/// `b2_maxSubSteps`: TOI events per contact per step.
pub const MAX_SUB_STEPS: u32 = 8;
pub const TIME_TO_SLEEP: f32 = 0.5;
pub const LINEAR_SLEEP_TOLERANCE: f32 = 0.01;
pub const ANGULAR_SLEEP_TOLERANCE: f32 = 2.0 / 180.0 * std::f32::consts::PI;
pub const AABB_EXTENSION: f32 = 0.1;
pub const AABB_MULTIPLIER: f32 = 2.0;

/// A convex polygon in its body frame: CCW vertices, outward unit normals, area centroid.
#[derive(Clone, Copy, Debug)]
pub struct Polygon<const N: usize> {
    pub vertices: [Vec2; N],
    pub normals: [Vec2; N],
    pub centroid: Vec2,
}

impl<const N: usize> Polygon<N> {
    /// Normals (`Cross(edge, 1)`, normalised) and centroid of CCW vertices (`b2PolygonShape::Set`).
    fn from_ccw(vertices: [Vec2; N]) -> Self {
        let mut normals = [[0.0f32; 2]; N];
        for i in 0..N {
            let e = sub(vertices[(i + 1) % N], vertices[i]);
            normals[i] = normalize([e[1], -e[0]]);
        }
        Self {
            vertices,
            normals,
            centroid: compute_centroid(&vertices),
        }
    }

    /// `b2PolygonShape::ComputeMass` (radius ignored): (mass, centre, inertia about the origin).
    fn mass(&self, density: f32) -> (f32, Vec2, f32) {
        let mut s = [0.0f32; 2];
        for v in &self.vertices {
            s = [s[0] + v[0], s[1] + v[1]];
        }
        let inv_n = 1.0 / N as f32;
        s = [s[0] * inv_n, s[1] * inv_n];
        let k_inv3 = 1.0f32 / 3.0;
        let (mut area, mut center, mut inertia) = (0.0f32, [0.0f32; 2], 0.0f32);
        for i in 0..N {
            let e1 = sub(self.vertices[i], s);
            let e2 = sub(self.vertices[(i + 1) % N], s);
            let d = cross(e1, e2);
            let tri = 0.5 * d;
            area += tri;
            let w = tri * k_inv3;
            center = [
                center[0] + w * (e1[0] + e2[0]),
                center[1] + w * (e1[1] + e2[1]),
            ];
            let intx2 = e1[0] * e1[0] + e2[0] * e1[0] + e2[0] * e2[0];
            let inty2 = e1[1] * e1[1] + e2[1] * e1[1] + e2[1] * e2[1];
            inertia += (0.25 * k_inv3 * d) * (intx2 + inty2);
        }
        let mass = density * area;
        let inv_area = 1.0 / area;
        center = [center[0] * inv_area, center[1] * inv_area];
        let c = [center[0] + s[0], center[1] + s[1]];
        let mut i_origin = density * inertia;
        i_origin +=
            mass * ((c[0] * c[0] + c[1] * c[1]) - (center[0] * center[0] + center[1] * center[1]));
        (mass, c, i_origin)
    }
}

/// `ComputeCentroid` of `b2PolygonShape.cpp` (reference point at the origin).
fn compute_centroid<const N: usize>(vs: &[Vec2; N]) -> Vec2 {
    let inv3 = 1.0f32 / 3.0;
    let (mut c, mut area) = ([0.0f32; 2], 0.0f32);
    for i in 0..N {
        let p2 = vs[i];
        let p3 = vs[(i + 1) % N];
        let d = cross(p2, p3);
        let tri = 0.5 * d;
        area += tri;
        c = [
            c[0] + tri * inv3 * (p2[0] + p3[0]),
            c[1] + tri * inv3 * (p2[1] + p3[1]),
        ];
    }
    let inv = 1.0 / area;
    [c[0] * inv, c[1] * inv]
}

/// Mass data of one body, as `b2Body::ResetMassData` leaves it.
#[derive(Clone, Copy, Debug)]
pub struct MassData {
    pub mass: f32,
    pub inv_mass: f32,
    /// Rotational inertia about the centre of mass.
    pub inertia: f32,
    pub inv_inertia: f32,
    pub local_center: Vec2,
}

fn reset_mass_data(mass: f32, center: Vec2, i_origin: f32) -> MassData {
    let inv_mass = 1.0 / mass;
    let lc = [mass * center[0] * inv_mass, mass * center[1] * inv_mass];
    let inertia = i_origin - mass * (lc[0] * lc[0] + lc[1] * lc[1]);
    MassData {
        mass,
        inv_mass,
        inertia,
        inv_inertia: 1.0 / inertia,
        local_center: lc,
    }
}

/// Everything constant about the lander: shapes, mass data, joint anchors.
#[derive(Clone, Copy, Debug)]
pub struct LanderShapes {
    pub hull: Polygon<6>,
    pub leg: Polygon<4>,
    /// Index 0 hull, 1 legs[0], 2 legs[1].
    pub mass: [MassData; 3],
    /// `localAnchorB` of joint j (leg j): (i·LEG_AWAY, LEG_DOWN)/SCALE with i = −1, +1.
    pub anchor_b: [Vec2; 2],
    /// The largest distance of a vertex from the body's centre of mass (bounds how far a
    /// rotating body's points move, §C.10).
    pub max_radius: [f32; 3],
}

impl LanderShapes {
    pub fn new() -> Self {
        // `b2PolygonShape::Set` runs gift wrapping from the right-most, lowest point, which
        // reorders LANDER_POLY to start at (17, −10) and go CCW (§C.2).
        let p = |k: usize| {
            [
                (LANDER_POLY[k].0 / SCALE) as f32,
                (LANDER_POLY[k].1 / SCALE) as f32,
            ]
        };
        let hull = Polygon::from_ccw([p(3), p(4), p(5), p(0), p(1), p(2)]);
        let (hx, hy) = ((LEG_W / SCALE) as f32, (LEG_H / SCALE) as f32);
        // `SetAsBox(hx, hy)`: fixed vertex order and axis normals, centroid at the origin.
        let leg = Polygon {
            vertices: [[-hx, -hy], [hx, -hy], [hx, hy], [-hx, hy]],
            normals: [[0.0, -1.0], [1.0, 0.0], [0.0, 1.0], [-1.0, 0.0]],
            centroid: [0.0, 0.0],
        };
        let (m, c, i) = hull.mass(5.0);
        let hull_mass = reset_mass_data(m, c, i);
        let (m, c, i) = leg.mass(1.0);
        let leg_mass = reset_mass_data(m, [c[0], c[1]], i);
        let ax = (LEG_AWAY / SCALE) as f32;
        let dy = (LEG_DOWN / SCALE) as f32;
        let reach = |vs: &[Vec2], c: Vec2| {
            vs.iter()
                .map(|v| {
                    let d = sub(*v, c);
                    (d[0] * d[0] + d[1] * d[1]).sqrt()
                })
                .fold(0.0f32, f32::max)
                * 1.001
        };
        let hull_r = reach(&hull.vertices, hull_mass.local_center);
        let leg_r = reach(&leg.vertices, leg_mass.local_center);
        Self {
            hull,
            leg,
            mass: [hull_mass, leg_mass, leg_mass],
            anchor_b: [[-ax, dy], [ax, dy]],
            max_radius: [hull_r, leg_r, leg_r],
        }
    }
}

impl Default for LanderShapes {
    fn default() -> Self {
        Self::new()
    }
}

#[cfg(test)]
mod tests {
    use super::*;

    /// envs.md §B.3 (measured from pybox2d).
    #[test]
    fn mass_properties_match_pybox2d() {
        let s = LanderShapes::new();
        let h = s.mass[0];
        assert!((h.mass - 4.816667).abs() < 1e-5, "{}", h.mass);
        assert!(h.local_center[0].abs() < 1e-6);
        assert!(
            (h.local_center[1] - 0.1013072).abs() < 1e-6,
            "{:?}",
            h.local_center
        );
        assert!((h.inertia - 0.783881).abs() < 1e-5, "{}", h.inertia);
        let l = s.mass[1];
        assert!((l.mass - 0.0711111).abs() < 1e-6, "{}", l.mass);
        assert!((l.inertia - 0.00179095).abs() < 1e-7, "{}", l.inertia);
        assert_eq!(
            s.hull.vertices[0],
            [(17.0f64 / 30.0) as f32, (-10.0f64 / 30.0) as f32]
        );
    }
}
