//! Quantile regression DQN (QR-DQN, Dabney et al. 2018; docs/method.md §3, "Quantile
//! regression"): the network's output layer holds K values per action, the τ̂_i = (2i + 1)/(2K)
//! quantiles of that action's return, i = 0..K. Row a·K + i of the output layer is quantile i
//! of action a.
//!
//! The greedy action maximises the mean of an action's quantiles. The mean of K linear outputs
//! is itself a linear output (the mean of their weight rows and biases), so the acting network
//! the backends run is the ordinary `[obs, hidden…, actions]` MLP with the quantile rows
//! averaged ([`fold`]): nothing in the backends, the WGSL kernels or a checkpoint's acting
//! weights knows about quantiles.

use crate::agents::slots::huber;
use crate::backend::MlpShape;
use candle_core::{DType, Device, Tensor, D};

/// The learner's network for an acting `shape` with `k` quantiles per action.
pub fn learner_shape(shape: &MlpShape, k: usize) -> MlpShape {
    let mut sizes = shape.sizes.clone();
    if let Some(out) = sizes.last_mut() {
        *out *= k;
    }
    MlpShape::new(sizes)
}

/// The acting network's flat weights from the learner's (`learner` the learner's shape, `k`
/// quantiles): every layer but the last as it is, the last one's K rows and biases of each
/// action averaged. With k = 1 the weights themselves.
pub fn fold(learner: &MlpShape, k: usize, flat: Vec<f32>) -> Vec<f32> {
    if k == 1 {
        return flat;
    }
    let last = learner.num_layers() - 1;
    let (w_off, b_off) = learner.offsets(last);
    let n_in = learner.sizes[last];
    let actions = learner.output() / k;
    let mut out = flat[..w_off].to_vec();
    let mean_of = |rows: &dyn Fn(usize) -> f32| (0..k).map(rows).sum::<f32>() / k as f32;
    for a in 0..actions {
        for j in 0..n_in {
            out.push(mean_of(&|i| flat[w_off + (a * k + i) * n_in + j]));
        }
    }
    for a in 0..actions {
        out.push(mean_of(&|i| flat[b_off + a * k + i]));
    }
    out
}

/// The quantiles' midpoints τ̂_i = (2i + 1)/(2K), shaped `[1, K, 1, 1]` to weigh the pairwise
/// errors `[S, K_i, K_j, n]`.
fn midpoints(k: usize, dev: &Device) -> candle_core::Result<Tensor> {
    let t: Vec<f32> = (0..k)
        .map(|i| (2 * i + 1) as f32 / (2 * k) as f32)
        .collect();
    Tensor::from_vec(t, (1, k, 1, 1), dev)
}

/// `z` `[S, A, K, n]` at the action `[S, 1, n]` of each column: `[S, K, n]`.
pub fn at_actions(z: &Tensor, actions: &Tensor) -> candle_core::Result<Tensor> {
    let (s, _, k, n) = z.dims4()?;
    let idx = actions
        .unsqueeze(2)?
        .broadcast_as((s, 1, k, n))?
        .contiguous()?;
    z.gather(&idx, 1)?.squeeze(1)
}

/// Each slot's quantile Huber loss (Dabney et al. 2018, Eq. 10): for predicted quantiles `z`
/// `[S, K, n]` and target samples `y` `[S, K, n]`, the errors u_ij = y_j − z_i are weighed by
/// |τ̂_i − 1{u_ij < 0}| · L_κ(u_ij)/κ, summed over i and averaged over j and the minibatch: `[S]`.
pub fn quantile_huber_losses(z: &Tensor, y: &Tensor, kappa: f64) -> candle_core::Result<Tensor> {
    let k = z.dim(1)?;
    let u = y.unsqueeze(1)?.broadcast_sub(&z.unsqueeze(2)?)?;
    let huber = huber(&u, kappa)?;
    let below = u.detach().lt(0.0)?.to_dtype(DType::F32)?;
    let weight = midpoints(k, u.device())?.broadcast_sub(&below)?.abs()?;
    ((weight * huber)? / kappa)?
        .sum(1)?
        .mean(D::Minus1)?
        .mean(D::Minus1)
}
