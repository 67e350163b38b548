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
        h = h.matmul(&w.t()?)?.broadcast_add(&b)?;
        if l < last {
            h = h.relu()?;
        }
    }
    Ok(h)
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
    let s = params.dim(0)?;
    let mut h = x.clone();
    let last = shape.num_layers() - 1;
    for l in 0..=last {
        let (w_off, b_off) = shape.offsets(l);
        let (n_in, n_out) = (shape.sizes[l], shape.sizes[l + 1]);
        let w = params
            .narrow(1, w_off, n_in * n_out)?
            .reshape((s, n_out, n_in))?;
        let b = params.narrow(1, b_off, n_out)?.reshape((s, n_out, 1))?;
        h = w.matmul(&h)?.broadcast_add(&b)?;
        if l < last {
            h = h.relu()?;
        }
    }
    Ok(h)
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

/// A target network's parameters: a copy of `online` that tracks no gradient graph. (A copy that
/// did — `Tensor::copy` of a variable records its op — would make every Polyak step keep the
/// previous target alive through the graph: memory growing with every update.)
pub fn target_copy(online: &Tensor) -> candle_core::Result<Tensor> {
    Ok(online.copy()?.detach())
}

/// Polyak averaging, target ← τ·online + (1 − τ)·target, detached (see [`target_copy`]).
pub fn polyak(target: &Tensor, online: &Tensor, tau: f64) -> candle_core::Result<Tensor> {
    Ok(((online.detach() * tau)? + (target * (1.0 - tau))?)?.detach())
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
        match self.params.rank() {
            2 => self.params.dims()[0],
            _ => 1,
        }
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

/// Restore what [`save_network_state`] wrote into a network of the same shape (one network, or
/// a stack of one); `what` names it in errors.
pub fn load_network_state(
    r: &mut crate::snapshot::Reader<'_>,
    net: &QNetwork,
    target: &mut Tensor,
    opt: &mut crate::agents::adam::Adam,
    what: &str,
) -> Result<(), crate::snapshot::SnapshotError> {
    if net.slots() != 1 {
        return Err(r.invalid(format!(
            "{what}: a resume state restores one network, not a stack of {}",
            net.slots()
        )));
    }
    let n = net.shape.num_params();
    let (mut online, mut tgt) = (vec![0f32; n], vec![0f32; n]);
    r.fill(&mut online, what)?;
    r.fill(&mut tgt, &format!("{what}'s target"))?;
    net.load_flat(&online)
        .map_err(|e| r.invalid(format!("{what}: {e}")))?;
    *target = Tensor::from_slice(&tgt, target.shape(), &Device::Cpu)
        .map_err(|e| r.invalid(format!("{what}'s target: {e}")))?;
    opt.load(r)
}

#[cfg(test)]
mod tests {
    use super::*;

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
