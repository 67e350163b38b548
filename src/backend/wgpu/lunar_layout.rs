//! The lander program's host side of the shader layout (shaders/lunar_lander/): the constants the
//! WGSL solver shares with the Rust one (generated here from the Rust definitions, so the two
//! backends use the same f32 and f64 values), the rollout fields, and the word layout of one
//! instance's state (`LunarInst` of shaders/lunar_lander/common.wgsl).

use super::layout::{field_offset, fields_words};
use super::lunar::LunarActions;
use crate::envs::lunar_lander::consts as c;
use crate::envs::lunar_lander::physics::{distance, island, shapes, toi, world, Model};

/// Rollout fields of the lander program in buffer order, with their widths in words; the kernel
/// gets their `LRO_*` offsets (in rows) from this table.
pub const LUNAR_ROLLOUT_FIELDS: [(&str, usize); 11] = [
    ("OBS", c::OBS_DIM),
    ("NEXT_OBS", c::OBS_DIM),
    ("ACTION", 1),
    ("ACTION_F32", c::ACTION_DIM),
    ("REWARD", 1),
    ("TERMINATED", 1),
    ("TRUNCATED", 1),
    ("EP_RETURN", 1),
    ("EP_LENGTH", 1),
    ("EPSILON", 1),
    ("LANDED", 1),
];

/// Words per lander rollout row.
pub const LUNAR_ROLLOUT_WORDS: usize = fields_words(&LUNAR_ROLLOUT_FIELDS);

/// Offset (in rows) of lander rollout field `name`.
pub fn lunar_rollout_offset(name: &str) -> usize {
    field_offset(&LUNAR_ROLLOUT_FIELDS, name)
}

/// Words of the WGSL `World` (shaders/lunar_lander/physics/world.wgsl): bodies 3 × 14, joints
/// 2 × 6, contacts 33 × 22, terrain 100, then force, torque, inv_dt0, awake, steps, game_over,
/// ground_contact and a pad.
pub const WORLD_WORDS: usize = 3 * 14 + 2 * 6 + 33 * 22 + 100 + 10;
/// Words of `LunarMeta` (shaders/lunar_lander/common.wgsl): four f64, the observation, the
/// continuous action, 14 words of state and counters, then the step's results for the
/// exploration update (next observation, 6 words).
pub const META_WORDS: usize = 8 + 8 + 2 + 14 + 8 + 6;
/// Words per instance of the counters readback (`lunar_counters` of kernel.wgsl): episodes,
/// summed lengths, summed returns, last landed, ε, Δr.
pub const COUNTER_WORDS: usize = 6;
/// `params.op` of the lander kernel (shaders/lunar_lander/kernel.wgsl, act.wgsl), emitted as
/// `LUNAR_OP_*`: an agent step, the hidden reset step, the first reset, the counters readback,
/// the exploration update, the current observations readback (host-stepped batches).
pub const OP_AGENT: u32 = 0;
pub const OP_RESET: u32 = 1;
pub const OP_INIT: u32 = 2;
pub const OP_COUNTERS: u32 = 3;
pub const OP_EXPLORE: u32 = 4;
pub const OP_OBSERVE: u32 = 5;
/// A replay's `aux` words (env.wgsl, `LunarActions::Replay`): per instance 12 heights, the
/// initial force and the reset's dispersion, each f64 as two words; per (step, instance) row the
/// action (two words) and the dispersion (two f64).
pub const REPLAY_RESET_WORDS: usize = (c::CHUNKS + 1 + 2 + 2) * 2;
pub const REPLAY_STEP_WORDS: usize = 2 + 2 * 2;
/// Words of one `LunarInst`.
pub const INST_WORDS: usize = WORLD_WORDS + META_WORDS;

fn f32_lit(x: f32) -> String {
    // Debug prints the shortest decimal that reads back as the same f32.
    format!("{x:?}f")
}

fn f64_lit(x: f64) -> String {
    format!("{x:?}lf")
}

fn vec2_lit(v: [f32; 2]) -> String {
    format!("vec2<f32>({}, {})", f32_lit(v[0]), f32_lit(v[1]))
}

fn vec2_array(vs: &[[f32; 2]]) -> String {
    let items: Vec<String> = vs.iter().map(|v| vec2_lit(*v)).collect();
    format!("array<vec2<f32>, {}>({})", vs.len(), items.join(", "))
}

fn f32_array(xs: &[f32]) -> String {
    let items: Vec<String> = xs.iter().map(|x| f32_lit(*x)).collect();
    format!("array<f32, {}>({})", xs.len(), items.join(", "))
}

/// WGSL `const` declarations of every value the lander shaders share with the Rust solver and
/// env: Box2D's settings (shapes.rs), the scene's sizes and orders (world.rs, island.rs, toi.rs),
/// the shapes and mass data and joints of [`Model::new`], and Gymnasium's constants (consts.rs).
pub fn lunar_constants() -> String {
    let mut s = String::new();
    let mut f32c =
        |name: &str, v: f32| s.push_str(&format!("const {name}: f32 = {};\n", f32_lit(v)));
    f32c("F32_EPSILON", f32::EPSILON);
    f32c("F32_MAX", f32::MAX);
    // `b2_pi` (the same f32 as Rust's), for `b2Sweep::Normalize` in toi.wgsl.
    f32c("PI_F32", std::f32::consts::PI);
    f32c("LINEAR_SLOP", shapes::LINEAR_SLOP);
    f32c("POLYGON_RADIUS", shapes::POLYGON_RADIUS);
    f32c("ANGULAR_SLOP", shapes::ANGULAR_SLOP);
    f32c("MAX_LINEAR_CORRECTION", shapes::MAX_LINEAR_CORRECTION);
    f32c("MAX_ANGULAR_CORRECTION", shapes::MAX_ANGULAR_CORRECTION);
    f32c("MAX_TRANSLATION", shapes::MAX_TRANSLATION);
    f32c("MAX_ROTATION", shapes::MAX_ROTATION);
    f32c("BAUMGARTE", shapes::BAUMGARTE);
    f32c("TOI_BAUMGARTE", shapes::TOI_BAUMGARTE);
    f32c("TIME_TO_SLEEP", shapes::TIME_TO_SLEEP);
    f32c("LINEAR_SLEEP_TOLERANCE", shapes::LINEAR_SLEEP_TOLERANCE);
    f32c("ANGULAR_SLEEP_TOLERANCE", shapes::ANGULAR_SLEEP_TOLERANCE);
    f32c("AABB_EXTENSION", shapes::AABB_EXTENSION);
    f32c("AABB_MULTIPLIER", shapes::AABB_MULTIPLIER);
    f32c("DT", world::DT);
    f32c("GRAVITY", c::GRAVITY);
    f32c("TOI_TARGET", toi::TARGET);
    f32c("TOI_TOLERANCE", toi::TOLERANCE);
    // `W as f32` (naga does not fold an f64 constant into f32).
    f32c("LUNAR_W_F32", c::W as f32);
    // The continuous lander's action box (shaders/explore_continuous.wgsl).
    let bounds = crate::envs::EnvId::LunarLanderContinuous
        .action_space()
        .as_box()
        .expect("LunarLanderContinuous-v3 has a box action space");
    f32c("BOX_LOW", bounds.low);
    f32c("BOX_HIGH", bounds.high);
    let mut u32c = |name: &str, v: usize| s.push_str(&format!("const {name}: u32 = {v}u;\n"));
    u32c("MAX_SUB_STEPS", shapes::MAX_SUB_STEPS as usize);
    u32c("HULL", world::HULL);
    u32c("NUM_BODIES", world::NUM_BODIES);
    u32c("NUM_EDGES", world::NUM_EDGES);
    u32c("SLOTS_PER_BODY", island::SLOTS_PER_BODY);
    u32c("NUM_SLOTS", island::NUM_SLOTS);
    u32c("NO_EDGE", island::NO_EDGE as usize);
    u32c("TOI_ITERATIONS", toi::TOI_ITERATIONS as usize);
    u32c("ROOT_ITERATIONS", toi::ROOT_ITERATIONS as usize);
    u32c("MAX_POLYGON_VERTICES", distance::MAX_POLYGON_VERTICES);
    u32c(
        "TOI_POSITION_ITERATIONS",
        toi::TOI_POSITION_ITERATIONS as usize,
    );
    u32c("MAX_TOI_CONTACTS", toi::MAX_TOI_CONTACTS);
    u32c("CHUNKS", c::CHUNKS);
    u32c("LUNAR_COUNTER_WORDS", COUNTER_WORDS);
    u32c("REPLAY_RESET_WORDS", REPLAY_RESET_WORDS);
    u32c("REPLAY_STEP_WORDS", REPLAY_STEP_WORDS);
    for (name, v) in [
        ("AGENT", OP_AGENT),
        ("RESET", OP_RESET),
        ("INIT", OP_INIT),
        ("COUNTERS", OP_COUNTERS),
        ("EXPLORE", OP_EXPLORE),
        ("OBSERVE", OP_OBSERVE),
    ] {
        u32c(&format!("LUNAR_OP_{name}"), v as usize);
    }
    // Where `params.mode` says an agent step's actions come from (`LunarActions`).
    for (name, a) in [
        ("RANDOM", LunarActions::Random),
        ("NET", LunarActions::Policy),
        ("HEURISTIC", LunarActions::Heuristic),
        ("REPLAY", LunarActions::Replay),
        ("HOST", LunarActions::Host),
    ] {
        u32c(&format!("LUNAR_ACTIONS_{name}"), a as usize);
    }
    let order = |xs: &[usize]| {
        let items: Vec<String> = xs.iter().map(|x| format!("{x}u")).collect();
        format!("array<u32, {}>({})", xs.len(), items.join(", "))
    };
    s.push_str(&format!(
        "const CONTACT_BODY_ORDER = {};\n",
        order(&island::CONTACT_BODY_ORDER)
    ));
    s.push_str(&format!(
        "const JOINT_ORDER = {};\n",
        order(&island::JOINT_ORDER)
    ));
    for (name, v) in [
        ("LUNAR_W", c::W),
        ("LUNAR_H", c::H),
        ("FPS", c::FPS),
        ("SCALE", c::SCALE),
        ("HELIPAD_Y", c::HELIPAD_Y),
        ("LEG_DOWN", c::LEG_DOWN),
        ("MAIN_ENGINE_Y_LOCATION", c::MAIN_ENGINE_Y_LOCATION),
        ("MAIN_ENGINE_POWER", c::MAIN_ENGINE_POWER),
        ("SIDE_ENGINE_POWER", c::SIDE_ENGINE_POWER),
        ("SIDE_ENGINE_AWAY", c::SIDE_ENGINE_AWAY),
        ("SIDE_ENGINE_HEIGHT", c::SIDE_ENGINE_HEIGHT),
        ("INITIAL_RANDOM", c::INITIAL_RANDOM),
        ("PI_F64", std::f64::consts::PI),
    ] {
        s.push_str(&format!("const {name}: f64 = {};\n", f64_lit(v)));
    }
    let model = Model::new();
    let sh = &model.shapes;
    s.push_str(&format!(
        "const HULL_VERTICES = {};\n",
        vec2_array(&sh.hull.vertices)
    ));
    s.push_str(&format!(
        "const HULL_NORMALS = {};\n",
        vec2_array(&sh.hull.normals)
    ));
    s.push_str(&format!(
        "const HULL_CENTROID: vec2<f32> = {};\n",
        vec2_lit(sh.hull.centroid)
    ));
    s.push_str(&format!(
        "const LEG_VERTICES = {};\n",
        vec2_array(&sh.leg.vertices)
    ));
    s.push_str(&format!(
        "const LEG_NORMALS = {};\n",
        vec2_array(&sh.leg.normals)
    ));
    s.push_str(&format!(
        "const LEG_CENTROID: vec2<f32> = {};\n",
        vec2_lit(sh.leg.centroid)
    ));
    let per_body = |f: &dyn Fn(usize) -> f32| f32_array(&[f(0), f(1), f(2)]);
    s.push_str(&format!(
        "const MASS_INV_MASS = {};\n",
        per_body(&|b| sh.mass[b].inv_mass)
    ));
    s.push_str(&format!(
        "const MASS_INV_INERTIA = {};\n",
        per_body(&|b| sh.mass[b].inv_inertia)
    ));
    let centers: Vec<[f32; 2]> = sh.mass.iter().map(|m| m.local_center).collect();
    s.push_str(&format!(
        "const MASS_LOCAL_CENTER = {};\n",
        vec2_array(&centers)
    ));
    s.push_str(&format!(
        "const MAX_RADIUS = {};\n",
        f32_array(&sh.max_radius)
    ));
    s.push_str(&format!(
        "const BODY_FRICTION = {};\n",
        f32_array(&model.body_friction)
    ));
    let joints: Vec<String> = model
        .joints
        .iter()
        .map(|j| {
            format!(
                "JointDef({}, {}, {})",
                vec2_lit(j.anchor_a),
                vec2_lit(j.anchor_b),
                [
                    j.reference_angle,
                    j.lower,
                    j.upper,
                    j.motor_speed,
                    j.max_motor_impulse,
                    j.m_a,
                    j.i_a,
                    j.m_b,
                    j.i_b
                ]
                .map(f32_lit)
                .join(", ")
            )
        })
        .collect();
    s.push_str(&format!(
        "const JOINT_DEFS = array<JointDef, 2>({});\n",
        joints.join(", ")
    ));
    for (f, _) in LUNAR_ROLLOUT_FIELDS {
        s.push_str(&format!(
            "const LRO_{f}: u32 = {}u;\n",
            lunar_rollout_offset(f)
        ));
    }
    s
}

/// The lander program: the shared constants, these, then the WGSL files in dependency order.
pub fn lunar_shader_source() -> String {
    let mut s = super::layout::shared_constants();
    s.push_str(&lunar_constants());
    for part in [
        include_str!("../../../shaders/params.wgsl"),
        include_str!("../../../shaders/rng.wgsl"),
        include_str!("../../../shaders/math.wgsl"),
        include_str!("../../../shaders/lunar_lander/math64.wgsl"),
        include_str!("../../../shaders/lunar_lander/physics/b2.wgsl"),
        include_str!("../../../shaders/lunar_lander/physics/shapes.wgsl"),
        include_str!("../../../shaders/lunar_lander/physics/collide.wgsl"),
        include_str!("../../../shaders/lunar_lander/physics/contact_solver.wgsl"),
        include_str!("../../../shaders/lunar_lander/physics/joint.wgsl"),
        include_str!("../../../shaders/lunar_lander/physics/world.wgsl"),
        include_str!("../../../shaders/lunar_lander/physics/island.wgsl"),
        include_str!("../../../shaders/lunar_lander/physics/distance.wgsl"),
        include_str!("../../../shaders/lunar_lander/physics/toi.wgsl"),
        include_str!("../../../shaders/lunar_lander/physics/mod.wgsl"),
        include_str!("../../../shaders/lunar_lander/terrain.wgsl"),
        include_str!("../../../shaders/lunar_lander/common.wgsl"),
        include_str!("../../../shaders/lunar_lander/lander.wgsl"),
        include_str!("../../../shaders/lunar_lander/env.wgsl"),
        include_str!("../../../shaders/lunar_lander/heuristic.wgsl"),
        include_str!("../../../shaders/explore_continuous.wgsl"),
        include_str!("../../../shaders/lunar_lander/kernel.wgsl"),
    ] {
        s.push_str(part);
        s.push('\n');
    }
    s
}

/// The lander's acting program (shaders/lunar_lander/act.wgsl): the lander program with the
/// MLP forward and the strategies, its private arrays sized for layers up to `max_w` wide and
/// `max_a` Q-values or candidates. A module of its own, so the solver's pipelines do not depend
/// on the networks' sizes.
pub fn lunar_act_source(max_w: u32, max_a: u32) -> String {
    let mut s = format!("const MAX_W: u32 = {max_w}u;\nconst MAX_A: u32 = {max_a}u;\n");
    s.push_str(&lunar_shader_source());
    for part in [
        include_str!("../../../shaders/mlp.wgsl"),
        include_str!("../../../shaders/explore.wgsl"),
        include_str!("../../../shaders/lunar_lander/act.wgsl"),
    ] {
        s.push_str(part);
        s.push('\n');
    }
    s
}

#[cfg(test)]
mod tests {
    use super::*;

    #[test]
    fn generated_constants_read_back_as_the_rust_values() {
        let s = lunar_constants();
        let line = |name: &str| {
            s.lines()
                .find(|l| l.starts_with(&format!("const {name}:")))
                .unwrap_or_else(|| panic!("{name} missing in\n{s}"))
                .to_string()
        };
        let value = |name: &str| -> String {
            let l = line(name);
            l.split('=')
                .nth(1)
                .unwrap()
                .trim()
                .trim_end_matches(';')
                .to_string()
        };
        let f = value("ANGULAR_SLOP");
        assert_eq!(
            f.trim_end_matches('f').parse::<f32>().unwrap(),
            shapes::ANGULAR_SLOP
        );
        let h = value("HELIPAD_Y");
        assert_eq!(
            h.trim_end_matches("lf").parse::<f64>().unwrap(),
            c::HELIPAD_Y
        );
        assert!(
            s.contains("const JOINT_DEFS = array<JointDef, 2>(JointDef("),
            "{s}"
        );
        assert_eq!(value("LRO_NEXT_OBS"), "8u");
        assert_eq!(LUNAR_ROLLOUT_WORDS, 26);
    }

    /// Both lander programs parse and validate as naga (and so wgpu) would take them, and
    /// `LunarInst` is as long as the host's word count: without an adapter, so a broken shader
    /// fails here too and not only where a GPU runs the tests.
    #[test]
    fn the_lander_programs_validate_and_the_instance_layout_matches() {
        for (what, src) in [
            ("lander", lunar_shader_source()),
            ("acting", lunar_act_source(64, 16)),
        ] {
            let module = naga::front::wgsl::parse_str(&src)
                .unwrap_or_else(|e| panic!("{what}: {}", e.emit_to_string(&src)));
            naga::valid::Validator::new(
                naga::valid::ValidationFlags::all(),
                naga::valid::Capabilities::FLOAT64,
            )
            .validate(&module)
            .unwrap_or_else(|e| panic!("{what}: {}", e.emit_to_string(&src)));
            let inst = module
                .types
                .iter()
                .find(|(_, t)| t.name.as_deref() == Some("LunarInst"))
                .map(|(h, _)| h)
                .expect("LunarInst");
            let mut layouter = naga::proc::Layouter::default();
            layouter.update(module.to_ctx()).unwrap();
            assert_eq!(
                layouter[inst].size as usize,
                INST_WORDS * 4,
                "{what}: LunarInst"
            );
            let params = module
                .types
                .iter()
                .find(|(_, t)| t.name.as_deref() == Some("Params"))
                .map(|(h, _)| h)
                .expect("Params");
            assert_eq!(
                layouter[params].size as usize,
                std::mem::size_of::<super::super::layout::Params>(),
                "{what}: Params"
            );
        }
    }
}
