// The acting MLP's forward pass, the twin of src/backend/mlp.rs: weights and biases in one storage
// buffer in the flat layout of `MlpShape` (per layer l: W_l [out][in] row-major, then b_l [out]),
// layer sizes from the uniform, ReLU on hidden layers, linear output.
// The input is act_a[0..in]; the output ends in q_cur[0..out].

var<private> act_a: array<f32, MAX_W>;
var<private> act_b: array<f32, MAX_W>;
var<private> q_cur: array<f32, MAX_A>;

// Weight j of the flat vector.
fn weight(j: u32) -> f32 {
    return weights[j >> 2u][j & 3u];
}

fn mlp_size(l: u32) -> u32 {
    return params.sizes[l / 4u][l % 4u];
}

// dst[o] = act(b[o] + Σ_i W[o][i]·src[i]), accumulated in input order as the Rust forward does.
fn mlp_layer(src: ptr<private, array<f32, MAX_W>>, dst: ptr<private, array<f32, MAX_W>>,
             inp: u32, out: u32, w_off: u32, relu: bool) {
    let b_off = w_off + inp * out;
    for (var o = 0u; o < out; o += 1u) {
        var acc = weight(b_off + o);
        let row = w_off + o * inp;
        var i = 0u;
        if ((row & 3u) == 0u) {
            // Aligned row: eight weights in two vec4 loads (a SIMD-per-lane driver such as
            // llvmpipe pays per load and per loop iteration); same order of additions.
            for (; i + 8u <= inp; i += 8u) {
                let w0 = weights[(row + i) >> 2u];
                let w1 = weights[((row + i) >> 2u) + 1u];
                acc = acc + (*src)[i] * w0.x;
                acc = acc + (*src)[i + 1u] * w0.y;
                acc = acc + (*src)[i + 2u] * w0.z;
                acc = acc + (*src)[i + 3u] * w0.w;
                acc = acc + (*src)[i + 4u] * w1.x;
                acc = acc + (*src)[i + 5u] * w1.y;
                acc = acc + (*src)[i + 6u] * w1.z;
                acc = acc + (*src)[i + 7u] * w1.w;
            }
        }
        for (; i < inp; i += 1u) {
            acc = acc + (*src)[i] * weight(row + i);
        }
        (*dst)[o] = select(acc, max(acc, 0.0), relu);
    }
}

fn mlp_forward() {
    let nl = params.num_layers;
    var w_off = 0u;
    for (var l = 0u; l < nl; l += 1u) {
        let inp = mlp_size(l);
        let out = mlp_size(l + 1u);
        let relu = l + 1u < nl;
        if ((l & 1u) == 0u) {
            mlp_layer(&act_a, &act_b, inp, out, w_off, relu);
        } else {
            mlp_layer(&act_b, &act_a, inp, out, w_off, relu);
        }
        w_off += inp * out + out;
    }
    let n_out = mlp_size(nl);
    for (var a = 0u; a < n_out; a += 1u) {
        if ((nl & 1u) == 1u) {
            q_cur[a] = act_b[a];
        } else {
            q_cur[a] = act_a[a];
        }
    }
}
