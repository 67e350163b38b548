// The acting MLP's forward pass, the twin of src/backend/mlp.rs: weights and biases in one storage
// buffer in the flat layout of `MlpShape` (per layer l: W_l [out][in] row-major, then b_l [out]),
// layer sizes from `params`, ReLU on hidden layers, linear output.
// The input is act_a[0..in]; the output ends in q_cur[0..out].

// Activations four to a vec4: whole-vector reads and writes instead of per-lane dynamic
// indexing, which a SIMD-per-lane driver such as llvmpipe turns into gathers and scatters.
const MAX_W4: u32 = (MAX_W + 3u) / 4u;
var<private> act_a: array<vec4<f32>, MAX_W4>;
var<private> act_b: array<vec4<f32>, MAX_W4>;
var<private> q_cur: array<f32, MAX_A>;

// Weight j of the flat vector.
fn weight(j: u32) -> f32 {
    return weights[j >> 2u][j & 3u];
}

fn mlp_size(l: u32) -> u32 {
    return params.sizes[l / 4u][l % 4u];
}

// dst[o] = act(b[o] + Σ_i W[o][i]·src[i]) for four outputs at a time, each accumulated in input
// order i = 0, 1, … as the Rust forward does. Rows that start on a vec4 boundary (every layer
// whose `in` and offset are multiples of 4) read four weights per load.
fn mlp_layer(src: ptr<private, array<vec4<f32>, MAX_W4>>, dst: ptr<private, array<vec4<f32>, MAX_W4>>,
             inp: u32, out: u32, w_off: u32, relu: bool) {
    let b_off = w_off + inp * out;
    let aligned = ((w_off | inp) & 3u) == 0u;
    for (var o0 = 0u; o0 < out; o0 += 4u) {
        // Rows past `out` repeat the last one; their results are zeroed below.
        let r0 = w_off + min(o0, out - 1u) * inp;
        let r1 = w_off + min(o0 + 1u, out - 1u) * inp;
        let r2 = w_off + min(o0 + 2u, out - 1u) * inp;
        let r3 = w_off + min(o0 + 3u, out - 1u) * inp;
        var a0 = weight(b_off + min(o0, out - 1u));
        var a1 = weight(b_off + min(o0 + 1u, out - 1u));
        var a2 = weight(b_off + min(o0 + 2u, out - 1u));
        var a3 = weight(b_off + min(o0 + 3u, out - 1u));
        if (aligned) {
            for (var i = 0u; i < inp; i += 4u) {
                let x = (*src)[i >> 2u];
                let w0 = weights[(r0 + i) >> 2u];
                let w1 = weights[(r1 + i) >> 2u];
                let w2 = weights[(r2 + i) >> 2u];
                let w3 = weights[(r3 + i) >> 2u];
                a0 = a0 + x.x * w0.x;
                a0 = a0 + x.y * w0.y;
                a0 = a0 + x.z * w0.z;
                a0 = a0 + x.w * w0.w;
                a1 = a1 + x.x * w1.x;
                a1 = a1 + x.y * w1.y;
                a1 = a1 + x.z * w1.z;
                a1 = a1 + x.w * w1.w;
                a2 = a2 + x.x * w2.x;
                a2 = a2 + x.y * w2.y;
                a2 = a2 + x.z * w2.z;
                a2 = a2 + x.w * w2.w;
                a3 = a3 + x.x * w3.x;
                a3 = a3 + x.y * w3.y;
                a3 = a3 + x.z * w3.z;
                a3 = a3 + x.w * w3.w;
            }
        } else {
            for (var i = 0u; i < inp; i += 1u) {
                let x = (*src)[i >> 2u][i & 3u];
                a0 = a0 + x * weight(r0 + i);
                a1 = a1 + x * weight(r1 + i);
                a2 = a2 + x * weight(r2 + i);
                a3 = a3 + x * weight(r3 + i);
            }
        }
        var v = vec4<f32>(a0, a1, a2, a3);
        if (relu) {
            v = max(v, vec4<f32>(0.0));
        }
        let live = vec4<bool>(o0 < out, o0 + 1u < out, o0 + 2u < out, o0 + 3u < out);
        (*dst)[o0 >> 2u] = select(vec4<f32>(0.0), v, live);
    }
}

// The forward pass of the network in `params.sizes[0..]`: act_a holds the input; the output
// ends in q_cur[0..out].
fn mlp_forward() {
    mlp_forward_net(0u, params.num_layers, 0u);
}

// vec4s of one run's block of `weights` (fused.wgsl, docs/design.md §M): the flat vector of the
// network in `params.sizes`, padded to a multiple of 4 (`WgpuBackend::set_run_weights`).
fn mlp_run_stride4() -> u32 {
    var p = 0u;
    for (var l = 0u; l < params.num_layers; l += 1u) {
        p += mlp_size(l) * mlp_size(l + 1u) + mlp_size(l + 1u);
    }
    return (p + 3u) / 4u;
}

// The forward pass of the network whose layer sizes start at `params.sizes` entry `size_base`
// and whose weights start at weight `w_base` (the lander's actor and critic share the buffer,
// shaders/lunar_lander/act.wgsl): act_a holds the input; the output ends in q_cur[0..out].
fn mlp_forward_net(size_base: u32, nl: u32, w_base: u32) {
    var w_off = w_base;
    for (var l = 0u; l < nl; l += 1u) {
        let inp = mlp_size(size_base + l);
        let out = mlp_size(size_base + l + 1u);
        let relu = l + 1u < nl;
        if ((l & 1u) == 0u) {
            mlp_layer(&act_a, &act_b, inp, out, w_off, relu);
        } else {
            mlp_layer(&act_b, &act_a, inp, out, w_off, relu);
        }
        w_off += inp * out + out;
    }
    let n_out = mlp_size(size_base + nl);
    for (var a = 0u; a < n_out; a += 1u) {
        if ((nl & 1u) == 1u) {
            q_cur[a] = act_b[a >> 2u][a & 3u];
        } else {
            q_cur[a] = act_a[a >> 2u][a & 3u];
        }
    }
}
