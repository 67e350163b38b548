// Twin of `step_world` in src/envs/lunar_lander/physics/mod.rs: a small 2-D rigid-body solver with
// Box2D 2.3's semantics for exactly the LunarLander scene (envs.md §C): one static moon of edges,
// a hull polygon and two leg boxes joined by revolute joints. One invocation steps one world, the
// private `w` (`step_worlds` and its AVX2 build are the Rust's lane grouping and are not
// translated).

// `step_world` in two halves, run by two kernel passes (llvmpipe compiles the island solve and
// the TOI thirty times slower in one shader than in two): collide, integrate, solve the island,
// sleep and fixture bookkeeping ...
fn step_world_solve(it: Iterations) {
    world_collide();
    world_integrate_velocities();
    let solved = solve_island(it);
    world_finish_step(solved);
}

// ... then the continuous collision and the clearing of forces.
fn step_world_toi(it: Iterations) {
    world_finish_step_toi(it.velocity);
}
