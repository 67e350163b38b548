//! Gymnasium's LunarLander constants (envs.md §B.2), in Gymnasium's own units (pixels unless
//! stated); metres are pixels / SCALE.

pub const FPS: f64 = 50.0;
pub const SCALE: f64 = 30.0;
pub const MAIN_ENGINE_POWER: f64 = 13.0;
pub const SIDE_ENGINE_POWER: f64 = 0.6;
/// Magnitude of the two initial-force draws (newtons).
pub const INITIAL_RANDOM: f64 = 1000.0;
pub const LANDER_POLY: [(f64, f64); 6] = [
    (-14.0, 17.0),
    (-17.0, 0.0),
    (-17.0, -10.0),
    (17.0, -10.0),
    (17.0, 0.0),
    (14.0, 17.0),
];
pub const LEG_AWAY: f64 = 20.0;
pub const LEG_DOWN: f64 = 18.0;
/// Half-extents passed to `SetAsBox`.
pub const LEG_W: f64 = 2.0;
pub const LEG_H: f64 = 8.0;
pub const LEG_SPRING_TORQUE: f64 = 40.0;
pub const SIDE_ENGINE_HEIGHT: f64 = 14.0;
pub const SIDE_ENGINE_AWAY: f64 = 12.0;
pub const MAIN_ENGINE_Y_LOCATION: f64 = 4.0;
pub const VIEWPORT_W: f64 = 600.0;
pub const VIEWPORT_H: f64 = 400.0;
/// World width and height in metres.
pub const W: f64 = VIEWPORT_W / SCALE;
pub const H: f64 = VIEWPORT_H / SCALE;
pub const CHUNKS: usize = 11;
/// The helipad height (the *unsmoothed* `H/4`; the smoothed pad sits at 0.33·3·H/4 = 3.3, §B.4).
pub const HELIPAD_Y: f64 = H / 4.0;
pub const GRAVITY: f32 = -10.0;
pub const MAX_EPISODE_STEPS: u32 = 1000;
pub const OBS_DIM: usize = 8;
pub const N_ACTIONS: usize = 4;
pub const ACTION_DIM: usize = 2;
