//! Edge–polygon contact manifolds: `b2CollideEdgeAndPolygon` / `b2EPCollider::Collide` of Box2D
//! 2.3 for a standalone edge (no ghost vertices), envs.md §C.4.
//!
//! The edge belongs to the static moon at the world origin, so its transform is the identity and
//! the polygon's "frame A" transform is just its body transform.

use super::b2::{dot, normalize, sub, Transform, Vec2};
use super::shapes::{Polygon, ANGULAR_SLOP, POLYGON_RADIUS};

/// `b2ContactFeature` types.
const FEATURE_VERTEX: u32 = 0;
const FEATURE_FACE: u32 = 1;

/// `b2ContactID::key`: indexA | indexB << 8 | typeA << 16 | typeB << 24.
#[inline(always)]
fn feature_key(index_a: u32, index_b: u32, type_a: u32, type_b: u32) -> u32 {
    index_a | (index_b << 8) | (type_a << 16) | (type_b << 24)
}

/// One manifold point (`b2ManifoldPoint`).
#[derive(Clone, Copy, Debug, Default, PartialEq)]
pub struct ManifoldPoint {
    /// faceA: the clip point in the polygon's body frame; faceB: the edge vertex (world = edge
    /// frame).
    pub local_point: Vec2,
    pub id: u32,
    pub normal_impulse: f32,
    pub tangent_impulse: f32,
}

/// `b2Manifold` for an (edge, polygon) pair.
#[derive(Clone, Copy, Debug, Default, PartialEq)]
pub struct Manifold {
    /// `e_faceB` (the polygon face is the reference) rather than `e_faceA` (the edge is).
    pub face_b: bool,
    pub count: u32,
    /// faceA: the edge normal in the edge frame; faceB: the polygon face normal in its frame.
    pub local_normal: Vec2,
    pub local_point: Vec2,
    pub points: [ManifoldPoint; 2],
}

crate::snapshot_struct!(ManifoldPoint {
    local_point,
    id,
    normal_impulse,
    tangent_impulse
});

impl crate::snapshot::Snapshot for Manifold {
    fn save(&self, w: &mut crate::snapshot::Writer) {
        w.put(&self.face_b);
        w.put(&self.count);
        w.put(&self.local_normal);
        w.put(&self.local_point);
        w.put(&self.points);
    }
    fn load(r: &mut crate::snapshot::Reader<'_>) -> Result<Self, crate::snapshot::SnapshotError> {
        let face_b = r.get()?;
        let count: u32 = r.get()?;
        if count > 2 {
            // The solver indexes `points` by `count`: refuse rather than panic later.
            return Err(r.invalid(format!(
                "a contact manifold with {count} points (at most 2)"
            )));
        }
        Ok(Self {
            face_b,
            count,
            local_normal: r.get()?,
            local_point: r.get()?,
            points: r.get()?,
        })
    }
}

#[derive(Clone, Copy, Debug)]
struct ClipVertex {
    v: Vec2,
    index_a: u32,
    index_b: u32,
    type_a: u32,
    type_b: u32,
}

impl ClipVertex {
    const NONE: ClipVertex = ClipVertex {
        v: [0.0, 0.0],
        index_a: 0,
        index_b: 0,
        type_a: 0,
        type_b: 0,
    };
}

/// `b2ClipSegmentToLine`: keep the points behind the plane, add the crossing point.
fn clip_segment_to_line(
    v_in: &[ClipVertex; 2],
    normal: Vec2,
    offset: f32,
    vertex_index_a: u32,
) -> ([ClipVertex; 2], usize) {
    let mut out = [ClipVertex::NONE; 2];
    let mut n = 0;
    let d0 = dot(normal, v_in[0].v) - offset;
    let d1 = dot(normal, v_in[1].v) - offset;
    if d0 <= 0.0 {
        out[n] = v_in[0];
        n += 1;
    }
    if d1 <= 0.0 {
        out[n] = v_in[1];
        n += 1;
    }
    if d0 * d1 < 0.0 && n < 2 {
        let interp = d0 / (d0 - d1);
        let e = sub(v_in[1].v, v_in[0].v);
        out[n] = ClipVertex {
            v: [v_in[0].v[0] + interp * e[0], v_in[0].v[1] + interp * e[1]],
            index_a: vertex_index_a,
            index_b: v_in[0].index_b,
            type_a: FEATURE_VERTEX,
            type_b: FEATURE_FACE,
        };
        n += 1;
    }
    (out, n)
}

/// The contact manifold between edge (v1, v2) of the static moon and polygon `poly` of a body
/// with origin transform `xf` (§C.4). `count == 0` means not touching.
pub fn collide_edge_polygon<const N: usize>(
    v1: Vec2,
    v2: Vec2,
    poly: &Polygon<N>,
    xf: Transform,
) -> Manifold {
    let mut manifold = Manifold::default();
    // The polygon in the edge's (world) frame.
    let centroid_b = xf.apply(poly.centroid);
    let mut verts = [[0.0f32; 2]; N];
    let mut norms = [[0.0f32; 2]; N];
    for i in 0..N {
        verts[i] = xf.apply(poly.vertices[i]);
        norms[i] = xf.q.apply(poly.normals[i]);
    }
    let e = normalize(sub(v2, v1));
    let normal1 = [e[1], -e[0]];
    let offset1 = dot(normal1, sub(centroid_b, v1));
    // No adjacent edges: front/back from the centroid; the normal limits are −normal, which never
    // reject a polygon axis (the adjacency test below always passes), so they are not kept.
    let front = offset1 >= 0.0;
    let normal = if front {
        normal1
    } else {
        [-normal1[0], -normal1[1]]
    };
    let radius = 2.0 * POLYGON_RADIUS;

    // ComputeEdgeSeparation.
    let mut edge_sep = f32::MAX;
    for v in &verts {
        let s = dot(normal, sub(*v, v1));
        if s < edge_sep {
            edge_sep = s;
        }
    }
    if edge_sep > radius {
        return manifold;
    }

    // ComputePolygonSeparation.
    let mut poly_axis: Option<(usize, f32)> = None;
    let mut poly_sep = -f32::MAX;
    let perp = [-normal[1], normal[0]];
    let limit = [-normal[0], -normal[1]];
    for i in 0..N {
        let n = [-norms[i][0], -norms[i][1]];
        let s1 = dot(n, sub(verts[i], v1));
        let s2 = dot(n, sub(verts[i], v2));
        let s = if s1 < s2 { s1 } else { s2 };
        if s > radius {
            return manifold;
        }
        // Adjacency (both limits are −normal here).
        let _ = dot(n, perp);
        if dot(sub(n, limit), normal) < -ANGULAR_SLOP {
            continue;
        }
        if s > poly_sep {
            poly_sep = s;
            poly_axis = Some((i, s));
        }
    }

    // Hysteresis for jitter reduction.
    const K_RELATIVE_TOL: f32 = 0.98;
    const K_ABSOLUTE_TOL: f32 = 0.001;
    let primary_poly = match poly_axis {
        Some((_, s)) => s > K_RELATIVE_TOL * edge_sep + K_ABSOLUTE_TOL,
        None => false,
    };

    let mut ie = [ClipVertex::NONE; 2];
    // Reference face: (i1, i2, v1, v2, normal).
    let (rf_i1, rf_i2, rf_v1, rf_v2, rf_normal);
    if !primary_poly {
        manifold.face_b = false;
        // The polygon face most anti-parallel to the edge normal is the incident face.
        let mut best = 0;
        let mut best_value = dot(normal, norms[0]);
        for (i, n) in norms.iter().enumerate().skip(1) {
            let value = dot(normal, *n);
            if value < best_value {
                best_value = value;
                best = i;
            }
        }
        let i1 = best;
        let i2 = if i1 + 1 < N { i1 + 1 } else { 0 };
        ie[0] = ClipVertex {
            v: verts[i1],
            index_a: 0,
            index_b: i1 as u32,
            type_a: FEATURE_FACE,
            type_b: FEATURE_VERTEX,
        };
        ie[1] = ClipVertex {
            v: verts[i2],
            index_a: 0,
            index_b: i2 as u32,
            type_a: FEATURE_FACE,
            type_b: FEATURE_VERTEX,
        };
        if front {
            (rf_i1, rf_i2, rf_v1, rf_v2, rf_normal) = (0u32, 1u32, v1, v2, normal1);
        } else {
            (rf_i1, rf_i2, rf_v1, rf_v2, rf_normal) =
                (1u32, 0u32, v2, v1, [-normal1[0], -normal1[1]]);
        }
    } else {
        manifold.face_b = true;
        let index = poly_axis.map(|(i, _)| i).unwrap_or(0);
        ie[0] = ClipVertex {
            v: v1,
            index_a: 0,
            index_b: index as u32,
            type_a: FEATURE_VERTEX,
            type_b: FEATURE_FACE,
        };
        ie[1] = ClipVertex {
            v: v2,
            index_a: 0,
            index_b: index as u32,
            type_a: FEATURE_VERTEX,
            type_b: FEATURE_FACE,
        };
        let i2 = if index + 1 < N { index + 1 } else { 0 };
        (rf_i1, rf_i2, rf_v1, rf_v2, rf_normal) = (
            index as u32,
            i2 as u32,
            verts[index],
            verts[i2],
            norms[index],
        );
    }
    let side_normal1 = [rf_normal[1], -rf_normal[0]];
    let side_normal2 = [-side_normal1[0], -side_normal1[1]];
    let side_offset1 = dot(side_normal1, rf_v1);
    let side_offset2 = dot(side_normal2, rf_v2);

    // Clip the incident segment against both side planes; fewer than 2 points means no contact.
    let (clip1, np) = clip_segment_to_line(&ie, side_normal1, side_offset1, rf_i1);
    if np < 2 {
        return manifold;
    }
    let (clip2, np) = clip_segment_to_line(&clip1, side_normal2, side_offset2, rf_i2);
    if np < 2 {
        return manifold;
    }

    if !primary_poly {
        manifold.local_normal = rf_normal;
        manifold.local_point = rf_v1;
    } else {
        manifold.local_normal = poly.normals[rf_i1 as usize];
        manifold.local_point = poly.vertices[rf_i1 as usize];
    }
    let mut count = 0usize;
    for cv in &clip2 {
        let separation = dot(rf_normal, sub(cv.v, rf_v1));
        if separation <= radius {
            let cp = &mut manifold.points[count];
            if !primary_poly {
                cp.local_point = xf.apply_t(cv.v);
                cp.id = feature_key(cv.index_a, cv.index_b, cv.type_a, cv.type_b);
            } else {
                cp.local_point = cv.v;
                cp.id = feature_key(cv.index_b, cv.index_a, cv.type_b, cv.type_a);
            }
            cp.normal_impulse = 0.0;
            cp.tangent_impulse = 0.0;
            count += 1;
        }
    }
    manifold.count = count as u32;
    manifold
}

#[cfg(test)]
mod tests {
    use super::super::b2::Rot;
    use super::super::shapes::LanderShapes;
    use super::*;

    fn leg_at(y_bottom: f32) -> Transform {
        let s = LanderShapes::new();
        let hy = s.leg.vertices[2][1];
        Transform {
            p: [9.0, y_bottom + hy],
            q: Rot::new(0.0),
        }
    }

    /// §C.4: a level leg touches a flat edge once its core is within 0.02 m (two points).
    #[test]
    fn touching_margin_is_two_skins() {
        let s = LanderShapes::new();
        let (v1, v2) = ([8.0f32, 3.3], [10.0f32, 3.3]);
        let m = collide_edge_polygon(v1, v2, &s.leg, leg_at(3.3 + 0.019));
        assert_eq!(m.count, 2);
        assert!(!m.face_b);
        assert_eq!(m.local_normal, [0.0, 1.0]);
        let m = collide_edge_polygon(v1, v2, &s.leg, leg_at(3.3 + 0.021));
        assert_eq!(m.count, 0);
    }

    /// A face lying entirely past the edge's end gets no contact from that edge (§C.4 step 5).
    #[test]
    fn polygon_past_edge_end_has_no_contact() {
        let s = LanderShapes::new();
        let m = collide_edge_polygon([0.0, 3.3], [8.8, 3.3], &s.leg, leg_at(3.29));
        assert_eq!(m.count, 0);
        let m = collide_edge_polygon([0.0, 3.3], [9.0, 3.3], &s.leg, leg_at(3.29));
        assert_eq!(
            m.count, 2,
            "half the face over the edge still clips to 2 points"
        );
    }
}
