// Twin of `Terrain::from_heights` in src/envs/lunar_lander/physics/world.rs (kept apart from
// world.wgsl because it is the one f64 part of the scene): from the 12 raw `uniform(0, H/2)`
// draws, the helipad overwrite, the 0.33 smoothing with Python's wrap-around at index −1, and the
// chunk x positions, in f64 as Gymnasium computes them, then rounded to f32 as Box2D stores them.
// The draws come from Philox and always lie in [0, H/2), so there is no error case here.

fn terrain_from_heights(heights: array<f64, 12>) -> Terrain {
    var height = heights;
    for (var i = CHUNKS / 2u - 2u; i <= CHUNKS / 2u + 2u; i += 1u) {
        height[i] = HELIPAD_Y;
    }
    let n = CHUNKS + 1u;
    var smooth_y: array<f64, 11>;
    var chunk_x: array<f64, 11>;
    for (var i = 0u; i < CHUNKS; i += 1u) {
        smooth_y[i] = 0.33lf * (height[(i + n - 1u) % n] + height[i] + height[i + 1u]);
        chunk_x[i] = LUNAR_W / (f64(CHUNKS) - 1.0lf) * f64(i);
    }
    var t: Terrain;
    t.edges[0] = array<vec2<f32>, 2>(vec2<f32>(0.0, 0.0), vec2<f32>(LUNAR_W_F32, 0.0));
    t.friction[0] = 0.2;
    for (var i = 0u; i < CHUNKS - 1u; i += 1u) {
        t.edges[i + 1u] = array<vec2<f32>, 2>(
            vec2<f32>(f32(chunk_x[i]), f32(smooth_y[i])),
            vec2<f32>(f32(chunk_x[i + 1u]), f32(smooth_y[i + 1u])),
        );
        t.friction[i + 1u] = 0.1;
    }
    for (var e = 0u; e < NUM_EDGES; e += 1u) {
        let v1 = t.edges[e][0];
        let v2 = t.edges[e][1];
        let r = POLYGON_RADIUS;
        // Rust's f32::min / max: the same as `select` for the finite values here.
        let tight = Aabb(
            vec2<f32>(select(v2.x, v1.x, v1.x < v2.x) - r, select(v2.y, v1.y, v1.y < v2.y) - r),
            vec2<f32>(select(v2.x, v1.x, v1.x > v2.x) + r, select(v2.y, v1.y, v1.y > v2.y) + r),
        );
        t.fat[e] = aabb_fattened(tight);
    }
    return t;
}
