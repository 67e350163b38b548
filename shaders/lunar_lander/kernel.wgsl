// The lander's act-and-step loop (design.md §D), one invocation per instance, the instance's world
// in the private `w` and its `LunarMeta` in storage between dispatches. Same sequence as
// `step_chunk` in src/envs/lunar_lander/env.rs driven by the CPU backend (src/backend/cpu/generic.rs):
// action → dispersion → engines → `world.Step` → observation, reward, termination → rollout row
// → same-step auto-reset.
//
// One env step is three passes, three pipelines: `lunar_solve` (action, engines, collide, island
// solve), `lunar_toi` (continuous collision) and `lunar_finish` (observation, reward, row, and on
// an episode end the reset's draws and new world). llvmpipe's compile time grows much faster
// than the shader: the whole step in one pipeline took ten minutes on a cold cache, and a
// reset's hidden step is a second world step. So the host dispatches, per env step, the three
// passes with `params.op` = LUNAR_OP_AGENT (every instance), then again with LUNAR_OP_RESET (only
// instances whose episode just ended; the others return at once). What varies otherwise is uniform too:
// `params.mode` (where actions come from: LUNAR_ACTIONS_RANDOM uniform random actions, the `bench`
// path; LUNAR_ACTIONS_NET the acting networks and the strategy, chosen by the `lunar_act` pass of
// act.wgsl before `lunar_solve`; LUNAR_ACTIONS_HEURISTIC Gymnasium's heuristic;
// LUNAR_ACTIONS_REPLAY every draw from the host in `aux`, env.wgsl: a recorded episode's replay;
// LUNAR_ACTIONS_HOST the host's actions in `aux`, two words per local instance, every other draw
// Philox's: the Python API's step), `params.record` (1 writes the rollout row of step
// `params.t_base`).
// The LUNAR_OP_* and LUNAR_ACTIONS_* values are generated from the host's (`lunar_layout.rs`):
// LUNAR_OP_INIT and LUNAR_OP_COUNTERS are `lunar_finish` only (every instance's first reset;
// gathering the counters), LUNAR_OP_EXPLORE is `lunar_act` only (act.wgsl: the exploration update
// after an agent step), LUNAR_OP_OBSERVE is `lunar_finish` only (every instance's current
// observation, after the step's auto-reset, into the OBS field of row `params.t_base`: what a
// host-stepped batch hands its caller).
const PHASE_AGENT: u32 = 0u;
const PHASE_RESET: u32 = 1u;

// Field offsets (in rows) of the structure-of-arrays rollout: the LRO_* constants generated
// from `LUNAR_ROLLOUT_FIELDS` (src/backend/wgpu/lunar_layout.rs).

fn lunar_write_obs(field: u32, row: u32, obs: array<f32, 8>) {
    let base = params.rows * field + row * 8u;
    for (var k = 0u; k < 8u; k += 1u) {
        rollout[base + k] = bitcast<u32>(obs[k]);
    }
}

// The action of instance `i` (local index `li`) at its step `m.gstep`.
fn lunar_action(i: u32, li: u32, m: LunarMeta) -> Action {
    let continuous = params.continuous == 1u;
    var a = Action(0u, vec2<f32>(0.0, 0.0));
    if (params.mode == LUNAR_ACTIONS_RANDOM) {
        if (continuous) {
            a.cont = uniform_box_action(i, m.gstep);
        } else {
            // `Philox::random_discrete_action`: half g & 1 of word (g >> 1) & 3 of call g >> 3.
            let g = m.gstep;
            let x = rng_u32x4(i, g >> 3u, PURPOSE_RANDOM_ACTION, 0u);
            let h = (x[(g >> 1u) & 3u] >> (16u * (g & 1u))) & 0xFFFFu;
            a.discrete = (h * 4u) >> 16u;
        }
    } else if (params.mode == LUNAR_ACTIONS_NET) {
        a.discrete = m.act_discrete;
        a.cont = m.act_cont;
    } else if (params.mode == LUNAR_ACTIONS_HEURISTIC) {
        if (continuous) {
            a.cont = heuristic_continuous(m.obs);
        } else {
            a.discrete = heuristic_discrete(m.obs);
        }
    } else if (params.mode == LUNAR_ACTIONS_REPLAY || params.mode == LUNAR_ACTIONS_HOST) {
        let j = select(replay_step_word(li), 2u * li, params.mode == LUNAR_ACTIONS_HOST);
        if (continuous) {
            a.cont = vec2<f32>(bitcast<f32>(aux[j]), bitcast<f32>(aux[j + 1u]));
        } else {
            a.discrete = aux[j];
        }
    }
    return a;
}

// Whether instance state `m` takes part in this dispatch's pass.
fn lunar_in_pass(m: LunarMeta) -> bool {
    return select(m.phase == PHASE_AGENT, m.phase == PHASE_RESET, params.op == LUNAR_OP_RESET);
}

// Pass 1: the agent step's action and engines (LUNAR_OP_AGENT), then the first half of the world
// step for every instance in the pass.
@compute @workgroup_size(64)
fn lunar_solve(@builtin(global_invocation_id) gid: vec3<u32>) {
    rng_key_from_params();
    let li = gid.x;
    if (li >= params.n) {
        return;
    }
    var m = lunar_state[li].info;
    if (!lunar_in_pass(m)) {
        return;
    }
    w = lunar_state[li].world;
    if (params.op == LUNAR_OP_AGENT) {
        let i = params.first + li;
        if (params.reset_counters == 1u) {
            m.done_count = 0u;
            m.done_len = 0u;
            m.done_ret = 0.0;
        }
        let a = lunar_action(i, li, m);
        m.act_discrete = a.discrete;
        m.act_cont = a.cont;
        if (params.mode != LUNAR_ACTIONS_NET) {
            // A policy without exploration state explores fully (the rollout's ε column).
            m.eps_used = 1.0;
        }
        let d = lunar_dispersion(i, li, m.gstep);
        let powers = pre_step(&m, params.continuous == 1u, a, d);
        m.powers_main = powers.main;
        m.powers_side = powers.side;
    }
    step_world_solve(iterations());
    lunar_state[li].world = w;
    lunar_state[li].info = m;
}

// Pass 2: the second half of the world step (TOI, clearing the forces).
@compute @workgroup_size(64)
fn lunar_toi(@builtin(global_invocation_id) gid: vec3<u32>) {
    rng_key_from_params();
    let li = gid.x;
    if (li >= params.n) {
        return;
    }
    if (!lunar_in_pass(lunar_state[li].info)) {
        return;
    }
    w = lunar_state[li].world;
    step_world_toi(iterations());
    lunar_state[li].world = w;
}

// Pass 3: the step's results. An agent step writes its
// rollout row and, at an episode end, begins the reset; a reset step gives the first observation.
@compute @workgroup_size(64)
fn lunar_finish(@builtin(global_invocation_id) gid: vec3<u32>) {
    rng_key_from_params();
    let li = gid.x;
    if (li >= params.n) {
        return;
    }
    var m = lunar_state[li].info;
    if (params.op == LUNAR_OP_COUNTERS) {
        lunar_counters(li, m);
        return;
    }
    if (params.op == LUNAR_OP_OBSERVE) {
        lunar_write_obs(LRO_OBS, params.t_base * params.n + li, m.obs);
        return;
    }
    if (params.op == LUNAR_OP_INIT) {
        m.eps = params.eps_init;
        begin_reset(params.first + li, &m);
        lunar_state[li].world = w;
        lunar_state[li].info = m;
        return;
    }
    if (!lunar_in_pass(m)) {
        return;
    }
    w = lunar_state[li].world;
    let r = post_step(&m, Powers(m.powers_main, m.powers_side));
    if (params.op == LUNAR_OP_RESET) {
        end_reset(&m, r);
    } else {
        m.gstep += 1u;
        m.ep_step += 1u;
        m.ep_return += r.reward;
        let truncated = !r.terminated && m.ep_step >= params.max_steps;
        let done = r.terminated || truncated;
        // What the exploration update (act.wgsl, LUNAR_OP_EXPLORE) reads.
        m.next_obs = r.obs;
        m.step_reward = f32(r.reward);
        m.step_return = select(0.0, f32(m.ep_return), done);
        m.step_flags = select(0u, STEP_TERMINATED, r.terminated) | select(0u, STEP_DONE, done);
        if (params.record == 1u) {
            let row = params.t_base * params.n + li;
            lunar_write_obs(LRO_OBS, row, m.obs);
            lunar_write_obs(LRO_NEXT_OBS, row, r.obs);
            rollout[params.rows * LRO_ACTION + row] = m.act_discrete;
            rollout[params.rows * LRO_ACTION_F32 + row * 2u] = bitcast<u32>(m.act_cont.x);
            rollout[params.rows * LRO_ACTION_F32 + row * 2u + 1u] = bitcast<u32>(m.act_cont.y);
            rollout[params.rows * LRO_REWARD + row] = bitcast<u32>(f32(r.reward));
            rollout[params.rows * LRO_TERMINATED + row] = select(0u, 1u, r.terminated);
            rollout[params.rows * LRO_TRUNCATED + row] = select(0u, 1u, truncated);
            rollout[params.rows * LRO_EP_RETURN + row] = bitcast<u32>(select(0.0, f32(m.ep_return), done));
            rollout[params.rows * LRO_EP_LENGTH + row] = select(0u, m.ep_step, done);
            rollout[params.rows * LRO_EPSILON + row] = bitcast<u32>(m.eps_used);
            rollout[params.rows * LRO_LANDED + row] = select(0u, 1u, r.landed);
        }
        if (done) {
            m.done_count += 1u;
            m.done_len += m.ep_step;
            m.done_ret += f32(m.ep_return);
            m.landed = select(0u, 1u, r.landed);
            // The reset draws use the counter of the step after the episode end.
            begin_reset(params.first + li, &m);
        } else {
            m.obs = r.obs;
        }
    }
    lunar_state[li].world = w;
    lunar_state[li].info = m;
}

// The episode counters and exploration state of instance `li`, LUNAR_COUNTER_WORDS words
// (count, summed lengths, summed returns, last landed, ε, Δr = |r_LT − r_MT|), so `run_steps`
// and `exploration_stats` read 24 bytes per instance, not 3.7 kB.
fn lunar_counters(li: u32, m: LunarMeta) {
    let at = li * LUNAR_COUNTER_WORDS;
    rollout[at] = m.done_count;
    rollout[at + 1u] = m.done_len;
    rollout[at + 2u] = bitcast<u32>(m.done_ret);
    rollout[at + 3u] = m.landed;
    rollout[at + 4u] = bitcast<u32>(m.eps);
    rollout[at + 5u] = bitcast<u32>(abs(m.r_lt - m.r_mt));
}
