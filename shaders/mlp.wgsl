// The acting MLP's forward pass, the twin of src/backend/mlp.rs: weights and biases in one storage
// buffer in the flat layout of `MlpShape` (per layer l: W_l [out][in] row-major, then b_l [out]),
// layer sizes from the uniform, ReLU on hidden layers, linear output.
// The input is act_a[0..in]; the output ends in q_cur[0..out].

var<private> act_a: array<f32, MAX_W>;
var<private> act_b: array<f32, MAX_W>;
var<private> q_cur: array<f32, MAX_A>;

fn mlp_size(l: u32) -> u32 {
    return params.sizes[l / 4u][l % 4u];
}

// dst[o] = act(b[o] + Σ_i W[o][i]·src[i]), accumulated in input order as the Rust forward does.
fn mlp_layer(src: ptr<private, array<f32, MAX_W>>, dst: ptr<private, array<f32, MAX_W>>,
             inp: u32, out: u32, w_off: u32, relu: bool) {
    let b_off = w_off + inp * out;
    for (var o = 0u; o < out; o += 1u) {
        var acc = weights[b_off + o];
        let row = w_off + o * inp;
        // Unrolled by 8 (same order of additions): a SIMD-per-lane driver such as llvmpipe pays
        // a large fixed cost per loop iteration.
        var i = 0u;
        for (; i + 8u <= inp; i += 8u) {
            acc = acc + (*src)[i] * weights[row + i];
            acc = acc + (*src)[i + 1u] * weights[row + i + 1u];
            acc = acc + (*src)[i + 2u] * weights[row + i + 2u];
            acc = acc + (*src)[i + 3u] * weights[row + i + 3u];
            acc = acc + (*src)[i + 4u] * weights[row + i + 4u];
            acc = acc + (*src)[i + 5u] * weights[row + i + 5u];
            acc = acc + (*src)[i + 6u] * weights[row + i + 6u];
            acc = acc + (*src)[i + 7u] * weights[row + i + 7u];
        }
        for (; i < inp; i += 1u) {
            acc = acc + (*src)[i] * weights[row + i];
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
