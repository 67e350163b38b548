//! A small 2-D rigid-body solver with Box2D 2.3's semantics for exactly the LunarLander scene
//! (envs.md §C): one static moon of edges, a hull polygon and two leg boxes joined by revolute
//! joints. Per-world state is fixed-size plain data ([`World`]); the iterative island solve runs
//! `L` worlds in lock step ([`island::solve_group`]).

// Lane and SoA loops index several parallel fixed-size arrays with one counter on purpose: they
// read like their WGSL twins and LLVM vectorises them.
#![allow(clippy::needless_range_loop)]

pub mod b2;
pub mod collide;
pub mod contact_solver;
pub mod distance;
pub mod island;
pub mod joint;
pub mod lanes;
pub mod shapes;
pub mod toi;
pub mod world;

pub use island::Iterations;
pub use world::{Model, Terrain, TerrainError, World};

/// Worlds solved together in one lane group.
pub const LANES: usize = 8;

/// One `b2World::Step(dt, velocityIterations, positionIterations)` for each world of `worlds`
/// (any number), `LANES` at a time. Forces and impulses must already be applied.
pub fn step_worlds(model: &Model, worlds: &mut [World], it: Iterations) {
    #[cfg(target_arch = "x86_64")]
    if crate::parallel::has_avx2_fma() {
        // SAFETY: the CPU has AVX2 and FMA (checked just above).
        unsafe { step_worlds_avx2(model, worlds, it) };
        return;
    }
    step_worlds_body(model, worlds, it)
}

/// The same step compiled for AVX2 (one 8-lane instruction per lane operation). No `mul_add` is
/// written and Rust never contracts `a * b + c`, so results are bit-identical to the baseline.
#[cfg(target_arch = "x86_64")]
#[target_feature(enable = "avx2,fma")]
unsafe fn step_worlds_avx2(model: &Model, worlds: &mut [World], it: Iterations) {
    step_worlds_body(model, worlds, it)
}

#[inline(always)]
fn step_worlds_body(model: &Model, worlds: &mut [World], it: Iterations) {
    for group in worlds.chunks_mut(LANES) {
        for w in group.iter_mut() {
            w.collide(model);
            w.integrate_velocities(model);
        }
        let solved: [bool; LANES] = island::solve_group::<LANES>(model, group, it);
        for (w, &s) in group.iter_mut().zip(solved.iter()) {
            w.finish_step(model, s, it.velocity);
        }
    }
}

/// The same step for one world (scalar lanes), e.g. for replays.
pub fn step_world(model: &Model, world: &mut World, it: Iterations) {
    world.collide(model);
    world.integrate_velocities(model);
    let solved = island::solve_group::<1>(model, std::slice::from_mut(world), it);
    world.finish_step(model, solved[0], it.velocity);
}
