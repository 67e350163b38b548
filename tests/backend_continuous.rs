//! The CPU backend's continuous acting (DDPG, docs/method.md §2) against an independent
//! recomputation of every decision: the actor's μ(s) from candle's forward, the documented
//! Philox draws, the candidate sets and their critic scores from the f64 reference forward, the
//! Softmax pick of Eq. 2, and the RBE ε update of Eqs. 3–7 from the rollout's own rewards.

use candle_core::{Device, Tensor};
use vec_train::agents::ddpg::{actor_forward, DdpgConfig};
use vec_train::backend::cpu::CpuBackend;
use vec_train::backend::mlp::{forward_reference, init_weights};
use vec_train::backend::{ActorCritic, Backend, BackendConfig, Policy};
use vec_train::envs::{ActionBox, EnvId, EnvOptions};
use vec_train::explore::continuous::{candidate_set, uniform_box_action, Choice};
use vec_train::explore::{softmax_sample, Explorer, RbeParams, StrategyConfig};
use vec_train::rng::Philox;

const BOX: ActionBox = ActionBox {
    dim: 2,
    low: -1.0,
    high: 1.0,
};
const OBS: usize = 8;

fn spec(strategy: StrategyConfig) -> ActorCritic {
    let d = DdpgConfig {
        actor_hidden: vec![32, 24],
        critic_hidden: vec![24, 16],
        ..DdpgConfig::default()
    };
    ActorCritic {
        actor: d.actor_shape(OBS, 2),
        critic: d.critic_shape(OBS, 2),
        strategy,
        candidates: 16,
        candidate_sigma: 0.3,
        action_noise: 0.0,
    }
}

/// Weights with larger values than the default init, so the critic's scores spread and the
/// Softmax picks differ from candidate 0.
fn weights(s: &ActorCritic) -> Vec<f32> {
    let mut w = init_weights(&s.actor, &Philox::new(11));
    w.extend(
        init_weights(&s.critic, &Philox::new(12))
            .into_iter()
            .map(|x| 6.0 * x),
    );
    w
}

fn backend(s: &ActorCritic, n: usize) -> CpuBackend {
    let mut b = CpuBackend::new(&BackendConfig {
        env: EnvId::LunarLanderContinuous,
        env_options: EnvOptions::default(),
        num_envs: n,
        seed: 21,
        policy: Policy::ActorCritic(s.clone()),
        gamma: 0.99,
    })
    .unwrap();
    b.set_weights(&weights(s)).unwrap();
    b
}

fn mu_candle(s: &ActorCritic, w: &[f32], obs: &[f32]) -> Vec<f32> {
    let na = s.actor.num_params();
    let p = Tensor::from_slice(&w[..na], na, &Device::Cpu).unwrap();
    let x = Tensor::from_slice(obs, (obs.len() / OBS, OBS), &Device::Cpu).unwrap();
    actor_forward(&s.actor, BOX, &p, &x)
        .unwrap()
        .flatten_all()
        .unwrap()
        .to_vec1::<f32>()
        .unwrap()
}

/// Replays `steps` collects of one step each and checks every row's action and ε.
fn check(strategy: StrategyConfig, n: usize, steps: usize) -> (usize, usize, usize) {
    let s = spec(strategy.clone());
    let w = weights(&s);
    let mut b = backend(&s, n);
    let mut ex = Explorer::new(strategy, n, 2);
    let rng = Philox::new(21);
    let na = s.actor.num_params();
    let (mut greedy, mut uniform, mut cands) = (0, 0, 0);
    let mut mismatches = 0;
    for t in 0..steps {
        let r = b.collect(1).unwrap().clone();
        assert_eq!(
            (r.action_dim, r.actions_f32.len(), r.actions.len()),
            (2, 2 * n, 0)
        );
        let mu = mu_candle(&s, &w, &r.obs);
        for i in 0..n {
            let a = &r.actions_f32[i * 2..i * 2 + 2];
            assert!(a.iter().all(|x| (-1.0..=1.0).contains(x)), "{a:?}");
            assert_eq!(r.epsilon[i], ex.epsilon[i], "ε of instance {i} at step {t}");
            let (xi, u) = rng.explore_uniforms(i as u32, t as u32);
            let want: Vec<f32> = match ex.continuous_choice(i, xi) {
                Choice::Greedy => {
                    greedy += 1;
                    mu[i * 2..i * 2 + 2].to_vec()
                }
                Choice::Uniform => {
                    uniform += 1;
                    let mut a = [0.0f32; 2];
                    uniform_box_action(&rng, i as u32, t as u32, BOX, &mut a);
                    a.to_vec()
                }
                Choice::Candidates => {
                    cands += 1;
                    let mut c = vec![0.0f32; 32];
                    candidate_set(&rng, i as u32, t as u32, a_mu(&mu, i), 0.3, BOX, &mut c);
                    let obs = &r.obs[i * OBS..(i + 1) * OBS];
                    let q: Vec<f32> = (0..16)
                        .map(|k| {
                            let mut x = obs.to_vec();
                            x.extend_from_slice(&c[k * 2..k * 2 + 2]);
                            forward_reference(&s.critic, &w[na..], &x)[0]
                        })
                        .collect();
                    let pick = softmax_sample(&q, 1.0 / 5.0, u) as usize;
                    c[pick * 2..pick * 2 + 2].to_vec()
                }
            };
            // μ from candle and from the blocked CPU forward agree to f32 rounding; a candidate
            // pick can flip only where u falls within rounding of a CDF boundary.
            if (a[0] - want[0]).abs() > 1e-5 || (a[1] - want[1]).abs() > 1e-5 {
                mismatches += 1;
            }
            let done = r.terminated[i] != 0 || r.truncated[i] != 0;
            ex.update_one(i, r.rewards[i], done, r.episode_return[i], 0.0, 0);
        }
    }
    assert!(
        mismatches <= 1,
        "{mismatches} of {} decisions differ from the recomputation",
        n * steps
    );
    (greedy, uniform, cands)
}

fn a_mu(mu: &[f32], i: usize) -> &[f32] {
    &mu[i * 2..i * 2 + 2]
}

#[test]
fn rb_ddpg_decisions_and_epsilon_match_the_recomputation() {
    let (greedy, uniform, cands) = check(StrategyConfig::RbeSoftmax(RbeParams::default()), 96, 40);
    assert_eq!(uniform, 0);
    assert!(
        greedy > 0 && cands > 0,
        "greedy {greedy}, candidates {cands}"
    );
}

#[test]
fn softmax_over_candidates_is_taken_every_step() {
    let (greedy, uniform, cands) = check(StrategyConfig::Softmax { tau: 5.0 }, 64, 10);
    assert_eq!((greedy, uniform, cands), (0, 0, 640));
}

#[test]
fn epsilon_greedy_takes_uniform_actions_at_rate_epsilon() {
    let eg = StrategyConfig::EpsilonGreedy {
        epsilon: 0.2,
        epsilon_start: 1.0,
        epsilon_end: 0.05,
        decay_steps: 0,
    };
    let (greedy, uniform, cands) = check(eg, 128, 25);
    assert_eq!(cands, 0);
    let rate = uniform as f64 / (greedy + uniform) as f64;
    // 3200 decisions at p = 0.2: σ ≈ 0.007.
    assert!((rate - 0.2).abs() < 0.03, "uniform rate {rate}");
}

#[test]
fn greedy_acting_is_mu_and_the_same_seed_gives_the_same_rollout() {
    let s = spec(StrategyConfig::Greedy);
    let (mut a, mut b) = (backend(&s, 32), backend(&s, 32));
    for _ in 0..3 {
        let ra = a.collect(5).unwrap().clone();
        let rb = b.collect(5).unwrap();
        assert_eq!(ra.actions_f32, rb.actions_f32);
        assert_eq!(ra.obs, rb.obs);
        let mu = mu_candle(&s, &weights(&s), &ra.obs);
        for (x, y) in ra.actions_f32.iter().zip(&mu) {
            assert!((x - y).abs() < 1e-5, "{x} vs {y}");
        }
    }
}

#[test]
fn bad_policies_are_errors_not_panics() {
    let s = spec(StrategyConfig::Greedy);
    let cfg = |env, policy| BackendConfig {
        env,
        env_options: EnvOptions::default(),
        num_envs: 4,
        seed: 0,
        policy,
        gamma: 0.99,
    };
    let e = CpuBackend::new(&cfg(EnvId::LunarLander, Policy::ActorCritic(s.clone())))
        .err()
        .unwrap()
        .to_string();
    assert!(e.contains("discrete actions"), "{e}");
    let mut wrong = s.clone();
    wrong.actor = vec_train::backend::MlpShape::new(vec![8, 16, 3]);
    let e = CpuBackend::new(&cfg(
        EnvId::LunarLanderContinuous,
        Policy::ActorCritic(wrong),
    ))
    .err()
    .unwrap()
    .to_string();
    assert!(e.contains("actor shape"), "{e}");
    let vdbe = spec(StrategyConfig::VdbeSoftmax(Default::default()));
    let e = CpuBackend::new(&cfg(
        EnvId::LunarLanderContinuous,
        Policy::ActorCritic(vdbe),
    ))
    .err()
    .unwrap()
    .to_string();
    assert!(e.contains("vdbe-softmax"), "{e}");
    let mut b = backend(&s, 4);
    let e = b.set_weights(&[0.0; 7]).unwrap_err().to_string();
    assert!(e.contains("weight vector has 7 values"), "{e}");
}
