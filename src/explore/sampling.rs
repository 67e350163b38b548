//! Action selection primitives shared by every strategy (mirrored in `shaders/explore.wgsl`).

/// argmax with numpy's tie rule: the first maximal index.
#[inline]
pub fn argmax(q: &[f32]) -> u32 {
    let mut best = 0usize;
    let mut best_q = q[0];
    for (a, &v) in q.iter().enumerate().skip(1) {
        if v > best_q {
            best = a;
            best_q = v;
        }
    }
    best as u32
}

/// A uniform action from u ∈ [0, 1): ⌊u·n⌋, clamped against rounding to n.
#[inline]
pub fn uniform_action(u: f32, n: usize) -> u32 {
    ((u * n as f32) as u32).min(n as u32 - 1)
}

/// τ as Eq. 2's sampler takes it: > 0, and large enough that its f32 reciprocal (the
/// `inv_tau` below, and its WGSL twin's) is finite. Past that 0 · ∞ is NaN in every weight, and
/// the sampler returns its last action whatever the Q-values.
pub fn check_tau(tau: f32) -> Result<(), String> {
    if tau.is_infinite() && tau > 0.0 {
        // A value past f32's range reads as inf: say so rather than print "inf".
        return Err(format!(
            "tau is past f32's largest value, {:e}; give a finite τ > 0",
            f32::MAX
        ));
    }
    if !(tau > 0.0 && tau.is_finite()) {
        return Err(format!("tau = {tau} must be > 0"));
    }
    if !(1.0 / tau).is_finite() {
        return Err(format!(
            "tau = {tau:e} is too small: 1/tau overflows f32 (tau must be at least {:e})",
            1.0 / f32::MAX
        ));
    }
    Ok(())
}

/// Eq. 2: sample a ~ exp(Q(s,a)/τ) / Σ_b exp(Q(s,b)/τ) by inverse CDF with u ∈ [0, 1).
/// The max is subtracted first, so no exponent is positive and nothing overflows.
#[inline]
pub fn softmax_sample(q: &[f32], inv_tau: f32, u: f32) -> u32 {
    let m = q.iter().copied().fold(f32::NEG_INFINITY, f32::max);
    let mut total = 0.0f32;
    for &v in q {
        total += ((v - m) * inv_tau).exp();
    }
    let target = u * total;
    let mut cum = 0.0f32;
    for (a, &v) in q.iter().enumerate() {
        cum += ((v - m) * inv_tau).exp();
        if target < cum {
            return a as u32;
        }
    }
    // u·total rounded up to total: the last action with non-zero weight.
    (q.len() - 1) as u32
}

/// The exact Softmax probabilities (f64), for tests and diagnostics.
pub fn softmax_probs(q: &[f32], tau: f64) -> Vec<f64> {
    let m = q.iter().copied().fold(f32::NEG_INFINITY, f32::max) as f64;
    let w: Vec<f64> = q.iter().map(|&v| ((v as f64 - m) / tau).exp()).collect();
    let s: f64 = w.iter().sum();
    w.into_iter().map(|x| x / s).collect()
}
