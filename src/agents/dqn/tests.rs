use super::*;

fn batch(obs: Vec<f32>, next: Vec<f32>, a: Vec<u32>, r: Vec<f32>, t: Vec<f32>) -> Batch {
    Batch {
        size: a.len(),
        obs,
        actions: a,
        actions_f32: Vec::new(),
        rewards: r,
        next_obs: next,
        terminated: t,
        discounts: Vec::new(),
    }
}

/// Two transitions of a 2-dimensional env, the second terminating.
fn two_rows() -> Batch {
    batch(
        vec![0.1, 0.2, 0.3, 0.4],
        vec![0.2, 0.1, 0.0, 0.3],
        vec![0, 1],
        vec![-1.0, -1.0],
        vec![0.0, 1.0],
    )
}

/// A small learner's config the unit tests share.
pub(crate) fn cfg() -> DqnConfig {
    DqnConfig {
        hidden: vec![8],
        learning_rate: 1e-2,
        gamma: 0.9,
        max_grad_norm: 0.0,
        ..DqnConfig::default()
    }
}

/// Train a learner of config `c` (hard target copies every 20 updates) on a one-state MDP,
/// s' = s: four rows of actions 0, 1, 0, 1 with `rewards`, the termination flag `term` and
/// the n-step `discounts` (empty: γ); the Q-values it ends with.
fn one_state_q(c: DqnConfig, rewards: [f32; 4], term: f32, discounts: Vec<f32>) -> Vec<f32> {
    let c = DqnConfig {
        target_update: 20,
        ..c
    };
    let mut l = DqnLearner::new(c, MlpShape::new(vec![2, 8, 2]), &Philox::new(1)).unwrap();
    let s = vec![0.5f32, -0.5];
    let mut b = batch(
        s.repeat(4),
        s.repeat(4),
        vec![0, 1, 0, 1],
        rewards.to_vec(),
        vec![term; 4],
    );
    b.discounts = discounts;
    for _ in 0..4000 {
        l.update(&b).unwrap();
    }
    l.online
        .forward(&Tensor::from_slice(&s, (1, 2), &Device::Cpu).unwrap())
        .unwrap()
        .to_vec2::<f32>()
        .unwrap()
        .remove(0)
}

/// A one-state MDP: s' = s, reward 1, never terminating → Q* = 1/(1 − γ) = 10 for every
/// action (γ = 0.9). With termination flagged on every row the target is r alone → Q* = 1.
/// With an n-step discount of 0.5 on every row (the replay buffer's γ^m) the bootstrap takes
/// it instead of γ → Q* = 1/(1 − 0.5) = 2.
#[test]
fn q_converges_to_the_bellman_fixed_point_and_termination_cuts_the_bootstrap() {
    for (term, discounts, want) in [
        (0.0f32, vec![], 10.0f32),
        (1.0, vec![], 1.0),
        (0.0, vec![0.5; 4], 2.0),
    ] {
        let q = one_state_q(cfg(), [1.0; 4], term, discounts);
        for a in 0..2 {
            assert!((q[a] - want).abs() < 0.3, "term={term}: Q={q:?}");
        }
    }
}

/// Advantage learning's fixed point in the one-state MDP where action 0 pays 1 and action 1
/// pays 0, γ = 0.9: the best action keeps the Bellman value V = 1/(1 − γ) = 10, and the
/// other's gap to it widens from (r₀ − r₁) = 1 to (r₀ − r₁)/(1 − α) — Q₁ = 9 with α = 0 and
/// 8 with α = 0.5 (docs/method.md §3).
#[test]
fn advantage_learning_widens_the_action_gap_and_keeps_the_best_value() {
    for (alpha, want) in [(0.0, [10.0f32, 9.0]), (0.5, [10.0, 8.0])] {
        let c = DqnConfig {
            advantage_alpha: alpha,
            ..cfg()
        };
        let q = one_state_q(c, [1.0, 0.0, 1.0, 0.0], 0.0, vec![]);
        for a in 0..2 {
            assert!(
                (q[a] - want[a]).abs() < 0.3,
                "alpha={alpha}: Q={q:?}, want {want:?}"
            );
        }
    }
}

#[test]
fn hard_target_update_copies_every_n_steps_and_polyak_blends() {
    let b = two_rows();
    let mut c = cfg();
    c.target_update = 3;
    let mut l = DqnLearner::new(c, MlpShape::new(vec![2, 8, 2]), &Philox::new(2)).unwrap();
    let t0 = l.target_weights(0).unwrap();
    l.update(&b).unwrap();
    l.update(&b).unwrap();
    assert_eq!(l.target_weights(0).unwrap(), t0, "no copy before step 3");
    l.update(&b).unwrap();
    assert_eq!(l.target_weights(0).unwrap(), l.acting_weights(0).unwrap());

    let mut c = cfg();
    c.polyak_tau = Some(0.25);
    let mut l = DqnLearner::new(c, MlpShape::new(vec![2, 8, 2]), &Philox::new(2)).unwrap();
    let t0 = l.target_weights(0).unwrap();
    l.update(&b).unwrap();
    let on = l.acting_weights(0).unwrap();
    for ((t, t0), o) in l.target_weights(0).unwrap().iter().zip(&t0).zip(&on) {
        assert!((t - (0.25 * o + 0.75 * t0)).abs() < 1e-6);
    }
    // The target records no gradient graph: otherwise every Polyak step would keep the
    // previous target alive (memory growing with the updates).
    l.update(&b).unwrap();
    assert!(!l.target.track_op());

    // Acting with the target: the pushed weights are the Polyak average, not the online net.
    let mut c = cfg();
    c.polyak_tau = Some(0.25);
    c.acting_network = ActingNetwork::Target;
    let mut l = DqnLearner::new(c, MlpShape::new(vec![2, 8, 2]), &Philox::new(2)).unwrap();
    l.update(&b).unwrap();
    assert_eq!(l.acting_weights(0).unwrap(), l.target_weights(0).unwrap());
    assert_ne!(l.acting_weights(0).unwrap(), l.online_weights(0).unwrap());
}

/// The states of two learners alone, loaded into the slots of a stack: the stack then holds
/// and keeps learning exactly their networks (a batch resumed, docs/design.md §S).
#[test]
fn states_saved_alone_load_into_the_slots_of_a_stack() {
    for k in [1, 3] {
        stack_of_states_saved_alone(k);
    }
}

/// The test above for a learner of `k` quantiles per action.
fn stack_of_states_saved_alone(k: usize) {
    let b = two_rows();
    let mut c = cfg();
    c.polyak_tau = Some(0.25);
    c.quantiles = k;
    let shape = MlpShape::new(vec![2, 8, 2]);
    let mut alone: Vec<DqnLearner> = [5, 6]
        .map(|s| DqnLearner::new(c.clone(), shape.clone(), &Philox::new(s)).unwrap())
        .into();
    let mut states = Vec::new();
    for l in &mut alone {
        for _ in 0..3 {
            l.update(&b).unwrap();
        }
        let mut w = Writer::default();
        l.save_state(&mut w, 0).unwrap();
        states.push(w.buf);
    }
    let mut stack = DqnLearner::stacked(c, shape, &[Philox::new(7), Philox::new(8)]).unwrap();
    for (slot, st) in states.iter().enumerate() {
        stack.load_state(&mut Reader::new(st), slot).unwrap();
    }
    let both = [b.clone(), b.clone()];
    for round in 0..2 {
        for (slot, l) in alone.iter().enumerate() {
            assert_eq!(
                stack.online_weights(slot).unwrap(),
                l.online_weights(0).unwrap()
            );
            assert_eq!(
                stack.target_weights(slot).unwrap(),
                l.target_weights(0).unwrap()
            );
            let (mut a, mut s) = (Writer::default(), Writer::default());
            l.save_state(&mut a, 0).unwrap();
            stack.save_state(&mut s, slot).unwrap();
            assert_eq!(
                a.buf, s.buf,
                "slot {slot}, round {round}: the state, Adam's too"
            );
        }
        stack.update_slots(&both).unwrap();
        for l in &mut alone {
            l.update(&b).unwrap();
        }
    }
    // A state of another update count does not join the batch.
    alone[0].update(&b).unwrap();
    let mut w = Writer::default();
    alone[0].save_state(&mut w, 0).unwrap();
    let e = stack.load_state(&mut Reader::new(&w.buf), 1).unwrap_err();
    assert!(e.to_string().contains("gradient update"), "{e}");
    // Nor does a state of another number of quantiles (another network).
    let other = DqnConfig {
        quantiles: k + 1,
        ..stack.cfg.clone()
    };
    let mut l = DqnLearner::new(other, MlpShape::new(vec![2, 8, 2]), &Philox::new(9)).unwrap();
    let mut w = Writer::default();
    stack.save_state(&mut w, 0).unwrap();
    let e = l.load_state(&mut Reader::new(&w.buf), 0).unwrap_err();
    assert!(e.to_string().contains("Q-network"), "{e}");
}

#[test]
fn non_finite_loss_is_reported_with_the_step_and_not_applied() {
    let mut l = DqnLearner::new(cfg(), MlpShape::new(vec![2, 8, 2]), &Philox::new(4)).unwrap();
    let good = batch(
        vec![0.1; 4],
        vec![0.1; 4],
        vec![0, 1],
        vec![-1.0; 2],
        vec![0.0; 2],
    );
    l.update(&good).unwrap();
    let before = l.acting_weights(0).unwrap();
    let bad = batch(
        vec![0.1; 4],
        vec![0.1; 4],
        vec![0, 1],
        vec![f32::NAN; 2],
        vec![0.0; 2],
    );
    match l.update(&bad) {
        Err(UpdateError::NonFinite { step, .. }) => assert_eq!(step, 2),
        other => panic!("expected NonFinite, got {other:?}"),
    }
    assert_eq!(l.acting_weights(0).unwrap(), before);
    assert_eq!(l.updates(), 1);
}

#[test]
fn learning_rate_schedule_is_linear_from_start_to_end() {
    let c = DqnConfig {
        learning_rate: 1e-3,
        learning_rate_end: Some(1e-4),
        ..DqnConfig::default()
    };
    let l = DqnLearner::new(c, MlpShape::new(vec![2, 4, 2]), &Philox::new(0)).unwrap();
    assert_eq!(l.learning_rate_at(0.0), 1e-3);
    assert!((l.learning_rate_at(0.5) - 5.5e-4).abs() < 1e-12);
    assert_eq!(l.learning_rate_at(2.0), 1e-4);
    let flat = DqnLearner::new(
        DqnConfig::default(),
        MlpShape::new(vec![2, 4, 2]),
        &Philox::new(0),
    )
    .unwrap();
    assert_eq!(
        flat.learning_rate_at(0.7),
        DqnConfig::default().learning_rate
    );
}

#[test]
fn validation_names_field_and_range() {
    let c = DqnConfig {
        gamma: 1.5,
        ..DqnConfig::default()
    };
    assert!(c
        .validate()
        .unwrap_err()
        .contains("dqn.gamma = 1.5 is outside [0, 1]"));
    let c = DqnConfig {
        buffer_size: 10,
        ..DqnConfig::default()
    };
    assert!(c.validate().unwrap_err().contains("dqn.buffer_size"));
    let c = DqnConfig {
        replay_ratio: Some(1.0),
        ..DqnConfig::default()
    };
    assert!(c.validate().unwrap_err().contains("exclusive"));
    let c = DqnConfig {
        acting_network: ActingNetwork::Target,
        ..DqnConfig::default()
    };
    assert!(c
        .validate()
        .unwrap_err()
        .contains("dqn.acting_network = \"target\" needs dqn.polyak_tau"));
    for alpha in [-0.1, 1.0, f64::NAN] {
        let c = DqnConfig {
            advantage_alpha: alpha,
            ..DqnConfig::default()
        };
        let e = c.validate().unwrap_err();
        assert!(
            e.contains("dqn.advantage_alpha") && e.contains("[0, 1)"),
            "{e}"
        );
    }
    for k in [0, MAX_QUANTILES + 1] {
        let c = DqnConfig {
            quantiles: k,
            ..DqnConfig::default()
        };
        let e = c.validate().unwrap_err();
        assert!(
            e.contains(&format!("dqn.quantiles = {k} is outside")),
            "{e}"
        );
    }
    let c = DqnConfig {
        quantiles: 8,
        advantage_alpha: 0.5,
        ..DqnConfig::default()
    };
    let e = c.validate().unwrap_err();
    assert!(e.contains("cannot be combined"), "{e}");
}

/// QR-DQN in a one-state MDP whose episodes end at once: action 0 pays 0 or 10 with equal
/// frequency, action 1 pays 4. The quantiles of action 0 split between the two outcomes (the
/// lower half near 0, the upper near 10, where the quantile Huber loss puts them), those of action 1 gather at 4, and the acting network
/// (the quantiles' mean, folded into one output per action) values them 5 and 4 — so the greedy
/// action is the one of the larger mean, not of the larger median or mode.
#[test]
fn quantile_regression_learns_the_return_distribution_and_acts_on_its_mean() {
    let k = 8;
    let c = DqnConfig {
        quantiles: k,
        ..cfg()
    };
    let shape = MlpShape::new(vec![2, 8, 2]);
    let mut l = DqnLearner::new(c, shape.clone(), &Philox::new(1)).unwrap();
    let s = vec![0.5f32, -0.5];
    let b = batch(
        s.repeat(4),
        s.repeat(4),
        vec![0, 1, 0, 1],
        vec![0.0, 4.0, 10.0, 4.0],
        vec![1.0; 4],
    );
    for _ in 0..4000 {
        l.update(&b).unwrap();
    }
    let x = Tensor::from_slice(&s, (1, 2), &Device::Cpu).unwrap();
    let z = l
        .online
        .forward(&x)
        .unwrap()
        .to_vec2::<f32>()
        .unwrap()
        .remove(0);
    assert_eq!(z.len(), 2 * k, "K outputs per action");
    let (z0, z1) = z.split_at(k);
    // The quantile Huber loss (κ = 1) has its minimum for the τ-quantile of {0, 10} where the
    // quadratic pull of the near outcome, (1 − τ)·θ, meets the linear pull τ of the far one:
    // θ = τ/(1 − τ) below the median, 10 − (1 − τ)/τ above it.
    for (i, z) in z0.iter().enumerate() {
        let t = (2 * i + 1) as f32 / (2 * k) as f32;
        let want = if t < 0.5 {
            t / (1.0 - t)
        } else {
            10.0 - (1.0 - t) / t
        };
        assert!(
            (z - want).abs() < 0.1,
            "quantile {i}: {z} against {want}: {z0:?}"
        );
    }
    assert!(z1.iter().all(|q| (q - 4.0).abs() < 0.3), "{z1:?}");
    let acting = QNetwork::from_flat(shape, &l.online_weights(0).unwrap()).unwrap();
    let q = acting
        .forward(&x)
        .unwrap()
        .to_vec2::<f32>()
        .unwrap()
        .remove(0);
    let mean = |z: &[f32]| z.iter().sum::<f32>() / k as f32;
    assert!(
        (q[0] - mean(z0)).abs() < 1e-4 && (q[1] - mean(z1)).abs() < 1e-4,
        "{q:?} {z:?}"
    );
    assert!(
        (q[0] - 5.0).abs() < 0.3 && (q[1] - 4.0).abs() < 0.3,
        "{q:?}"
    );
}

/// With K quantiles the target bootstraps from the next state's quantiles of the action with
/// the largest mean: in the one-state MDP of reward 1 that never ends, every quantile of every
/// action reaches the Bellman value 1/(1 − γ) = 10, as the expected-value DQN's Q does.
#[test]
fn quantile_targets_bootstrap_to_the_bellman_value() {
    let c = DqnConfig {
        quantiles: 4,
        ..cfg()
    };
    let z = one_state_q(c, [1.0; 4], 0.0, vec![]);
    assert_eq!(z.len(), 8);
    assert!(z.iter().all(|q| (q - 10.0).abs() < 0.3), "{z:?}");
}
