//! The acting MLP's forward pass on the CPU (design.md §Data flow: "the same forward exists in Rust
//! for the CPU backend"), mirrored by `shaders/mlp.wgsl` and held against candle's forward.
//!
//! Layout of the flat weight vector: [`MlpShape`] (per layer W `[out][in]` row-major, then b).
//! For speed the weights are kept transposed (`[in][out_pad]`, out padded to a multiple of
//! [`LANES`]) so the inner loop runs over contiguous outputs: for a block of [`ROWS`] inputs and
//! [`LANES`] outputs the accumulators stay in registers, each weight load is reused [`ROWS`] times,
//! and the loop runs as AVX-512 or AVX2/FMA kernels (selected at run time, the same bits) or
//! vectorises to plain SSE2.

use super::MlpShape;

/// Outputs per register block (two AVX2 vectors of f32, one AVX-512 vector).
pub const LANES: usize = 16;
/// Input rows per register block.
pub const ROWS: usize = 4;

/// Why a weight vector does not fit a shape.
#[derive(Debug, thiserror::Error, PartialEq)]
pub enum MlpError {
    #[error("MLP shape {0:?} needs at least an input and an output size, all > 0")]
    BadShape(Vec<usize>),
    #[error("weight vector has {got} values but MLP shape {sizes:?} needs {want}")]
    WrongLength {
        sizes: Vec<usize>,
        want: usize,
        got: usize,
    },
    #[error("weight {index} of the flat vector is not finite ({value})")]
    NotFinite { index: usize, value: f32 },
}

/// Check a shape: ≥ 2 sizes, none zero.
pub fn check_shape(shape: &MlpShape) -> Result<(), MlpError> {
    if shape.sizes.len() < 2 || shape.sizes.contains(&0) {
        return Err(MlpError::BadShape(shape.sizes.clone()));
    }
    Ok(())
}

/// Check a flat weight vector against a shape (length, finiteness).
pub fn check_weights(shape: &MlpShape, flat: &[f32]) -> Result<(), MlpError> {
    check_shape(shape)?;
    if flat.len() != shape.num_params() {
        return Err(MlpError::WrongLength {
            sizes: shape.sizes.clone(),
            want: shape.num_params(),
            got: flat.len(),
        });
    }
    if let Some((index, &value)) = flat.iter().enumerate().find(|(_, v)| !v.is_finite()) {
        return Err(MlpError::NotFinite { index, value });
    }
    Ok(())
}

/// Deterministic initial weights: PyTorch's `nn.Linear` default (kaiming-uniform with a = √5,
/// i.e. U(−1/√fan_in, 1/√fan_in) for W, and the same bound for b), drawn from `rng` so a seed
/// fixes the network and every backend starts from the same one: value k of layer l (W then b)
/// is word k % 4 of the call (l, k / 4, Init, 0).
pub fn init_weights(shape: &MlpShape, rng: &crate::rng::Philox) -> Vec<f32> {
    let mut flat = vec![0.0f32; shape.num_params()];
    for l in 0..shape.num_layers() {
        let (w_off, b_off) = shape.offsets(l);
        let bound = 1.0 / (shape.sizes[l] as f32).sqrt();
        let end = b_off + shape.sizes[l + 1];
        for (j, idx) in (w_off..end).enumerate() {
            let u = rng.uniform4(l as u32, (j / 4) as u32, crate::rng::Purpose::Init, 0)[j % 4];
            flat[idx] = (2.0 * u - 1.0) * bound;
        }
    }
    flat
}

struct Layer {
    inp: usize,
    out_pad: usize,
    /// `[inp][out_pad]`, zero in the padding.
    wt: Vec<f32>,
    /// `[out_pad]`.
    bias: Vec<f32>,
    relu: bool,
}

/// The MLP with weights laid out for the blocked forward.
pub struct MlpCpu {
    shape: MlpShape,
    layers: Vec<Layer>,
    max_pad: usize,
}

/// Per-thread activations of one chunk of rows.
#[derive(Default)]
pub struct Scratch {
    a: Vec<f32>,
    b: Vec<f32>,
}

impl MlpCpu {
    /// Build from the flat layout of [`MlpShape`] (checked).
    pub fn new(shape: &MlpShape, flat: &[f32]) -> Result<Self, MlpError> {
        check_weights(shape, flat)?;
        let nl = shape.num_layers();
        let mut layers = Vec::with_capacity(nl);
        for l in 0..nl {
            let (inp, out) = (shape.sizes[l], shape.sizes[l + 1]);
            let out_pad = out.div_ceil(LANES) * LANES;
            let (w_off, b_off) = shape.offsets(l);
            let mut wt = vec![0.0f32; inp * out_pad];
            for o in 0..out {
                for i in 0..inp {
                    wt[i * out_pad + o] = flat[w_off + o * inp + i];
                }
            }
            let mut bias = vec![0.0f32; out_pad];
            bias[..out].copy_from_slice(&flat[b_off..b_off + out]);
            layers.push(Layer {
                inp,
                out_pad,
                wt,
                bias,
                relu: l + 1 < nl,
            });
        }
        let max_pad = layers.iter().map(|l| l.out_pad).max().unwrap_or(LANES);
        Ok(Self {
            shape: shape.clone(),
            layers,
            max_pad,
        })
    }

    pub fn shape(&self) -> &MlpShape {
        &self.shape
    }

    /// Forward `rows` inputs `x` (`[rows × in]`) into `q` (`[rows × out]`).
    pub fn forward(&self, x: &[f32], rows: usize, q: &mut [f32], s: &mut Scratch) {
        let inp = self.shape.input();
        let out = self.shape.output();
        assert!(
            x.len() >= rows * inp && q.len() >= rows * out,
            "forward: buffers too short"
        );
        // Rows padded to a multiple of ROWS (zeros), so every register block is full.
        let rows_pad = rows.div_ceil(ROWS) * ROWS;
        let need = rows_pad * self.max_pad.max(inp);
        if s.a.len() < need {
            s.a.resize(need, 0.0);
            s.b.resize(need, 0.0);
        }
        s.a[..rows * inp].copy_from_slice(&x[..rows * inp]);
        s.a[rows * inp..rows_pad * inp].fill(0.0);
        let mut stride = inp;
        let mut in_a = true;
        for layer in &self.layers {
            let (src, dst) = if in_a {
                (&s.a[..], &mut s.b[..])
            } else {
                (&s.b[..], &mut s.a[..])
            };
            layer_forward(layer, src, stride, rows_pad, dst);
            stride = layer.out_pad;
            in_a = !in_a;
        }
        let last = &self.layers[self.layers.len() - 1];
        let res = if in_a { &s.a } else { &s.b };
        for r in 0..rows {
            q[r * out..(r + 1) * out]
                .copy_from_slice(&res[r * last.out_pad..r * last.out_pad + out]);
        }
    }
}

/// One layer over `rows` rows (a multiple of [`ROWS`]): dst[r][o] = act(b[o] + Σ_i src[r][i]·W[o][i]),
/// accumulated in input order i = 0, 1, … (as `shaders/mlp.wgsl` does).
fn layer_forward(layer: &Layer, src: &[f32], stride: usize, rows: usize, dst: &mut [f32]) {
    debug_assert!(rows.is_multiple_of(ROWS));
    assert!(src.len() >= rows * stride && dst.len() >= rows * layer.out_pad && stride >= layer.inp);
    #[cfg(target_arch = "x86_64")]
    {
        if crate::parallel::has_avx512f() {
            // SAFETY: AVX-512F is present (checked just above); the bounds were asserted.
            unsafe { layer_avx512(layer, src, stride, rows, dst) };
            return;
        }
        if crate::parallel::has_avx2_fma() {
            // SAFETY: AVX2 and FMA are present (checked just above); the bounds were asserted.
            unsafe { layer_avx2(layer, src, stride, rows, dst) };
            return;
        }
    }
    layer_scalar(layer, src, stride, rows, dst);
}

fn layer_scalar(layer: &Layer, src: &[f32], stride: usize, rows: usize, dst: &mut [f32]) {
    let (inp, out_pad) = (layer.inp, layer.out_pad);
    for r in 0..rows {
        let d = &mut dst[r * out_pad..(r + 1) * out_pad];
        d.copy_from_slice(&layer.bias);
        for i in 0..inp {
            let xv = src[r * stride + i];
            let w = &layer.wt[i * out_pad..(i + 1) * out_pad];
            for (dv, &wv) in d.iter_mut().zip(w) {
                *dv += xv * wv;
            }
        }
        if layer.relu {
            for dv in d.iter_mut() {
                *dv = dv.max(0.0);
            }
        }
    }
}

/// The AVX2 + FMA kernel: a [`ROWS`] × [`LANES`] block of accumulators (8 ymm registers) per
/// step of i, one broadcast of x per row and two weight loads reused by all rows.
#[cfg(target_arch = "x86_64")]
#[target_feature(enable = "avx2,fma")]
unsafe fn layer_avx2(layer: &Layer, src: &[f32], stride: usize, rows: usize, dst: &mut [f32]) {
    use std::arch::x86_64::*;
    let (inp, out_pad) = (layer.inp, layer.out_pad);
    let wt = layer.wt.as_ptr();
    let bias = layer.bias.as_ptr();
    let sp = src.as_ptr();
    let dp = dst.as_mut_ptr();
    let zero = _mm256_setzero_ps();
    for r0 in (0..rows).step_by(ROWS) {
        for ob in (0..out_pad).step_by(LANES) {
            // SAFETY (all pointer arithmetic below): r0 + 3 < rows, ob + 16 ≤ out_pad,
            // i < inp ≤ stride, and the slices hold rows·stride, rows·out_pad, inp·out_pad.
            let b0 = _mm256_loadu_ps(bias.add(ob));
            let b1 = _mm256_loadu_ps(bias.add(ob + 8));
            let mut acc = [[b0, b1]; ROWS];
            for i in 0..inp {
                let w0 = _mm256_loadu_ps(wt.add(i * out_pad + ob));
                let w1 = _mm256_loadu_ps(wt.add(i * out_pad + ob + 8));
                for (r, a) in acc.iter_mut().enumerate() {
                    let xv = _mm256_broadcast_ss(&*sp.add((r0 + r) * stride + i));
                    a[0] = _mm256_fmadd_ps(xv, w0, a[0]);
                    a[1] = _mm256_fmadd_ps(xv, w1, a[1]);
                }
            }
            for (r, a) in acc.iter().enumerate() {
                let (mut v0, mut v1) = (a[0], a[1]);
                if layer.relu {
                    v0 = _mm256_max_ps(v0, zero);
                    v1 = _mm256_max_ps(v1, zero);
                }
                let d = dp.add((r0 + r) * out_pad + ob);
                _mm256_storeu_ps(d, v0);
                _mm256_storeu_ps(d.add(8), v1);
            }
        }
    }
}

/// The AVX-512 kernel: [`layer_avx2`]'s arithmetic lane for lane (bias, then one FMA per input
/// in input order, then ReLU), so its outputs are the same bits; a 512-bit register holds all
/// [`LANES`] outputs of a block, and a CPU with full-width 512-bit units (AMD Zen 5, Intel
/// server cores) runs twice the FMAs per cycle. Blocks of 2·[`LANES`] outputs where the padded
/// width allows keep 8 accumulators in flight (an FMA's latency over its throughput), as the
/// AVX2 kernel does.
#[cfg(target_arch = "x86_64")]
#[target_feature(enable = "avx512f")]
unsafe fn layer_avx512(layer: &Layer, src: &[f32], stride: usize, rows: usize, dst: &mut [f32]) {
    use std::arch::x86_64::*;
    let (inp, out_pad) = (layer.inp, layer.out_pad);
    let wt = layer.wt.as_ptr();
    let bias = layer.bias.as_ptr();
    let sp = src.as_ptr();
    let dp = dst.as_mut_ptr();
    let zero = _mm512_setzero_ps();
    for r0 in (0..rows).step_by(ROWS) {
        let mut ob = 0;
        while ob + 2 * LANES <= out_pad {
            // SAFETY (all pointer arithmetic below): r0 + 3 < rows, ob + 32 ≤ out_pad,
            // i < inp ≤ stride, and the slices hold rows·stride, rows·out_pad, inp·out_pad.
            let b0 = _mm512_loadu_ps(bias.add(ob));
            let b1 = _mm512_loadu_ps(bias.add(ob + LANES));
            let mut acc = [[b0, b1]; ROWS];
            for i in 0..inp {
                let w0 = _mm512_loadu_ps(wt.add(i * out_pad + ob));
                let w1 = _mm512_loadu_ps(wt.add(i * out_pad + ob + LANES));
                for (r, a) in acc.iter_mut().enumerate() {
                    let xv = _mm512_set1_ps(*sp.add((r0 + r) * stride + i));
                    a[0] = _mm512_fmadd_ps(xv, w0, a[0]);
                    a[1] = _mm512_fmadd_ps(xv, w1, a[1]);
                }
            }
            for (r, a) in acc.iter().enumerate() {
                let (mut v0, mut v1) = (a[0], a[1]);
                if layer.relu {
                    v0 = _mm512_max_ps(v0, zero);
                    v1 = _mm512_max_ps(v1, zero);
                }
                let d = dp.add((r0 + r) * out_pad + ob);
                _mm512_storeu_ps(d, v0);
                _mm512_storeu_ps(d.add(LANES), v1);
            }
            ob += 2 * LANES;
        }
        if ob < out_pad {
            // SAFETY: as above, with ob + 16 = out_pad (out_pad is a multiple of LANES).
            let mut acc = [_mm512_loadu_ps(bias.add(ob)); ROWS];
            for i in 0..inp {
                let w = _mm512_loadu_ps(wt.add(i * out_pad + ob));
                for (r, a) in acc.iter_mut().enumerate() {
                    let xv = _mm512_set1_ps(*sp.add((r0 + r) * stride + i));
                    *a = _mm512_fmadd_ps(xv, w, *a);
                }
            }
            for (r, a) in acc.iter().enumerate() {
                let v = if layer.relu {
                    _mm512_max_ps(*a, zero)
                } else {
                    *a
                };
                _mm512_storeu_ps(dp.add((r0 + r) * out_pad + ob), v);
            }
        }
    }
}

/// Plain reference forward (f64 accumulation), for tests.
pub fn forward_reference(shape: &MlpShape, flat: &[f32], x: &[f32]) -> Vec<f32> {
    let mut cur: Vec<f64> = x.iter().map(|&v| v as f64).collect();
    for l in 0..shape.num_layers() {
        let (inp, out) = (shape.sizes[l], shape.sizes[l + 1]);
        let (w_off, b_off) = shape.offsets(l);
        let mut next = vec![0.0f64; out];
        for o in 0..out {
            let mut s = flat[b_off + o] as f64;
            for i in 0..inp {
                s += flat[w_off + o * inp + i] as f64 * cur[i];
            }
            next[o] = if l + 1 < shape.num_layers() {
                s.max(0.0)
            } else {
                s
            };
        }
        cur = next;
    }
    cur.into_iter().map(|v| v as f32).collect()
}

#[cfg(test)]
mod tests {
    use super::*;

    #[test]
    fn blocked_forward_matches_reference() {
        for sizes in [vec![6, 64, 64, 3], vec![6, 10, 7, 33, 3]] {
            let shape = MlpShape::new(sizes);
            let flat = init_weights(&shape, &crate::rng::Philox::new(11));
            let net = MlpCpu::new(&shape, &flat).unwrap();
            let rows = 13; // not a multiple of ROWS: exercises the padded tail block
            let rng = crate::rng::Philox::new(5);
            let x: Vec<f32> = (0..rows * 6)
                .map(|j| 4.0 * rng.uniform4(j as u32, 0, crate::rng::Purpose::Init, 1)[0] - 2.0)
                .collect();
            let mut q = vec![0.0; rows * 3];
            net.forward(&x, rows, &mut q, &mut Scratch::default());
            for r in 0..rows {
                let want = forward_reference(&shape, &flat, &x[r * 6..(r + 1) * 6]);
                for a in 0..3 {
                    let (g, w) = (q[r * 3 + a], want[a]);
                    assert!(
                        (g - w).abs() <= 1e-5 * w.abs().max(1e-3),
                        "{:?} row {r} a {a}: {g} vs {w}",
                        shape.sizes
                    );
                }
            }
        }
    }

    /// The AVX-512 kernel gives the AVX2 kernel's bits (the same FMAs in the same order), so
    /// the CPU backend's actions do not depend on which of the two it picked; odd widths
    /// exercise its single-register tail block and the padding.
    #[cfg(target_arch = "x86_64")]
    #[test]
    fn the_avx512_kernel_gives_the_avx2_bits() {
        if !(crate::parallel::has_avx2_fma() && crate::parallel::has_avx512f()) {
            println!("skipped: this CPU lacks AVX2+FMA or AVX-512F");
            return;
        }
        for sizes in [vec![6, 64, 64, 3], vec![6, 10, 7, 33, 3], vec![5, 48, 17]] {
            let shape = MlpShape::new(sizes);
            let flat = init_weights(&shape, &crate::rng::Philox::new(3));
            let net = MlpCpu::new(&shape, &flat).unwrap();
            let (inp, rows) = (shape.input(), 12);
            let rng = crate::rng::Philox::new(8);
            let x: Vec<f32> = (0..rows * inp)
                .map(|j| 4.0 * rng.uniform4(j as u32, 0, crate::rng::Purpose::Init, 1)[0] - 2.0)
                .collect();
            let run = |wide: bool| {
                let mut cur = x.clone();
                let mut stride = inp;
                for layer in &net.layers {
                    let mut next = vec![0.0f32; rows * layer.out_pad];
                    // SAFETY: both feature sets are present (checked above); `next` holds
                    // rows·out_pad and `cur` rows·stride values.
                    unsafe {
                        if wide {
                            layer_avx512(layer, &cur, stride, rows, &mut next);
                        } else {
                            layer_avx2(layer, &cur, stride, rows, &mut next);
                        }
                    }
                    (cur, stride) = (next, layer.out_pad);
                }
                cur.iter().map(|v| v.to_bits()).collect::<Vec<u32>>()
            };
            assert_eq!(run(true), run(false), "{:?}", shape.sizes);
        }
    }

    #[test]
    fn bad_weights_are_errors() {
        let shape = MlpShape::new(vec![6, 4, 3]);
        assert!(matches!(
            MlpCpu::new(&shape, &[0.0; 5]),
            Err(MlpError::WrongLength {
                want: 43,
                got: 5,
                ..
            })
        ));
        let mut w = vec![0.0; 43];
        w[7] = f32::NAN;
        assert!(matches!(
            MlpCpu::new(&shape, &w),
            Err(MlpError::NotFinite { index: 7, .. })
        ));
        assert!(check_shape(&MlpShape::new(vec![6])).is_err());
    }
}
