//! RBE (paper Eqs. 3–7) against values computed by hand, and its steady state.

use vec_train::explore::rbe::{self, k_value, RbeParams, RbeState};
use vec_train::explore::{Explorer, StrategyConfig};

/// τ_MT = τ_LT = 2, τ = 5, θ = 0.1, ε_0 = 1, rewards −1, −1, 0:
///
/// t = 1: r_MT = 0/2 + (−1) = −1;          r_LT = 0/2 + (−1) = −1;
///        k = |tanh((−1 − (−1)) / 10)| = 0;  ε = 0.1·0 + 0.9·1 = 0.9
/// t = 2: r_MT = −1/2 + (−1) = −1.5;       r_LT = −1/2 + (−1.5) = −2;
///        k = |tanh((−1.5 + 2) / 10)| = tanh(0.05) = 0.0499583957;
///        ε = 0.1·0.0499583957 + 0.9·0.9 = 0.8149958396
/// t = 3: r_MT = −1.5/2 + 0 = −0.75;       r_LT = −2/2 + (−0.75) = −1.75;
///        k = |tanh(1.0 / 10)| = tanh(0.1) = 0.0996679946;
///        ε = 0.1·0.0996679946 + 0.9·0.8149958396 = 0.7434630551
#[test]
fn hand_computed_sequence() {
    let p = RbeParams::default();
    assert_eq!(
        (p.tau, p.tau_mt, p.tau_lt, p.theta, p.epsilon_init),
        (5.0, 2.0, 2.0, 0.1, 1.0)
    );
    let mut s = RbeState::new(1);
    let mut eps = vec![1.0f32];
    let expect = [
        (-1.0, -1.0, 0.0, 0.9),
        (-1.5, -2.0, 0.049_958_395_7, 0.814_995_839_6),
        (-0.75, -1.75, 0.099_667_994_6, 0.743_463_055_1),
    ];
    for (r, (mt, lt, k, e)) in [-1.0f32, -1.0, 0.0].into_iter().zip(expect) {
        rbe::update(&p, &mut s, &mut eps, 0, r, false, 0.0);
        assert!(
            (s.r_mt[0] as f64 - mt).abs() < 1e-6,
            "r_MT {} vs {mt}",
            s.r_mt[0]
        );
        assert!(
            (s.r_lt[0] as f64 - lt).abs() < 1e-6,
            "r_LT {} vs {lt}",
            s.r_lt[0]
        );
        let kk = k_value(s.r_mt[0], s.r_lt[0], p.tau) as f64;
        assert!((kk - k).abs() < 1e-7, "k {kk} vs {k}");
        assert!((eps[0] as f64 - e).abs() < 1e-6, "ε {} vs {e}", eps[0]);
    }
}

/// Eq. 6 as published (the Boltzmann form) equals the overflow-free |tanh| form used here.
#[test]
fn eq6_boltzmann_form_equals_tanh_form() {
    for (a, b) in [(-1.5f32, -2.0f32), (3.0, -4.0), (0.2, 0.2), (-80.0, -160.0)] {
        let tau = 5.0f64;
        let (ea, eb) = ((a as f64 / tau).exp(), (b as f64 / tau).exp());
        let boltzmann = ((ea - eb) / (ea + eb)).abs();
        assert!((k_value(a, b, tau as f32) as f64 - boltzmann).abs() < 1e-6);
    }
    // Rewards whose exponentials overflow f32 still give a finite k ≤ 1.
    let k = k_value(5000.0, -5000.0, 5.0);
    assert!(k.is_finite() && (k - 1.0).abs() < 1e-6);
}

/// Constant reward r: r_MT → 2r, r_LT → 4r, so k → |tanh(r/τ)| and ε → k (method.md §1).
#[test]
fn steady_state_is_tanh_r_over_tau() {
    for r in [-1.0f32, 0.5, 3.0] {
        let p = RbeParams::default();
        let mut s = RbeState::new(1);
        let mut eps = vec![1.0f32];
        for _ in 0..2000 {
            rbe::update(&p, &mut s, &mut eps, 0, r, false, 0.0);
        }
        assert!((s.r_mt[0] - 2.0 * r).abs() < 1e-5);
        assert!((s.r_lt[0] - 4.0 * r).abs() < 1e-5);
        let want = (r as f64 / 5.0).tanh().abs();
        assert!(
            (eps[0] as f64 - want).abs() < 1e-5,
            "r = {r}: ε {} vs {want}",
            eps[0]
        );
    }
    // Acrobot's −1 per step settles near tanh(0.2) ≈ 0.197.
    assert!(((0.2f64).tanh() - 0.197_375).abs() < 1e-6);
}

/// Episode granularity feeds the episode return only at episode ends; reset_on_episode_end
/// restores the initial state.
#[test]
fn granularity_and_reset_options() {
    let p = RbeParams {
        granularity: rbe::Granularity::Episode,
        ..RbeParams::default()
    };
    let mut ex = Explorer::new(StrategyConfig::RbeSoftmax(p), 1, 3);
    ex.update_one(0, -1.0, false, 0.0, 0.0, 1);
    assert_eq!(
        (ex.rbe.r_mt[0], ex.epsilon[0]),
        (0.0, 1.0),
        "no update mid-episode"
    );
    ex.update_one(0, -1.0, true, -120.0, 0.0, 2);
    assert_eq!(ex.rbe.r_mt[0], -120.0);
    let p = RbeParams {
        reset_on_episode_end: true,
        ..RbeParams::default()
    };
    let mut ex = Explorer::new(StrategyConfig::RbeSoftmax(p), 1, 3);
    ex.update_one(0, -1.0, false, 0.0, 0.0, 1);
    ex.update_one(0, -1.0, false, 0.0, 0.0, 2);
    assert!(ex.epsilon[0] < 1.0);
    ex.update_one(0, -1.0, true, -3.0, 0.0, 3);
    assert_eq!(
        (ex.rbe.r_mt[0], ex.rbe.r_lt[0], ex.epsilon[0]),
        (0.0, 0.0, 1.0)
    );
}

#[test]
fn parameter_ranges_are_checked() {
    let bad = [
        RbeParams {
            tau: 0.0,
            ..RbeParams::default()
        },
        RbeParams {
            tau_mt: -1.0,
            ..RbeParams::default()
        },
        // Below 1 the traces grow geometrically (Eqs. 3–4): ε would become NaN mid-run.
        RbeParams {
            tau_lt: 0.5,
            ..RbeParams::default()
        },
        RbeParams {
            theta: 1.0,
            ..RbeParams::default()
        },
        RbeParams {
            epsilon_init: 1.5,
            ..RbeParams::default()
        },
    ];
    for p in bad {
        assert!(p.validate().is_err(), "{p:?}");
    }
    assert!(RbeParams::default().validate().is_ok());
    // τ = 1 is a plain sum: it grows, but only linearly, and stays finite over a run.
    let sum = RbeParams {
        tau_mt: 1.0,
        tau_lt: 1.0,
        ..RbeParams::default()
    };
    assert!(sum.validate().is_ok());
}
