//! The stacked Q-network forward (`nets::forward_stacked`) as one candle op with its own
//! backward: S networks as the rows of a flat `[S, P]` parameter tensor, feature-major inputs
//! `[S, in, B]`, one batched matmul per layer.
//!
//! Why one op: written as candle's own graph, each layer reads W and b out of the flat rows with
//! `narrow`, and candle's backward of every node adds its gradient into a zeroed tensor of the
//! argument's size — for each of the six narrows a zeroed `[S, P]`, a concatenation and an add
//! of that size, beside the zeroed tensors and adds of every bias, matmul and ReLU node. Here the
//! backward writes each layer's dW and db straight into one flat `[S, P]` gradient and hands
//! the next layer down its gradient without the zero-and-add. The arithmetic is the graph's, op
//! for op in the same order (`tests` holds the two to the bit): W·h, + b, ReLU forward; then
//! per layer from the last, the ReLU mask, dW = g·hᵀ, db = Σ_B g, g ← Wᵀ·g.

use super::nets::{relu_backward, relu_forward};
use crate::backend::MlpShape;
use candle_core::cpu::kernels::VecOps;
use candle_core::{CpuStorage, Layout, Shape, Storage, Tensor};
use std::sync::Mutex;

/// `forward_stacked` of `shape` as a candle op on (params `[S, P]`, x `[S, in, B]`). It keeps
/// what its backward reads besides its two arguments (each hidden layer's pre-activation and
/// output) from its forward.
pub(super) struct StackedMlp {
    shape: MlpShape,
    saved: Mutex<Option<Saved>>,
}

/// Per hidden layer: its pre-activation `[S, out, B]` (where ReLU's gradient passes) and its
/// output, the next layer's input. W and the first layer's input are the op's arguments.
struct Saved {
    pre: Vec<Vec<f32>>,
    hidden: Vec<Vec<f32>>,
}

impl StackedMlp {
    pub(super) fn new(shape: &MlpShape) -> Self {
        Self {
            shape: shape.clone(),
            saved: Mutex::new(None),
        }
    }

    /// (S, P, B) of the operands, checked against the shape.
    fn dims(&self, params: &[usize], x: &[usize]) -> candle_core::Result<(usize, usize, usize)> {
        let p = self.shape.num_params();
        match (params, x) {
            (&[s, pp], &[s2, d, n]) if pp == p && s2 == s && d == self.shape.input() => {
                Ok((s, p, n))
            }
            _ => Err(candle_core::Error::Msg(format!(
                "stacked forward of {:?}: parameters {params:?} and inputs {x:?} \
                 (want [S, {p}] and [S, {}, B])",
                self.shape.sizes,
                self.shape.input()
            ))),
        }
    }
}

/// The contiguous values of a CPU operand.
fn values<'a>(s: &'a CpuStorage, l: &Layout, what: &str) -> candle_core::Result<&'a [f32]> {
    let Some((o0, o1)) = l.contiguous_offsets() else {
        return Err(candle_core::Error::Msg(format!(
            "stacked forward: non-contiguous {what}"
        )));
    };
    Ok(&s.as_slice::<f32>()?[o0..o1])
}

/// The contiguous CPU values behind a tensor's storage guard.
fn tensor_values<'a>(
    storage: &'a Storage,
    l: &Layout,
    what: &str,
) -> candle_core::Result<&'a [f32]> {
    match storage {
        Storage::Cpu(c) => values(c, l, what),
        _ => Err(candle_core::Error::Msg(format!(
            "stacked forward: {what} not on the CPU"
        ))),
    }
}

/// One operand of [`batched_matmul`]: item r's element (i, j) is
/// `data[r·batch + i·rs + j·cs]` (candle's row and column strides).
#[derive(Clone, Copy)]
struct Strided<'a> {
    data: &'a [f32],
    batch: usize,
    rs: usize,
    cs: usize,
}

impl Strided<'_> {
    /// Whether S items of `rows × cols` lie inside `data`.
    fn holds(&self, s: usize, rows: usize, cols: usize) -> bool {
        s > 0
            && rows > 0
            && cols > 0
            && (s - 1) * self.batch + (rows - 1) * self.rs + (cols - 1) * self.cs < self.data.len()
    }
}

/// dst item r (`m × n`, row-major, rows `dst_rs` apart, items `dst_batch` apart) = lhs item r
/// (`m × k`) · rhs item r (`k × n`), for r in 0..S: the gemm call candle's CPU matmul makes per
/// batch item (same strides, α = 0, β = 1, dst not read, candle's thread count), so the products
/// are candle's bits, read from and written to where the values lie rather than through
/// candle's contiguous copies.
#[allow(clippy::too_many_arguments)]
fn batched_matmul(
    s: usize,
    (m, n, k): (usize, usize, usize),
    lhs: Strided<'_>,
    rhs: Strided<'_>,
    dst: &mut [f32],
    dst_batch: usize,
    dst_rs: usize,
) -> candle_core::Result<()> {
    let out = Strided {
        data: dst,
        batch: dst_batch,
        rs: dst_rs,
        cs: 1,
    };
    if !(lhs.holds(s, m, k) && rhs.holds(s, k, n) && out.holds(s, m, n)) {
        return Err(candle_core::Error::Msg(format!(
            "stacked forward: a {s} × ({m} × {k}) · ({k} × {n}) product outside its operands"
        )));
    }
    let threads = candle_core::utils::get_num_threads();
    let parallelism = if threads > 1 {
        gemm::Parallelism::Rayon(threads)
    } else {
        gemm::Parallelism::None
    };
    let d = dst.as_mut_ptr();
    for r in 0..s {
        // SAFETY: `holds` checked that every element the call reads or writes, for every item,
        // lies inside its slice; dst is borrowed mutably and does not alias lhs or rhs.
        unsafe {
            gemm::gemm(
                m,
                n,
                k,
                d.add(r * dst_batch),
                1,
                dst_rs as isize,
                false,
                lhs.data.as_ptr().add(r * lhs.batch),
                lhs.cs as isize,
                lhs.rs as isize,
                rhs.data.as_ptr().add(r * rhs.batch),
                rhs.cs as isize,
                rhs.rs as isize,
                0f32,
                1f32,
                false,
                false,
                false,
                parallelism,
            );
        }
    }
    Ok(())
}

impl candle_core::CustomOp2 for StackedMlp {
    fn name(&self) -> &'static str {
        "stacked-mlp"
    }

    fn cpu_fwd(
        &self,
        s1: &CpuStorage,
        l1: &Layout,
        s2: &CpuStorage,
        l2: &Layout,
    ) -> candle_core::Result<(CpuStorage, Shape)> {
        let (s, p, n) = self.dims(l1.dims(), l2.dims())?;
        let params = values(s1, l1, "parameters")?;
        let x = values(s2, l2, "inputs")?;
        let last = self.shape.num_layers() - 1;
        let mut saved = Saved {
            pre: Vec::with_capacity(last),
            hidden: Vec::with_capacity(last),
        };
        for l in 0..=last {
            let (w_off, b_off) = self.shape.offsets(l);
            let (n_in, n_out) = (self.shape.sizes[l], self.shape.sizes[l + 1]);
            let h = if l == 0 { x } else { &saved.hidden[l - 1] };
            // W·h: network r's W is its row's [out][in] block, its input the r-th [in, B].
            let mut z = vec![0f32; s * n_out * n];
            let w = Strided {
                data: &params[w_off..],
                batch: p,
                rs: n_in,
                cs: 1,
            };
            let h = Strided {
                data: h,
                batch: n_in * n,
                rs: n,
                cs: 1,
            };
            batched_matmul(s, (n_out, n, n_in), w, h, &mut z, n_out * n, n)?;
            // + b: row (r, o) of the output gets bias o of network r.
            for (k, row) in z.chunks_exact_mut(n).enumerate() {
                let c = params[(k / n_out) * p + b_off + k % n_out];
                row.iter_mut().for_each(|v| *v += c);
            }
            if l == last {
                *self.saved.lock().map_err(|_| poisoned())? = Some(saved);
                return Ok((CpuStorage::F32(z), Shape::from((s, n_out, n))));
            }
            saved.hidden.push(relu_forward(&z));
            saved.pre.push(z);
        }
        unreachable!("an MlpShape has at least one layer")
    }

    fn bwd(
        &self,
        params: &Tensor,
        x: &Tensor,
        _res: &Tensor,
        grad: &Tensor,
    ) -> candle_core::Result<(Option<Tensor>, Option<Tensor>)> {
        let Saved { pre, hidden } = self
            .saved
            .lock()
            .map_err(|_| poisoned())?
            .take()
            .ok_or_else(|| candle_core::Error::Msg("stacked backward before its forward".into()))?;
        let (s, p, n) = self.dims(params.dims(), x.dims())?;
        let grad = grad.contiguous()?;
        let mut flat = vec![0f32; s * p];
        let dx = {
            let (ps, pl) = params.storage_and_layout();
            let (xs, xl) = x.storage_and_layout();
            let (gs, gl) = grad.storage_and_layout();
            let pv = tensor_values(&ps, pl, "parameters")?;
            let xv = tensor_values(&xs, xl, "inputs")?;
            let mut g = tensor_values(&gs, gl, "gradient")?.to_vec();
            for l in (0..self.shape.num_layers()).rev() {
                let (n_in, n_out) = (self.shape.sizes[l], self.shape.sizes[l + 1]);
                let (w_off, b_off) = self.shape.offsets(l);
                if l < pre.len() {
                    relu_backward(&pre[l], &mut g);
                }
                let gm = Strided {
                    data: &g,
                    batch: n_out * n,
                    rs: n,
                    cs: 1,
                };
                // dW = g·hᵀ, straight into each network's W block of the flat gradient.
                let input_t = Strided {
                    data: if l == 0 { xv } else { &hidden[l - 1] },
                    batch: n_in * n,
                    rs: 1,
                    cs: n,
                };
                batched_matmul(
                    s,
                    (n_out, n_in, n),
                    gm,
                    input_t,
                    &mut flat[w_off..],
                    p,
                    n_in,
                )?;
                // db = Σ_B g, as candle's sum over the last dimension adds.
                for r in 0..s {
                    for o in 0..n_out {
                        let row = &g[(r * n_out + o) * n..][..n];
                        let mut db = 0f32;
                        // SAFETY: `row` holds n values; `db` is one valid f32.
                        unsafe { f32::vec_reduce_sum(row.as_ptr(), &mut db, n) };
                        flat[r * p + b_off + o] = db;
                    }
                }
                if l > 0 || x.track_op() {
                    // g ← Wᵀ·g
                    let wt = Strided {
                        data: &pv[w_off..],
                        batch: p,
                        rs: 1,
                        cs: n_in,
                    };
                    let mut next = vec![0f32; s * n_in * n];
                    batched_matmul(s, (n_in, n, n_out), wt, gm, &mut next, n_in * n, n)?;
                    g = next;
                }
            }
            x.track_op().then_some(g)
        };
        let dx = dx
            .map(|g| Tensor::from_vec(g, x.shape(), x.device()))
            .transpose()?;
        Ok((Some(Tensor::from_vec(flat, (s, p), params.device())?), dx))
    }
}

fn poisoned() -> candle_core::Error {
    candle_core::Error::Msg("stacked forward: a poisoned lock".into())
}

#[cfg(test)]
mod tests {
    use super::super::nets::{forward_stacked, QNetwork};
    use crate::backend::MlpShape;
    use crate::rng::Philox;
    use candle_core::{Device, Tensor, Var};

    /// candle's own graph of the stacked forward (what `forward_stacked` was before the op).
    fn graph_forward(shape: &MlpShape, params: &Tensor, x: &Tensor) -> Tensor {
        let s = params.dim(0).unwrap();
        let mut h = x.clone();
        let last = shape.num_layers() - 1;
        for l in 0..=last {
            let (w_off, b_off) = shape.offsets(l);
            let (n_in, n_out) = (shape.sizes[l], shape.sizes[l + 1]);
            let w = params
                .narrow(1, w_off, n_in * n_out)
                .unwrap()
                .reshape((s, n_out, n_in))
                .unwrap();
            let b = params
                .narrow(1, b_off, n_out)
                .unwrap()
                .reshape((s, n_out, 1))
                .unwrap();
            h = w.matmul(&h).unwrap().broadcast_add(&b).unwrap();
            if l < last {
                h = h.relu().unwrap();
            }
        }
        h
    }

    fn bits(t: Option<&Tensor>) -> Vec<u32> {
        let v = t.unwrap().flatten_all().unwrap().to_vec1::<f32>().unwrap();
        v.iter().map(|x| x.to_bits()).collect()
    }

    /// The op's output and its gradients for the parameters and (when tracked) the inputs are
    /// candle's graph's, bit for bit: three stacked networks, a loss that weighs every output,
    /// inputs that leave some hidden units dead, and the forward of an untracked copy.
    #[test]
    fn the_op_is_candles_graph_to_the_bit_forward_and_backward() {
        let dev = Device::Cpu;
        let shape = MlpShape::new(vec![6, 16, 8, 3]);
        let rngs: Vec<Philox> = (0..3).map(|s| Philox::new(90 + s)).collect();
        let net = QNetwork::stacked(shape.clone(), &rngs).unwrap();
        let (s, b) = (3, 7);
        let xv: Vec<f32> = (0..s * 6 * b)
            .map(|k| ((k as f32) * 0.73).sin() * 2.0)
            .collect();
        let wv: Vec<f32> = (0..s * 3 * b).map(|k| ((k as f32) * 0.29).cos()).collect();
        let weigh = Tensor::from_vec(wv, (s, 3, b), &dev).unwrap();
        for track_x in [false, true] {
            let x = Var::from_vec(xv.clone(), (s, 6, b), &dev).unwrap();
            let xt = if track_x {
                x.as_tensor().clone()
            } else {
                x.as_tensor().detach()
            };
            let run = |op: bool| {
                let p = net.params.as_tensor();
                let q = if op {
                    forward_stacked(&shape, p, &xt).unwrap()
                } else {
                    graph_forward(&shape, p, &xt)
                };
                let grads = (&q * &weigh)
                    .unwrap()
                    .sum_all()
                    .unwrap()
                    .backward()
                    .unwrap();
                let dx = grads.get(x.as_tensor()).map(|g| bits(Some(g)));
                (bits(Some(&q)), bits(grads.get(p)), dx)
            };
            let (op, graph) = (run(true), run(false));
            assert_eq!(op, graph, "inputs tracked: {track_x}");
            assert_eq!(op.2.is_some(), track_x);
        }
        let untracked = net.params.as_tensor().detach();
        let x = Tensor::from_vec(xv, (s, 6, b), &dev).unwrap();
        assert_eq!(
            bits(Some(&forward_stacked(&shape, &untracked, &x).unwrap())),
            bits(Some(&graph_forward(&shape, &untracked, &x)))
        );
        assert!(forward_stacked(&shape, &untracked, &x.narrow(1, 0, 5).unwrap()).is_err());
    }
}
