//! The Q-network: an MLP whose parameters live in ONE flat candle `Var` laid out exactly as
//! [`MlpShape`] documents (per layer: W `[out][in]` row-major, then b `[out]`).
//!
//! Why one flat variable: the acting weights the backends need (`Backend::set_weights`) are that
//! flat vector, so export/import is a single copy; and Adam, the gradient-norm clip and Polyak
//! averaging each become a handful of tensor ops instead of a handful per layer, which matters
//! because at these sizes candle's cost is per op, not per flop (method.md §3, issue 5).
//!
//! The backends act with the same forward in plain Rust (`backend::mlp::MlpCpu`); a test holds
//! the two against each other.

use crate::backend::mlp::init_weights;
use crate::backend::MlpShape;
use crate::rng::Philox;
use candle_core::{Device, Tensor, Var};

/// Errors from building or loading a network.
#[derive(Debug, thiserror::Error)]
pub enum NetError {
    #[error("network {sizes:?} needs {expected} parameters, got {got}")]
    ParamCount {
        sizes: Vec<usize>,
        expected: usize,
        got: usize,
    },
    #[error("a network needs at least an input and an output size, got {0:?}")]
    BadShape(Vec<usize>),
    #[error(transparent)]
    Candle(#[from] candle_core::Error),
}

/// Check that a shape has ≥ 2 sizes, all ≥ 1.
pub fn check_shape(shape: &MlpShape) -> Result<(), NetError> {
    if shape.sizes.len() < 2 || shape.sizes.contains(&0) {
        return Err(NetError::BadShape(shape.sizes.clone()));
    }
    Ok(())
}

/// Forward pass of the MLP whose parameters are the flat tensor `params` (ReLU on hidden
/// layers, linear output) on rows `x` `[B, in]`, giving `[B, out]`. Works for the trained `Var`
/// (gradients flow into the flat vector through `narrow`) and for the detached target copy alike.
///
/// With S networks stacked as the rows of `params` `[S, P]` (the DDPG learner under `sweep
/// --batch-seeds`, docs/design.md §M), `x` is `[S, B, in]` (slice s is network s's batch) and the
/// output `[S, B, out]`: each layer is one batched matmul whose slice s is the same product, term
/// by term, as network s's own two-dimensional one, so a stacked network computes what it would
/// alone.
pub fn forward_flat(shape: &MlpShape, params: &Tensor, x: &Tensor) -> candle_core::Result<Tensor> {
    let p_dim = params.rank() - 1;
    let stack = &params.dims()[..p_dim];
    let mut h = x.clone();
    let last = shape.num_layers() - 1;
    for l in 0..=last {
        let (w_off, b_off) = shape.offsets(l);
        let (n_in, n_out) = (shape.sizes[l], shape.sizes[l + 1]);
        let w = params
            .narrow(p_dim, w_off, n_in * n_out)?
            .reshape([stack, &[n_out, n_in]].concat())?;
        let mut b = params.narrow(p_dim, b_off, n_out)?;
        if p_dim > 0 {
            b = b.reshape([stack, &[1, n_out]].concat())?;
        }
        h = h.matmul(&w.t()?)?.apply_op2(&b, AddBias)?;
        if l < last {
            h = h.apply_op1(Relu)?;
        }
    }
    Ok(h)
}

/// `h + b`, the bias `b` added to every row: `h` `[B, out]` with `b` `[out]`, or a stack `h`
/// `[S, B, out]` with `b` `[S, 1, out]`. The same sums as candle's `broadcast_add`, value for
/// value, and so is the gradient: `b`'s is the sum of the rows of the output's gradient, taken
/// row after row in the order candle's reduction over a leading dimension takes them. Only faster:
/// candle sums over a dimension that is not the last one element by element with an index
/// division per element, a large share of a DDPG update's time (BENCHMARKS.md, "The learners'
/// backward").
struct AddBias;

impl AddBias {
    /// (rows per bias, out) of `h`'s dims, checked against `b`'s.
    fn split(h: &[usize], b: &[usize]) -> candle_core::Result<(usize, usize)> {
        match (h, b) {
            (&[rows, out], &[o]) if o == out => Ok((rows, out)),
            (&[s, rows, out], &[s2, 1, o]) if s2 == s && o == out => Ok((rows, out)),
            _ => Err(candle_core::Error::Msg(format!(
                "add-bias: a bias of shape {b:?} for rows of shape {h:?}"
            ))),
        }
    }
}

impl candle_core::CustomOp2 for AddBias {
    fn name(&self) -> &'static str {
        "add-bias"
    }

    fn cpu_fwd(
        &self,
        s1: &candle_core::CpuStorage,
        l1: &candle_core::Layout,
        s2: &candle_core::CpuStorage,
        l2: &candle_core::Layout,
    ) -> candle_core::Result<(candle_core::CpuStorage, candle_core::Shape)> {
        let (rows, out) = Self::split(l1.dims(), l2.dims())?;
        let (Some((h0, h1)), Some((b0, b1))) = (l1.contiguous_offsets(), l2.contiguous_offsets())
        else {
            return Err(candle_core::Error::Msg(
                "add-bias: non-contiguous operands".into(),
            ));
        };
        let h = &s1.as_slice::<f32>()?[h0..h1];
        let b = &s2.as_slice::<f32>()?[b0..b1];
        let mut y = Vec::with_capacity(h.len());
        for (r, row) in h.chunks_exact(out).enumerate() {
            let bias = &b[(r / rows) * out..][..out];
            y.extend(row.iter().zip(bias).map(|(x, c)| x + c));
        }
        Ok((candle_core::CpuStorage::F32(y), l1.shape().clone()))
    }

    fn bwd(
        &self,
        h: &Tensor,
        b: &Tensor,
        _res: &Tensor,
        grad: &Tensor,
    ) -> candle_core::Result<(Option<Tensor>, Option<Tensor>)> {
        // A bias that records no gradient (the critic held fixed in the actor's step) gets none.
        if !b.track_op() {
            return Ok((Some(grad.clone()), None));
        }
        let (rows, out) = Self::split(h.dims(), b.dims())?;
        let g = grad.flatten_all()?.to_vec1::<f32>()?;
        let mut db = vec![0f32; b.elem_count()];
        for (r, row) in g.chunks_exact(out).enumerate() {
            let acc = &mut db[(r / rows) * out..][..out];
            for (a, x) in acc.iter_mut().zip(row) {
                *a += x;
            }
        }
        Ok((
            Some(grad.clone()),
            Some(Tensor::from_vec(db, b.shape(), b.device())?),
        ))
    }
}

/// ReLU, `max(x, 0)`, as candle's `relu` computes it, value for value, forward and backward (the
/// gradient passes where `x ≥ 0`, times one, and is zero elsewhere). Only faster: candle's
/// backward builds the mask with a comparison against a tensor of zeros that it runs element by
/// element, then converts and multiplies it in two more passes (BENCHMARKS.md, "The learners'
/// backward").
struct Relu;

impl candle_core::CustomOp1 for Relu {
    fn name(&self) -> &'static str {
        "relu-fast-backward"
    }

    fn cpu_fwd(
        &self,
        s: &candle_core::CpuStorage,
        l: &candle_core::Layout,
    ) -> candle_core::Result<(candle_core::CpuStorage, candle_core::Shape)> {
        let Some((o0, o1)) = l.contiguous_offsets() else {
            return Err(candle_core::Error::Msg(
                "relu: a non-contiguous input".into(),
            ));
        };
        let y = relu_forward(&s.as_slice::<f32>()?[o0..o1]);
        Ok((candle_core::CpuStorage::F32(y), l.shape().clone()))
    }

    fn bwd(
        &self,
        arg: &Tensor,
        _res: &Tensor,
        grad: &Tensor,
    ) -> candle_core::Result<Option<Tensor>> {
        let x = arg.flatten_all()?.to_vec1::<f32>()?;
        let mut g = grad.flatten_all()?.to_vec1::<f32>()?;
        relu_backward(&x, &mut g);
        Ok(Some(Tensor::from_vec(g, arg.shape(), arg.device())?))
    }
}

/// ReLU's values, `max(x, 0)` (a NaN gives 0, as candle's `relu`).
pub(super) fn relu_forward(x: &[f32]) -> Vec<f32> {
    x.iter().map(|v| v.max(0f32)).collect()
}

/// ReLU's gradient, in place: `g` where the input `x` is ≥ 0, times one, and `g·0` elsewhere
/// (candle's product with the mask: a non-finite `g` gives NaN where the mask is 0).
pub(super) fn relu_backward(x: &[f32], g: &mut [f32]) {
    for (g, x) in g.iter_mut().zip(x) {
        *g *= if *x >= 0.0 { 1f32 } else { 0f32 };
    }
}

/// The forward of S networks stacked as the rows of `params` `[S, P]` (the DQN learner, one
/// network per run of `sweep --batch-seeds`, docs/design.md §M), one batched matmul per layer:
/// `x` is feature-major, `[S, in, B]` (column b of slice s is input b of network s), and so is
/// the output `[S, out, B]`. Feature-major because each layer is then W·h with W as stored
/// (`[out][in]`), and the bias gradient is a sum over the last dimension, which candle's CPU
/// reduction runs vectorised (a sum over a middle dimension walks element by element).
pub fn forward_stacked(
    shape: &MlpShape,
    params: &Tensor,
    x: &Tensor,
) -> candle_core::Result<Tensor> {
    // One op with its own backward (`stacked_mlp.rs`): what candle's graph of narrows, matmuls,
    // bias adds and ReLUs computes, without its zero-and-add per node.
    params
        .contiguous()?
        .apply_op2(&x.contiguous()?, super::stacked_mlp::StackedMlp::new(shape))
}

/// Row `slot` of stacked parameters `[S, P]` (or the whole of `[P]`, slot 0) as a flat vector.
pub fn slot_row(t: &Tensor, slot: usize) -> candle_core::Result<Vec<f32>> {
    match t.rank() {
        2 => t.narrow(0, slot, 1)?.flatten_all()?.to_vec1::<f32>(),
        _ if slot == 0 => t.flatten_all()?.to_vec1::<f32>(),
        _ => Err(candle_core::Error::Msg(format!(
            "slot {slot} of a single network"
        ))),
    }
}

/// The networks in `t`: S of a stack's `[S, P]`, 1 of a network's `[P]`.
pub fn stack_len(t: &Tensor) -> usize {
    match t.rank() {
        2 => t.dims()[0],
        _ => 1,
    }
}

/// `t` (one network's parameters `[P]`, or a stack's `[S, P]`) with the row of network `slot`
/// replaced by `row`: how a resume state written by a run alone goes into its slot of a stack.
pub fn with_slot_row(t: &Tensor, slot: usize, row: &[f32]) -> candle_core::Result<Tensor> {
    let slots = stack_len(t);
    let mut all = t.flatten_all()?.to_vec1::<f32>()?;
    if slot >= slots || all.len() != slots * row.len() {
        return Err(candle_core::Error::Msg(format!(
            "a row of {} values for slot {slot} of {slots} networks of {} parameters",
            row.len(),
            all.len() / slots
        )));
    }
    all[slot * row.len()..][..row.len()].copy_from_slice(row);
    Tensor::from_slice(&all, t.shape(), t.device())
}

/// A target network's parameters: a copy of `online` that tracks no gradient graph. (A copy that
/// did — `Tensor::copy` of a variable records its op — would make every Polyak step keep the
/// previous target alive through the graph: memory growing with every update.)
pub fn target_copy(online: &Tensor) -> candle_core::Result<Tensor> {
    Ok(online.copy()?.detach())
}

/// Polyak averaging in place, target ← τ·online + (1 − τ)·target: one pass over the target's
/// own storage (a [`target_copy`], which nothing else shares), with the f32 operations of
/// candle's `online * τ + target * (1 − τ)` in their order (`x * c` is `x · c + 0`).
pub fn polyak(target: &Tensor, online: &Tensor, tau: f64) -> candle_core::Result<()> {
    target.inplace_op2(&online.contiguous()?, &PolyakStep { tau })
}

/// The f32 values of an in-place op's two operands of one length, contiguous (`what` names the
/// op in errors): what Polyak averaging and Adam's step (`agents::adam`) walk element by element.
pub(crate) fn in_place_operands<'a>(
    dst: &'a mut candle_core::CpuStorage,
    ld: &candle_core::Layout,
    src: &'a candle_core::CpuStorage,
    ls: &candle_core::Layout,
    what: &str,
) -> candle_core::Result<(&'a mut [f32], &'a [f32])> {
    let fail = |why: String| Err(candle_core::Error::Msg(format!("{what}: {why}")));
    let (Some((d0, d1)), Some((s0, s1))) = (ld.contiguous_offsets(), ls.contiguous_offsets())
    else {
        return fail("non-contiguous operands".into());
    };
    let candle_core::CpuStorage::F32(dst) = dst else {
        return fail("operands not f32".into());
    };
    let src = &src.as_slice::<f32>()?[s0..s1];
    if d1 - d0 != src.len() {
        return fail(format!("{} values updated from {}", d1 - d0, src.len()));
    }
    Ok((&mut dst[d0..d1], src))
}

struct PolyakStep {
    tau: f64,
}

impl candle_core::InplaceOp2 for PolyakStep {
    fn name(&self) -> &'static str {
        "polyak"
    }

    fn cpu_fwd(
        &self,
        target: &mut candle_core::CpuStorage,
        lt: &candle_core::Layout,
        online: &candle_core::CpuStorage,
        lo: &candle_core::Layout,
    ) -> candle_core::Result<()> {
        let (target, online) = in_place_operands(target, lt, online, lo, "Polyak averaging")?;
        let (tau, keep) = (self.tau as f32, (1.0 - self.tau) as f32);
        for (t, &o) in target.iter_mut().zip(online) {
            *t = (o * tau + 0.0) + (*t * keep + 0.0);
        }
        Ok(())
    }
}

/// A trainable Q-network: the shape and its flat parameter variable.
pub struct QNetwork {
    pub shape: MlpShape,
    pub params: Var,
}

impl QNetwork {
    /// A freshly initialised network (`backend::mlp::init_weights`).
    pub fn new(shape: MlpShape, rng: &Philox) -> Result<Self, NetError> {
        check_shape(&shape)?;
        let flat = init_weights(&shape, rng);
        Self::from_flat(shape, &flat)
    }

    /// S networks stacked as one `[S, P]` variable (`sweep --batch-seeds`), network s
    /// initialised from `rngs[s]` exactly as [`QNetwork::new`] would.
    pub fn stacked(shape: MlpShape, rngs: &[Philox]) -> Result<Self, NetError> {
        check_shape(&shape)?;
        let p = shape.num_params();
        let flat: Vec<f32> = rngs.iter().flat_map(|r| init_weights(&shape, r)).collect();
        let params = Var::from_slice(&flat, (rngs.len(), p), &Device::Cpu)?;
        Ok(Self { shape, params })
    }

    /// A network with the given flat parameters (the `MlpShape` layout).
    pub fn from_flat(shape: MlpShape, flat: &[f32]) -> Result<Self, NetError> {
        check_shape(&shape)?;
        if flat.len() != shape.num_params() {
            return Err(NetError::ParamCount {
                sizes: shape.sizes.clone(),
                expected: shape.num_params(),
                got: flat.len(),
            });
        }
        let params = Var::from_slice(flat, flat.len(), &Device::Cpu)?;
        Ok(Self { shape, params })
    }

    /// Networks in the variable: 1, or S when stacked.
    pub fn slots(&self) -> usize {
        stack_len(self.params.as_tensor())
    }

    /// Q-values `[B, out]` of rows `x` `[B, in]`: of the network, or of network `slot` of a stack.
    pub fn forward(&self, x: &Tensor) -> candle_core::Result<Tensor> {
        self.forward_slot(0, x)
    }

    pub fn forward_slot(&self, slot: usize, x: &Tensor) -> candle_core::Result<Tensor> {
        let p = self.params.as_tensor();
        match p.rank() {
            2 => forward_stacked(&self.shape, &p.narrow(0, slot, 1)?, &x.t()?.unsqueeze(0)?)?
                .squeeze(0)?
                .t(),
            _ => forward_flat(&self.shape, p, x),
        }
    }

    /// The parameters as the flat vector backends take (`Backend::set_weights`); network
    /// `slot` of a stacked variable.
    pub fn to_flat(&self, slot: usize) -> candle_core::Result<Vec<f32>> {
        slot_row(self.params.as_tensor(), slot)
    }

    /// Overwrite network `slot`'s parameters (the network's, unstacked) from a flat vector.
    pub fn load_slot(&self, slot: usize, flat: &[f32]) -> Result<(), NetError> {
        let want = self.shape.num_params();
        if flat.len() != want {
            return Err(NetError::ParamCount {
                sizes: self.shape.sizes.clone(),
                expected: want,
                got: flat.len(),
            });
        }
        self.params
            .set(&with_slot_row(self.params.as_tensor(), slot, flat)?)?;
        Ok(())
    }

    /// Overwrite the parameters (all slots) from a flat vector.
    pub fn load_flat(&self, flat: &[f32]) -> Result<(), NetError> {
        let want = self.params.elem_count();
        if flat.len() != want {
            return Err(NetError::ParamCount {
                sizes: self.shape.sizes.clone(),
                expected: want,
                got: flat.len(),
            });
        }
        self.params.set(&Tensor::from_slice(
            flat,
            self.params.shape(),
            &Device::Cpu,
        )?)?;
        Ok(())
    }
}

/// Write a trained network's resume state: online and target parameters, then its optimiser
/// (`--resume`, docs/design.md §S), of network `slot` (0 unless stacked): a stacked slot writes
/// exactly what the same network learning alone would. DQN's Q-network and each of DDPG's two
/// networks use it.
pub fn save_network_state(
    w: &mut crate::snapshot::Writer,
    net: &QNetwork,
    target: &Tensor,
    opt: &crate::agents::adam::Adam,
    slot: usize,
) -> candle_core::Result<()> {
    w.put(&net.to_flat(slot)?);
    w.put(&slot_row(target, slot)?);
    opt.save(w, slot)
}

/// The update count a resume state brings to slot `slot` must be the learner's own for a slot
/// after the first: one counter serves every slot of a stack (the runs of a batch step together).
pub fn check_same_updates(
    r: &crate::snapshot::Reader<'_>,
    slot: usize,
    saved: u64,
    current: u64,
) -> Result<(), crate::snapshot::SnapshotError> {
    if slot > 0 && saved != current {
        return Err(r.invalid(format!(
            "the run stopped at gradient update {saved}, the batch's other runs at {current}"
        )));
    }
    Ok(())
}

/// Restore what [`save_network_state`] wrote (a network alone, or one slot of a stack) into
/// network `slot` of a network or stack of the same shape; `what` names it in errors.
pub fn load_network_state(
    r: &mut crate::snapshot::Reader<'_>,
    net: &QNetwork,
    target: &mut Tensor,
    opt: &mut crate::agents::adam::Adam,
    slot: usize,
    what: &str,
) -> Result<(), crate::snapshot::SnapshotError> {
    let n = net.shape.num_params();
    let (mut online, mut tgt) = (vec![0f32; n], vec![0f32; n]);
    r.fill(&mut online, what)?;
    r.fill(&mut tgt, &format!("{what}'s target"))?;
    net.load_slot(slot, &online)
        .map_err(|e| r.invalid(format!("{what}: {e}")))?;
    *target = with_slot_row(target, slot, &tgt)
        .map_err(|e| r.invalid(format!("{what}'s target: {e}")))?;
    opt.load(r, slot)
}

#[cfg(test)]
mod tests {
    use super::*;

    #[test]
    fn polyak_in_place_is_candles_expression_to_the_bit() {
        let dev = Device::Cpu;
        let vals = |k: f32| -> Vec<f32> {
            let mut v: Vec<f32> = (0..3 * 29).map(|i| (i as f32 * k).sin() * 3.0).collect();
            v[0] = -0.0;
            v[1] = 1e-30;
            v[2] = -7e5;
            v
        };
        let online = Tensor::from_vec(vals(0.37), (3, 29), &dev).unwrap();
        let target = target_copy(&Tensor::from_vec(vals(1.9), (3, 29), &dev).unwrap()).unwrap();
        let mut expected = target.copy().unwrap();
        for tau in [0.01, 0.005, 0.3] {
            expected = ((&online * tau).unwrap() + (&expected * (1.0 - tau)).unwrap()).unwrap();
            polyak(&target, &online, tau).unwrap();
            let bits = |t: &Tensor| -> Vec<u32> {
                let v = t.flatten_all().unwrap().to_vec1::<f32>().unwrap();
                v.iter().map(|x| x.to_bits()).collect()
            };
            assert_eq!(bits(&target), bits(&expected), "tau {tau}");
        }
        // The online network is left as it was.
        assert_eq!(
            online.flatten_all().unwrap().to_vec1::<f32>().unwrap(),
            vals(0.37)
        );
    }

    /// The documented layout, written out naively: per layer W `[out][in]` then b.
    fn naive_forward(shape: &MlpShape, flat: &[f32], x: &[f32]) -> Vec<f32> {
        let mut h = x.to_vec();
        for l in 0..shape.num_layers() {
            let (w_off, b_off) = shape.offsets(l);
            let (n_in, n_out) = (shape.sizes[l], shape.sizes[l + 1]);
            let mut next = vec![0.0f64; n_out];
            for (o, v) in next.iter_mut().enumerate() {
                *v = flat[b_off + o] as f64;
                for i in 0..n_in {
                    *v += flat[w_off + o * n_in + i] as f64 * h[i] as f64;
                }
                if l + 1 < shape.num_layers() {
                    *v = v.max(0.0);
                }
            }
            h = next.into_iter().map(|v| v as f32).collect();
        }
        h
    }

    #[test]
    fn candle_and_host_forward_follow_the_flat_layout() {
        let shape = MlpShape::new(vec![6, 16, 8, 3]);
        let net = QNetwork::new(shape.clone(), &Philox::new(11)).unwrap();
        let flat = net.to_flat(0).unwrap();
        let rows = 5;
        let x: Vec<f32> = (0..rows * 6).map(|k| ((k as f32) * 0.37).sin()).collect();
        let xt = Tensor::from_slice(&x, (rows, 6), &Device::Cpu).unwrap();
        let q = net.forward(&xt).unwrap().to_vec2::<f32>().unwrap();
        let host = crate::backend::mlp::MlpCpu::new(&shape, &flat).unwrap();
        let mut hq = vec![0.0; rows * 3];
        host.forward(&x, rows, &mut hq, &mut Default::default());
        for r in 0..rows {
            let want = naive_forward(&shape, &flat, &x[r * 6..(r + 1) * 6]);
            for a in 0..3 {
                assert!((q[r][a] - want[a]).abs() < 1e-5, "candle {r},{a}");
                assert!((hq[r * 3 + a] - want[a]).abs() < 1e-5, "host {r},{a}");
            }
        }
    }

    /// The bias and ReLU ops compute what candle's `broadcast_add` and `relu` compute, forward
    /// and backward, bit for bit: flat and stacked, with negative, zero and NaN pre-activations
    /// and a bias that records no gradient.
    #[test]
    fn fast_bias_and_relu_equal_candles_own_to_the_bit() {
        let dev = Device::Cpu;
        for (h_dims, b_dims) in [
            (vec![5usize, 3], vec![3usize]),
            (vec![2, 4, 3], vec![2, 1, 3]),
        ] {
            let nh: usize = h_dims.iter().product();
            let nb: usize = b_dims.iter().product();
            let mut hv: Vec<f32> = (0..nh).map(|k| ((k as f32) * 0.91).sin() * 3.0).collect();
            hv[1] = 0.0;
            hv[2] = -0.0;
            hv[4] = f32::NAN;
            let bv: Vec<f32> = (0..nb).map(|k| ((k as f32) * 1.7).cos()).collect();
            let w: Vec<f32> = (0..nh).map(|k| ((k as f32) * 0.37).cos()).collect();
            let w = Tensor::from_vec(w, h_dims.clone(), &dev).unwrap();
            for track_bias in [true, false] {
                let h = Var::from_vec(hv.clone(), h_dims.clone(), &dev).unwrap();
                let b = Var::from_vec(bv.clone(), b_dims.clone(), &dev).unwrap();
                let bt = if track_bias {
                    b.as_tensor().clone()
                } else {
                    b.as_tensor().detach()
                };
                // ReLU of h + b, and of h itself (where the zeros and the NaN stand).
                let run = |fast: bool| {
                    let (y, r) = if fast {
                        let y = h.apply_op2(&bt, AddBias).unwrap().apply_op1(Relu).unwrap();
                        (y, h.apply_op1(Relu).unwrap())
                    } else {
                        (
                            h.broadcast_add(&bt).unwrap().relu().unwrap(),
                            h.relu().unwrap(),
                        )
                    };
                    let loss = ((&y * &w).unwrap() + (&r * &w).unwrap())
                        .unwrap()
                        .sum_all()
                        .unwrap();
                    let grads = loss.backward().unwrap();
                    let bits = |t: Option<&Tensor>| -> Option<Vec<u32>> {
                        t.map(|t| {
                            let v = t.flatten_all().unwrap().to_vec1::<f32>().unwrap();
                            v.iter().map(|x| x.to_bits()).collect()
                        })
                    };
                    (
                        bits(Some(&y)),
                        bits(grads.get(h.as_tensor())),
                        bits(grads.get(b.as_tensor())),
                    )
                };
                let (fast, candle) = (run(true), run(false));
                assert_eq!(fast, candle, "{h_dims:?}, bias tracked: {track_bias}");
                assert_eq!(fast.2.is_some(), track_bias);
            }
        }
    }

    #[test]
    fn flat_round_trip_and_size_errors() {
        let shape = MlpShape::new(vec![6, 4, 3]);
        let net = QNetwork::new(shape.clone(), &Philox::new(1)).unwrap();
        let v: Vec<f32> = (0..shape.num_params()).map(|k| k as f32).collect();
        net.load_flat(&v).unwrap();
        assert_eq!(net.to_flat(0).unwrap(), v);
        assert!(matches!(
            net.load_flat(&v[1..]),
            Err(NetError::ParamCount { .. })
        ));
        assert!(QNetwork::from_flat(MlpShape::new(vec![6]), &[]).is_err());
    }

    #[test]
    fn init_is_seeded_and_bounded() {
        let shape = MlpShape::new(vec![6, 64, 3]);
        let a = init_weights(&shape, &Philox::new(5));
        assert_eq!(a, init_weights(&shape, &Philox::new(5)));
        assert_ne!(a, init_weights(&shape, &Philox::new(6)));
        let (w1, _) = shape.offsets(1);
        let bound0 = 1.0 / 6f32.sqrt();
        assert!(a[..w1].iter().all(|v| v.abs() <= bound0));
        assert!(a[..w1].iter().any(|v| v.abs() > 0.9 * bound0));
    }
}
