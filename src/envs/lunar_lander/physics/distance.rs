//! `b2Distance` of Box2D 2.3 (GJK with a simplex cache, `b2Distance.cpp`) for the one pair the
//! continuous collision asks about: a ground edge (proxy A) and a lander polygon (proxy B), their
//! core shapes (no radii), docs/envs.md §C.10.
//!
//! The ground body is static at the origin with angle 0, so proxy A's transform is the identity,
//! under which Box2D's `b2Mul` / `b2MulT` return a point or direction unchanged: A's points are the
//! edge's own vertices and its support direction is the query direction itself.

use super::b2::{cross, dot, sub, Transform, Vec2};

/// `b2_maxPolygonVertices`.
pub const MAX_POLYGON_VERTICES: usize = 8;
/// GJK's iteration limit (`k_maxIters`).
const MAX_GJK_ITERATIONS: u32 = 20;

/// `b2DistanceProxy` without the radius: a convex set of at most six vertices.
#[derive(Clone, Copy, Debug)]
pub struct Proxy {
    pub vertices: [Vec2; 6],
    pub count: usize,
}

impl Proxy {
    /// An edge shape's proxy: its two vertices.
    pub fn edge(v1: Vec2, v2: Vec2) -> Proxy {
        let mut vertices = [[0.0f32; 2]; 6];
        vertices[0] = v1;
        vertices[1] = v2;
        Proxy { vertices, count: 2 }
    }

    /// A polygon shape's proxy: its vertices in `b2PolygonShape` order.
    pub fn polygon(vs: &[Vec2]) -> Proxy {
        let mut vertices = [[0.0f32; 2]; 6];
        vertices[..vs.len()].copy_from_slice(vs);
        Proxy {
            vertices,
            count: vs.len(),
        }
    }

    /// Vertex `i` (`b2DistanceProxy::GetVertex`).
    pub fn vertex(&self, i: usize) -> Vec2 {
        self.vertices[i]
    }

    /// `b2DistanceProxy::GetSupport`: the first vertex furthest along `d`.
    pub fn support(&self, d: Vec2) -> usize {
        let mut best = 0;
        let mut best_value = dot(self.vertex(0), d);
        for i in 1..self.count {
            let value = dot(self.vertex(i), d);
            if value > best_value {
                best = i;
                best_value = value;
            }
        }
        best
    }
}

/// `b2SimplexCache`: the simplex of the last query, which seeds the next one and tells the
/// separating-axis function of the time of impact which features are closest.
#[derive(Clone, Copy, Debug, Default)]
pub struct SimplexCache {
    pub metric: f32,
    pub count: usize,
    pub index_a: [usize; 3],
    pub index_b: [usize; 3],
}

/// `b2SimplexVertex`: support points on A and B, w = wB − wA, and the barycentric weight `a`.
#[derive(Clone, Copy, Debug, Default)]
struct SimplexVertex {
    w_a: Vec2,
    w_b: Vec2,
    w: Vec2,
    a: f32,
    index_a: usize,
    index_b: usize,
}

impl SimplexVertex {
    fn new(a: &Proxy, b: &Proxy, xf_b: Transform, index_a: usize, index_b: usize) -> Self {
        let w_a = a.vertex(index_a);
        let w_b = xf_b.apply(b.vertex(index_b));
        SimplexVertex {
            w_a,
            w_b,
            w: sub(w_b, w_a),
            a: 0.0,
            index_a,
            index_b,
        }
    }
}

fn length(v: Vec2) -> f32 {
    (v[0] * v[0] + v[1] * v[1]).sqrt()
}

/// `b2Simplex`.
struct Simplex {
    v: [SimplexVertex; 3],
    count: usize,
}

impl Simplex {
    /// `b2Simplex::ReadCache`: the cached simplex at the new poses, flushed if its size changed
    /// by more than a factor of two.
    fn read_cache(cache: &SimplexCache, a: &Proxy, b: &Proxy, xf_b: Transform) -> Simplex {
        let mut s = Simplex {
            v: [SimplexVertex::default(); 3],
            count: cache.count,
        };
        for i in 0..s.count {
            s.v[i] = SimplexVertex::new(a, b, xf_b, cache.index_a[i], cache.index_b[i]);
        }
        if s.count > 1 {
            let metric1 = cache.metric;
            let metric2 = s.metric();
            if metric2 < 0.5 * metric1 || 2.0 * metric1 < metric2 || metric2 < f32::EPSILON {
                s.count = 0;
            }
        }
        if s.count == 0 {
            s.v[0] = SimplexVertex::new(a, b, xf_b, 0, 0);
            s.v[0].a = 1.0;
            s.count = 1;
        }
        s
    }

    /// `b2Simplex::WriteCache`.
    fn write_cache(&self, cache: &mut SimplexCache) {
        cache.metric = self.metric();
        cache.count = self.count;
        for i in 0..self.count {
            cache.index_a[i] = self.v[i].index_a;
            cache.index_b[i] = self.v[i].index_b;
        }
    }

    /// `b2Simplex::GetMetric`.
    fn metric(&self) -> f32 {
        match self.count {
            2 => length(sub(self.v[0].w, self.v[1].w)),
            3 => cross(sub(self.v[1].w, self.v[0].w), sub(self.v[2].w, self.v[0].w)),
            _ => 0.0,
        }
    }

    /// `b2Simplex::GetSearchDirection` (one or two vertices).
    fn search_direction(&self) -> Vec2 {
        let w1 = self.v[0].w;
        if self.count == 1 {
            return [-w1[0], -w1[1]];
        }
        let e12 = sub(self.v[1].w, w1);
        let sgn = cross(e12, [-w1[0], -w1[1]]);
        if sgn > 0.0 {
            // Origin is left of e12: b2Cross(1, e12).
            [-e12[1], e12[0]]
        } else {
            // Origin is right of e12: b2Cross(e12, 1).
            [e12[1], -e12[0]]
        }
    }

    /// `b2Simplex::GetWitnessPoints`: the closest points on A and on B.
    fn witness_points(&self) -> (Vec2, Vec2) {
        let [v1, v2, v3] = self.v;
        match self.count {
            1 => (v1.w_a, v1.w_b),
            2 => (
                [
                    v1.a * v1.w_a[0] + v2.a * v2.w_a[0],
                    v1.a * v1.w_a[1] + v2.a * v2.w_a[1],
                ],
                [
                    v1.a * v1.w_b[0] + v2.a * v2.w_b[0],
                    v1.a * v1.w_b[1] + v2.a * v2.w_b[1],
                ],
            ),
            _ => {
                let p = [
                    v1.a * v1.w_a[0] + v2.a * v2.w_a[0] + v3.a * v3.w_a[0],
                    v1.a * v1.w_a[1] + v2.a * v2.w_a[1] + v3.a * v3.w_a[1],
                ];
                (p, p)
            }
        }
    }

    /// `b2Simplex::Solve2`: the closest point of a segment to the origin, in barycentric weights.
    fn solve2(&mut self) {
        let w1 = self.v[0].w;
        let w2 = self.v[1].w;
        let e12 = sub(w2, w1);
        // w1 region.
        let d12_2 = -dot(w1, e12);
        if d12_2 <= 0.0 {
            self.v[0].a = 1.0;
            self.count = 1;
            return;
        }
        // w2 region.
        let d12_1 = dot(w2, e12);
        if d12_1 <= 0.0 {
            self.v[1].a = 1.0;
            self.count = 1;
            self.v[0] = self.v[1];
            return;
        }
        // e12 region.
        let inv_d12 = 1.0 / (d12_1 + d12_2);
        self.v[0].a = d12_1 * inv_d12;
        self.v[1].a = d12_2 * inv_d12;
        self.count = 2;
    }

    /// `b2Simplex::Solve3`: the closest feature of a triangle to the origin (Voronoi regions).
    fn solve3(&mut self) {
        let w1 = self.v[0].w;
        let w2 = self.v[1].w;
        let w3 = self.v[2].w;
        let e12 = sub(w2, w1);
        let d12_1 = dot(w2, e12);
        let d12_2 = -dot(w1, e12);
        let e13 = sub(w3, w1);
        let d13_1 = dot(w3, e13);
        let d13_2 = -dot(w1, e13);
        let e23 = sub(w3, w2);
        let d23_1 = dot(w3, e23);
        let d23_2 = -dot(w2, e23);
        let n123 = cross(e12, e13);
        let d123_1 = n123 * cross(w2, w3);
        let d123_2 = n123 * cross(w3, w1);
        let d123_3 = n123 * cross(w1, w2);
        // w1 region.
        if d12_2 <= 0.0 && d13_2 <= 0.0 {
            self.v[0].a = 1.0;
            self.count = 1;
            return;
        }
        // e12.
        if d12_1 > 0.0 && d12_2 > 0.0 && d123_3 <= 0.0 {
            let inv_d12 = 1.0 / (d12_1 + d12_2);
            self.v[0].a = d12_1 * inv_d12;
            self.v[1].a = d12_2 * inv_d12;
            self.count = 2;
            return;
        }
        // e13.
        if d13_1 > 0.0 && d13_2 > 0.0 && d123_2 <= 0.0 {
            let inv_d13 = 1.0 / (d13_1 + d13_2);
            self.v[0].a = d13_1 * inv_d13;
            self.v[2].a = d13_2 * inv_d13;
            self.count = 2;
            self.v[1] = self.v[2];
            return;
        }
        // w2 region.
        if d12_1 <= 0.0 && d23_2 <= 0.0 {
            self.v[1].a = 1.0;
            self.count = 1;
            self.v[0] = self.v[1];
            return;
        }
        // w3 region.
        if d13_1 <= 0.0 && d23_1 <= 0.0 {
            self.v[2].a = 1.0;
            self.count = 1;
            self.v[0] = self.v[2];
            return;
        }
        // e23.
        if d23_1 > 0.0 && d23_2 > 0.0 && d123_1 <= 0.0 {
            let inv_d23 = 1.0 / (d23_1 + d23_2);
            self.v[1].a = d23_1 * inv_d23;
            self.v[2].a = d23_2 * inv_d23;
            self.count = 2;
            self.v[0] = self.v[2];
            return;
        }
        // Inside the triangle: the shapes overlap.
        let inv_d123 = 1.0 / (d123_1 + d123_2 + d123_3);
        self.v[0].a = d123_1 * inv_d123;
        self.v[1].a = d123_2 * inv_d123;
        self.v[2].a = d123_3 * inv_d123;
        self.count = 3;
    }
}

/// `b2Distance` with `useRadii = false`: the distance between proxy A (at the identity) and proxy
/// B at `xf_b`, 0 where they overlap. `cache` seeds the search and receives the final simplex.
pub fn distance(cache: &mut SimplexCache, a: &Proxy, b: &Proxy, xf_b: Transform) -> f32 {
    let mut s = Simplex::read_cache(cache, a, b, xf_b);
    let mut save_a = [0usize; 3];
    let mut save_b = [0usize; 3];
    let mut iter = 0;
    while iter < MAX_GJK_ITERATIONS {
        // The simplex before this iteration, to detect a repeated support point (cycling).
        let save_count = s.count;
        for i in 0..save_count {
            save_a[i] = s.v[i].index_a;
            save_b[i] = s.v[i].index_b;
        }
        match s.count {
            2 => s.solve2(),
            3 => s.solve3(),
            _ => {}
        }
        // Three points: the origin is inside the triangle.
        if s.count == 3 {
            break;
        }
        let d = s.search_direction();
        // The origin is (nearly) on the simplex: overlapping or touching.
        if dot(d, d) < f32::EPSILON * f32::EPSILON {
            break;
        }
        let index_a = a.support([-d[0], -d[1]]);
        let index_b = b.support(xf_b.q.apply_t(d));
        s.v[s.count] = SimplexVertex::new(a, b, xf_b, index_a, index_b);
        iter += 1;
        let duplicate = (0..save_count).any(|i| save_a[i] == index_a && save_b[i] == index_b);
        if duplicate {
            break;
        }
        s.count += 1;
    }
    let (point_a, point_b) = s.witness_points();
    s.write_cache(cache);
    length(sub(point_a, point_b))
}

#[cfg(test)]
mod tests {
    use super::*;

    fn square(c: Vec2, angle: f32) -> (Proxy, Transform) {
        let h = 0.1;
        let p = Proxy::polygon(&[[-h, -h], [h, -h], [h, h], [-h, h]]);
        (p, Transform::from_center(c, angle, [0.0, 0.0]))
    }

    /// Point–segment, segment–segment and overlapping configurations whose distances are known
    /// in closed form, each from an empty and from a stale cache.
    #[test]
    fn gjk_finds_the_distances_of_known_configurations() {
        let edge = Proxy::edge([-1.0, 0.0], [1.0, 0.0]);
        let tilted = std::f32::consts::FRAC_PI_4;
        let cases = [
            // Face parallel to the edge: 0.5 − 0.1.
            ([0.3, 0.5], 0.0, 0.4),
            // A corner down: 0.5 − 0.1·√2.
            ([0.0, 0.5], tilted, 0.5 - 0.1 * std::f32::consts::SQRT_2),
            // Beyond the edge's end: corner (1.2 − 0.1, 0.2 − 0.1) to (1, 0).
            ([1.2, 0.2], 0.0, (0.1f32 * 0.1 + 0.1 * 0.1).sqrt()),
            // Overlapping.
            ([0.0, 0.05], 0.0, 0.0),
        ];
        let mut stale = SimplexCache::default();
        for (c, angle, want) in cases {
            let (p, xf) = square(c, angle);
            let d_fresh = distance(&mut SimplexCache::default(), &edge, &p, xf);
            let d_warm = distance(&mut stale, &edge, &p, xf);
            for d in [d_fresh, d_warm] {
                assert!((d - want).abs() < 1e-6, "{c:?} {angle}: {d} vs {want}");
            }
        }
    }
}
