// Twin of src/envs/lunar_lander/lander.rs: one LunarLander step's env-level logic around the
// physics world (envs.md §B.5–§B.10): wind, engine impulses with dispersion, observation, shaping
// reward, termination. As in Gymnasium and on the CPU it is computed in f64 (math64.wgsl) and
// rounded to f32 where Box2D takes the values. The world is the private `w` (world.wgsl); the rest
// of the instance's state is its `LunarMeta` (lunar_common.wgsl).

// One instance's action: `discrete` (0 noop, 1 left, 2 main, 3 right engine) for LunarLander-v3,
// `cont` ([main, lateral], not yet clipped) for LunarLanderContinuous-v3.
struct Action {
    discrete: u32,
    cont: vec2<f32>,
}

// The engine powers a step used (fuel costs, §B.9).
struct Powers {
    main: f64,
    side: f64,
}

// The result of one env step.
struct StepResult {
    obs: array<f32, 8>,
    reward: f64,
    terminated: bool,
    // Terminated by sleeping (landed, +100) rather than by crash / out of bounds.
    landed: bool,
}

// The solver iteration counts of the run.
fn iterations() -> Iterations {
    return Iterations(params.velocity_iterations, params.position_iterations);
}

// The wind curve tanh(sin(0.02 k) + sin(π·0.01·k)) of §B.4 step 6.
fn wind_curve(k: i32) -> f64 {
    let kf = f64(k);
    return tanh_f64(sin_cos_f64(0.02lf * kf).x + sin_cos_f64(PI_F64 * 0.01lf * kf).x);
}

// §B.5 steps 1–5 on the world: wind, action clipping, engine impulses. `dispersion` holds the
// step's two raw uniform(−1, 1) draws.
fn pre_step(m: ptr<function, LunarMeta>, continuous: bool, action: Action, dispersion: vec2<f64>) -> Powers {
    if (params.enable_wind == 1u) {
        if (!(w.ground_contact[0] != 0u || w.ground_contact[1] != 0u)) {
            let wind_mag = wind_curve((*m).wind_idx) * f64(params.wind_power);
            (*m).wind_idx += 1;
            w.force.x += f32(wind_mag);
            let torque_mag = wind_curve((*m).torque_idx) * f64(params.turbulence_power);
            (*m).torque_idx += 1;
            w.torque += f32(torque_mag);
        }
    }
    var has_main = false;
    var main_power = 0.0lf;
    var has_side = false;
    var direction = 0.0lf;
    var side_power = 0.0lf;
    if (!continuous) {
        let a = action.discrete;
        has_main = a == 2u;
        main_power = 1.0lf;
        has_side = a == 1u || a == 3u;
        direction = f64(a) - 2.0lf;
        side_power = 1.0lf;
    } else {
        let a0 = clamp(f64(action.cont.x), -1.0lf, 1.0lf);
        let a1 = clamp(f64(action.cont.y), -1.0lf, 1.0lf);
        has_main = a0 > 0.0lf;
        main_power = (clamp(a0, 0.0lf, 1.0lf) + 1.0lf) * 0.5lf;
        has_side = abs(a1) > 0.5lf;
        // Rust's signum: ±1 (a1 is never 0 here).
        direction = select(1.0lf, -1.0lf, a1 < 0.0lf);
        side_power = clamp(abs(a1), 0.5lf, 1.0lf);
    }
    let origin = world_hull_origin();
    let px = f64(origin.p.x);
    let py = f64(origin.p.y);
    let angle = f64(origin.angle);
    let sc = sin_cos_f64(angle);
    let tip = vec2<f64>(sc.x, sc.y);
    let side_v = vec2<f64>(-tip.y, tip.x);
    let d = vec2<f64>(dispersion.x / SCALE, dispersion.y / SCALE);
    var powers = Powers(0.0lf, 0.0lf);
    if (has_main) {
        // §B.6: the main engine sits L = 4/30 + 2·d0 below the origin.
        let l = MAIN_ENGINE_Y_LOCATION / SCALE + 2.0lf * d.x;
        let ox = tip.x * l + side_v.x * d.y;
        let oy = -tip.y * l - side_v.y * d.y;
        let point = vec2<f32>(f32(px + ox), f32(py + oy));
        let impulse = vec2<f32>(f32(-ox * MAIN_ENGINE_POWER * main_power), f32(-oy * MAIN_ENGINE_POWER * main_power));
        world_apply_hull_impulse(impulse, point);
        powers.main = main_power;
    }
    if (has_side) {
        // §B.7, including Gymnasium's 17-vs-14 thruster position.
        let s = 3.0lf * d.y + direction * SIDE_ENGINE_AWAY / SCALE;
        let ox = tip.x * d.x + side_v.x * s;
        let oy = -tip.y * d.x - side_v.y * s;
        let point = vec2<f32>(f32(px + ox - tip.x * 17.0lf / SCALE), f32(py + oy + tip.y * SIDE_ENGINE_HEIGHT / SCALE));
        let impulse = vec2<f32>(f32(-ox * SIDE_ENGINE_POWER * side_power), f32(-oy * SIDE_ENGINE_POWER * side_power));
        world_apply_hull_impulse(impulse, point);
        powers.side = side_power;
    }
    return powers;
}

// §B.8–§B.10 on the stepped world: observation, shaping reward, fuel, termination.
fn post_step(m: ptr<function, LunarMeta>, powers: Powers) -> StepResult {
    let origin = world_hull_origin();
    let hull = w.bodies[0];
    var state: array<f64, 8>;
    state[0] = (f64(origin.p.x) - LUNAR_W / 2.0lf) / (LUNAR_W / 2.0lf);
    state[1] = (f64(origin.p.y) - (HELIPAD_Y + LEG_DOWN / SCALE)) / (LUNAR_H / 2.0lf);
    state[2] = f64(hull.v.x) * (LUNAR_W / 2.0lf) / FPS;
    state[3] = f64(hull.v.y) * (LUNAR_H / 2.0lf) / FPS;
    state[4] = f64(origin.angle);
    state[5] = 20.0lf * f64(hull.w) / FPS;
    state[6] = select(0.0lf, 1.0lf, w.ground_contact[0] != 0u);
    state[7] = select(0.0lf, 1.0lf, w.ground_contact[1] != 0u);
    let shaping = -100.0lf * sqrt(state[0] * state[0] + state[1] * state[1])
        - 100.0lf * sqrt(state[2] * state[2] + state[3] * state[3])
        - 100.0lf * abs(state[4])
        + 10.0lf * state[6]
        + 10.0lf * state[7];
    var reward = select(0.0lf, shaping - (*m).prev_shaping, (*m).has_prev != 0u);
    (*m).prev_shaping = shaping;
    (*m).has_prev = 1u;
    reward -= powers.main * 0.30lf;
    reward -= powers.side * 0.03lf;
    var terminated = false;
    var landed = false;
    if (w.game_over != 0u || abs(state[0]) >= 1.0lf) {
        terminated = true;
        reward = -100.0lf;
    }
    if (w.awake == 0u) {
        terminated = true;
        landed = true;
        reward = 100.0lf;
    }
    var obs: array<f32, 8>;
    for (var k = 0u; k < 8u; k += 1u) {
        obs[k] = f32(state[k]);
    }
    return StepResult(obs, reward, terminated, landed);
}
