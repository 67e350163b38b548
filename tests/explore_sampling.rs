//! Frequency tests of the action samplers against their exact probabilities: Pearson's
//! chi-square with a fixed seed and ≥ 100k draws (uniforms from the project's Philox streams).

use statrs::distribution::{ChiSquared, ContinuousCDF};
use vec_train::explore::sampling::softmax_probs;
use vec_train::explore::{Explorer, RbeParams, StrategyConfig};
use vec_train::rng::{Philox, Purpose};

const DRAWS: u32 = 200_000;

/// Draw `DRAWS` actions for one instance with (ξ, u) from Philox and count them.
fn counts(ex: &Explorer, q: &[f32], seed: u64) -> Vec<u64> {
    let rng = Philox::new(seed);
    let mut c = vec![0u64; q.len()];
    for t in 0..DRAWS {
        let w = rng.uniform4(0, t, Purpose::ActionNoise, 0);
        c[ex.select_one(0, q, w[0], w[1]) as usize] += 1;
    }
    c
}

/// p-value of Pearson's chi-square for observed counts vs probabilities.
fn chi_square_p(obs: &[u64], probs: &[f64]) -> f64 {
    let n: u64 = obs.iter().sum();
    let stat: f64 = obs
        .iter()
        .zip(probs)
        .map(|(&o, &p)| {
            let e = p * n as f64;
            (o as f64 - e).powi(2) / e
        })
        .sum();
    let dist = ChiSquared::new((obs.len() - 1) as f64).unwrap();
    1.0 - dist.cdf(stat)
}

#[test]
fn softmax_frequencies_match_eq2() {
    let q = [1.0f32, 2.5, -0.5, 4.0];
    for tau in [1.0f32, 5.0] {
        let ex = Explorer::new(StrategyConfig::Softmax { tau }, 1, q.len());
        let probs = softmax_probs(&q, tau as f64);
        let p = chi_square_p(&counts(&ex, &q, 11), &probs);
        assert!(p > 1e-3, "τ = {tau}: chi-square p = {p}");
    }
}

/// The same test rejects a sampler whose temperature is 20% off: it has the power to fail.
#[test]
fn chi_square_detects_a_wrong_temperature() {
    let q = [1.0f32, 2.5, -0.5, 4.0];
    let ex = Explorer::new(StrategyConfig::Softmax { tau: 1.2 }, 1, q.len());
    let p = chi_square_p(&counts(&ex, &q, 11), &softmax_probs(&q, 1.0));
    assert!(p < 1e-6, "p = {p}");
}

#[test]
fn softmax_never_overflows() {
    let q = [1e30f32, -1e30, 3e38];
    let ex = Explorer::new(StrategyConfig::Softmax { tau: 1e-3 }, 1, 3);
    for u in [0.0f32, 0.5, 0.999_999_9] {
        assert_eq!(ex.select_one(0, &q, 0.0, u), 2);
    }
}

#[test]
fn epsilon_greedy_frequencies_match_eq1() {
    let q = [0.0f32, 5.0, 1.0];
    let eps = 0.3f64;
    let ex = Explorer::new(
        StrategyConfig::EpsilonGreedy {
            epsilon: eps as f32,
            epsilon_start: 1.0,
            epsilon_end: 0.05,
            decay_steps: 0,
        },
        1,
        3,
    );
    let probs = [eps / 3.0, 1.0 - eps + eps / 3.0, eps / 3.0];
    let p = chi_square_p(&counts(&ex, &q, 5), &probs);
    assert!(p > 1e-3, "chi-square p = {p}");
}

/// Eq. 8: with prob. ε a Softmax sample, else argmax, so P(a) = ε·softmax(a) + (1 − ε)·[a = argmax].
#[test]
fn rbe_softmax_mixture_frequencies_match_eq8() {
    let q = [0.5f32, -1.0, 2.0];
    let mut ex = Explorer::new(StrategyConfig::RbeSoftmax(RbeParams::default()), 1, 3);
    ex.epsilon[0] = 0.4;
    let sm = softmax_probs(&q, 5.0);
    let probs: Vec<f64> = (0..3)
        .map(|a| 0.4 * sm[a] + if a == 2 { 0.6 } else { 0.0 })
        .collect();
    let p = chi_square_p(&counts(&ex, &q, 9), &probs);
    assert!(p > 1e-3, "chi-square p = {p}");
}

#[test]
fn epsilon_schedule_is_linear_then_flat() {
    let mut ex = Explorer::new(
        StrategyConfig::EpsilonGreedy {
            epsilon: 0.1,
            epsilon_start: 1.0,
            epsilon_end: 0.1,
            decay_steps: 1000,
        },
        1,
        3,
    );
    assert_eq!(ex.epsilon[0], 1.0);
    ex.update_one(0, 0.0, false, 0.0, 0.0, 500);
    assert!((ex.epsilon[0] - 0.55).abs() < 1e-6);
    ex.update_one(0, 0.0, false, 0.0, 0.0, 5000);
    assert!((ex.epsilon[0] - 0.1).abs() < 1e-6);
}

#[test]
fn vdbe_epsilon_follows_td_error() {
    let mut ex = Explorer::new(StrategyConfig::VdbeSoftmax(Default::default()), 1, 3);
    // δ = 0 forever: f = 0, ε ← (2/3)·ε → 0.
    for _ in 0..200 {
        ex.update_one(0, 0.0, false, 0.0, 0.0, 0);
    }
    assert!(ex.epsilon[0] < 1e-6);
    // |δ| = 2, σ = 1: f = (1 − e^−2)/(1 + e^−2) = tanh(1); ε → f.
    for _ in 0..200 {
        ex.update_one(0, 0.0, false, 0.0, -2.0, 0);
    }
    assert!((ex.epsilon[0] as f64 - 1f64.tanh()).abs() < 1e-5);
}
