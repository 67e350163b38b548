// Twin of src/envs/lunar_lander/physics/collide.rs: edge–polygon contact manifolds,
// `b2CollideEdgeAndPolygon` / `b2EPCollider::Collide` of Box2D 2.3 for a standalone edge (no ghost
// vertices), envs.md §C.4. The edge belongs to the static moon at the world origin, so its
// transform is the identity and the polygon's "frame A" transform is its body transform.
// Booleans stored in the world state are u32 (0/1): storage buffers hold no `bool`.

// One manifold point (`b2ManifoldPoint`).
struct ManifoldPoint {
    // faceA: the clip point in the polygon's body frame; faceB: the edge vertex.
    local_point: vec2<f32>,
    id: u32,
    normal_impulse: f32,
    tangent_impulse: f32,
    pad: u32,
}

// `b2Manifold` for an (edge, polygon) pair.
struct Manifold {
    // faceA: the edge normal in the edge frame; faceB: the polygon face normal in its frame.
    local_normal: vec2<f32>,
    local_point: vec2<f32>,
    // 1: `e_faceB` (the polygon face is the reference); 0: `e_faceA` (the edge is).
    face_b: u32,
    count: u32,
    points: array<ManifoldPoint, 2>,
}

// `b2ContactFeature` types.
const FEATURE_VERTEX: u32 = 0u;
const FEATURE_FACE: u32 = 1u;

// `b2ContactID::key`: indexA | indexB << 8 | typeA << 16 | typeB << 24.
fn feature_key(index_a: u32, index_b: u32, type_a: u32, type_b: u32) -> u32 {
    return index_a | (index_b << 8u) | (type_a << 16u) | (type_b << 24u);
}

// (The Rust `Snapshot` impl of `Manifold` is host-only serialisation: no twin here.)

struct ClipVertex {
    v: vec2<f32>,
    index_a: u32,
    index_b: u32,
    type_a: u32,
    type_b: u32,
}

// `ClipVertex::NONE`.
const CLIP_VERTEX_NONE = ClipVertex(vec2<f32>(0.0, 0.0), 0u, 0u, 0u, 0u);

// The Rust `([ClipVertex; 2], usize)` result of `clip_segment_to_line`: the clipped points and how
// many of them are set.
struct ClipOut {
    out: array<ClipVertex, 2>,
    n: u32,
}

// `b2ClipSegmentToLine`: keep the points behind the plane, add the crossing point.
fn clip_segment_to_line(
    v_in: array<ClipVertex, 2>,
    normal: vec2<f32>,
    offset: f32,
    vertex_index_a: u32,
) -> ClipOut {
    var out = array<ClipVertex, 2>(CLIP_VERTEX_NONE, CLIP_VERTEX_NONE);
    var n = 0u;
    let d0 = b2_dot(normal, v_in[0].v) - offset;
    let d1 = b2_dot(normal, v_in[1].v) - offset;
    if (d0 <= 0.0) {
        out[n] = v_in[0];
        n += 1u;
    }
    if (d1 <= 0.0) {
        out[n] = v_in[1];
        n += 1u;
    }
    if (d0 * d1 < 0.0 && n < 2u) {
        let interp = d0 / (d0 - d1);
        let e = v_in[1].v - v_in[0].v;
        out[n] = ClipVertex(
            vec2<f32>(v_in[0].v.x + interp * e.x, v_in[0].v.y + interp * e.y),
            vertex_index_a,
            v_in[0].index_b,
            FEATURE_VERTEX,
            FEATURE_FACE,
        );
        n += 1u;
    }
    return ClipOut(out, n);
}

// The contact manifold between edge (v1, v2) of the static moon and the polygon of body `b` (the
// hull for b == HULL, else a leg box: the Rust `poly: &Polygon<N>`) with origin transform `xf`
// (§C.4). `count == 0` means not touching.
fn collide_edge_polygon(v1: vec2<f32>, v2: vec2<f32>, b: u32, xf: Transform) -> Manifold {
    // Zero-initialised: `Manifold::default()` (face_b = 0, count = 0).
    var manifold: Manifold;
    let n_verts = polygon_count(b);
    // The polygon in the edge's (world) frame.
    let centroid_b = transform_apply(xf, polygon_centroid(b));
    var verts: array<vec2<f32>, 6>;
    var norms: array<vec2<f32>, 6>;
    for (var i = 0u; i < n_verts; i += 1u) {
        verts[i] = transform_apply(xf, polygon_vertex(b, i));
        norms[i] = rot_apply(xf.q, polygon_normal(b, i));
    }
    let e = b2_normalize(v2 - v1);
    let normal1 = vec2<f32>(e.y, -e.x);
    let offset1 = b2_dot(normal1, centroid_b - v1);
    // No adjacent edges: front/back from the centroid; the normal limits are −normal, which never
    // reject a polygon axis (the adjacency test below always passes), so they are not kept.
    let front = offset1 >= 0.0;
    var normal: vec2<f32>;
    if (front) {
        normal = normal1;
    } else {
        normal = vec2<f32>(-normal1.x, -normal1.y);
    }
    let radius = 2.0 * POLYGON_RADIUS;

    // ComputeEdgeSeparation.
    var edge_sep = F32_MAX;
    for (var i = 0u; i < n_verts; i += 1u) {
        let s = b2_dot(normal, verts[i] - v1);
        if (s < edge_sep) {
            edge_sep = s;
        }
    }
    if (edge_sep > radius) {
        return manifold;
    }

    // ComputePolygonSeparation. The Rust `poly_axis: Option<(usize, f32)>` is
    // (has_axis, axis_index, axis_sep).
    var has_axis = false;
    var axis_index = 0u;
    var axis_sep = 0.0;
    var poly_sep = -F32_MAX;
    let perp = vec2<f32>(-normal.y, normal.x);
    let limit = vec2<f32>(-normal.x, -normal.y);
    for (var i = 0u; i < n_verts; i += 1u) {
        let n = vec2<f32>(-norms[i].x, -norms[i].y);
        let s1 = b2_dot(n, verts[i] - v1);
        let s2 = b2_dot(n, verts[i] - v2);
        // `if s1 < s2 { s1 } else { s2 }`.
        let s = b2_min(s1, s2);
        if (s > radius) {
            return manifold;
        }
        // Adjacency (both limits are −normal here).
        _ = b2_dot(n, perp);
        if (b2_dot(n - limit, normal) < -ANGULAR_SLOP) {
            continue;
        }
        if (s > poly_sep) {
            poly_sep = s;
            has_axis = true;
            axis_index = i;
            axis_sep = s;
        }
    }

    // Hysteresis for jitter reduction.
    const K_RELATIVE_TOL: f32 = 0.98;
    const K_ABSOLUTE_TOL: f32 = 0.001;
    // `match poly_axis { Some((_, s)) => s > …, None => false }`.
    let primary_poly = has_axis && (axis_sep > K_RELATIVE_TOL * edge_sep + K_ABSOLUTE_TOL);

    var ie = array<ClipVertex, 2>(CLIP_VERTEX_NONE, CLIP_VERTEX_NONE);
    // Reference face: (i1, i2, v1, v2, normal).
    var rf_i1: u32;
    var rf_i2: u32;
    var rf_v1: vec2<f32>;
    var rf_v2: vec2<f32>;
    var rf_normal: vec2<f32>;
    if (!primary_poly) {
        manifold.face_b = 0u;
        // The polygon face most anti-parallel to the edge normal is the incident face.
        var best = 0u;
        var best_value = b2_dot(normal, norms[0]);
        for (var i = 1u; i < n_verts; i += 1u) {
            let value = b2_dot(normal, norms[i]);
            if (value < best_value) {
                best_value = value;
                best = i;
            }
        }
        let i1 = best;
        var i2 = 0u;
        if (i1 + 1u < n_verts) {
            i2 = i1 + 1u;
        }
        ie[0] = ClipVertex(verts[i1], 0u, i1, FEATURE_FACE, FEATURE_VERTEX);
        ie[1] = ClipVertex(verts[i2], 0u, i2, FEATURE_FACE, FEATURE_VERTEX);
        if (front) {
            rf_i1 = 0u;
            rf_i2 = 1u;
            rf_v1 = v1;
            rf_v2 = v2;
            rf_normal = normal1;
        } else {
            rf_i1 = 1u;
            rf_i2 = 0u;
            rf_v1 = v2;
            rf_v2 = v1;
            rf_normal = vec2<f32>(-normal1.x, -normal1.y);
        }
    } else {
        manifold.face_b = 1u;
        // `poly_axis.map(|(i, _)| i).unwrap_or(0)`.
        var index = 0u;
        if (has_axis) {
            index = axis_index;
        }
        ie[0] = ClipVertex(v1, 0u, index, FEATURE_VERTEX, FEATURE_FACE);
        ie[1] = ClipVertex(v2, 0u, index, FEATURE_VERTEX, FEATURE_FACE);
        var i2 = 0u;
        if (index + 1u < n_verts) {
            i2 = index + 1u;
        }
        rf_i1 = index;
        rf_i2 = i2;
        rf_v1 = verts[index];
        rf_v2 = verts[i2];
        rf_normal = norms[index];
    }
    let side_normal1 = vec2<f32>(rf_normal.y, -rf_normal.x);
    let side_normal2 = vec2<f32>(-side_normal1.x, -side_normal1.y);
    let side_offset1 = b2_dot(side_normal1, rf_v1);
    let side_offset2 = b2_dot(side_normal2, rf_v2);

    // Clip the incident segment against both side planes; fewer than 2 points means no contact.
    let clip1 = clip_segment_to_line(ie, side_normal1, side_offset1, rf_i1);
    if (clip1.n < 2u) {
        return manifold;
    }
    let clip2 = clip_segment_to_line(clip1.out, side_normal2, side_offset2, rf_i2);
    if (clip2.n < 2u) {
        return manifold;
    }

    if (!primary_poly) {
        manifold.local_normal = rf_normal;
        manifold.local_point = rf_v1;
    } else {
        manifold.local_normal = polygon_normal(b, rf_i1);
        manifold.local_point = polygon_vertex(b, rf_i1);
    }
    var count = 0u;
    for (var k = 0u; k < 2u; k += 1u) {
        let cv = clip2.out[k];
        let separation = b2_dot(rf_normal, cv.v - rf_v1);
        if (separation <= radius) {
            if (!primary_poly) {
                manifold.points[count].local_point = transform_apply_t(xf, cv.v);
                manifold.points[count].id =
                    feature_key(cv.index_a, cv.index_b, cv.type_a, cv.type_b);
            } else {
                manifold.points[count].local_point = cv.v;
                manifold.points[count].id =
                    feature_key(cv.index_b, cv.index_a, cv.type_b, cv.type_a);
            }
            manifold.points[count].normal_impulse = 0.0;
            manifold.points[count].tangent_impulse = 0.0;
            count += 1u;
        }
    }
    manifold.count = count;
    return manifold;
}
