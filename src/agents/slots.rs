//! What the two stacked learners (DQN and DDPG) share: S runs' networks as the rows of one
//! `[S, P]` variable each (`sweep --batch-seeds`, docs/design.md §M), one loss per row, and the
//! bookkeeping of which rows failed ([`UpdateStats`], [`UpdateError`]). A single run is a stack of one and takes the same code.

use super::adam::Adam;
use super::replay_buffer::Batch;
use candle_core::{Tensor, Var, D};

/// The bootstrap term of the TD target from `live` = (1 − terminated)·v `[S, n]` (or `[S, K, n]`): γ·live with
/// one-step returns, each row's own γ^m·live with n-step returns (the minibatches' `discounts`,
/// docs/method.md §3, "n-step returns").
pub fn discounted(batches: &[Batch], live: Tensor, gamma: f32) -> candle_core::Result<Tensor> {
    if batches.iter().all(|b| b.discounts.is_empty()) {
        return live.affine(gamma as f64, 0.0);
    }
    if batches.iter().any(|b| b.discounts.len() != b.size) {
        return Err(candle_core::Error::Msg(
            "update_slots: minibatches with and without n-step discounts".into(),
        ));
    }
    let d: Vec<f32> = batches
        .iter()
        .flat_map(|b| b.discounts.iter().copied())
        .collect();
    // `live` is `[S, n]`, or `[S, K, n]` for K quantiles, which share their row's discount.
    let mut dims = vec![1; live.rank()];
    dims[0] = live.dim(0)?;
    dims[live.rank() - 1] = live.dim(D::Minus1)?;
    let d = Tensor::from_vec(d, dims, live.device())?;
    live.broadcast_mul(&d)
}

/// What one gradient update measured.
#[derive(Clone, Copy, Debug, Default)]
pub struct UpdateStats {
    pub loss: f32,
    /// Global gradient L2 norm before clipping.
    pub grad_norm: f32,
    pub q_mean: f32,
}

/// Why an update could not be applied.
#[derive(Debug, thiserror::Error)]
pub enum UpdateError {
    /// The loss (or gradient norm) is NaN or infinite: the update was NOT applied.
    #[error("the loss is {value} at gradient update {step}; stopped before applying it")]
    NonFinite { step: u64, value: f32 },
    #[error(transparent)]
    Candle(#[from] candle_core::Error),
}

/// Every slot's outcome of one update.
pub type SlotResults = Vec<Result<UpdateStats, UpdateError>>;

/// The minibatch size, after checking there is one minibatch per slot, all of one size.
pub fn minibatch_size(batches: &[Batch], slots: usize) -> candle_core::Result<usize> {
    let n = batches.first().map_or(0, |b| b.size);
    if batches.len() != slots || batches.iter().any(|b| b.size != n) {
        return Err(candle_core::Error::Msg(format!(
            "update_slots: {} minibatches for {slots} learners (all of one size needed)",
            batches.len()
        )));
    }
    Ok(n)
}

/// What [`step_slots`] applied: each row's loss and its gradient norm before clipping.
pub struct Stepped {
    pub losses: Vec<f32>,
    pub norms: Vec<f32>,
}

/// One optimiser step of the stacked networks `params` on their per-row losses `losses` `[S]`.
/// A row whose loss or gradient norm is not finite is marked in `bad` (its row is then no longer
/// meaningful); when every row is bad nothing is applied and this returns None. Gradients are
/// clipped to `max_norm` per row (0 = no clipping).
pub fn step_slots(
    params: &Var,
    opt: &mut Adam,
    losses: &Tensor,
    bad: &mut [Option<f32>],
    max_norm: f64,
) -> candle_core::Result<Option<Stepped>> {
    let loss_v = losses.to_vec1::<f32>()?;
    for (b, &l) in bad.iter_mut().zip(&loss_v) {
        if b.is_none() && !l.is_finite() {
            *b = Some(l);
        }
    }
    if bad.iter().all(Option::is_some) {
        return Ok(None);
    }
    // The sum's gradient in row s is row s's own loss gradient: no operation mixes rows.
    let mut grads = losses.sum_all()?.backward()?;
    let g = grads
        .remove(params.as_tensor())
        .ok_or_else(|| candle_core::Error::Msg("a network got no gradient".into()))?;
    let (g, norms) = clip_grad_norms(g, max_norm)?;
    for (b, &n) in bad.iter_mut().zip(&norms) {
        if b.is_none() && !n.is_finite() {
            *b = Some(n);
        }
    }
    if bad.iter().all(Option::is_some) {
        return Ok(None);
    }
    opt.step(params, &g)?;
    Ok(Some(Stepped {
        losses: loss_v,
        norms,
    }))
}

/// Global-norm clipping as PyTorch's `clip_grad_norm_` (SB3 DQN uses it), of each row of a
/// stacked gradient `[S, P]` on its own (one network per row), or of a flat `[P]` as one row:
/// where a row's L2 norm exceeds `max`, scale it by max / (norm + 1e-6). `max = 0` disables it.
/// Returns the gradient and each row's norm before clipping.
pub fn clip_grad_norms(g: Tensor, max: f64) -> candle_core::Result<(Tensor, Vec<f32>)> {
    let last = g.rank() - 1;
    let norms = g
        .sqr()?
        .sum_keepdim(last)?
        .sqrt()?
        .flatten_all()?
        .to_vec1::<f32>()?;
    let scales: Vec<f32> = norms
        .iter()
        .map(|&n| {
            if max > 0.0 && n.is_finite() && n as f64 > max {
                (max / (n as f64 + 1e-6)) as f32
            } else {
                1.0
            }
        })
        .collect();
    if scales.iter().all(|&s| s == 1.0) {
        return Ok((g, norms));
    }
    let mut dims = g.dims().to_vec();
    dims[last] = 1;
    let scales = Tensor::from_vec(scales, dims, g.device())?;
    Ok((g.broadcast_mul(&scales)?, norms))
}

/// Slot i's stats `stats(i)`, or `NonFinite` at gradient update `step` where `bad[i]` holds the
/// value that failed it.
pub fn slot_results(
    bad: &[Option<f32>],
    step: u64,
    stats: impl Fn(usize) -> UpdateStats,
) -> SlotResults {
    bad.iter()
        .enumerate()
        .map(|(i, b)| match *b {
            Some(value) => Err(UpdateError::NonFinite { step, value }),
            None => Ok(stats(i)),
        })
        .collect()
}

/// Every slot's `NonFinite` (nothing applied).
pub fn non_finite(bad: &[Option<f32>], step: u64) -> SlotResults {
    bad.iter()
        .map(|v| {
            Err(UpdateError::NonFinite {
                step,
                value: v.unwrap_or(f32::NAN),
            })
        })
        .collect()
}

/// The one slot's outcome of a single learner's update.
pub fn only_slot(out: Result<SlotResults, candle_core::Error>) -> Result<UpdateStats, UpdateError> {
    out?.pop()
        .ok_or_else(|| UpdateError::Candle(candle_core::Error::Msg("no slot".into())))?
}

/// The elementwise Huber loss (candle-nn's `huber` before its mean over all elements, which
/// would mix the stacked learners' rows): ½d² where |d| ≤ δ, else δ(|d| − ½δ).
pub fn huber_elements(inp: &Tensor, target: &Tensor, delta: f64) -> candle_core::Result<Tensor> {
    huber(&(inp - target)?, delta)
}

/// The elementwise Huber loss of the errors `diff` (see [`huber_elements`]).
pub fn huber(diff: &Tensor, delta: f64) -> candle_core::Result<Tensor> {
    let abs_diff = diff.abs()?;
    let mask = abs_diff.le(delta)?;
    let squared_loss = ((diff * diff)? * 0.5)?;
    let linear_loss = ((abs_diff * delta)? - 0.5 * delta.powi(2))?;
    mask.where_cond(&squared_loss, &linear_loss)
}

#[cfg(test)]
mod tests {
    use super::*;
    use candle_core::Device;

    #[test]
    fn gradient_clipping_scales_to_the_max_norm_only_when_above() {
        let g = Tensor::from_slice(&[3.0f32, 4.0], 2, &Device::Cpu).unwrap();
        let (c, n) = clip_grad_norms(g.clone(), 1.0).unwrap();
        assert_eq!(n, vec![5.0]);
        let c = c.to_vec1::<f32>().unwrap();
        assert!(
            (c[0] - 0.6).abs() < 1e-5 && (c[1] - 0.8).abs() < 1e-5,
            "{c:?}"
        );
        for max in [10.0, 0.0] {
            let (c, _) = clip_grad_norms(g.clone(), max).unwrap();
            assert_eq!(c.to_vec1::<f32>().unwrap(), vec![3.0, 4.0]);
        }
    }
}
