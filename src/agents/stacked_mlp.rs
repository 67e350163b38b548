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
use candle_core::{CpuStorage, Device, Layout, Shape, Tensor};
use std::sync::Mutex;

/// `forward_stacked` of `shape` as a candle op on (params `[S, P]`, x `[S, in, B]`). It keeps
/// what its backward reads (each layer's W, input and pre-activation) from its forward.
pub(super) struct StackedMlp {
    shape: MlpShape,
    saved: Mutex<Option<Saved>>,
}

/// Per layer: W `[S, out, in]`, the layer's input `[S, in, B]`, and for hidden layers the
/// pre-activation `[S, out, B]` (where ReLU's gradient passes).
struct Saved {
    weights: Vec<Tensor>,
    inputs: Vec<Tensor>,
    pre: Vec<Tensor>,
}

impl StackedMlp {
    pub(super) fn new(shape: &MlpShape) -> Self {
        Self {
            shape: shape.clone(),
            saved: Mutex::new(None),
        }
    }

    /// (S, P, in, B) of the operands, checked against the shape.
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
        let dev = Device::Cpu;
        let mut h = Tensor::from_slice(values(s2, l2, "inputs")?, l2.dims(), &dev)?;
        let last = self.shape.num_layers() - 1;
        let mut saved = Saved {
            weights: Vec::with_capacity(last + 1),
            inputs: Vec::with_capacity(last + 1),
            pre: Vec::with_capacity(last),
        };
        for l in 0..=last {
            let (w_off, b_off) = self.shape.offsets(l);
            let (n_in, n_out) = (self.shape.sizes[l], self.shape.sizes[l + 1]);
            let mut w = Vec::with_capacity(s * n_in * n_out);
            for r in 0..s {
                w.extend_from_slice(&params[r * p + w_off..][..n_in * n_out]);
            }
            let w = Tensor::from_vec(w, (s, n_out, n_in), &dev)?;
            let mut z = w.matmul(&h)?.flatten_all()?.to_vec1::<f32>()?;
            // + b: row (r, o) of the output gets bias o of network r.
            for (k, row) in z.chunks_exact_mut(n).enumerate() {
                let c = params[(k / n_out) * p + b_off + k % n_out];
                row.iter_mut().for_each(|v| *v += c);
            }
            saved.weights.push(w);
            saved.inputs.push(h);
            if l == last {
                *self.saved.lock().map_err(|_| poisoned())? = Some(saved);
                return Ok((CpuStorage::F32(z), Shape::from((s, n_out, n))));
            }
            let a = relu_forward(&z);
            saved.pre.push(Tensor::from_vec(z, (s, n_out, n), &dev)?);
            h = Tensor::from_vec(a, (s, n_out, n), &dev)?;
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
        let Saved {
            weights,
            inputs,
            pre,
        } = self
            .saved
            .lock()
            .map_err(|_| poisoned())?
            .take()
            .ok_or_else(|| candle_core::Error::Msg("stacked backward before its forward".into()))?;
        let (s, p, _) = self.dims(params.dims(), x.dims())?;
        let mut flat = vec![0f32; s * p];
        let mut g = grad.contiguous()?;
        for l in (0..self.shape.num_layers()).rev() {
            if l < pre.len() {
                let z = pre[l].flatten_all()?.to_vec1::<f32>()?;
                let gv = g.flatten_all()?.to_vec1::<f32>()?;
                g = Tensor::from_vec(relu_backward(&z, &gv), g.shape(), g.device())?;
            }
            let dw = g.matmul(&inputs[l].t()?)?.flatten_all()?.to_vec1::<f32>()?;
            let db = g.sum_keepdim(2)?.flatten_all()?.to_vec1::<f32>()?;
            let (w_off, b_off) = self.shape.offsets(l);
            let (nw, nb) = (dw.len() / s, db.len() / s);
            for r in 0..s {
                flat[r * p + w_off..][..nw].copy_from_slice(&dw[r * nw..][..nw]);
                flat[r * p + b_off..][..nb].copy_from_slice(&db[r * nb..][..nb]);
            }
            if l > 0 || x.track_op() {
                g = weights[l].t()?.matmul(&g)?;
            }
        }
        let dx = x.track_op().then_some(g);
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
