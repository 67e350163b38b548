//! `vec-train render`: a few episodes of one policy drawn as Gymnasium draws its envs, written as
//! an animated GIF (frames drawn with plotters, encoded on a fixed palette, `GifWriter`): Acrobot-v1's two links, joints and the target line at
//! height 1; the lander's moon (white) under a black sky, the helipad flags, the hull and legs in
//! Gymnasium's colours, and a flame where an engine fires. The env is the project's own CPU env
//! (one instance), so what is drawn is what trains.

use crate::backend::actor_critic::ActorCriticCpu;
use crate::backend::mlp::{MlpCpu, Scratch};
use crate::backend::Policy;
use crate::envs::acrobot::AcrobotVec;
use crate::envs::lunar_lander::consts as lc;
use crate::envs::lunar_lander::{heuristic, LunarLanderVec};
use crate::envs::registry::{make_cpu_acrobot, make_cpu_lander};
use crate::envs::{Actions, EnvId, EnvOptions, VecEnv};
use crate::explore::sampling::argmax;
use crate::rng::{u32_to_unit_f32, Philox, Purpose};
use plotters::coord::types::RangedCoordf64;
use plotters::coord::Shift;
use plotters::prelude::*;
use std::path::Path;

/// Where actions come from.
pub enum Actor {
    /// Uniform random actions (Philox, a stream of the render's seed).
    Random(Philox),
    /// Gymnasium's heuristic lander controller.
    Heuristic,
    /// A DQN checkpoint: argmax of the Q-network.
    Greedy(MlpCpu, Scratch),
    /// A DDPG checkpoint: the actor's μ(s).
    Mu(Box<ActorCriticCpu>),
}

/// One action, as the env takes it.
pub enum Act {
    Discrete(u32),
    Continuous([f32; 2]),
}

impl Actor {
    /// The actor for `policy` with `weights` (a checkpoint's), or `Random` / `Heuristic` by name.
    pub fn from_policy(
        env: EnvId,
        policy: &Policy,
        weights: &[f32],
        seed: u64,
    ) -> anyhow::Result<Actor> {
        Ok(match policy {
            Policy::Random => Actor::Random(Philox::new(seed).derive(0x5245_4E44)),
            Policy::Mlp { shape, .. } => {
                Actor::Greedy(MlpCpu::new(shape, weights)?, Scratch::default())
            }
            Policy::ActorCritic(ac) => {
                let bounds = env
                    .action_space()
                    .as_box()
                    .ok_or_else(|| anyhow::anyhow!("{env} has no continuous actions"))?;
                let mut a = ActorCriticCpu::new(ac, env.obs_dim(), bounds, seed)?;
                a.set_weights(weights)?;
                Actor::Mu(Box::new(a))
            }
        })
    }

    fn act(&mut self, env: EnvId, obs: &[f32], step: u32) -> Act {
        let continuous = env == EnvId::LunarLanderContinuous;
        match self {
            Actor::Random(rng) => {
                if continuous {
                    let u = rng.u32x4(0, step, Purpose::RandomAction, 0);
                    Act::Continuous([
                        -1.0 + 2.0 * u32_to_unit_f32(u[0]),
                        -1.0 + 2.0 * u32_to_unit_f32(u[1]),
                    ])
                } else {
                    let n = match env.action_space() {
                        crate::envs::ActionSpace::Discrete(n) => n as u32,
                        crate::envs::ActionSpace::Box { .. } => 1,
                    };
                    Act::Discrete(rng.random_discrete_action(0, step, n))
                }
            }
            Actor::Heuristic => {
                if continuous {
                    Act::Continuous(heuristic::continuous(obs))
                } else {
                    Act::Discrete(heuristic::discrete(obs))
                }
            }
            Actor::Greedy(net, scratch) => {
                let mut q = vec![0.0f32; net.shape().sizes[net.shape().sizes.len() - 1]];
                net.forward(obs, 1, &mut q, scratch);
                // The evaluation's argmax (numpy's tie rule: the first maximal action).
                Act::Discrete(argmax(&q))
            }
            Actor::Mu(ac) => {
                let mut a = [0.0f32; 2];
                ac.mu(obs, 1, &mut a);
                Act::Continuous(a)
            }
        }
    }
}

/// What to draw.
pub struct RenderOptions {
    pub env: EnvId,
    pub env_options: EnvOptions,
    pub episodes: usize,
    pub seed: u64,
    /// Draw every this many env steps (1: every step).
    pub every: usize,
    /// Stop an episode after this many steps (the env's time limit if larger).
    pub max_steps: Option<u32>,
}

/// What was drawn.
#[derive(Debug, Clone, serde::Serialize)]
pub struct RenderSummary {
    pub frames: usize,
    pub returns: Vec<f64>,
    pub lengths: Vec<u32>,
}

/// The env being drawn: the project's CPU env with one instance.
enum Scene {
    Acrobot(AcrobotVec),
    Lander(
        Box<LunarLanderVec>,
        crate::envs::lunar_lander::physics::Model,
    ),
}

/// Frame size in pixels: Gymnasium's screens (Acrobot 500 × 500, the lander 600 × 400).
fn frame_size(env: EnvId) -> (u32, u32) {
    match env {
        EnvId::Acrobot => (500, 500),
        _ => (lc::VIEWPORT_W as u32, lc::VIEWPORT_H as u32),
    }
}

/// Gymnasium's `render_fps`: Acrobot 15, the landers 50.
fn fps(env: EnvId) -> u32 {
    match env {
        EnvId::Acrobot => 15,
        _ => lc::FPS as u32,
    }
}

fn plot_err<E: std::fmt::Debug>(e: E) -> anyhow::Error {
    anyhow::anyhow!("drawing a frame: {e:?}")
}

/// Play `opts.episodes` episodes with `actor` and write them to `path` as one GIF.
pub fn render_gif(
    path: &Path,
    opts: &RenderOptions,
    actor: &mut Actor,
) -> anyhow::Result<RenderSummary> {
    anyhow::ensure!(opts.episodes > 0, "--episodes must be at least 1 (got 0)");
    anyhow::ensure!(opts.every > 0, "--every must be at least 1 (got 0)");
    super::report::figures::font_once()?;
    let env = opts.env;
    // The env the run trained on, with its options and time limit (`make_cpu_env`'s). No
    // auto-reset: an episode's last state is drawn before the next one starts.
    let mut scene = match env {
        EnvId::Acrobot => {
            Scene::Acrobot(make_cpu_acrobot(1, opts.seed, &opts.env_options)?.without_auto_reset())
        }
        EnvId::LunarLander | EnvId::LunarLanderContinuous => Scene::Lander(
            Box::new(make_cpu_lander(env, 1, opts.seed, &opts.env_options)?.without_auto_reset()),
            crate::envs::lunar_lander::physics::Model::new(),
        ),
    };
    let size = frame_size(env);
    let mut gif = GifWriter::create(path, size, FrameClock::new(opts.every, fps(env)))?;
    let mut summary = RenderSummary {
        frames: 0,
        returns: Vec::new(),
        lengths: Vec::new(),
    };
    let limit = opts
        .max_steps
        .unwrap_or(u32::MAX)
        .min(opts.env_options.time_limit(env));
    let mut step = 0u32;
    for episode in 0..opts.episodes {
        let (mut ret, mut t) = (0.0f64, 0u32);
        let mut last: Option<Act> = None;
        let mut done = false;
        loop {
            // Every K-th step, and the state the episode ended in (Gymnasium's `render()` after
            // the final step), so a solved Acrobot ends above its goal line and a lander on the
            // ground.
            let ended = done || t >= limit;
            if ended || (t as usize).is_multiple_of(opts.every) {
                let caption = format!(
                    "{env}\nepisode {}/{}  step {t}  return {ret:.1}",
                    episode + 1,
                    opts.episodes
                );
                gif.frame(|root| match &scene {
                    Scene::Acrobot(a) => draw_acrobot(root, a.state(0), &caption),
                    Scene::Lander(l, model) => {
                        draw_lander(root, l.world(0), model, last.as_ref(), &caption)
                    }
                })?;
                summary.frames += 1;
            }
            if ended {
                break;
            }
            crate::train::interrupt::check("no GIF written")?;
            let obs: Vec<f32> = match &scene {
                Scene::Acrobot(a) => a.obs().to_vec(),
                Scene::Lander(l, _) => l.obs().to_vec(),
            };
            let act = actor.act(env, &obs, step);
            step += 1;
            let r = {
                let actions = match &act {
                    Act::Discrete(a) => Actions::Discrete(std::slice::from_ref(a)),
                    Act::Continuous(a) => Actions::Continuous(a),
                };
                match &mut scene {
                    Scene::Acrobot(a) => a.step(actions)?,
                    Scene::Lander(l, _) => l.step(actions)?,
                }
            };
            ret += r.reward[0] as f64;
            t += 1;
            done = r.done(0);
            last = Some(act);
        }
        summary.returns.push(ret);
        summary.lengths.push(t);
        if episode + 1 < opts.episodes {
            // The draws the auto-reset would have made (`without_auto_reset`), or, after a cut
            // by --max-steps, a fresh episode.
            match &mut scene {
                Scene::Acrobot(a) => {
                    a.reset();
                }
                Scene::Lander(l, _) => {
                    l.reset();
                }
            }
        }
    }
    gif.finish()?;
    Ok(summary)
}

/// What one frame shows: an Acrobot state, or a lander's world with the action it last took
/// (its engines' flames).
pub enum FrameScene<'a> {
    Acrobot([f64; 4]),
    Lander {
        world: &'a crate::envs::lunar_lander::physics::World,
        model: &'a crate::envs::lunar_lander::physics::Model,
        last: Option<&'a Act>,
    },
}

/// One frame of `env` drawn as `vec-train render` draws it (nothing written over it when
/// `caption` is empty), as Gymnasium's `rgb_array`: RGB bytes, row-major, and the
/// `(width, height)` of Gymnasium's screen for the env.
pub fn frame_rgb(
    env: EnvId,
    scene: FrameScene<'_>,
    caption: &str,
) -> anyhow::Result<(Vec<u8>, (u32, u32))> {
    super::report::figures::font_once()?;
    let size = frame_size(env);
    let mut rgb = vec![0u8; (size.0 * size.1 * 3) as usize];
    {
        let root = BitMapBackend::with_buffer(&mut rgb, size).into_drawing_area();
        match scene {
            FrameScene::Acrobot(s) => draw_acrobot(&root, s, caption)?,
            FrameScene::Lander { world, model, last } => {
                draw_lander(&root, world, model, last, caption)?
            }
        }
        root.present().map_err(plot_err)?;
    }
    Ok((rgb, size))
}

/// The GIF's frame delays: `every` env steps at the env's `fps` per frame, in the hundredths of a
/// second GIF counts in, each rounded so that their running sum stays on the exact time (at 15
/// fps, one step a frame: 7, 6, 7, 7, 6, … rather than 6 throughout, 10 % fast).
struct FrameClock {
    every: u128,
    fps: u128,
    frames: u128,
}

impl FrameClock {
    fn new(every: usize, fps: u32) -> Self {
        FrameClock {
            every: every as u128,
            fps: fps.max(1) as u128,
            frames: 0,
        }
    }

    /// The delay of the next frame (at least 1).
    fn next_delay(&mut self) -> u16 {
        let at = |k: u128| (k * self.every * 100 + self.fps / 2) / self.fps;
        let d = at(self.frames + 1) - at(self.frames);
        self.frames += 1;
        d.clamp(1, u16::MAX as u128) as u16
    }
}

/// An animated GIF on a fixed palette: the scene's colours and their blends with white and
/// black (the anti-aliased edges and text), each pixel mapped to the nearest entry. A palette
/// quantised per frame (plotters' own GIF backend) loses the small coloured shapes of these
/// scenes to the large white and black areas.
struct GifWriter {
    encoder: gif::Encoder<std::io::BufWriter<std::fs::File>>,
    size: (u32, u32),
    clock: FrameClock,
    palette: Vec<[u8; 3]>,
    nearest: std::collections::HashMap<[u8; 3], u8>,
    rgb: Vec<u8>,
}

impl GifWriter {
    fn create(path: &Path, size: (u32, u32), clock: FrameClock) -> anyhow::Result<Self> {
        let mut palette: Vec<[u8; 3]> = Vec::new();
        let bases = [
            WHITE,
            BLACK,
            ACROBOT_LINK,
            ACROBOT_JOINT,
            LANDER_FILL,
            LANDER_EDGE,
            FLAG,
            FLAME,
            CAPTION_DARK,
            CAPTION_LIGHT,
        ];
        for c in bases {
            for bg in [WHITE, BLACK] {
                for k in 0..8u32 {
                    let mix = |a: u8, b: u8| ((a as u32 * k + b as u32 * (7 - k)) / 7) as u8;
                    let p = [mix(c.0, bg.0), mix(c.1, bg.1), mix(c.2, bg.2)];
                    if !palette.contains(&p) {
                        palette.push(p);
                    }
                }
            }
        }
        debug_assert!(palette.len() <= 256);
        let flat: Vec<u8> = palette.iter().flatten().copied().collect();
        let file = std::fs::File::create(path)
            .map_err(|e| anyhow::anyhow!("cannot write `{}`: {e}", path.display()))?;
        let gif_err = |e: gif::EncodingError| anyhow::anyhow!("writing `{}`: {e}", path.display());
        let mut encoder = gif::Encoder::new(
            std::io::BufWriter::new(file),
            size.0 as u16,
            size.1 as u16,
            &flat,
        )
        .map_err(gif_err)?;
        encoder.set_repeat(gif::Repeat::Infinite).map_err(gif_err)?;
        Ok(GifWriter {
            encoder,
            size,
            clock,
            palette,
            nearest: std::collections::HashMap::new(),
            rgb: vec![0; (size.0 * size.1 * 3) as usize],
        })
    }

    /// Draw one frame with `draw` and append it.
    fn frame(
        &mut self,
        draw: impl FnOnce(&DrawingArea<BitMapBackend<'_>, Shift>) -> anyhow::Result<()>,
    ) -> anyhow::Result<()> {
        {
            let root = BitMapBackend::with_buffer(&mut self.rgb, self.size).into_drawing_area();
            draw(&root)?;
            root.present().map_err(plot_err)?;
        }
        let palette = &self.palette;
        let nearest = &mut self.nearest;
        let pixels: Vec<u8> = self
            .rgb
            .chunks_exact(3)
            .map(|px| {
                let key = [px[0], px[1], px[2]];
                *nearest.entry(key).or_insert_with(|| {
                    let d = |p: &[u8; 3]| {
                        (0..3)
                            .map(|i| (p[i] as i32 - key[i] as i32).pow(2))
                            .sum::<i32>()
                    };
                    (0..palette.len())
                        .min_by_key(|&i| d(&palette[i]))
                        .unwrap_or(0) as u8
                })
            })
            .collect();
        let mut frame =
            gif::Frame::from_indexed_pixels(self.size.0 as u16, self.size.1 as u16, &pixels, None);
        frame.delay = self.clock.next_delay();
        self.encoder
            .write_frame(&frame)
            .map_err(|e| anyhow::anyhow!("writing a GIF frame: {e}"))
    }

    fn finish(self) -> anyhow::Result<()> {
        let mut w = self
            .encoder
            .into_inner()
            .map_err(|e| anyhow::anyhow!("{e}"))?;
        std::io::Write::flush(&mut w).map_err(|e| anyhow::anyhow!("writing the GIF: {e}"))
    }
}

const ACROBOT_LINK: RGBColor = RGBColor(0, 204, 204);
const ACROBOT_JOINT: RGBColor = RGBColor(204, 204, 0);
const LANDER_FILL: RGBColor = RGBColor(128, 102, 230);
const LANDER_EDGE: RGBColor = RGBColor(77, 77, 128);
const FLAG: RGBColor = RGBColor(204, 204, 0);
const FLAME: RGBColor = RGBColor(255, 140, 20);
const CAPTION_DARK: RGBColor = RGBColor(90, 90, 90);
const CAPTION_LIGHT: RGBColor = RGBColor(220, 220, 220);

/// A frame's caption in its top-left corner, one line under another (nothing for an empty one:
/// Python's `rgb_array`).
fn draw_caption<DB: DrawingBackend>(
    root: &DrawingArea<DB, Shift>,
    caption: &str,
    colour: &RGBColor,
) -> anyhow::Result<()>
where
    DB::ErrorType: 'static,
{
    // Short lines: a single long one ran over the lander where it starts, at the top centre.
    for (k, line) in caption.lines().enumerate() {
        root.draw(&Text::new(
            line.to_string(),
            (8, 6 + 20 * k as i32),
            caption_style(colour),
        ))
        .map_err(plot_err)?;
    }
    Ok(())
}

/// The caption of a frame, dark on Acrobot's white, light on the lander's black sky.
fn caption_style(colour: &RGBColor) -> TextStyle<'static> {
    ("sans-serif", 16).into_font().color(colour)
}

/// Gymnasium's `AcrobotEnv.render`: the pivot at the centre, bound 2.2, link 1 from the pivot to
/// (sin θ1, −cos θ1), link 2 on to that plus (sin(θ1 + θ2), −cos(θ1 + θ2)), the goal line at
/// height 1.
fn draw_acrobot<DB: DrawingBackend>(
    root: &DrawingArea<DB, Shift>,
    s: [f64; 4],
    caption: &str,
) -> anyhow::Result<()>
where
    DB::ErrorType: 'static,
{
    root.fill(&WHITE).map_err(plot_err)?;
    let bound = 2.2;
    let mut chart = ChartBuilder::on(root)
        .build_cartesian_2d(-bound..bound, -bound..bound)
        .map_err(plot_err)?;
    let (t1, t2) = (s[0], s[1]);
    let p1 = (t1.sin(), -t1.cos());
    let p2 = (p1.0 + (t1 + t2).sin(), p1.1 - (t1 + t2).cos());
    let px = root.dim_in_pixel().0 as f64 / (2.0 * bound);
    chart
        .draw_series(std::iter::once(PathElement::new(
            vec![(-bound, 1.0), (bound, 1.0)],
            BLACK.stroke_width(1),
        )))
        .map_err(plot_err)?;
    for (a, b) in [((0.0, 0.0), p1), (p1, p2)] {
        chart
            .draw_series(std::iter::once(PathElement::new(
                vec![a, b],
                ACROBOT_LINK.stroke_width((0.1 * px) as u32),
            )))
            .map_err(plot_err)?;
    }
    for p in [(0.0, 0.0), p1] {
        chart
            .draw_series(std::iter::once(Circle::new(
                p,
                (0.05 * px) as u32,
                ACROBOT_JOINT.filled(),
            )))
            .map_err(plot_err)?;
    }
    draw_caption(root, caption, &CAPTION_DARK)
}

/// Gymnasium's `LunarLander.render` without its particles: white moon under a black sky, the
/// helipad flags, the hull and legs filled and outlined, and a flame for each engine the last
/// action fired (main: action 2 or a main throttle > 0; sides: 1 / 3 or |lateral| > 0.5).
fn draw_lander<DB: DrawingBackend>(
    root: &DrawingArea<DB, Shift>,
    world: &crate::envs::lunar_lander::physics::World,
    model: &crate::envs::lunar_lander::physics::Model,
    last: Option<&Act>,
    caption: &str,
) -> anyhow::Result<()>
where
    DB::ErrorType: 'static,
{
    root.fill(&WHITE).map_err(plot_err)?;
    let (w, h) = (lc::W, lc::H);
    let mut chart = ChartBuilder::on(root)
        .build_cartesian_2d(0.0..w, 0.0..h)
        .map_err(plot_err)?;
    let f = |v: [f32; 2]| (v[0] as f64, v[1] as f64);
    // The sky: above each terrain edge (edge 0 is the world's floor).
    for e in world.terrain.edges.iter().skip(1) {
        let (a, b) = (f(e[0]), f(e[1]));
        chart
            .draw_series(std::iter::once(Polygon::new(
                vec![a, b, (b.0, h), (a.0, h)],
                BLACK.filled(),
            )))
            .map_err(plot_err)?;
    }
    // Helipad flags at the chunks either side of the middle one.
    let chunk_x = |i: usize| w / (lc::CHUNKS as f64 - 1.0) * i as f64;
    let helipad_y = world.terrain.helipad_y() as f64;
    for x in [chunk_x(lc::CHUNKS / 2 - 1), chunk_x(lc::CHUNKS / 2 + 1)] {
        let top = helipad_y + 50.0 / lc::SCALE;
        chart
            .draw_series(std::iter::once(PathElement::new(
                vec![(x, helipad_y), (x, top)],
                WHITE.stroke_width(1),
            )))
            .map_err(plot_err)?;
        chart
            .draw_series(std::iter::once(Polygon::new(
                vec![
                    (x, top),
                    (x, top - 10.0 / lc::SCALE),
                    (x + 25.0 / lc::SCALE, top - 5.0 / lc::SCALE),
                ],
                FLAG.filled(),
            )))
            .map_err(plot_err)?;
    }
    // Flames first, so the hull covers their roots.
    let hull = &world.bodies[0];
    let xf = model.transform(0, hull);
    let (sin, cos) = (hull.a.sin() as f64, hull.a.cos() as f64);
    let tip = (-sin, cos);
    let side = (cos, sin);
    let centre = f(xf.p);
    // Which side flames: Gymnasium's side engine with direction d (action − 2, or the sign of
    // the lateral throttle) emits its particles at −d·SIDE_ENGINE_AWAY along the hull's x axis.
    let (main, lateral) = match last {
        Some(Act::Discrete(a)) => (*a == 2, [0.0, 1.0, 0.0, -1.0][*a as usize % 4]),
        Some(Act::Continuous(a)) => (
            a[0] > 0.0,
            if a[1].abs() > 0.5 {
                -a[1].signum() as f64
            } else {
                0.0
            },
        ),
        None => (false, 0.0),
    };
    let flame = |from: (f64, f64), dir: (f64, f64), len: f64, half: f64| {
        let n = (-dir.1, dir.0);
        vec![
            (from.0 + n.0 * half, from.1 + n.1 * half),
            (from.0 - n.0 * half, from.1 - n.1 * half),
            (from.0 + dir.0 * len, from.1 + dir.1 * len),
        ]
    };
    if main {
        let base = (centre.0 - tip.0 * 0.35, centre.1 - tip.1 * 0.35);
        chart
            .draw_series(std::iter::once(Polygon::new(
                flame(base, (-tip.0, -tip.1), 0.9, 0.18),
                FLAME.filled(),
            )))
            .map_err(plot_err)?;
    }
    if lateral != 0.0 {
        let (away, up) = (
            lc::SIDE_ENGINE_AWAY / lc::SCALE,
            lc::SIDE_ENGINE_HEIGHT / lc::SCALE,
        );
        let base = (
            centre.0 + side.0 * lateral * away + tip.0 * up,
            centre.1 + side.1 * lateral * away + tip.1 * up,
        );
        chart
            .draw_series(std::iter::once(Polygon::new(
                flame(base, (side.0 * lateral, side.1 * lateral), 0.45, 0.08),
                FLAME.filled(),
            )))
            .map_err(plot_err)?;
    }
    // Legs, then the hull.
    for b in [1usize, 2] {
        let xf = model.transform(b, &world.bodies[b]);
        let pts: Vec<(f64, f64)> = model
            .shapes
            .leg
            .vertices
            .iter()
            .map(|&v| f(xf.apply(v)))
            .collect();
        draw_body(&mut chart, pts)?;
    }
    let pts: Vec<(f64, f64)> = model
        .shapes
        .hull
        .vertices
        .iter()
        .map(|&v| f(xf.apply(v)))
        .collect();
    draw_body(&mut chart, pts)?;
    draw_caption(root, caption, &CAPTION_LIGHT)
}

type WorldChart<'a, DB> = ChartContext<'a, DB, Cartesian2d<RangedCoordf64, RangedCoordf64>>;

fn draw_body<DB: DrawingBackend>(
    chart: &mut WorldChart<'_, DB>,
    pts: Vec<(f64, f64)>,
) -> anyhow::Result<()>
where
    DB::ErrorType: 'static,
{
    let mut ring = pts.clone();
    ring.push(pts[0]);
    chart
        .draw_series(std::iter::once(Polygon::new(pts, LANDER_FILL.filled())))
        .map_err(plot_err)?;
    chart
        .draw_series(std::iter::once(PathElement::new(
            ring,
            LANDER_EDGE.stroke_width(2),
        )))
        .map_err(plot_err)?;
    Ok(())
}

#[cfg(test)]
mod tests {
    use super::FrameClock;

    /// The delays add up to the exact time of the frames drawn: `every` steps at `fps` each.
    #[test]
    fn frame_delays_keep_to_the_envs_fps() {
        for (every, fps) in [(1usize, 15u32), (2, 15), (5, 15), (1, 50), (2, 50), (3, 50)] {
            let mut clock = FrameClock::new(every, fps);
            let delays: Vec<u32> = (0..300).map(|_| clock.next_delay() as u32).collect();
            let exact = 300.0 * every as f64 * 100.0 / fps as f64;
            let total: u32 = delays.iter().sum();
            assert!(
                (total as f64 - exact).abs() <= 0.5,
                "{every} at {fps}: {total} vs {exact}"
            );
            let (lo, hi) = (delays.iter().min().unwrap(), delays.iter().max().unwrap());
            assert!(hi - lo <= 1, "{every} at {fps}: delays from {lo} to {hi}");
        }
        // Acrobot at one step a frame: 7, 6, 7 hundredths, not 6 throughout.
        let mut clock = FrameClock::new(1, 15);
        let first: Vec<u16> = (0..3).map(|_| clock.next_delay()).collect();
        assert_eq!(first, vec![7, 6, 7]);
    }
}
