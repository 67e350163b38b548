//! The acting MLP's forward pass as straight-line WGSL for one fixed [`MlpShape`], spliced into
//! the fused kernel (and a probe) on software adapters.
//!
//! Why: llvmpipe (Mesa 22.3's gallivm) runs every invocation as one lane of an 8-wide SIMD
//! program, and it cannot tell that a storage-buffer index is the same in every lane: each
//! `weights[j]` of the looped forward in `shaders/mlp.wgsl` becomes a loop over the 8 lanes with a
//! branch per lane, and each dynamically indexed private array a gather. Loaded once per dispatch
//! into `let` values (`wp0 … wpM`, vec4s of the flat vector) and read with constant indices by
//! unrolled code, the weights cost one vector reload each instead: the fused act-and-step kernel
//! went from 0.36 M to 2.35–2.55 M env steps/s at K = 32, N = 4096 and 65536 (BENCHMARKS.md).
//! The price is compile time: about a minute per pipeline on llvmpipe, most of it in LLVM's
//! coroutine pass (the 1,217 loads are each a per-lane loop); Mesa's shader cache keeps the
//! result for later runs. A module-scope private array with the same constant-index accesses
//! runs as fast but did not finish compiling in ten minutes; reading the `let`s from a uniform
//! view of the buffer compiles in ≈ 30 s but runs 20 % slower. Hence the `let`s and the text splice.
//!
//! The arithmetic is that of `shaders/mlp.wgsl` and `src/backend/mlp.rs`: per output o,
//! acc = b[o], then acc = fma(x[i], W[o][i], acc) for i = 0, 1, … in input order, ReLU on hidden
//! layers, linear output into `q_cur`.
//!
//! Real GPUs keep the looped forward: there, a uniform index is a broadcast from cache, and
//! thousands of live `let`s would spill to local memory.

use crate::backend::MlpShape;

/// Largest flat weight vector that is unrolled (6→64→64→3 has 4,867); bigger nets take the looped
/// forward, since compile time and spills grow with the unrolled code.
pub const MAX_FIXED_PARAMS: usize = 8192;

/// Marker lines in `shaders/` replaced by [`splice`].
pub const MARK_WEIGHTS: &str = "// @mlp-weights";
pub const MARK_FORWARD: &str = "// @mlp-forward";

/// Whether the fused kernel on an adapter of `device_type` unrolls `shape`.
pub fn wanted(device_type: ::wgpu::DeviceType, shape: &MlpShape) -> bool {
    device_type == ::wgpu::DeviceType::Cpu && shape.num_params() <= MAX_FIXED_PARAMS
}

/// Component `j` of the flat weight vector, as the `let` that holds it.
fn w(j: usize) -> String {
    format!("wp{}.{}", j / 4, ['x', 'y', 'z', 'w'][j % 4])
}

/// One `let` per vec4 of the flat vector, read from the run's block of the buffer (the host pads
/// each run's vector to a multiple of 4); the splice site defines `w_base4`, the block's first
/// vec4 (docs/design.md §M; a constant 0 when the program holds one run).
pub fn weights_block(shape: &MlpShape) -> String {
    let mut s = String::new();
    for c in 0..shape.num_params().div_ceil(4) {
        s.push_str(&format!("    let wp{c} = weights[w_base4 + {c}u];\n"));
    }
    s
}

/// The forward pass from `act_a[0..in]` into `q_cur[0..out]`, as a block of statements.
pub fn forward_block(shape: &MlpShape) -> String {
    let mut s = String::from("{\n");
    let n_in = shape.input();
    s.push_str(&format!(
        "    let x_in = array<vec4<f32>, {}>(",
        n_in.div_ceil(4)
    ));
    for c in 0..n_in.div_ceil(4) {
        s.push_str(&format!("{}act_a[{c}]", if c > 0 { ", " } else { "" }));
    }
    s.push_str(");\n");
    let mut xs: Vec<String> = (0..n_in)
        .map(|i| format!("x_in[{}].{}", i / 4, ['x', 'y', 'z', 'w'][i % 4]))
        .collect();
    let nl = shape.num_layers();
    for l in 0..nl {
        let (inp, out) = (shape.sizes[l], shape.sizes[l + 1]);
        let (w_off, b_off) = shape.offsets(l);
        let relu = l + 1 < nl;
        let mut next = Vec::with_capacity(out);
        for o in 0..out {
            let acc = format!("a{l}_{o}");
            s.push_str(&format!("    var {acc} = {};\n", w(b_off + o)));
            for (i, x) in xs.iter().enumerate() {
                s.push_str(&format!(
                    "    {acc} = fma({x}, {}, {acc});\n",
                    w(w_off + o * inp + i)
                ));
            }
            if relu {
                s.push_str(&format!("    let h{l}_{o} = max({acc}, 0.0);\n"));
                next.push(format!("h{l}_{o}"));
            } else {
                next.push(acc);
            }
        }
        xs = next;
    }
    for (a, x) in xs.iter().enumerate() {
        s.push_str(&format!("    q_cur[{a}] = {x};\n"));
    }
    s.push_str("}\n");
    s
}

/// Replace the markers of `src`: with the unrolled code for `shape`, or (None) with the looped
/// forward of `shaders/mlp.wgsl`, both on the weights from vec4 `w_base4` on.
pub fn splice(src: &str, shape: Option<&MlpShape>) -> String {
    let (weights, forward) = match shape {
        Some(sh) => (weights_block(sh), forward_block(sh)),
        None => (
            String::new(),
            "mlp_forward_net(0u, params.num_layers, 4u * w_base4);".to_string(),
        ),
    };
    src.replace(MARK_WEIGHTS, &weights)
        .replace(MARK_FORWARD, &forward)
}

#[cfg(test)]
mod tests {
    use super::*;

    #[test]
    fn unrolled_forward_reads_every_weight_once_in_input_order() {
        let shape = MlpShape::new(vec![2, 3, 1]);
        let f = forward_block(&shape);
        // 2·3 + 3·1 multiply-adds, one per weight.
        assert_eq!(f.matches("fma(").count(), 9);
        // Layer 0, output 1: bias b[1] (flat 7), then W[1][0] (flat 2) before W[1][1] (flat 3).
        let b = f.find("var a0_1 = wp1.w;").expect("bias of output 1");
        let w0 = f
            .find("a0_1 = fma(x_in[0].x, wp0.z, a0_1);")
            .expect("W[1][0]");
        let w1 = f
            .find("a0_1 = fma(x_in[0].y, wp0.w, a0_1);")
            .expect("W[1][1]");
        assert!(b < w0 && w0 < w1);
        // Hidden ReLU, linear output.
        assert!(f.contains("let h0_2 = max(a0_2, 0.0);"));
        assert!(f.contains("q_cur[0] = a1_0;"));
        // 2·3 + 3 + 3 + 1 = 13 weights → 4 vec4 lets.
        assert_eq!(weights_block(&shape).lines().count(), 4);
    }

    #[test]
    fn splice_without_shape_keeps_the_looped_forward() {
        let src = format!("a\n{MARK_WEIGHTS}\nb\n{MARK_FORWARD}\n");
        let out = splice(&src, None);
        assert!(out.contains("mlp_forward_net(0u, params.num_layers, 4u * w_base4);"));
        assert!(!out.contains("@mlp"));
    }
}
