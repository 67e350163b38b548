#!/usr/bin/env python3
"""Record the reference data the tests hold vec-train against, from the real Gymnasium envs.

Setup (once; pinned versions):
    python3 -m venv /tmp/vt-ref && /tmp/vt-ref/bin/pip install "gymnasium[box2d]==1.4.0" numpy==2.4.6 box2d==2.3.10

Usage:
    /tmp/vt-ref/bin/python scripts/record-reference.py --out tests/data            # the committed data
    /tmp/vt-ref/bin/python scripts/record-reference.py --out DIR --trace-seeds 0-4 --stats-seeds 0-999

Writes DIR/traces/{acrobot-v1,lunar-lander-v3,lunar-lander-continuous-v3}.json (format
`vec-train-trace/1`, described in tests/data/README.md) and DIR/gymnasium-stats.json (return
statistics over many seeds). Every float is written with Python's shortest round-trip repr, so it
parses back to the exact float64; values that Gymnasium or Box2D hold as float32 are those float32
values widened, so casting them to f32 gives back the original bits.

The random draws a replay needs are recorded beside the actions: LunarLander's terrain heights, the
initial force and every step's two dispersion draws are captured from the env's own generator
(`env.np_random`) as Gymnasium makes them, so the recorder does not re-derive numpy's streams.
"""

import argparse
import json
import math
import os
import sys

import numpy as np
import gymnasium as gym
import gymnasium.core
from gymnasium.envs.box2d import lunar_lander as ll

VERSIONS = {
    "gymnasium": gym.__version__,
    "numpy": np.__version__,
}


def box2d_version():
    import importlib.metadata

    try:
        return importlib.metadata.version("box2d")
    except importlib.metadata.PackageNotFoundError:
        return importlib.metadata.version("Box2D")


def f32(x):
    """A float32 quantity widened to float64 (exact)."""
    return float(np.float32(x))


def seeds_arg(text):
    """'0-4' -> [0..4], '3,7,9' -> [3, 7, 9]."""
    out = []
    for part in text.split(","):
        if "-" in part:
            lo, hi = part.split("-")
            out.extend(range(int(lo), int(hi) + 1))
        else:
            out.append(int(part))
    return out


class RecordingGenerator:
    """Forwards to the env's numpy Generator and logs every `uniform` draw it hands out."""

    def __init__(self, inner):
        self.inner = inner
        self.log = []

    def uniform(self, *args, **kwargs):
        v = self.inner.uniform(*args, **kwargs)
        # A copy: LunarLander overwrites the helipad's terrain heights in the array it drew.
        self.log.append(np.copy(v))
        return v

    def __getattr__(self, name):
        return getattr(self.inner, name)


def install_recording_rng():
    """Make `env.np_random` of every Gymnasium env a RecordingGenerator over its own generator.

    `Env.reset(seed=...)` assigns `_np_random`; the envs draw through the `np_random` property, so
    wrapping the property sees every draw in the order the env makes them."""
    base = gymnasium.core.Env.np_random

    def getter(self):
        inner = base.fget(self)
        rec = self.__dict__.get("_vt_rec")
        if rec is None or rec.inner is not inner:
            rec = RecordingGenerator(inner)
            self.__dict__["_vt_rec"] = rec
        return rec

    def setter(self, value):
        base.fset(self, value)

    gymnasium.core.Env.np_random = property(getter, setter)


def take_draws(env):
    rec = env.unwrapped.np_random
    draws = rec.log
    rec.log = []
    return draws


# ---------------------------------------------------------------------------------------------
# Acrobot-v1


def acrobot_policy(name, seed):
    if name == "fixed":
        return lambda t, obs: (7 * t + seed) % 3
    if name == "swingup":
        return lambda t, obs: 2 if obs[5] > 0 else 0
    if name == "random":
        rng = np.random.default_rng(10000 + seed)
        return lambda t, obs: int(rng.integers(0, 3))
    raise ValueError(name)


def acrobot_episode(env, seed, policy):
    obs, _ = env.reset(seed=seed)
    reset_obs = [float(x) for x in obs]
    act = acrobot_policy(policy, seed)
    state0 = [float(x) for x in env.unwrapped.state]
    steps = {k: [] for k in ("action", "obs", "reward", "terminated", "truncated", "state")}
    total, t = 0.0, 0
    while True:
        a = act(t, obs)
        obs, r, term, trunc, _ = env.step(a)
        steps["action"].append(int(a))
        steps["obs"].append([float(x) for x in obs])
        steps["reward"].append(float(r))
        steps["terminated"].append(bool(term))
        steps["truncated"].append(bool(trunc))
        steps["state"].append([float(x) for x in env.unwrapped.state])
        total += float(r)
        t += 1
        if term or trunc:
            break
    return {
        "seed": seed,
        "policy": policy,
        "reset": {"state": state0},
        "reset_obs": reset_obs,
        "steps": steps,
        "length": t,
        "return": total,
    }


def record_acrobot(seeds):
    env = gym.make("Acrobot-v1")
    episodes = [
        acrobot_episode(env, seed, policy) for policy in ("fixed", "swingup", "random") for seed in seeds
    ]
    env.close()
    return {"format": "vec-train-trace/1", "env": "Acrobot-v1", "episodes": episodes}


# ---------------------------------------------------------------------------------------------
# LunarLander-v3 / LunarLanderContinuous-v3 (wind off)


def body_state(b):
    """[origin.x, origin.y, angle, vel.x, vel.y, omega]: origin position, centre-of-mass velocity."""
    return [
        f32(b.position[0]),
        f32(b.position[1]),
        f32(b.angle),
        f32(b.linearVelocity[0]),
        f32(b.linearVelocity[1]),
        f32(b.angularVelocity),
    ]


def lunar_policy(name, seed, continuous):
    if name == "fixed":
        if continuous:
            return lambda t, env, obs: [math.sin(0.1 * t + seed), math.cos(0.07 * t)]
        return lambda t, env, obs: (5 * t + seed) % 4
    if name == "heuristic":
        if continuous:
            return lambda t, env, obs: [float(x) for x in ll.heuristic(env, obs)]
        return lambda t, env, obs: int(ll.heuristic(env, obs))
    if name == "random":
        rng = np.random.default_rng(10000 + seed)
        if continuous:
            return lambda t, env, obs: [float(x) for x in rng.uniform(-1, 1, size=2)]
        return lambda t, env, obs: int(rng.integers(0, 4))
    raise ValueError(name)


def lunar_reset(env, seed):
    take_draws(env)
    obs, _ = env.reset(seed=seed)
    draws = take_draws(env)
    # reset(): uniform(0, H/2, size=12) terrain, two uniform(-1000, 1000) for the initial force,
    # then the no-op step inside reset draws its two dispersion values.
    if len(draws) != 5 or np.shape(draws[0]) != (12,):
        raise RuntimeError(f"unexpected draws in reset: {[np.shape(d) for d in draws]}")
    u = env.unwrapped
    reset = {
        "terrain_heights": [float(x) for x in draws[0]],
        "initial_force": [float(draws[1]), float(draws[2])],
        "dispersion": [float(draws[3]), float(draws[4])],
        "lander": body_state(u.lander),
        "legs": [body_state(leg) for leg in u.legs],
    }
    return obs, reset


def lunar_episode(env, seed, policy, continuous):
    obs, reset = lunar_reset(env, seed)
    act = lunar_policy(policy, seed, continuous)
    keys = ("action", "dispersion", "obs", "reward", "terminated", "truncated", "lander", "legs", "awake")
    steps = {k: [] for k in keys}
    reset_obs = [float(x) for x in obs]
    total, t = 0.0, 0
    u = env.unwrapped
    while True:
        a = act(t, env, obs)
        obs, r, term, trunc, _ = env.step(np.array(a, dtype=np.float64) if continuous else a)
        d = take_draws(env)
        if len(d) != 2:
            raise RuntimeError(f"step {t}: {len(d)} draws (wind must be off)")
        steps["action"].append(a)
        steps["dispersion"].append([float(d[0]), float(d[1])])
        steps["obs"].append([float(x) for x in obs])
        steps["reward"].append(float(r))
        steps["terminated"].append(bool(term))
        steps["truncated"].append(bool(trunc))
        steps["lander"].append(body_state(u.lander))
        steps["legs"].append([body_state(leg) for leg in u.legs])
        steps["awake"].append(bool(u.lander.awake))
        total += float(r)
        t += 1
        if term or trunc:
            break
    return {
        "seed": seed,
        "policy": policy,
        "reset": reset,
        "reset_obs": reset_obs,
        "steps": steps,
        "length": t,
        "return": total,
    }


def record_lunar(env_id, seeds):
    continuous = "Continuous" in env_id
    env = gym.make(env_id)
    episodes = [
        lunar_episode(env, seed, policy, continuous)
        for policy in ("fixed", "heuristic", "random")
        for seed in seeds
    ]
    env.close()
    return {"format": "vec-train-trace/1", "env": env_id, "episodes": episodes}


# ---------------------------------------------------------------------------------------------
# Return statistics over many seeds


def stats_row(env_id, policy, returns, lengths, ends):
    r = np.asarray(returns, dtype=np.float64)
    n = len(r)
    std = float(np.std(r, ddof=1))
    kinds = sorted(set(ends))
    return {
        "env": env_id,
        "policy": policy,
        "episodes": n,
        "return_mean": float(np.mean(r)),
        "return_std": std,
        "return_sem": std / math.sqrt(n),
        "return_p10_p50_p90": [float(np.percentile(r, p)) for p in (10, 50, 90)],
        "length_mean": float(np.mean(lengths)),
        "end_fraction": {k: ends.count(k) / n for k in kinds},
    }


def run_stats(env_id, policy, seeds, progress):
    env = gym.make(env_id)
    lunar = env_id.startswith("LunarLander")
    continuous = "Continuous" in env_id
    returns, lengths, ends = [], [], []
    for i, seed in enumerate(seeds):
        obs, _ = env.reset(seed=seed)
        rng = np.random.default_rng(10000 + seed)
        total, t = 0.0, 0
        while True:
            if policy == "heuristic":
                a = ll.heuristic(env, obs)
            elif continuous:
                a = rng.uniform(-1, 1, size=2)
            else:
                a = int(rng.integers(0, env.action_space.n))
            obs, r, term, trunc, _ = env.step(a)
            total += float(r)
            t += 1
            if term or trunc:
                break
        if not lunar:
            ends.append("terminated" if term else "truncated")
        elif term:
            # Terminal rewards: +100 when the lander sleeps (landed), -100 on crash / off-screen.
            ends.append("landed" if r == 100 else "crashed")
        else:
            ends.append("truncated")
        returns.append(total)
        lengths.append(t)
        if progress and (i + 1) % 100 == 0:
            print(f"  {env_id} {policy}: {i + 1}/{len(seeds)}", file=sys.stderr)
    env.close()
    return stats_row(env_id, policy, returns, lengths, ends)


def describe_seeds(seeds):
    if seeds == list(range(seeds[0], seeds[-1] + 1)):
        return f"{seeds[0]}..{seeds[-1]}"
    return ",".join(map(str, seeds))


def write_json(path, value, compact):
    os.makedirs(os.path.dirname(path), exist_ok=True)
    tmp = path + ".tmp"
    with open(tmp, "w") as f:
        if compact:
            json.dump(value, f, separators=(",", ":"))
        else:
            json.dump(value, f, indent=1)
    os.replace(tmp, path)


def main():
    p = argparse.ArgumentParser(description=__doc__.split("\n\n")[0])
    p.add_argument("--out", required=True, help="output folder (traces/ and gymnasium-stats.json)")
    p.add_argument("--trace-seeds", default="100-104", type=seeds_arg, help="seeds of the traces")
    p.add_argument("--stats-seeds", default="1000-1999", type=seeds_arg, help="seeds of the statistics")
    p.add_argument("--only", choices=["traces", "stats"], help="record only one of the two")
    args = p.parse_args()

    install_recording_rng()
    source = dict(VERSIONS, box2d=box2d_version())

    if args.only != "stats":
        for name, env_id in (
            ("acrobot-v1", "Acrobot-v1"),
            ("lunar-lander-v3", "LunarLander-v3"),
            ("lunar-lander-continuous-v3", "LunarLanderContinuous-v3"),
        ):
            trace = record_acrobot(args.trace_seeds) if env_id == "Acrobot-v1" else record_lunar(env_id, args.trace_seeds)
            trace = {"format": trace["format"], "env": env_id, "source": source, "episodes": trace["episodes"]}
            path = os.path.join(args.out, "traces", name + ".json")
            write_json(path, trace, compact=True)
            print(f"wrote {path}: {len(trace['episodes'])} episodes", file=sys.stderr)

    if args.only != "traces":
        seeds = args.stats_seeds
        rows = [
            run_stats(env_id, policy, seeds, progress=True)
            for env_id, policy in (
                ("Acrobot-v1", "random"),
                ("LunarLander-v3", "heuristic"),
                ("LunarLander-v3", "random"),
                ("LunarLanderContinuous-v3", "heuristic"),
                ("LunarLanderContinuous-v3", "random"),
            )
        ]
        stats = {
            "source": {"gymnasium": gym.__version__},
            "seeds": f"reset(seed=i), i in {describe_seeds(seeds)}; random actions from numpy default_rng(10000+i)",
            "results": rows,
        }
        path = os.path.join(args.out, "gymnasium-stats.json")
        write_json(path, stats, compact=False)
        print(f"wrote {path}", file=sys.stderr)


if __name__ == "__main__":
    main()
