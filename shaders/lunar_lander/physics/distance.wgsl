// Twin of src/envs/lunar_lander/physics/distance.rs: `b2Distance` of Box2D 2.3 (GJK with a simplex
// cache, `b2Distance.cpp`) for a ground edge (proxy A) and a lander polygon (proxy B), their core
// shapes (no radii), docs/envs.md §C.10.
//
// The ground body is static at the origin with angle 0, so proxy A's transform is the identity,
// under which Box2D's `b2Mul` / `b2MulT` return a point or direction unchanged: A's points are the
// edge's own vertices and its support direction is the query direction itself.
//
// `MAX_POLYGON_VERTICES` is generated from distance.rs. The Rust methods that change a simplex in
// place (`&mut self`) take and return the simplex here; the Rust `usize` indices are u32.

// GJK's iteration limit (`k_maxIters`).
const MAX_GJK_ITERATIONS: u32 = 20u;

// `b2DistanceProxy` without the radius: a convex set of vertices. It names its shape (body `body`'s
// polygon, or the edge v1–v2 where `body` is EDGE_PROXY) instead of holding a vertex array as the
// Rust does, so that no invocation copies arrays around: `proxy_vertex` is the Rust's
// `vertices[i]`.
struct Proxy {
    body: u32,
    v1: vec2<f32>,
    v2: vec2<f32>,
    count: u32,
}

const EDGE_PROXY: u32 = 0xffffffffu;

// An edge shape's proxy: its two vertices (`Proxy::edge`).
fn proxy_edge(v1: vec2<f32>, v2: vec2<f32>) -> Proxy {
    return Proxy(EDGE_PROXY, v1, v2, 2u);
}

// Body `b`'s polygon's proxy: its vertices in `b2PolygonShape` order (`Proxy::polygon`).
fn proxy_polygon(b: u32) -> Proxy {
    return Proxy(b, vec2<f32>(0.0, 0.0), vec2<f32>(0.0, 0.0), polygon_count(b));
}

// Vertex `i` of the proxy (`Proxy::vertex`).
fn proxy_vertex(p: Proxy, i: u32) -> vec2<f32> {
    if (p.body == EDGE_PROXY) {
        return select(p.v1, p.v2, i == 1u);
    }
    return polygon_vertex(p.body, i);
}

// `b2DistanceProxy::GetSupport`: the first vertex furthest along `d` (`Proxy::support`).
fn proxy_support(p: Proxy, d: vec2<f32>) -> u32 {
    var best = 0u;
    var best_value = b2_dot(proxy_vertex(p, 0), d);
    for (var i = 1u; i < p.count; i += 1u) {
        let value = b2_dot(proxy_vertex(p, i), d);
        if (value > best_value) {
            best = i;
            best_value = value;
        }
    }
    return best;
}

// `b2SimplexCache`.
struct SimplexCache {
    metric: f32,
    count: u32,
    index_a: array<u32, 3>,
    index_b: array<u32, 3>,
}

// `b2SimplexVertex`: support points on A and B, w = wB − wA, and the barycentric weight `a`.
struct SimplexVertex {
    w_a: vec2<f32>,
    w_b: vec2<f32>,
    w: vec2<f32>,
    a: f32,
    index_a: u32,
    index_b: u32,
}

// `SimplexVertex::new`.
fn simplex_vertex_new(a: Proxy, b: Proxy, xf_b: Transform, index_a: u32, index_b: u32)
    -> SimplexVertex {
    let w_a = proxy_vertex(a, index_a);
    let w_b = transform_apply(xf_b, proxy_vertex(b, index_b));
    return SimplexVertex(w_a, w_b, w_b - w_a, 0.0, index_a, index_b);
}

fn b2_length(v: vec2<f32>) -> f32 {
    return sqrt(v.x * v.x + v.y * v.y);
}

// `b2Simplex`.
struct Simplex {
    v: array<SimplexVertex, 3>,
    count: u32,
}

// `b2Simplex::GetMetric` (`Simplex::metric`).
fn simplex_metric(s: Simplex) -> f32 {
    if (s.count == 2u) {
        return b2_length(s.v[0].w - s.v[1].w);
    }
    if (s.count == 3u) {
        return b2_cross(s.v[1].w - s.v[0].w, s.v[2].w - s.v[0].w);
    }
    return 0.0;
}

// `b2Simplex::ReadCache`: the cached simplex at the new poses, flushed if its size changed by more
// than a factor of two (`Simplex::read_cache`).
fn simplex_read_cache(cache: SimplexCache, a: Proxy, b: Proxy, xf_b: Transform) -> Simplex {
    var s: Simplex;
    s.count = cache.count;
    for (var i = 0u; i < s.count; i += 1u) {
        s.v[i] = simplex_vertex_new(a, b, xf_b, cache.index_a[i], cache.index_b[i]);
    }
    if (s.count > 1u) {
        let metric1 = cache.metric;
        let metric2 = simplex_metric(s);
        if (metric2 < 0.5 * metric1 || 2.0 * metric1 < metric2 || metric2 < F32_EPSILON) {
            s.count = 0u;
        }
    }
    if (s.count == 0u) {
        s.v[0] = simplex_vertex_new(a, b, xf_b, 0u, 0u);
        s.v[0].a = 1.0;
        s.count = 1u;
    }
    return s;
}

// `b2Simplex::WriteCache` (`Simplex::write_cache`).
fn simplex_write_cache(s: Simplex, cache: ptr<function, SimplexCache>) {
    (*cache).metric = simplex_metric(s);
    (*cache).count = s.count;
    for (var i = 0u; i < s.count; i += 1u) {
        (*cache).index_a[i] = s.v[i].index_a;
        (*cache).index_b[i] = s.v[i].index_b;
    }
}

// `b2Simplex::GetSearchDirection` (one or two vertices).
fn simplex_search_direction(s: Simplex) -> vec2<f32> {
    let w1 = s.v[0].w;
    if (s.count == 1u) {
        return vec2<f32>(-w1.x, -w1.y);
    }
    let e12 = s.v[1].w - w1;
    let sgn = b2_cross(e12, vec2<f32>(-w1.x, -w1.y));
    if (sgn > 0.0) {
        // Origin is left of e12: b2Cross(1, e12).
        return vec2<f32>(-e12.y, e12.x);
    }
    // Origin is right of e12: b2Cross(e12, 1).
    return vec2<f32>(e12.y, -e12.x);
}

// `b2Simplex::GetWitnessPoints`: the closest points on A (`[0]`) and on B (`[1]`).
fn simplex_witness_points(s: Simplex) -> array<vec2<f32>, 2> {
    let v1 = s.v[0];
    let v2 = s.v[1];
    let v3 = s.v[2];
    if (s.count == 1u) {
        return array<vec2<f32>, 2>(v1.w_a, v1.w_b);
    }
    if (s.count == 2u) {
        return array<vec2<f32>, 2>(
            vec2<f32>(v1.a * v1.w_a.x + v2.a * v2.w_a.x, v1.a * v1.w_a.y + v2.a * v2.w_a.y),
            vec2<f32>(v1.a * v1.w_b.x + v2.a * v2.w_b.x, v1.a * v1.w_b.y + v2.a * v2.w_b.y),
        );
    }
    let p = vec2<f32>(
        v1.a * v1.w_a.x + v2.a * v2.w_a.x + v3.a * v3.w_a.x,
        v1.a * v1.w_a.y + v2.a * v2.w_a.y + v3.a * v3.w_a.y,
    );
    return array<vec2<f32>, 2>(p, p);
}

// `b2Simplex::Solve2`: the closest point of a segment to the origin, in barycentric weights.
fn simplex_solve2(s_in: Simplex) -> Simplex {
    var s = s_in;
    let w1 = s.v[0].w;
    let w2 = s.v[1].w;
    let e12 = w2 - w1;
    // w1 region.
    let d12_2 = -b2_dot(w1, e12);
    if (d12_2 <= 0.0) {
        s.v[0].a = 1.0;
        s.count = 1u;
        return s;
    }
    // w2 region.
    let d12_1 = b2_dot(w2, e12);
    if (d12_1 <= 0.0) {
        s.v[1].a = 1.0;
        s.count = 1u;
        s.v[0] = s.v[1];
        return s;
    }
    // e12 region.
    let inv_d12 = 1.0 / (d12_1 + d12_2);
    s.v[0].a = d12_1 * inv_d12;
    s.v[1].a = d12_2 * inv_d12;
    s.count = 2u;
    return s;
}

// `b2Simplex::Solve3`: the closest feature of a triangle to the origin (Voronoi regions).
fn simplex_solve3(s_in: Simplex) -> Simplex {
    var s = s_in;
    let w1 = s.v[0].w;
    let w2 = s.v[1].w;
    let w3 = s.v[2].w;
    let e12 = w2 - w1;
    let d12_1 = b2_dot(w2, e12);
    let d12_2 = -b2_dot(w1, e12);
    let e13 = w3 - w1;
    let d13_1 = b2_dot(w3, e13);
    let d13_2 = -b2_dot(w1, e13);
    let e23 = w3 - w2;
    let d23_1 = b2_dot(w3, e23);
    let d23_2 = -b2_dot(w2, e23);
    let n123 = b2_cross(e12, e13);
    let d123_1 = n123 * b2_cross(w2, w3);
    let d123_2 = n123 * b2_cross(w3, w1);
    let d123_3 = n123 * b2_cross(w1, w2);
    // w1 region.
    if (d12_2 <= 0.0 && d13_2 <= 0.0) {
        s.v[0].a = 1.0;
        s.count = 1u;
        return s;
    }
    // e12.
    if (d12_1 > 0.0 && d12_2 > 0.0 && d123_3 <= 0.0) {
        let inv_d12 = 1.0 / (d12_1 + d12_2);
        s.v[0].a = d12_1 * inv_d12;
        s.v[1].a = d12_2 * inv_d12;
        s.count = 2u;
        return s;
    }
    // e13.
    if (d13_1 > 0.0 && d13_2 > 0.0 && d123_2 <= 0.0) {
        let inv_d13 = 1.0 / (d13_1 + d13_2);
        s.v[0].a = d13_1 * inv_d13;
        s.v[2].a = d13_2 * inv_d13;
        s.count = 2u;
        s.v[1] = s.v[2];
        return s;
    }
    // w2 region.
    if (d12_1 <= 0.0 && d23_2 <= 0.0) {
        s.v[1].a = 1.0;
        s.count = 1u;
        s.v[0] = s.v[1];
        return s;
    }
    // w3 region.
    if (d13_1 <= 0.0 && d23_1 <= 0.0) {
        s.v[2].a = 1.0;
        s.count = 1u;
        s.v[0] = s.v[2];
        return s;
    }
    // e23.
    if (d23_1 > 0.0 && d23_2 > 0.0 && d123_1 <= 0.0) {
        let inv_d23 = 1.0 / (d23_1 + d23_2);
        s.v[1].a = d23_1 * inv_d23;
        s.v[2].a = d23_2 * inv_d23;
        s.count = 2u;
        s.v[0] = s.v[2];
        return s;
    }
    // Inside the triangle: the shapes overlap.
    let inv_d123 = 1.0 / (d123_1 + d123_2 + d123_3);
    s.v[0].a = d123_1 * inv_d123;
    s.v[1].a = d123_2 * inv_d123;
    s.v[2].a = d123_3 * inv_d123;
    s.count = 3u;
    return s;
}

// `b2Distance` with `useRadii = false`: the distance between proxy A (at the identity) and proxy B
// at `xf_b`, 0 where they overlap. `cache` seeds the search and receives the final simplex.
fn distance(cache: ptr<function, SimplexCache>, a: Proxy, b: Proxy, xf_b: Transform) -> f32 {
    var s = simplex_read_cache(*cache, a, b, xf_b);
    var save_a: array<u32, 3>;
    var save_b: array<u32, 3>;
    var iter = 0u;
    while (iter < MAX_GJK_ITERATIONS) {
        // The simplex before this iteration, to detect a repeated support point (cycling).
        let save_count = s.count;
        for (var i = 0u; i < save_count; i += 1u) {
            save_a[i] = s.v[i].index_a;
            save_b[i] = s.v[i].index_b;
        }
        if (s.count == 2u) {
            s = simplex_solve2(s);
        } else if (s.count == 3u) {
            s = simplex_solve3(s);
        }
        // Three points: the origin is inside the triangle.
        if (s.count == 3u) {
            break;
        }
        let d = simplex_search_direction(s);
        // The origin is (nearly) on the simplex: overlapping or touching.
        if (b2_dot(d, d) < F32_EPSILON * F32_EPSILON) {
            break;
        }
        let index_a = proxy_support(a, vec2<f32>(-d.x, -d.y));
        let index_b = proxy_support(b, rot_apply_t(xf_b.q, d));
        s.v[s.count] = simplex_vertex_new(a, b, xf_b, index_a, index_b);
        iter += 1u;
        var duplicate = false;
        for (var i = 0u; i < save_count; i += 1u) {
            if (save_a[i] == index_a && save_b[i] == index_b) {
                duplicate = true;
            }
        }
        if (duplicate) {
            break;
        }
        s.count += 1u;
    }
    let points = simplex_witness_points(s);
    simplex_write_cache(s, cache);
    return b2_length(points[0] - points[1]);
}
