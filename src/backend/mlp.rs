//! The acting MLP's forward pass on the CPU (design.md §Data flow: "the same forward exists in Rust
//! for the CPU backend"), mirrored by `shaders/mlp.wgsl` and held against candle's forward.
//!
//! Layout of the flat weight vector: [`MlpShape`] (per layer W `[out][in]` row-major, then b).
//! For speed the weights are kept transposed (`[in][out_pad]`, out padded to a multiple of
//! [`LANES`]) so the inner loop runs over contiguous outputs: for a block of [`ROWS`] inputs and
//! [`LANES`] outputs the accumulators stay in registers, each weight load is reused [`ROWS`] times,
//! and the loop vectorises to AVX2/FMA (selected at run time) or plain SSE2.

use super::MlpShape;

/// Outputs per register block (two AVX2 vectors of f32).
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

/// Deterministic initial weights (PyTorch/candle `Linear` default: U(−1/√in, 1/√in) for W and b),
/// drawn from the run's generator with `Purpose::Init` so every backend starts from the same net.
pub fn init_weights(shape: &MlpShape, seed: u64) -> Vec<f32> {
    let rng = crate::rng::Philox::new(seed);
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
    out: usize,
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
                out,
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
        #[cfg(target_arch = "x86_64")]
        {
            if std::arch::is_x86_feature_detected!("avx2")
                && std::arch::is_x86_feature_detected!("fma")
            {
                // SAFETY: the CPU supports AVX2 and FMA (checked just above).
                unsafe { self.forward_avx2(x, rows, q, s) };
                return;
            }
        }
        self.forward_impl::<false>(x, rows, q, s);
    }

    #[cfg(target_arch = "x86_64")]
    #[target_feature(enable = "avx2,fma")]
    fn forward_avx2(&self, x: &[f32], rows: usize, q: &mut [f32], s: &mut Scratch) {
        self.forward_impl::<true>(x, rows, q, s);
    }

    #[inline(always)]
    fn forward_impl<const FMA: bool>(
        &self,
        x: &[f32],
        rows: usize,
        q: &mut [f32],
        s: &mut Scratch,
    ) {
        let need = rows.div_ceil(ROWS) * ROWS * self.max_pad;
        if s.a.len() < need {
            s.a.resize(need, 0.0);
            s.b.resize(need, 0.0);
        }
        let nl = self.layers.len();
        // Input rows are read with stride `in`; hidden activations with stride `out_pad`.
        let mut src_is_x = true;
        let mut src_stride = self.shape.input();
        for (l, layer) in self.layers.iter().enumerate() {
            let (src, dst): (&[f32], &mut Vec<f32>) = if src_is_x {
                (x, &mut s.a)
            } else if l % 2 == 1 {
                (&s.a, &mut s.b)
            } else {
                (&s.b, &mut s.a)
            };
            layer_forward::<FMA>(layer, src, src_stride, rows, dst);
            src_is_x = false;
            src_stride = layer.out_pad;
        }
        let last = &self.layers[nl - 1];
        let out = if nl % 2 == 1 { &s.a } else { &s.b };
        for r in 0..rows {
            q[r * last.out..(r + 1) * last.out]
                .copy_from_slice(&out[r * last.out_pad..r * last.out_pad + last.out]);
        }
    }
}

/// One layer over `rows` rows: dst[r][o] = act(b[o] + Σ_i src[r][i]·W[o][i]).
#[inline(always)]
fn layer_forward<const FMA: bool>(
    layer: &Layer,
    src: &[f32],
    stride: usize,
    rows: usize,
    dst: &mut [f32],
) {
    let (inp, out_pad) = (layer.inp, layer.out_pad);
    let full = rows / ROWS * ROWS;
    let mut r0 = 0;
    while r0 < rows {
        let nr = if r0 < full { ROWS } else { rows - r0 };
        for ob in (0..out_pad).step_by(LANES) {
            let mut acc = [[0.0f32; LANES]; ROWS];
            for row in acc.iter_mut() {
                row.copy_from_slice(&layer.bias[ob..ob + LANES]);
            }
            for i in 0..inp {
                let w: &[f32; LANES] = layer.wt[i * out_pad + ob..i * out_pad + ob + LANES]
                    .try_into()
                    .expect("LANES-wide weight block");
                for (r, row) in acc.iter_mut().enumerate() {
                    // Rows past `nr` read row r0 again (in bounds) and are discarded below.
                    let xr = src[(r0 + if r < nr { r } else { 0 }) * stride + i];
                    for l in 0..LANES {
                        row[l] = if FMA {
                            xr.mul_add(w[l], row[l])
                        } else {
                            row[l] + xr * w[l]
                        };
                    }
                }
            }
            for (r, row) in acc.iter().enumerate().take(nr) {
                let d = &mut dst[(r0 + r) * out_pad + ob..(r0 + r) * out_pad + ob + LANES];
                for l in 0..LANES {
                    d[l] = if layer.relu { row[l].max(0.0) } else { row[l] };
                }
            }
        }
        r0 += nr;
    }
    let _ = layer.out;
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
        let shape = MlpShape::new(vec![6, 64, 64, 3]);
        let flat = init_weights(&shape, 11);
        let net = MlpCpu::new(&shape, &flat).unwrap();
        let rows = 13; // not a multiple of ROWS: exercises the tail block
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
                    "row {r} a {a}: {g} vs {w}"
                );
            }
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
