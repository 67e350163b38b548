//! One LunarLander episode's env-level logic around the physics world (envs.md §B.4–§B.10):
//! wind, engine impulses with dispersion, the Box2D step, observation, shaping reward,
//! termination. All draws are passed in, so the same code serves the batched env (Philox draws)
//! and trace replay (recorded draws).

use super::consts::*;
use super::physics::{step_world, Iterations, Model, Terrain, World};
use super::LunarOptions;

/// One instance's action after the batch-level checks.
#[derive(Clone, Copy, Debug, PartialEq)]
pub enum Action {
    /// 0 noop, 1 left engine, 2 main engine, 3 right engine.
    Discrete(u32),
    /// [main, lateral], not yet clipped.
    Continuous([f64; 2]),
}

impl Action {
    pub fn noop(continuous: bool) -> Action {
        if continuous {
            Action::Continuous([0.0, 0.0])
        } else {
            Action::Discrete(0)
        }
    }
}

/// The result of one env step.
#[derive(Clone, Copy, Debug, PartialEq)]
pub struct StepResult {
    pub obs: [f32; OBS_DIM],
    pub reward: f64,
    pub terminated: bool,
    /// Terminated by sleeping (landed, +100) rather than by crash / out of bounds.
    pub landed: bool,
}

/// The engine powers a step used (fuel costs, §B.9).
#[derive(Clone, Copy, Debug, Default, PartialEq)]
pub struct Powers {
    pub main: f64,
    pub side: f64,
}

crate::snapshot_struct!(Powers { main, side });

/// One instance: its world plus the env's own state.
#[derive(Clone, Copy, Debug, PartialEq)]
pub struct Lander {
    pub world: World,
    pub prev_shaping: Option<f64>,
    /// (wind_idx, torque_idx) when wind is enabled (§B.4 step 6).
    pub wind: Option<(i32, i32)>,
}

impl Lander {
    /// A fresh world before the hidden reset step (§B.4 steps 1–7).
    pub fn new(
        model: &Model,
        terrain: Terrain,
        initial_force: [f64; 2],
        wind: Option<(i32, i32)>,
    ) -> Lander {
        Lander {
            world: World::new(model, terrain, initial_force),
            prev_shaping: None,
            wind,
        }
    }

    /// §B.4 step 8: the hidden no-op step; returns the first observation.
    pub fn reset_step(
        &mut self,
        model: &Model,
        opts: &LunarOptions,
        continuous: bool,
        dispersion: [f64; 2],
    ) -> [f32; OBS_DIM] {
        let powers = self.pre_step(model, opts, Action::noop(continuous), dispersion);
        step_world(model, &mut self.world, iterations(opts));
        self.post_step(model, powers).obs
    }

    /// §B.5 steps 1–5: wind, action clipping, engine impulses. `dispersion` holds the step's two
    /// raw uniform(−1, 1) draws.
    pub fn pre_step(
        &mut self,
        model: &Model,
        opts: &LunarOptions,
        action: Action,
        dispersion: [f64; 2],
    ) -> Powers {
        pre_step(
            model,
            opts,
            &mut self.world,
            &mut self.wind,
            action,
            dispersion,
        )
    }

    /// §B.8–§B.10 after `world.Step`: observation, shaping reward, fuel, termination.
    pub fn post_step(&mut self, model: &Model, powers: Powers) -> StepResult {
        post_step(model, &self.world, &mut self.prev_shaping, powers)
    }

    /// A full env step on this instance alone (scalar lanes).
    pub fn step(
        &mut self,
        model: &Model,
        opts: &LunarOptions,
        action: Action,
        dispersion: [f64; 2],
    ) -> StepResult {
        let powers = self.pre_step(model, opts, action, dispersion);
        step_world(model, &mut self.world, iterations(opts));
        self.post_step(model, powers)
    }
}

/// The solver iteration counts of `opts`.
pub fn iterations(opts: &LunarOptions) -> Iterations {
    Iterations {
        velocity: opts.velocity_iterations,
        position: opts.position_iterations,
    }
}

/// §B.5 steps 1–5 on a world: wind, action clipping, engine impulses.
pub fn pre_step(
    model: &Model,
    opts: &LunarOptions,
    w: &mut World,
    wind: &mut Option<(i32, i32)>,
    action: Action,
    dispersion: [f64; 2],
) -> Powers {
    if let Some((wind_idx, torque_idx)) = wind.as_mut() {
        if !(w.ground_contact[0] || w.ground_contact[1]) {
            let f = |k: i32| {
                let k = k as f64;
                ((0.02 * k).sin() + (std::f64::consts::PI * 0.01 * k).sin()).tanh()
            };
            let wind_mag = f(*wind_idx) * opts.wind_power as f64;
            *wind_idx += 1;
            w.force[0] += wind_mag as f32;
            let torque_mag = f(*torque_idx) * opts.turbulence_power as f64;
            *torque_idx += 1;
            w.torque += torque_mag as f32;
        }
    }
    let (main, side) = match action {
        Action::Discrete(a) => (
            (a == 2).then_some(1.0),
            (a == 1 || a == 3).then_some((a as f64 - 2.0, 1.0)),
        ),
        Action::Continuous(a) => {
            let a = [a[0].clamp(-1.0, 1.0), a[1].clamp(-1.0, 1.0)];
            (
                (a[0] > 0.0).then(|| (a[0].clamp(0.0, 1.0) + 1.0) * 0.5),
                (a[1].abs() > 0.5).then(|| (a[1].signum(), a[1].abs().clamp(0.5, 1.0))),
            )
        }
    };
    let (pos, angle) = w.hull_origin(model);
    let (px, py) = (pos[0] as f64, pos[1] as f64);
    let angle = angle as f64;
    let tip = (angle.sin(), angle.cos());
    let side_v = (-tip.1, tip.0);
    let d = [dispersion[0] / SCALE, dispersion[1] / SCALE];
    let mut powers = Powers::default();
    if let Some(m_power) = main {
        // §B.6: the main engine sits L = 4/30 + 2·d0 below the origin.
        let l = MAIN_ENGINE_Y_LOCATION / SCALE + 2.0 * d[0];
        let ox = tip.0 * l + side_v.0 * d[1];
        let oy = -tip.1 * l - side_v.1 * d[1];
        let point = [(px + ox) as f32, (py + oy) as f32];
        let impulse = [
            (-ox * MAIN_ENGINE_POWER * m_power) as f32,
            (-oy * MAIN_ENGINE_POWER * m_power) as f32,
        ];
        w.apply_hull_impulse(model, impulse, point);
        powers.main = m_power;
    }
    if let Some((direction, s_power)) = side {
        // §B.7, including Gymnasium's 17-vs-14 thruster position.
        let s = 3.0 * d[1] + direction * SIDE_ENGINE_AWAY / SCALE;
        let ox = tip.0 * d[0] + side_v.0 * s;
        let oy = -tip.1 * d[0] - side_v.1 * s;
        let point = [
            (px + ox - tip.0 * 17.0 / SCALE) as f32,
            (py + oy + tip.1 * SIDE_ENGINE_HEIGHT / SCALE) as f32,
        ];
        let impulse = [
            (-ox * SIDE_ENGINE_POWER * s_power) as f32,
            (-oy * SIDE_ENGINE_POWER * s_power) as f32,
        ];
        w.apply_hull_impulse(model, impulse, point);
        powers.side = s_power;
    }
    powers
}

/// §B.8–§B.10 on a stepped world: observation, shaping reward, fuel, termination.
pub fn post_step(
    model: &Model,
    w: &World,
    prev_shaping: &mut Option<f64>,
    powers: Powers,
) -> StepResult {
    let (pos, angle) = w.hull_origin(model);
    let hull = &w.bodies[0];
    let state = [
        (pos[0] as f64 - W / 2.0) / (W / 2.0),
        (pos[1] as f64 - (HELIPAD_Y + LEG_DOWN / SCALE)) / (H / 2.0),
        hull.v[0] as f64 * (W / 2.0) / FPS,
        hull.v[1] as f64 * (H / 2.0) / FPS,
        angle as f64,
        20.0 * hull.w as f64 / FPS,
        if w.ground_contact[0] { 1.0 } else { 0.0 },
        if w.ground_contact[1] { 1.0 } else { 0.0 },
    ];
    let shaping = -100.0 * (state[0] * state[0] + state[1] * state[1]).sqrt()
        - 100.0 * (state[2] * state[2] + state[3] * state[3]).sqrt()
        - 100.0 * state[4].abs()
        + 10.0 * state[6]
        + 10.0 * state[7];
    let mut reward = match *prev_shaping {
        Some(prev) => shaping - prev,
        None => 0.0,
    };
    *prev_shaping = Some(shaping);
    reward -= powers.main * 0.30;
    reward -= powers.side * 0.03;
    let mut terminated = false;
    let mut landed = false;
    if w.game_over || state[0].abs() >= 1.0 {
        terminated = true;
        reward = -100.0;
    }
    if !w.awake {
        terminated = true;
        landed = true;
        reward = 100.0;
    }
    StepResult {
        obs: state.map(|x| x as f32),
        reward,
        terminated,
        landed,
    }
}
