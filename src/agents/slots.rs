//! What the two stacked learners (DQN and DDPG) share: S runs' networks as the rows of one
//! `[S, P]` variable each (`sweep --batch-seeds`, docs/design.md §M), one loss per row, and the
//! bookkeeping of which rows failed. A single run is a stack of one and takes the same code.

use super::adam::Adam;
use super::dqn::{clip_grad_norms, UpdateError, UpdateStats};
use super::replay_buffer::Batch;
use candle_core::{Tensor, Var};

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

/// One optimiser step of the stacked networks `params` on their per-row losses `losses` `[S]`.
/// A row whose loss or gradient norm is not finite is marked in `bad` (its row is then no longer
/// meaningful); when every row is bad nothing is applied and this returns None, else each row's
/// gradient norm before clipping to `max_norm` (0 = no clipping).
pub fn step_slots(
    params: &Var,
    opt: &mut Adam,
    losses: &Tensor,
    bad: &mut [Option<f32>],
    max_norm: f64,
) -> candle_core::Result<Option<Vec<f32>>> {
    for (b, l) in bad.iter_mut().zip(losses.to_vec1::<f32>()?) {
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
    Ok(Some(norms))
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
    let diff = (inp - target)?;
    let abs_diff = diff.abs()?;
    let mask = abs_diff.le(delta)?;
    let squared_loss = ((&diff * &diff)? * 0.5)?;
    let linear_loss = ((abs_diff * delta)? - 0.5 * delta.powi(2))?;
    mask.where_cond(&squared_loss, &linear_loss)
}
