#!/usr/bin/env python
"""Steps/s of vec_train's VectorEnv from Python, beside EnvPool and Gymnasium in the same process.

    pip install ./python                      # into a venv that also has envpool (optional)
    python python/bench.py [--json OUT.json] [--wgpu]

Protocol (the same for every library): random actions pre-generated with numpy outside the timed
region (16 batches, cycled), auto-reset on, 20 warm-up steps, the median of 3 timed runs; one
env transition = one step, so a batched step of N envs counts N. EnvPool runs with 2 threads
(`make_gymnasium(..., num_threads=2)`); its lander is LunarLanderContinuous-v2 (Box2D), ours v3.
For vec_train the Python layer's cost per batched step is also given: the wall time of
`envs.step` minus the time spent inside the Rust step (`RawVecEnv.step_time`).
"""

import argparse
import json
import os
import platform
import statistics
import time

import numpy as np

RUNS = 3
K = 16


def actions(discrete, n, dim=2):
    rng = np.random.default_rng(0)
    if discrete:
        return [rng.integers(0, 3, size=n) for _ in range(K)]
    return [rng.uniform(-1, 1, size=(n, dim)).astype(np.float32) for _ in range(K)]


def timed(step, acts, vsteps, n):
    for i in range(20):
        step(acts[i % K])
    runs = []
    for _ in range(RUNS):
        t0 = time.perf_counter()
        for i in range(vsteps):
            step(acts[i % K])
        runs.append(vsteps * n / (time.perf_counter() - t0))
    return runs


def bench_vec_train(rows, sizes, backend="cpu"):
    import vec_train

    # The device path moves the actions and one rollout row block across per step; on a software
    # adapter (lavapipe) it is far slower than the CPU envs, so its budgets are smaller.
    scale = 1 if backend == "cpu" else 10
    for env_id, discrete, budget in (("Acrobot-v1", True, 4_000_000), ("LunarLanderContinuous-v3", False, 400_000)):
        budget //= scale
        for n in sizes:
            try:
                envs = vec_train.make_vec(env_id, num_envs=n, seed=0, backend=backend)
            except ValueError as e:
                print(f"vec_train backend={backend} {env_id}: {e}; skipped")
                return
            lib = "vec_train" if backend == "cpu" else f"vec_train {backend} ({envs.backend_note})"
            envs.reset()
            acts = actions(discrete, n)
            vsteps = max(50, budget // n)
            calls0, inside0 = envs._raw.step_time
            t0 = time.perf_counter()
            runs = timed(envs.step, acts, vsteps, n)
            wall = time.perf_counter() - t0
            calls, inside = envs._raw.step_time
            calls, inside = calls - calls0, inside - inside0
            over_us = (wall - inside) / calls * 1e6
            rows.append(dict(lib=lib, env=env_id, N=n, sps=statistics.median(runs), runs=runs,
                             overhead_us=over_us, overhead_frac=(wall - inside) / wall))
            print_row(rows[-1])
            envs.close()


def bench_envpool(rows, sizes):
    try:
        import envpool
    except Exception as e:  # not installed in this venv
        print(f"envpool: not importable here ({e}); skipped")
        return
    for env_id, discrete, budget in (("Acrobot-v1", True, 400_000), ("LunarLanderContinuous-v2", False, 200_000)):
        for n in sizes:
            env = envpool.make_gymnasium(env_id, num_envs=n, num_threads=2, seed=0)
            env.reset()
            acts = actions(discrete, n)
            if discrete:
                acts = [a.astype(np.int32) for a in acts]
            runs = timed(env.step, acts, max(50, budget // n), n)
            rows.append(dict(lib="envpool", env=env_id, N=n, sps=statistics.median(runs), runs=runs))
            print_row(rows[-1])
            env.close()


def bench_gymnasium(rows):
    import gymnasium as gym

    for env_id, discrete in (("Acrobot-v1", True), ("LunarLanderContinuous-v3", False)):
        n = 64
        try:
            env = gym.make_vec(env_id, num_envs=n, vectorization_mode="sync")
        except Exception as e:  # e.g. no Box2D in this venv
            print(f"gymnasium {env_id}: {e}; skipped")
            continue
        env.reset(seed=0)
        acts = actions(discrete, n)
        runs = timed(env.step, acts, 200, n)
        rows.append(dict(lib="gymnasium SyncVectorEnv", env=env_id, N=n, sps=statistics.median(runs), runs=runs))
        print_row(rows[-1])
        env.close()


def print_row(r):
    extra = ""
    if "overhead_us" in r:
        extra = f"  Python layer {r['overhead_us']:.1f} µs/step ({100 * r['overhead_frac']:.1f} %)"
    print(f"{r['lib'][:40]:24s} {r['env']:26s} N={r['N']:<6d} {r['sps']:>14,.0f} steps/s{extra}", flush=True)


def main():
    ap = argparse.ArgumentParser(description=__doc__.split("\n")[0])
    ap.add_argument("--json", help="also write the rows to this file")
    ap.add_argument("--sizes", default="64,1024,4096", help="numbers of envs (comma-separated)")
    ap.add_argument("--skip", default="", help="libraries to leave out: envpool,gymnasium")
    ap.add_argument("--wgpu", action="store_true",
                    help="also time vec_train with backend='wgpu' (the best adapter wgpu finds)")
    a = ap.parse_args()
    sizes = [int(x) for x in a.sizes.split(",")]
    skip = set(filter(None, a.skip.split(",")))
    print(f"{platform.node()} {os.cpu_count()} cores, Python {platform.python_version()}, numpy {np.__version__}")
    rows = []
    bench_vec_train(rows, sizes)
    if a.wgpu:
        bench_vec_train(rows, sizes, backend="wgpu")
    if "envpool" not in skip:
        bench_envpool(rows, sizes)
    if "gymnasium" not in skip:
        bench_gymnasium(rows)
    ours = {(r["env"].split("-v")[0], r["N"]): r["sps"] for r in rows if r["lib"] == "vec_train"}
    for r in rows:
        if r["lib"] == "envpool" and (r["env"].split("-v")[0], r["N"]) in ours:
            k = (r["env"].split("-v")[0], r["N"])
            print(f"ratio vec_train / envpool, {k[0]}, N={k[1]}: {ours[k] / r['sps']:.1f}x")
    if a.json:
        with open(a.json, "w") as f:
            json.dump(rows, f, indent=1)


if __name__ == "__main__":
    main()
