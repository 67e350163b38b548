//! The Q-network: an MLP whose parameters live in ONE flat candle `Var` laid out exactly as
//! [`MlpShape`] documents (per layer: W `[out][in]` row-major, then b `[out]`).
//!
//! Why one flat variable: the acting weights the backends need (`Backend::set_weights`) are that
//! flat vector, so export/import is a single copy; and Adam, the gradient-norm clip and Polyak
//! averaging each become a handful of tensor ops instead of a handful per layer, which matters
//! because at these sizes candle's cost is per op, not per flop (method.md §3, issue 5).
//!
//! [`HostMlp`] is the same forward in plain Rust for the CPU-side greedy evaluation; a test holds
//! it against the candle forward.

use crate::backend::MlpShape;
use crate::rng::{Philox, Purpose};
use candle_core::{DType, Device, Tensor, Var};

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

/// PyTorch's `nn.Linear` default initialisation (kaiming-uniform with a = √5, which is
/// U(−1/√fan_in, 1/√fan_in) for W, and the same bound for b), drawn from the run's Philox
/// generator so a seed fixes the network: counter = (layer, block, Init, 0).
pub fn init_flat(shape: &MlpShape, rng: &Philox) -> Vec<f32> {
    let mut flat = vec![0.0f32; shape.num_params()];
    for l in 0..shape.num_layers() {
        let (w_off, b_off) = shape.offsets(l);
        let fan_in = shape.sizes[l];
        let fan_out = shape.sizes[l + 1];
        let bound = 1.0 / (fan_in as f32).sqrt();
        let count = fan_in * fan_out + fan_out;
        for block in 0..count.div_ceil(4) {
            let u = rng.uniform4(l as u32, block as u32, Purpose::Init, 0);
            for (j, &x) in u.iter().enumerate() {
                let k = block * 4 + j;
                if k < count {
                    flat[w_off + k] = (2.0 * x - 1.0) * bound;
                }
            }
        }
        debug_assert_eq!(w_off + fan_in * fan_out, b_off);
    }
    flat
}

/// Forward pass of the MLP whose parameters are the flat tensor `params` (ReLU on hidden
/// layers, linear output). Works for the trained `Var` (gradients flow into the flat vector
/// through `narrow`) and for the detached target copy alike.
pub fn forward_flat(shape: &MlpShape, params: &Tensor, x: &Tensor) -> candle_core::Result<Tensor> {
    let mut h = x.clone();
    let last = shape.num_layers() - 1;
    for l in 0..=last {
        let (w_off, b_off) = shape.offsets(l);
        let (n_in, n_out) = (shape.sizes[l], shape.sizes[l + 1]);
        let w = params
            .narrow(0, w_off, n_in * n_out)?
            .reshape((n_out, n_in))?;
        let b = params.narrow(0, b_off, n_out)?;
        h = h.matmul(&w.t()?)?.broadcast_add(&b)?;
        if l < last {
            h = h.relu()?;
        }
    }
    Ok(h)
}

/// A trainable Q-network: the shape and its flat parameter variable.
pub struct QNetwork {
    pub shape: MlpShape,
    pub params: Var,
}

impl QNetwork {
    /// A freshly initialised network (see [`init_flat`]).
    pub fn new(shape: MlpShape, rng: &Philox) -> Result<Self, NetError> {
        check_shape(&shape)?;
        let flat = init_flat(&shape, rng);
        Self::from_flat(shape, &flat)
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

    pub fn forward(&self, x: &Tensor) -> candle_core::Result<Tensor> {
        forward_flat(&self.shape, self.params.as_tensor(), x)
    }

    /// The parameters as the flat vector backends take (`Backend::set_weights`).
    pub fn to_flat(&self) -> candle_core::Result<Vec<f32>> {
        self.params
            .as_tensor()
            .to_dtype(DType::F32)?
            .to_vec1::<f32>()
    }

    /// Overwrite the parameters from a flat vector.
    pub fn load_flat(&self, flat: &[f32]) -> Result<(), NetError> {
        if flat.len() != self.shape.num_params() {
            return Err(NetError::ParamCount {
                sizes: self.shape.sizes.clone(),
                expected: self.shape.num_params(),
                got: flat.len(),
            });
        }
        self.params
            .set(&Tensor::from_slice(flat, flat.len(), &Device::Cpu)?)?;
        Ok(())
    }
}

/// The same MLP forward in plain Rust, over a batch of rows, for host-side acting and greedy
/// evaluation. Weights are kept transposed (`[in][out]`) so the inner loop is an axpy over
/// contiguous outputs, which the compiler vectorises without reassociating any sum.
#[derive(Clone, Debug)]
pub struct HostMlp {
    shape: MlpShape,
    /// Per layer: W transposed `[in][out]`, then b `[out]`.
    wt: Vec<Vec<f32>>,
    b: Vec<Vec<f32>>,
    scratch: [Vec<f32>; 2],
}

impl HostMlp {
    pub fn new(shape: MlpShape, flat: &[f32]) -> Result<Self, NetError> {
        check_shape(&shape)?;
        let mut m = Self {
            wt: Vec::new(),
            b: Vec::new(),
            scratch: [Vec::new(), Vec::new()],
            shape,
        };
        m.set_weights(flat)?;
        Ok(m)
    }

    pub fn shape(&self) -> &MlpShape {
        &self.shape
    }

    /// Load a flat vector in the `MlpShape` layout.
    pub fn set_weights(&mut self, flat: &[f32]) -> Result<(), NetError> {
        let shape = &self.shape;
        if flat.len() != shape.num_params() {
            return Err(NetError::ParamCount {
                sizes: shape.sizes.clone(),
                expected: shape.num_params(),
                got: flat.len(),
            });
        }
        self.wt.clear();
        self.b.clear();
        for l in 0..shape.num_layers() {
            let (w_off, b_off) = shape.offsets(l);
            let (n_in, n_out) = (shape.sizes[l], shape.sizes[l + 1]);
            let mut wt = vec![0.0f32; n_in * n_out];
            for o in 0..n_out {
                for i in 0..n_in {
                    wt[i * n_out + o] = flat[w_off + o * n_in + i];
                }
            }
            self.wt.push(wt);
            self.b.push(flat[b_off..b_off + n_out].to_vec());
        }
        Ok(())
    }

    /// Q-values `[rows × out]` for observations `x` `[rows × in]`.
    pub fn forward(&mut self, x: &[f32], rows: usize, out: &mut Vec<f32>) {
        let last = self.shape.num_layers() - 1;
        let [cur, next] = &mut self.scratch;
        for l in 0..=last {
            let (n_in, n_out) = (self.shape.sizes[l], self.shape.sizes[l + 1]);
            let src: &[f32] = if l == 0 { x } else { &cur[..] };
            let dst: &mut Vec<f32> = if l == last { &mut *out } else { &mut *next };
            dst.clear();
            dst.resize(rows * n_out, 0.0);
            layer(src, &self.wt[l], &self.b[l], n_in, n_out, l < last, dst);
            if l < last {
                std::mem::swap(cur, next);
            }
        }
    }
}

/// One dense layer over `rows = src.len() / n_in` rows: dst = src·Wᵀ + b (ReLU if `relu`).
fn layer(
    src: &[f32],
    wt: &[f32],
    bias: &[f32],
    n_in: usize,
    n_out: usize,
    relu: bool,
    dst: &mut [f32],
) {
    for (x, h) in src.chunks_exact(n_in).zip(dst.chunks_exact_mut(n_out)) {
        h.copy_from_slice(bias);
        for (&xi, w) in x.iter().zip(wt.chunks_exact(n_out)) {
            for (ho, &wo) in h.iter_mut().zip(w) {
                *ho += xi * wo;
            }
        }
        if relu {
            for v in h.iter_mut() {
                *v = v.max(0.0);
            }
        }
    }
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
        let flat = net.to_flat().unwrap();
        let rows = 5;
        let x: Vec<f32> = (0..rows * 6).map(|k| ((k as f32) * 0.37).sin()).collect();
        let xt = Tensor::from_slice(&x, (rows, 6), &Device::Cpu).unwrap();
        let q = net.forward(&xt).unwrap().to_vec2::<f32>().unwrap();
        let mut host = HostMlp::new(shape.clone(), &flat).unwrap();
        let mut hq = Vec::new();
        host.forward(&x, rows, &mut hq);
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
        assert_eq!(net.to_flat().unwrap(), v);
        assert!(matches!(
            net.load_flat(&v[1..]),
            Err(NetError::ParamCount { .. })
        ));
        assert!(QNetwork::from_flat(MlpShape::new(vec![6]), &[]).is_err());
    }

    #[test]
    fn init_is_seeded_and_bounded() {
        let shape = MlpShape::new(vec![6, 64, 3]);
        let a = init_flat(&shape, &Philox::new(5));
        assert_eq!(a, init_flat(&shape, &Philox::new(5)));
        assert_ne!(a, init_flat(&shape, &Philox::new(6)));
        let (w1, _) = shape.offsets(1);
        let bound0 = 1.0 / 6f32.sqrt();
        assert!(a[..w1].iter().all(|v| v.abs() <= bound0));
        assert!(a[..w1].iter().any(|v| v.abs() > 0.9 * bound0));
    }
}
