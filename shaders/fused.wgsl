// The fused act-and-step kernel (design.md §Data flow): one invocation per instance runs K steps
// of obs → MLP → strategy → env step → exploration update → rollout row → auto-reset, with the
// instance's state read once and written once. Same sequence as `Shard::chunk_step` in
// src/backend/cpu/fused.rs; with random actions (MODE 0) the same steps run as `fused_random`.

// Pipeline constants (one pipeline per combination): LLVM drops the code of the other modes,
// which a SIMD-per-lane driver such as llvmpipe would otherwise execute under a mask.
// MODE 0 random / 1 MLP / 2 actions from the host (`fused_host`); RECORD 1 writes rollout rows;
// STRATEGY and REWARD_KIND as in `Params`.
override MODE: u32 = 0u;
override RECORD: u32 = 0u;
override STRATEGY: u32 = 0u;
override REWARD_KIND: u32 = 0u;
// 1 where the dispatch may hold several runs (docs/design.md §M): each run's acting weights are
// its own block of `weights`. 0 keeps the unrolled forward's weight reads at constant indices.
override MULTI_RUN: u32 = 0u;

// A dispatch holds the instances of one or more runs side by side (`sweep --batch-seeds`,
// docs/design.md §M): instance i of run `run` is state entry gi = run·n + i, stepped with that
// run's Philox key (in its `Inst`), acting weights and rollout rows, so each run's transitions
// are those it collects alone. Each run's instances start on a workgroup boundary (the host
// dispatches ⌈n/64⌉ workgroups per run), so every workgroup steps one run and the index of the
// run's weights is the same in all its lanes. `enter_run` sets these.
var<private> row_base: u32;

// Enter run `run` with instance state `st`: its key for every draw, the first of its rollout
// rows (each run's rows are one block of `params.rows / runs`).
fn enter_run(run: u32, runs: u32, st: Inst) {
    rng_key = vec2<u32>(st.key0, st.key1);
    row_base = run * (params.rows / runs);
}

// Rollout row of step t of instance i of the current run.
fn row_of(t: u32, i: u32) -> u32 {
    return row_base + (params.t_base + t) * params.n + i;
}

// Field offsets (in rows) of the structure-of-arrays rollout buffer: the RO_* constants,
// generated from `ROLLOUT_FIELDS` (src/backend/wgpu/layout.rs).

// The §A.2 observation of state `s` (with its `trig`) into rollout field `field`, row `row`.
fn write_obs_row(field: u32, row: u32, s: vec4<f32>, trig: vec4<f32>) {
    let base = params.rows * field + row * 6u;
    rollout[base] = bitcast<u32>(trig.y);
    rollout[base + 1u] = bitcast<u32>(trig.x);
    rollout[base + 2u] = bitcast<u32>(trig.w);
    rollout[base + 3u] = bitcast<u32>(trig.z);
    rollout[base + 4u] = bitcast<u32>(s.z);
    rollout[base + 5u] = bitcast<u32>(s.w);
}

// One rollout row: the transition (s, a, r, s', terminated, truncated), the finished episode's
// return and length on its last row (0 elsewhere), and the ε the action was chosen with.
fn write_row(row: u32, s: vec4<f32>, trig: vec4<f32>, ns: vec4<f32>, trig_ns: vec4<f32>, a: u32, r: f32,
             terminated: bool, truncated: bool, st: Inst, eps_used: f32) {
    let done = terminated || truncated;
    write_obs_row(RO_OBS, row, s, trig);
    write_obs_row(RO_NEXT_OBS, row, ns, trig_ns);
    rollout[params.rows * RO_ACTION + row] = a;
    rollout[params.rows * RO_REWARD + row] = bitcast<u32>(r);
    rollout[params.rows * RO_TERMINATED + row] = select(0u, 1u, terminated);
    rollout[params.rows * RO_TRUNCATED + row] = select(0u, 1u, truncated);
    rollout[params.rows * RO_EP_RETURN + row] = bitcast<u32>(select(0.0, st.ep_ret, done));
    rollout[params.rows * RO_EP_LENGTH + row] = select(0u, st.ep_step, done);
    rollout[params.rows * RO_EPSILON + row] = bitcast<u32>(eps_used);
}

// One instance of the random-action loop (`fused_random`): its state, the trigonometry of its
// current env state, the step count at which its dispatch ends, and this iteration's Philox words.
struct RandomLane {
    st: Inst,
    trig: vec4<f32>,
    // gstep after this dispatch's K steps.
    g_end: u32,
    pending_reset: bool,
    // The 16-bit halves lo..hi of `x` are this iteration's steps (none when it is a reset; `hi`
    // drops to 0 when an episode ends, so the later halves wait for the reset).
    lo: u32,
    hi: u32,
    x: vec4<u32>,
}

fn random_lane(st: Inst) -> RandomLane {
    return RandomLane(st, acrobot_trig(st.s), st.gstep + params.k, false, 0u, 0u, vec4<u32>(0u));
}

fn random_lane_busy(lane: RandomLane) -> bool {
    return lane.st.gstep != lane.g_end || lane.pending_reset;
}

// The one Philox call of an iteration: the reset of an instance whose episode ended in the
// previous iteration (applied here; the counter is the step after the episode end, as in the
// per-step loop), else the random-action block (i, g >> 3) of its current step g, whose halves
// g & 7 .. 7 it steps (fewer if the dispatch ends first).
fn random_draw(i: u32, lane: ptr<function, RandomLane>) {
    let g = (*lane).st.gstep;
    let reset = (*lane).pending_reset;
    let counter = select(
        vec4<u32>(i, g >> 3u, PURPOSE_RANDOM_ACTION, 0u),
        vec4<u32>(i, g, PURPOSE_RESET, 0u),
        reset,
    );
    let x = philox4x32_10(counter, rng_key);
    (*lane).x = x;
    let lo = g & 7u;
    (*lane).lo = lo;
    (*lane).hi = select(min(8u, lo + ((*lane).g_end - g)), 0u, reset);
    if (reset) {
        (*lane).st.s = acrobot_reset_from_words(x);
        (*lane).trig = acrobot_trig((*lane).st.s);
        (*lane).st.ep_step = 0u;
        (*lane).st.ep_ret = 0.0;
        (*lane).pending_reset = false;
    }
}

// Half `w` of the drawn block as one env step, if it is one of this iteration's steps; the
// action is ⌊h·n / 2^16⌋ of the half h (`Philox::random_discrete_action`).
fn random_substep(i: u32, lane: ptr<function, RandomLane>, w: u32) {
    if (w < (*lane).lo || w >= (*lane).hi) {
        return;
    }
    let h = ((*lane).x[w >> 1u] >> (16u * (w & 1u))) & 0xFFFFu;
    let a = (h * params.n_actions) >> 16u;
    // This step's index in the dispatch (the rollout row block), before the counters advance.
    let t = params.k - ((*lane).g_end - (*lane).st.gstep);
    let s = (*lane).st.s;
    let e = acrobot_transition(REWARD_KIND, s, (*lane).trig, f32(a) - 1.0);
    (*lane).st.gstep += 1u;
    (*lane).st.ep_step += 1u;
    (*lane).st.ep_ret += e.r;
    let truncated = !e.terminated && (*lane).st.ep_step >= params.max_steps;
    if (RECORD == 1u) {
        write_row(row_of(t, i), s, (*lane).trig, e.ns, e.trig_ns, a, e.r, e.terminated, truncated,
                  (*lane).st, 1.0);
    }
    (*lane).st.s = e.ns;
    (*lane).trig = e.trig_ns;
    if (e.terminated || truncated) {
        (*lane).st.done_count += 1u;
        (*lane).st.done_len += (*lane).st.ep_step;
        (*lane).st.done_ret += (*lane).st.ep_ret;
        (*lane).pending_reset = true;
        (*lane).hi = 0u;
    }
}

// Uniform random actions (MODE 0): the K steps of instance i in iterations of exactly one
// Philox call (`random_draw`): the call either resets an instance whose episode ended in the
// previous iteration, or gives the random-action block (i, g >> 3) — its 16-bit half g & 7 is
// step g's action (`Philox::random_discrete_action`) — and the instance takes the steps from g
// to the end of that block, stopping early at an episode end or at step K.
// Why this shape: llvmpipe runs 8 invocations per SIMD register and executes every branch
// under a mask, so a per-step loop paid ten Philox rounds per step for the action and ten more
// for the rarely taken reset (BENCHMARKS.md has the figures). Step for step the transitions,
// actions, resets and counters are those of `Shard::chunk_step` in src/backend/cpu/fused.rs: a reset
// keeps the counter of the step after the episode end and is computed before the instance's
// next step (design.md §Data flow).
fn fused_random(gi: u32, i: u32, st: Inst) {
    var lane = random_lane(st);
    loop {
        if (!random_lane_busy(lane)) {
            break;
        }
        random_draw(i, &lane);
        // Half by half, unrolled (constant word indices and shifts, no loop mask).
        random_substep(i, &lane, 0u);
        random_substep(i, &lane, 1u);
        random_substep(i, &lane, 2u);
        random_substep(i, &lane, 3u);
        random_substep(i, &lane, 4u);
        random_substep(i, &lane, 5u);
        random_substep(i, &lane, 6u);
        random_substep(i, &lane, 7u);
    }
    state[gi] = lane.st;
}

// Same-step auto-reset after a step to `ns` (with its trig): where the episode ended, its
// counters go to the statistics and the next one starts from Philox at the step counter after
// the end; otherwise the instance moves on to `ns`.
fn advance(i: u32, st: ptr<function, Inst>, trig: ptr<function, vec4<f32>>, ns: vec4<f32>,
           trig_ns: vec4<f32>, done: bool) {
    if (done) {
        (*st).done_count += 1u;
        (*st).done_len += (*st).ep_step;
        (*st).done_ret += (*st).ep_ret;
        (*st).s = acrobot_reset_state(i, (*st).gstep);
        *trig = acrobot_trig((*st).s);
        (*st).ep_step = 0u;
        (*st).ep_ret = 0.0;
    } else {
        (*st).s = ns;
        *trig = trig_ns;
    }
}

// Actions from the host (MODE 2, always with RECORD 1): the Python API's `step(actions)`
// (src/backend/wgpu/host_env.rs). Step t of instance i takes action aux[(t_base + t)·n + i]
// (checked to be below n_actions by the host). The same sequence as `AcrobotVec::step` of
// src/envs/acrobot.rs in f32: transition, counters, time limit, same-step auto-reset. The row's
// OBS field then holds the observation after the step and its auto-reset, the one the caller
// acts on next (`StepBatch::obs`); the one the action was chosen from is the caller's already.
fn fused_host(gi: u32, i: u32, st0: Inst) {
    var st = st0;
    var trig = acrobot_trig(st.s);
    for (var t = 0u; t < params.k; t += 1u) {
        let row = row_of(t, i);
        let a = aux[row];
        let s = st.s;
        let e = acrobot_transition(REWARD_KIND, s, trig, f32(a) - 1.0);
        st.gstep += 1u;
        st.ep_step += 1u;
        st.ep_ret += e.r;
        let truncated = !e.terminated && st.ep_step >= params.max_steps;
        write_row(row, s, trig, e.ns, e.trig_ns, a, e.r, e.terminated, truncated, st, 1.0);
        advance(i, &st, &trig, e.ns, e.trig_ns, e.terminated || truncated);
        write_obs_row(RO_OBS, row, st.s, trig);
    }
    state[gi] = st;
}

// An instance's state at the start of a dispatch (episode counters cleared on the first one).
fn load_inst(i: u32) -> Inst {
    var st = state[i];
    if (params.reset_counters == 1u) {
        st.done_count = 0u;
        st.done_len = 0u;
        st.done_ret = 0.0;
    }
    return st;
}

@compute @workgroup_size(64)
fn fused_main(@builtin(global_invocation_id) gid: vec3<u32>,
              @builtin(workgroup_id) wg: vec3<u32>) {
    let groups = (params.n + 63u) / 64u;
    let run = wg.x / groups;
    let i = gid.x - run * groups * 64u;
    let runs = arrayLength(&state) / params.n;
    // The run's block of `weights`, in vec4s; the unrolled forward's weights, once per dispatch
    // (software adapters: mlp_fixed.rs), read before any invocation returns: every lane of a
    // workgroup reads the same addresses, which llvmpipe then loads once for all lanes.
    let w_base4 = select(0u, min(run, runs - 1u) * mlp_run_stride4(), MULTI_RUN == 1u);
    // @mlp-weights
    if (i >= params.n || run >= runs) {
        return;
    }
    let gi = run * params.n + i;
    var st = load_inst(gi);
    enter_run(run, runs, st);
    if (MODE == 0u) {
        fused_random(gi, i, st);
        return;
    }
    if (MODE == 2u) {
        fused_host(gi, i, st);
        return;
    }
    let n_act = params.n_actions;
    let total0 = f32(params.total_hi) * 4294967296.0 + f32(params.total_lo);
    var trig = acrobot_trig(st.s);
    for (var t = 0u; t < params.k; t += 1u) {
        // obs → MLP → strategy (Eq. 1, 2, 8); MODE 0 (random actions) is `fused_random`.
        acrobot_observe_into_input(st.s, trig);
        // @mlp-forward
        // ξ and u from one Philox call (`Philox::explore_uniforms`).
        let xu = rng_u32x4(i, st.gstep, PURPOSE_EXPLORE_TEST, 0u);
        let xi = u32_to_unit_f32(xu.x);
        let u = u32_to_unit_f32(xu.y);
        let eps_used = st.eps;
        let a = explore_select(STRATEGY, st.eps, xi, u, n_act);
        let q_taken = q_cur[a];
        // Env step (envs.md §A.4), reward, counters, time limit.
        let s = st.s;
        let e = acrobot_transition(REWARD_KIND, s, trig, f32(a) - 1.0);
        let ns = e.ns;
        let trig_ns = e.trig_ns;
        let r = e.r;
        let terminated = e.terminated;
        st.gstep += 1u;
        st.ep_step += 1u;
        st.ep_ret += r;
        let truncated = !terminated && st.ep_step >= params.max_steps;
        let done = terminated || truncated;
        // Exploration update of this instance's ε (method.md §1).
        switch STRATEGY {
            case STRATEGY_EPSILON_GREEDY: {
                if (params.eg_has_decay == 1u) {
                    st.eps = epsilon_schedule(total0 + f32(t + 1u) * f32(params.n));
                }
            }
            case STRATEGY_RBE_SOFTMAX: {
                let s3 = rbe_update(vec3<f32>(st.r_mt, st.r_lt, st.eps), r, done, st.ep_ret);
                st.r_mt = s3.x;
                st.r_lt = s3.y;
                st.eps = s3.z;
            }
            case STRATEGY_VDBE_SOFTMAX: {
                // TD error δ = r + γ(1 − term)·max_a Q(s', a) − Q(s, a) from the acting net.
                acrobot_observe_into_input(ns, trig_ns);
                // @mlp-forward
                var mx = q_cur[0];
                for (var b = 1u; b < n_act; b += 1u) {
                    mx = max(mx, q_cur[b]);
                }
                let not_term = select(1.0, 0.0, terminated);
                st.eps = vdbe_update(st.eps, r + params.gamma * not_term * mx - q_taken);
            }
            default: {}
        }
        if (RECORD == 1u) {
            write_row(row_of(t, i), s, trig, ns, trig_ns, a, r, terminated, truncated, st, eps_used);
        }
        advance(i, &st, &trig, ns, trig_ns, done);
    }
    state[gi] = st;
}
