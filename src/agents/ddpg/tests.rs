use super::*;

pub(crate) const BOX1: ActionBox = ActionBox {
    dim: 1,
    low: -1.0,
    high: 1.0,
};

/// A small learner's config the unit tests share.
pub(crate) fn cfg() -> DdpgConfig {
    DdpgConfig {
        actor_hidden: vec![16],
        critic_hidden: vec![32],
        actor_learning_rate: 3e-3,
        critic_learning_rate: 3e-3,
        gamma: 0.9,
        polyak_tau: 0.05,
        batch_size: 8,
        buffer_size: 8,
        max_grad_norm: 0.0,
        ..DdpgConfig::default()
    }
}

fn batch(obs: Vec<f32>, next: Vec<f32>, a: Vec<f32>, r: Vec<f32>, t: Vec<f32>) -> Batch {
    Batch {
        size: r.len(),
        obs,
        actions: Vec::new(),
        actions_f32: a,
        rewards: r,
        next_obs: next,
        terminated: t,
        discounts: Vec::new(),
    }
}

/// Two transitions of a 2-dimensional env with one action, the second terminating.
fn two_rows() -> Batch {
    batch(
        vec![0.1, 0.2, 0.3, 0.4],
        vec![0.2, 0.1, 0.0, 0.3],
        vec![0.5, -0.5],
        vec![-1.0, 2.0],
        vec![0.0, 1.0],
    )
}

fn q_of(l: &DdpgLearner, s: &[f32], a: &[f32]) -> Vec<f32> {
    let dev = Device::Cpu;
    let n = a.len();
    let obs = Tensor::from_slice(s, (n, s.len() / n), &dev).unwrap();
    let act = Tensor::from_slice(a, (n, 1), &dev).unwrap();
    let critic = Tensor::new(l.critic.net.to_flat(0).unwrap(), &dev).unwrap();
    critic_forward(l.critic_shape(), &critic, &obs, &act)
        .unwrap()
        .to_vec1::<f32>()
        .unwrap()
}

fn mu_of(l: &DdpgLearner, s: &[f32]) -> Vec<f32> {
    let obs = Tensor::from_slice(s, (1, s.len()), &Device::Cpu).unwrap();
    let actor = Tensor::new(l.actor.net.to_flat(0).unwrap(), &Device::Cpu).unwrap();
    actor_forward(l.actor_shape(), l.bounds, &actor, &obs)
        .unwrap()
        .flatten_all()
        .unwrap()
        .to_vec1::<f32>()
        .unwrap()
}

/// A one-state MDP, reward 1 on every action, s' = s: the critic's fixed point is
/// Q = 1/(1 − γ) = 10 without termination and Q = r = 1 when every row terminates; with an
/// n-step discount of 0.5 on every row it is 1/(1 − 0.5) = 2.
#[test]
fn critic_converges_to_the_bellman_value_and_termination_cuts_the_bootstrap() {
    for (term, discounts, want) in [
        (0.0f32, vec![], 10.0f32),
        (1.0, vec![], 1.0),
        (0.0, vec![0.5; 8], 2.0),
    ] {
        let mut l = DdpgLearner::new(cfg(), 2, BOX1, &Philox::new(3)).unwrap();
        let s = [0.3f32, -0.6];
        let a: Vec<f32> = (0..8).map(|k| -0.9 + 0.25 * k as f32).collect();
        let mut b = batch(
            s.repeat(8),
            s.repeat(8),
            a.clone(),
            vec![1.0; 8],
            vec![term; 8],
        );
        b.discounts = discounts;
        for _ in 0..3000 {
            l.update(&b).unwrap();
        }
        for q in q_of(&l, &s.repeat(8), &a) {
            assert!((q - want).abs() < 0.5, "term={term}: Q = {q}, want {want}");
        }
    }
}

/// A bandit with r = −(a − 0.4)², every step terminal: the actor climbs the learned critic
/// to μ(s) ≈ 0.4 (inside the box, away from the tanh's flat ends).
#[test]
fn actor_ascends_the_critic_to_the_best_action() {
    let mut l = DdpgLearner::new(cfg(), 2, BOX1, &Philox::new(5)).unwrap();
    let s = [0.5f32, 0.1];
    let a: Vec<f32> = (0..8).map(|k| -0.95 + 0.27 * k as f32).collect();
    let r: Vec<f32> = a.iter().map(|x| -(x - 0.4) * (x - 0.4)).collect();
    let b = batch(s.repeat(8), s.repeat(8), a, r, vec![1.0; 8]);
    for _ in 0..4000 {
        l.update(&b).unwrap();
    }
    let mu = mu_of(&l, &s)[0];
    assert!((mu - 0.4).abs() < 0.1, "μ(s) = {mu}");
}

/// The states of two learners alone, loaded into the slots of a stack: the stack's state of
/// each slot is then theirs, bit for bit, also after further updates (a batch resumed,
/// docs/design.md §S).
#[test]
fn states_saved_alone_load_into_the_slots_of_a_stack() {
    for eval_polyak_tau in [None, Some(0.1)] {
        stack_of_states_saved_alone(DdpgConfig {
            eval_polyak_tau,
            ..cfg()
        });
    }
}

/// The test above for learners of config `cfg`.
fn stack_of_states_saved_alone(cfg: DdpgConfig) {
    let b = two_rows();
    let state = |l: &DdpgLearner, slot: usize| {
        let mut w = Writer::default();
        l.save_state(&mut w, slot).unwrap();
        w.buf
    };
    let mut alone: Vec<DdpgLearner> = [11, 12]
        .map(|s| DdpgLearner::new(cfg.clone(), 2, BOX1, &Philox::new(s)).unwrap())
        .into();
    for l in &mut alone {
        for _ in 0..3 {
            l.update(&b).unwrap();
        }
    }
    let rngs = [Philox::new(13), Philox::new(14)];
    let mut stack = DdpgLearner::stacked(cfg, 2, BOX1, &rngs).unwrap();
    for (slot, l) in alone.iter().enumerate() {
        stack
            .load_state(&mut Reader::new(&state(l, 0)), slot)
            .unwrap();
    }
    for round in 0..2 {
        for (slot, l) in alone.iter().enumerate() {
            assert_eq!(
                state(&stack, slot),
                state(l, 0),
                "slot {slot}, round {round}"
            );
        }
        for (slot, l) in alone.iter().enumerate() {
            assert_eq!(
                stack.eval_weights(slot).unwrap(),
                l.eval_weights(0).unwrap()
            );
        }
        stack.update_slots(&[b.clone(), b.clone()]).unwrap();
        for l in &mut alone {
            l.update(&b).unwrap();
        }
    }
}

/// `eval_polyak_tau`: the evaluations score a Polyak average of the online actor, moved after
/// every actor step, beside the acting critic; the learning itself is the same to the bit as
/// without it, and without it the evaluated weights are the acting ones.
#[test]
fn the_evaluated_average_follows_the_actor_and_leaves_learning_alone() {
    let b = two_rows();
    let mut plain = DdpgLearner::new(cfg(), 2, BOX1, &Philox::new(7)).unwrap();
    let c = DdpgConfig {
        eval_polyak_tau: Some(0.1),
        ..cfg()
    };
    let mut l = DdpgLearner::new(c, 2, BOX1, &Philox::new(7)).unwrap();
    let na = l.actor_shape().num_params();
    let w0 = l.online_weights(0).unwrap();
    assert_eq!(
        l.eval_weights(0).unwrap(),
        w0,
        "the average starts as the actor"
    );
    for _ in 0..3 {
        l.update(&b).unwrap();
        plain.update(&b).unwrap();
    }
    assert_eq!(
        l.online_weights(0).unwrap(),
        plain.online_weights(0).unwrap()
    );
    assert_eq!(
        l.target_weights(0).unwrap(),
        plain.target_weights(0).unwrap()
    );
    assert_eq!(
        plain.eval_weights(0).unwrap(),
        plain.acting_weights(0).unwrap()
    );
    let before = l.eval_weights(0).unwrap();
    l.update(&b).unwrap();
    let (ev, on) = (l.eval_weights(0).unwrap(), l.online_weights(0).unwrap());
    for ((e, e0), o) in ev[..na].iter().zip(&before[..na]).zip(&on[..na]) {
        assert!((e - (0.1 * o + 0.9 * e0)).abs() < 1e-6);
    }
    assert_eq!(ev[na..], on[na..], "beside the acting critic");
    assert_ne!(ev[..na], on[..na]);
}

/// Twin critics: the bootstrap is the smaller of the two target critics' values row by row
/// (so below Q'₁ where Q'₂ is lower), Q₂ is initialised apart from Q₁ and trained, its state
/// is saved and restored, and the acting weights are still actor ++ Q₁.
#[test]
fn twin_critics_bootstrap_from_the_smaller_target_value() {
    let twin = DdpgConfig {
        twin_critics: true,
        ..cfg()
    };
    let mut l = DdpgLearner::new(twin.clone(), 2, BOX1, &Philox::new(5)).unwrap();
    let single = DdpgLearner::new(cfg(), 2, BOX1, &Philox::new(5)).unwrap();
    assert_eq!(
        l.online_weights(0).unwrap(),
        single.online_weights(0).unwrap()
    );
    let dev = Device::Cpu;
    let s: Vec<f32> = (0..32).map(|k| (k as f32 * 0.37).sin()).collect();
    let next = Tensor::from_slice(&s, (1, 16, 2), &dev).unwrap();
    let row = |t: Tensor| t.flatten_all().unwrap().to_vec1::<f32>().unwrap();
    let q1 = row(single.bootstrap(&next, 1).unwrap());
    let c2 = l.critic2.as_ref().unwrap();
    let a_next = actor_forward(l.actor_shape(), l.bounds, &l.actor.target, &next).unwrap();
    let q2 = row(critic_forward(l.critic_shape(), &c2.target, &next, &a_next).unwrap());
    let both = row(l.bootstrap(&next, 1).unwrap());
    for ((b, x), y) in both.iter().zip(&q1).zip(&q2) {
        assert_eq!(*b, x.min(*y));
    }
    assert!(
        q1.iter().zip(&q2).any(|(x, y)| y < x),
        "Q'₂ below Q'₁ somewhere"
    );

    let c2_before = l.critic2.as_ref().unwrap().net.to_flat(0).unwrap();
    l.update(&two_rows()).unwrap();
    let c2 = l.critic2.as_ref().unwrap();
    assert_ne!(c2.net.to_flat(0).unwrap(), c2_before, "Q₂ is trained");
    let na = l.actor_shape().num_params();
    let acting = l.acting_weights(0).unwrap();
    assert_eq!(acting[na..], l.critic.net.to_flat(0).unwrap()[..]);

    let mut w = Writer::default();
    l.save_state(&mut w, 0).unwrap();
    let mut m = DdpgLearner::new(twin, 2, BOX1, &Philox::new(6)).unwrap();
    m.load_state(&mut Reader::new(&w.buf), 0).unwrap();
    assert_eq!(
        row(m.bootstrap(&next, 1).unwrap()),
        row(l.bootstrap(&next, 1).unwrap())
    );
    // A single-critic learner refuses a twin state rather than reading part of it.
    let mut one = DdpgLearner::new(cfg(), 2, BOX1, &Philox::new(6)).unwrap();
    let mut r = Reader::new(&w.buf);
    assert!(one.load_state(&mut r, 0).is_err() || r.finish().is_err());
}

/// Target policy smoothing: the noise of one update is N(0, σ·h) clipped to ±c·h (h the box's
/// half-width), its own per update and per slot (a stacked slot draws what it would alone),
/// and it moves the bootstrap, while σ = 0 leaves the target unsmoothed.
#[test]
fn target_policy_smoothing_draws_clipped_noise_per_update_and_slot() {
    let wide = ActionBox {
        dim: 2,
        low: -2.0,
        high: 2.0,
    };
    let smooth = DdpgConfig {
        target_noise: 0.2,
        target_noise_clip: 0.5,
        ..cfg()
    };
    let l = DdpgLearner::new(smooth.clone(), 2, wide, &Philox::new(14)).unwrap();
    let flat = |t: Tensor| t.flatten_all().unwrap().to_vec1::<f32>().unwrap();
    let n = 4000;
    let z = flat(l.target_noise(n, 7).unwrap());
    assert_eq!(z.len(), n * 2);
    assert!(z.iter().all(|x| x.abs() <= 1.0), "clipped to ±c·h = ±1");
    let clipped = z.iter().filter(|x| x.abs() == 1.0).count();
    // P(|N(0, 0.4)| > 1) = P(|N(0, 1)| > 2.5) ≈ 1.2 %.
    assert!(
        (40..=160).contains(&clipped),
        "{clipped} of {} clipped",
        z.len()
    );
    let inner: Vec<f64> = z
        .iter()
        .filter(|x| x.abs() < 1.0)
        .map(|&x| x as f64)
        .collect();
    let mean = inner.iter().sum::<f64>() / inner.len() as f64;
    let sd = (inner.iter().map(|x| (x - mean).powi(2)).sum::<f64>() / inner.len() as f64).sqrt();
    assert!(
        mean.abs() < 0.03 && (0.36..0.41).contains(&sd),
        "mean {mean}, sd {sd}"
    );
    assert_eq!(
        flat(l.target_noise(n, 7).unwrap()),
        z,
        "one update, one draw"
    );
    assert_ne!(
        flat(l.target_noise(n, 8).unwrap()),
        z,
        "a new draw per update"
    );

    let stack = DdpgLearner::stacked(smooth, 2, wide, &[Philox::new(13), Philox::new(14)]).unwrap();
    let both = flat(stack.target_noise(n, 7).unwrap());
    assert_eq!(
        both[n * 2..],
        z[..],
        "slot 1 draws what its learner alone does"
    );
    assert_ne!(both[..n * 2], z[..]);

    let plain = DdpgLearner::new(cfg(), 2, wide, &Philox::new(14)).unwrap();
    let s: Vec<f32> = (0..32).map(|k| (k as f32 * 0.37).sin()).collect();
    let next = Tensor::from_slice(&s, (1, 16, 2), &Device::Cpu).unwrap();
    let (q_smooth, q_plain) = (
        flat(l.bootstrap(&next, 1).unwrap()),
        flat(plain.bootstrap(&next, 1).unwrap()),
    );
    assert_eq!(
        l.online_weights(0).unwrap(),
        plain.online_weights(0).unwrap()
    );
    assert!(q_smooth.iter().zip(&q_plain).all(|(a, b)| a != b));
}

/// Delayed policy updates: with d = 2 the first update steps the critic only (actor and every
/// target stay), the second steps the actor and moves the targets.
#[test]
fn a_policy_delay_steps_the_actor_and_targets_every_dth_update() {
    let delayed = DdpgConfig {
        policy_delay: 2,
        ..cfg()
    };
    let mut l = DdpgLearner::new(delayed, 2, BOX1, &Philox::new(4)).unwrap();
    let (online0, target0) = (l.online_weights(0).unwrap(), l.target_weights(0).unwrap());
    let na = l.actor_shape().num_params();
    l.update(&two_rows()).unwrap();
    let (online1, target1) = (l.online_weights(0).unwrap(), l.target_weights(0).unwrap());
    assert_eq!(online1[..na], online0[..na], "the actor waits");
    assert_ne!(online1[na..], online0[na..], "the critic steps");
    assert_eq!(target1, target0, "the targets wait");
    assert_eq!(l.updates(), 1);
    l.update(&two_rows()).unwrap();
    let (online2, target2) = (l.online_weights(0).unwrap(), l.target_weights(0).unwrap());
    assert_ne!(online2[..na], online1[..na], "the actor steps");
    assert_ne!(target2[..na], target1[..na]);
    assert_ne!(target2[na..], target1[na..]);
    assert_eq!(l.updates(), 2);

    let mut every = DdpgLearner::new(cfg(), 2, BOX1, &Philox::new(4)).unwrap();
    every.update(&two_rows()).unwrap();
    assert_ne!(every.online_weights(0).unwrap()[..na], online0[..na]);
}

#[test]
fn targets_follow_by_polyak_and_acting_weights_are_actor_then_critic() {
    let mut l = DdpgLearner::new(cfg(), 2, BOX1, &Philox::new(7)).unwrap();
    let na = l.actor_shape().num_params();
    let nc = l.critic_shape().num_params();
    let w0 = l.online_weights(0).unwrap();
    assert_eq!(w0.len(), na + nc);
    assert_eq!(l.target_weights(0).unwrap(), w0, "targets start as copies");
    let b = two_rows();
    l.update(&b).unwrap();
    let (on, tg) = (l.online_weights(0).unwrap(), l.target_weights(0).unwrap());
    assert_ne!(on, w0, "both networks moved");
    for ((t, t0), o) in tg.iter().zip(&w0).zip(&on) {
        assert!((t - (0.05 * o + 0.95 * t0)).abs() < 1e-6);
    }
    // Targets record no gradient graph (a chain through every Polyak step would hold all
    // earlier targets in memory).
    l.update(&b).unwrap();
    assert!(!l.actor.target.track_op() && !l.critic.target.track_op());
    // load() restores both exactly.
    let mut m = DdpgLearner::new(cfg(), 2, BOX1, &Philox::new(8)).unwrap();
    m.load(&on, &tg).unwrap();
    assert_eq!(m.online_weights(0).unwrap(), on);
    assert_eq!(m.target_weights(0).unwrap(), tg);
    assert!(m.load(&on[1..], &tg).is_err());
    // acting_network = "target": the Polyak averages act, the online networks learn.
    let c = DdpgConfig {
        acting_network: ActingNetwork::Target,
        ..cfg()
    };
    let mut l = DdpgLearner::new(c, 2, BOX1, &Philox::new(7)).unwrap();
    l.update(&b).unwrap();
    assert_eq!(l.acting_weights(0).unwrap(), tg);
    assert_eq!(l.online_weights(0).unwrap(), on);
}

#[test]
fn a_non_finite_loss_is_reported_and_not_applied() {
    let mut l = DdpgLearner::new(cfg(), 2, BOX1, &Philox::new(9)).unwrap();
    let good = batch(
        vec![0.1; 4],
        vec![0.1; 4],
        vec![0.0; 2],
        vec![1.0; 2],
        vec![0.0; 2],
    );
    l.update(&good).unwrap();
    let before = (l.online_weights(0).unwrap(), l.target_weights(0).unwrap());
    let bad = batch(
        vec![0.1; 4],
        vec![0.1; 4],
        vec![0.0; 2],
        vec![f32::NAN; 2],
        vec![0.0; 2],
    );
    match l.update(&bad) {
        Err(UpdateError::NonFinite { step, .. }) => assert_eq!(step, 2),
        other => panic!("expected NonFinite, got {other:?}"),
    }
    assert_eq!(
        (l.online_weights(0).unwrap(), l.target_weights(0).unwrap()),
        before
    );
    assert_eq!(l.updates(), 1);
}

#[test]
fn the_tanh_output_is_scaled_to_the_box() {
    let b = ActionBox {
        dim: 1,
        low: -2.0,
        high: 6.0,
    };
    let l = DdpgLearner::new(cfg(), 2, b, &Philox::new(1)).unwrap();
    let (mul, add) = b.tanh_scale();
    assert_eq!((mul, add), (4.0, 2.0));
    let mu = mu_of(&l, &[100.0, -100.0])[0];
    assert!((-2.0..=6.0).contains(&mu), "{mu}");
}

/// `vec-train eval` loads what the run's evaluations scored: the acting pair, or the average
/// actor beside the acting critic.
#[test]
fn eval_checkpoint_prefixes_follow_the_evaluated_networks() {
    let with = |acting_network, eval_polyak_tau| {
        DdpgConfig {
            acting_network,
            eval_polyak_tau,
            ..DdpgConfig::default()
        }
        .eval_checkpoint_prefixes()
    };
    assert_eq!(with(ActingNetwork::Online, None), ("actor", "critic"));
    assert_eq!(
        with(ActingNetwork::Target, None),
        ("actor_target", "critic_target")
    );
    assert_eq!(
        with(ActingNetwork::Online, Some(1e-4)),
        (EVAL_AVERAGE_ACTOR, "critic")
    );
    assert_eq!(
        with(ActingNetwork::Target, Some(1e-4)),
        (EVAL_AVERAGE_ACTOR, "critic_target")
    );
}

#[test]
fn validation_names_field_and_range() {
    let bad = |c: DdpgConfig| c.validate().unwrap_err();
    assert!(bad(DdpgConfig {
        gamma: 1.5,
        ..DdpgConfig::default()
    })
    .contains("ddpg.gamma = 1.5 is outside [0, 1]"));
    assert!(bad(DdpgConfig {
        polyak_tau: 0.0,
        ..DdpgConfig::default()
    })
    .contains("ddpg.polyak_tau"));
    for t in [0.0, 1.5, f64::NAN] {
        assert!(bad(DdpgConfig {
            eval_polyak_tau: Some(t),
            ..DdpgConfig::default()
        })
        .contains("ddpg.eval_polyak_tau"));
    }
    assert!(bad(DdpgConfig {
        candidates: 0,
        ..DdpgConfig::default()
    })
    .contains("ddpg.candidates = 0"));
    assert!(bad(DdpgConfig {
        updates_per_collect: Some(4),
        replay_ratio: Some(1.0),
        ..DdpgConfig::default()
    })
    .contains("exclusive"));
    assert!(bad(DdpgConfig {
        actor_hidden: vec![],
        ..DdpgConfig::default()
    })
    .contains("ddpg.actor_hidden"));
    assert!(bad(DdpgConfig {
        critic_learning_rate_end: Some(-1.0),
        ..DdpgConfig::default()
    })
    .contains("ddpg.critic_learning_rate_end = -1"));
    for (c, want) in [
        (
            DdpgConfig {
                target_noise: -0.1,
                ..DdpgConfig::default()
            },
            "ddpg.target_noise = -0.1",
        ),
        (
            DdpgConfig {
                target_noise_clip: 0.0,
                ..DdpgConfig::default()
            },
            "ddpg.target_noise_clip = 0",
        ),
        (
            DdpgConfig {
                policy_delay: 0,
                ..DdpgConfig::default()
            },
            "ddpg.policy_delay = 0",
        ),
    ] {
        assert!(bad(c).contains(want), "{want}");
    }
    DdpgConfig::default().validate().unwrap();
    let l = DdpgLearner::new(
        DdpgConfig {
            actor_learning_rate: 1e-3,
            actor_learning_rate_end: Some(1e-4),
            critic_learning_rate: 2e-3,
            ..cfg()
        },
        2,
        BOX1,
        &Philox::new(0),
    )
    .unwrap();
    let (a, c) = l.learning_rates_at(0.5);
    assert!((a - 5.5e-4).abs() < 1e-12 && c == 2e-3, "{a} {c}");
    assert_eq!(l.learning_rates_at(3.0).0, 1e-4);
    // Neither updates_per_collect nor replay_ratio: replay_ratio 1.
    let c = DdpgConfig {
        replay_ratio: None,
        ..DdpgConfig::default()
    };
    assert_eq!(c.loop_params().updates_for(2560), 10);
}
