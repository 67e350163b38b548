//! Exploration over a continuous action box for DDPG (docs/method.md §2), one decision per
//! instance per step with the same counter discipline as the discrete strategies:
//!
//! - (ξ, u) = `Philox::explore_uniforms(instance, step)`: ξ for the test ξ < ε, u for the
//!   categorical draw over the candidates;
//! - ε-greedy: with probability ε a uniform action in the box — the random policy's draw,
//!   (instance, step, RandomAction, 0), word d for dimension d — else μ(s);
//! - Softmax over candidates: C(s) = {μ(s)} ∪ {clip(μ(s) + σ_c·n_k) : k = 1..K−1}, n_k from
//!   (instance, step, CandidateNoise, ·) ([`Philox::normals4`]), picked with probability
//!   ∝ exp(Q(s, a_k)/τ) (Eq. 2 with the critic as Q);
//! - RB-DDPG: with probability ε(r) (the RBE traces of Eqs. 3–7) the Softmax-over-candidates
//!   action, else μ(s) (Eq. 8).
//!
//! Candidates are built and scored only for the instances that take the Softmax branch. The
//! optional Gaussian `action_noise` is added last: normal d of (instance, step, ActionNoise, ·).

use super::{Explorer, StrategyConfig};
use crate::envs::ActionBox;
use crate::rng::{Philox, Purpose};

/// What an instance does this step.
#[derive(Clone, Copy, Debug, PartialEq, Eq)]
pub enum Choice {
    /// μ(s).
    Greedy,
    /// A uniform action in the box (ε-greedy's exploring branch).
    Uniform,
    /// The Softmax over the candidate set, scored by the critic.
    Candidates,
}

impl Explorer {
    /// The branch instance `i` takes with test uniform `xi`. VDBE is not defined for continuous
    /// actions (validated before a run starts); it acts greedily here.
    #[inline]
    pub fn continuous_choice(&self, i: usize, xi: f32) -> Choice {
        match &self.config {
            StrategyConfig::EpsilonGreedy { .. } => {
                if xi < self.epsilon[i] {
                    Choice::Uniform
                } else {
                    Choice::Greedy
                }
            }
            StrategyConfig::Softmax { .. } => Choice::Candidates,
            StrategyConfig::RbeSoftmax(_) => {
                if xi < self.epsilon[i] {
                    Choice::Candidates
                } else {
                    Choice::Greedy
                }
            }
            StrategyConfig::VdbeSoftmax(_) | StrategyConfig::Greedy => Choice::Greedy,
        }
    }
}

/// The uniform action of `instance` at `step` in `bounds` (d ≤ 4), written to `out[..d]`.
#[inline]
pub fn uniform_box_action(
    rng: &Philox,
    instance: u32,
    step: u32,
    bounds: ActionBox,
    out: &mut [f32],
) {
    let u = rng.uniform4(instance, step, Purpose::RandomAction, 0);
    for (a, &ud) in out[..bounds.dim].iter_mut().zip(u.iter()) {
        *a = bounds.low + (bounds.high - bounds.low) * ud;
    }
}

/// The candidate set of `instance` at `step`: `out` is `[k × d]`, row 0 = μ(s), row c ≥ 1 =
/// clip(μ(s) + σ_c · n_c) with n_c's component `dim` the normal j = (c − 1)·d + dim of the
/// (instance, step, CandidateNoise) stream.
pub fn candidate_set(
    rng: &Philox,
    instance: u32,
    step: u32,
    mu: &[f32],
    sigma: f32,
    bounds: ActionBox,
    out: &mut [f32],
) {
    let d = bounds.dim;
    out[..d].copy_from_slice(&mu[..d]);
    let noisy = out.len() - d;
    let mut z = [0.0f32; 4];
    for j in 0..noisy {
        if j % 4 == 0 {
            z = rng.normals4(instance, step, Purpose::CandidateNoise, (j / 4) as u32);
        }
        let dim = j % d;
        out[d + j] = bounds.clip(mu[dim] + sigma * z[j % 4]);
    }
}

/// Add σ·N(0, 1) to each dimension of `a` and clip to the box (the optional `action_noise`).
#[inline]
pub fn add_action_noise(
    rng: &Philox,
    instance: u32,
    step: u32,
    sigma: f32,
    bounds: ActionBox,
    a: &mut [f32],
) {
    let mut z = [0.0f32; 4];
    for (j, x) in a[..bounds.dim].iter_mut().enumerate() {
        if j % 4 == 0 {
            z = rng.normals4(instance, step, Purpose::ActionNoise, (j / 4) as u32);
        }
        *x = bounds.clip(*x + sigma * z[j % 4]);
    }
}

#[cfg(test)]
mod tests {
    use super::*;
    use crate::explore::RbeParams;

    const LUNAR: ActionBox = ActionBox {
        dim: 2,
        low: -1.0,
        high: 1.0,
    };

    #[test]
    fn candidate_zero_is_mu_and_the_rest_are_clipped_gaussian_perturbations() {
        let rng = Philox::new(9);
        let mu = [0.95f32, -0.2];
        let k = 16;
        let mut c = vec![0.0f32; k * 2];
        candidate_set(&rng, 3, 17, &mu, 0.3, LUNAR, &mut c);
        assert_eq!(&c[..2], &mu);
        for j in 0..(k - 1) * 2 {
            let z = rng.normals4(3, 17, Purpose::CandidateNoise, (j / 4) as u32)[j % 4];
            let want = (mu[j % 2] + 0.3 * z).clamp(-1.0, 1.0);
            assert_eq!(c[2 + j], want, "normal {j}");
        }
        assert!(c.iter().all(|x| (-1.0..=1.0).contains(x)));
        // Another step or instance gives other candidates; the same ones give the same.
        let mut again = vec![0.0f32; k * 2];
        candidate_set(&rng, 3, 17, &mu, 0.3, LUNAR, &mut again);
        assert_eq!(again, c);
        candidate_set(&rng, 3, 18, &mu, 0.3, LUNAR, &mut again);
        assert_ne!(again, c);
    }

    /// The perturbations have mean 0 and standard deviation σ (before clipping): 4000 draws.
    #[test]
    fn candidate_noise_is_standard_normal_scaled_by_sigma() {
        let rng = Philox::new(1);
        let mu = [0.0f32, 0.0];
        let mut c = vec![0.0f32; 16 * 2];
        let sigma = 0.01; // far from the box edges: no clipping
        let (mut s, mut s2, mut n) = (0.0f64, 0.0f64, 0.0f64);
        for step in 0..133 {
            candidate_set(&rng, 0, step, &mu, sigma, LUNAR, &mut c);
            for &x in &c[2..] {
                let z = x as f64 / sigma as f64;
                s += z;
                s2 += z * z;
                n += 1.0;
            }
        }
        let mean = s / n;
        let var = s2 / n - mean * mean;
        assert!(mean.abs() < 0.05, "mean {mean}");
        assert!((var - 1.0).abs() < 0.07, "var {var}");
    }

    #[test]
    fn branches_follow_the_strategy_and_epsilon() {
        let eg = Explorer::new(
            StrategyConfig::EpsilonGreedy {
                epsilon: 0.1,
                epsilon_start: 1.0,
                epsilon_end: 0.05,
                decay_steps: 0,
            },
            1,
            2,
        );
        assert_eq!(eg.continuous_choice(0, 0.05), Choice::Uniform);
        assert_eq!(eg.continuous_choice(0, 0.5), Choice::Greedy);
        let sm = Explorer::new(StrategyConfig::Softmax { tau: 5.0 }, 1, 2);
        assert_eq!(sm.continuous_choice(0, 0.99), Choice::Candidates);
        let mut rb = Explorer::new(StrategyConfig::RbeSoftmax(RbeParams::default()), 1, 2);
        rb.epsilon[0] = 0.3;
        assert_eq!(rb.continuous_choice(0, 0.29), Choice::Candidates);
        assert_eq!(rb.continuous_choice(0, 0.31), Choice::Greedy);
        let g = Explorer::new(StrategyConfig::Greedy, 1, 2);
        assert_eq!(g.continuous_choice(0, 0.0), Choice::Greedy);
    }

    #[test]
    fn uniform_actions_fill_the_box_and_noise_stays_inside() {
        let rng = Philox::new(4);
        let b = ActionBox {
            dim: 2,
            low: -2.0,
            high: 3.0,
        };
        let mut a = [0.0f32; 2];
        let (mut lo, mut hi) = (f32::INFINITY, f32::NEG_INFINITY);
        for step in 0..2000 {
            uniform_box_action(&rng, 1, step, b, &mut a);
            for &x in &a {
                assert!((-2.0..3.0).contains(&x));
                lo = lo.min(x);
                hi = hi.max(x);
            }
            add_action_noise(&rng, 1, step, 5.0, b, &mut a);
            assert!(a.iter().all(|x| (-2.0..=3.0).contains(x)));
        }
        assert!(lo < -1.95 && hi > 2.95, "{lo} {hi}");
    }
}
