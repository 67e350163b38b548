// The lander's acting and exploring passes (design.md §L), one invocation per instance, on the
// `LunarMeta` of its state only (the world is not touched). Same sequence as the CPU backend's
// generic loop (`Generic::run` in src/backend/cpu/generic.rs) and, for DDPG, `ActorCriticCpu::act`
// (src/backend/actor_critic.rs):
// - LUNAR_OP_AGENT, before `lunar_solve`: obs → network → strategy → the action of this step
//   (kept in the meta, where `lunar_solve` reads it with params.mode = LUNAR_ACTIONS_NET);
// - LUNAR_OP_EXPLORE, after `lunar_finish`: the per-instance ε update from the step's reward,
//   end and return (`Explorer::update_one`), with the acting net's max_a Q(s', a) for VDBE.
// The weights buffer holds the Q-network (LunarLander-v3), or the actor and from
// params.critic_w_off the critic (LunarLanderContinuous-v3), each in the flat layout of
// `MlpShape`; their layer sizes are params.sizes from entry 0 and from params.critic_sizes_at.

// The critic's score of each candidate (Eq. 2 samples over them from q_cur).
var<private> cand_q: array<f32, MAX_A>;

// Observation `o` as the network input act_a[0..8].
fn lunar_input_obs(o: array<f32, 8>) {
    act_a[0] = vec4<f32>(o[0], o[1], o[2], o[3]);
    act_a[1] = vec4<f32>(o[4], o[5], o[6], o[7]);
}

// LunarLander-v3: the Q-network's values and the strategy's action (Eqs. 1, 2, 8).
fn lunar_act_discrete(i: u32, m: ptr<function, LunarMeta>) {
    lunar_input_obs((*m).obs);
    mlp_forward();
    let xu = rng_u32x4(i, (*m).gstep, PURPOSE_EXPLORE_TEST, 0u);
    let xi = u32_to_unit_f32(xu.x);
    let u = u32_to_unit_f32(xu.y);
    (*m).eps_used = (*m).eps;
    let a = explore_select(params.strategy, (*m).eps, xi, u, params.n_actions);
    (*m).act_discrete = a;
    (*m).q_taken = q_cur[a];
}

// μ(s): the actor's output through tanh, scaled to the box (`ActorCriticCpu::mu`). The input is
// clamped to ±10, where tanh is 1 in f32, because a driver's tanh may compute e^{2x} and
// overflow to NaN.
fn lunar_mu(o: array<f32, 8>) -> vec2<f32> {
    lunar_input_obs(o);
    mlp_forward();
    let half = (BOX_HIGH - BOX_LOW) / 2.0;
    let add = BOX_LOW + half;
    let z = clamp(vec2<f32>(q_cur[0], q_cur[1]), vec2<f32>(-10.0), vec2<f32>(10.0));
    return half * tanh(z) + add;
}

// The critic's Q(s, a) of observation `o` and action `a`.
fn lunar_critic(o: array<f32, 8>, a: vec2<f32>) -> f32 {
    lunar_input_obs(o);
    act_a[2] = vec4<f32>(a.x, a.y, 0.0, 0.0);
    mlp_forward_net(params.critic_sizes_at, params.critic_num_layers, params.critic_w_off);
    return q_cur[0];
}

// LunarLanderContinuous-v3: μ(s), the strategy's branch, and on the Softmax branch the candidate
// set scored by the critic and sampled with Eq. 2 (method.md §2); the optional action noise last.
fn lunar_act_continuous(i: u32, m: ptr<function, LunarMeta>) {
    let g = (*m).gstep;
    let mu = lunar_mu((*m).obs);
    let xu = rng_u32x4(i, g, PURPOSE_EXPLORE_TEST, 0u);
    let xi = u32_to_unit_f32(xu.x);
    let u = u32_to_unit_f32(xu.y);
    (*m).eps_used = (*m).eps;
    var a = mu;
    let choice = continuous_choice(params.strategy, (*m).eps, xi);
    if (choice == CHOICE_UNIFORM) {
        a = uniform_box_action(i, g);
    } else if (choice == CHOICE_CANDIDATES) {
        let k = params.candidates;
        for (var c = 0u; c < k; c += 1u) {
            cand_q[c] = lunar_critic((*m).obs, candidate(i, g, mu, params.candidate_sigma, c));
        }
        for (var c = 0u; c < k; c += 1u) {
            q_cur[c] = cand_q[c];
        }
        let pick = explore_softmax_sample(k, params.inv_tau, u);
        a = candidate(i, g, mu, params.candidate_sigma, pick);
    }
    if (params.action_noise > 0.0) {
        a = add_action_noise(i, g, params.action_noise, a);
    }
    (*m).act_cont = a;
}

// `Explorer::update_one` after the agent step `lunar_finish` recorded in the meta.
fn lunar_explore(m: ptr<function, LunarMeta>) {
    let r = (*m).step_reward;
    let done = ((*m).step_flags & STEP_DONE) != 0u;
    let terminated = ((*m).step_flags & STEP_TERMINATED) != 0u;
    switch params.strategy {
        case STRATEGY_EPSILON_GREEDY: {
            if (params.eg_has_decay == 1u) {
                (*m).eps = params.eg_now;
            }
        }
        case STRATEGY_RBE_SOFTMAX: {
            let s3 = rbe_update(vec3<f32>((*m).r_mt, (*m).r_lt, (*m).eps), r, done, (*m).step_return);
            (*m).r_mt = s3.x;
            (*m).r_lt = s3.y;
            (*m).eps = s3.z;
        }
        case STRATEGY_VDBE_SOFTMAX: {
            // TD error δ = r + γ(1 − term)·max_a Q(s', a) − Q(s, a) from the acting net.
            lunar_input_obs((*m).next_obs);
            mlp_forward();
            var mx = q_cur[0];
            for (var b = 1u; b < params.n_actions; b += 1u) {
                mx = max(mx, q_cur[b]);
            }
            let not_term = select(1.0, 0.0, terminated);
            (*m).eps = vdbe_update((*m).eps, r + params.gamma * not_term * mx - (*m).q_taken);
        }
        default: {}
    }
}

@compute @workgroup_size(64)
fn lunar_act(@builtin(global_invocation_id) gid: vec3<u32>) {
    rng_key_from_params();
    let li = gid.x;
    if (li >= params.n) {
        return;
    }
    var m = lunar_state[li].info;
    if (params.op == LUNAR_OP_EXPLORE) {
        lunar_explore(&m);
    } else if (params.continuous == 1u) {
        lunar_act_continuous(params.first + li, &m);
    } else {
        lunar_act_discrete(params.first + li, &m);
    }
    lunar_state[li].info = m;
}
