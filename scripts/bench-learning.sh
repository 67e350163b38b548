#!/usr/bin/env bash
# Learning benchmarks (release build): train each variant of a suite for several seeds, then write
# a table — wall time and env steps to the first greedy eval ≥ the env's threshold, final and
# converged eval, the lowest of the last 5 evals — median [min, max] over seeds into BENCHMARKS.md
# between the suite's markers `<!-- bench-learning[-SUITE]:begin/end -->`.
#
# Usage: [SUITE=acrobot|lunar|lunar-dqn] scripts/bench-learning.sh [SEEDS...]   (seeds: 1 2 3 4 5)
#   acrobot    DQN on Acrobot-v1: configs/default.toml (RB-DQN) and the two Table-1 baselines,
#              `vec-train --envs 4096 --seed S`
#   lunar      DDPG on LunarLanderContinuous-v3: configs/lunar-rb-ddpg.toml and the two Table-2
#              baselines (VARIANTS=rbe-softmax runs RB-DDPG alone)
#   lunar-dqn  DQN + RBE-Softmax on LunarLander-v3: configs/lunar-dqn.toml
# Env: OUT (default runs/bench-learning[-SUITE]), BENCH_MD (default BENCHMARKS.md), BIN (default
# target/release/vec-train, built first), VARIANTS (a subset of the suite's strategies), EXTRA
# (more flags for every run), SB3_SPS (Stable-Baselines3 DDPG steps/s measured beside this run by
# ../peers/sb3_run.py; the lunar table then states the speed ratio), NOTE (a line for the table),
# REUSE=1 (keep a run whose summary.json says "completed" instead of training it again), TRAIN=0
# (train nothing: the table from the runs already in OUT; a variant with fewer seeds there than
# listed shows its own count).
set -euo pipefail
cd "$(dirname "$0")/.."
suite=${SUITE:-acrobot}
seeds=("$@")
[ ${#seeds[@]} -eq 0 ] && seeds=(1 2 3 4 5)
case "$suite" in
  acrobot)
    variants=(rbe-softmax epsilon-greedy softmax)
    declare -A cfg=([rbe-softmax]=configs/default.toml
      [epsilon-greedy]=configs/acrobot-dqn-epsilon-greedy.toml
      [softmax]=configs/acrobot-dqn-softmax.toml)
    flags=(--envs 4096)
    marker=bench-learning ;;
  lunar)
    variants=(rbe-softmax epsilon-greedy softmax)
    declare -A cfg=([rbe-softmax]=configs/lunar-rb-ddpg.toml
      [epsilon-greedy]=configs/lunar-ddpg-epsilon-greedy.toml
      [softmax]=configs/lunar-ddpg-softmax.toml)
    flags=()
    marker=bench-learning-lunar ;;
  lunar-dqn)
    variants=(rbe-softmax)
    declare -A cfg=([rbe-softmax]=configs/lunar-dqn.toml)
    flags=()
    marker=bench-learning-lunar-dqn ;;
  *) echo "unknown SUITE=$suite (acrobot, lunar or lunar-dqn)" >&2; exit 2 ;;
esac
[ -n "${VARIANTS:-}" ] && read -r -a variants <<< "${VARIANTS//,/ }"
if [ "$suite" = acrobot ]; then out=${OUT:-runs/bench-learning}; else out=${OUT:-runs/bench-learning-$suite}; fi
md=${BENCH_MD:-BENCHMARKS.md}
if [ -z "${BIN:-}" ]; then cargo build --release --quiet; fi
bin=${BIN:-target/release/vec-train}
for v in "${variants[@]}"; do
  [ -n "${cfg[$v]:-}" ] || { echo "variant $v is not in suite $suite" >&2; exit 2; }
  [ "${TRAIN:-1}" = 0 ] && continue
  for s in "${seeds[@]}"; do
    if [ "${REUSE:-0}" = 1 ] && grep -qs '"status": "completed"' "$out/$v-s$s/summary.json"; then
      echo "== $suite $v seed $s: kept ($out/$v-s$s)"; continue
    fi
    echo "== $suite $v seed $s ($(date -u +%H:%M:%S))"
    # shellcheck disable=SC2086
    "$bin" --config "${cfg[$v]}" "${flags[@]}" --seed "$s" --out "$out" \
      --name "$v-s$s" --force --quiet ${EXTRA:-}
  done
done
python3 - "$suite" "$out" "$md" "$marker" "$(nproc)" "$(uname -m)" "${SB3_SPS:-}" "${NOTE:-}" \
  "$(IFS=,; echo "${variants[*]}")" "${seeds[@]}" <<'PY'
import csv, datetime, json, os, re, statistics, sys
suite, out, md, marker, ncpu, arch, sb3_sps, note, variants = sys.argv[1:10]
seeds = sys.argv[10:]
variants = variants.split(",")

def stat(xs, fmt):
    xs = [x for x in xs if x is not None]
    if not xs:
        return "never"
    return f"{fmt(statistics.median(xs))} [{fmt(min(xs))}, {fmt(max(xs))}]"

def evals(run):
    """(env steps, mean return) of every evaluation of a run."""
    with open(os.path.join(out, run, "eval.csv")) as f:
        return [(int(r["env_steps"]), float(r["mean"])) for r in csv.DictReader(f)]

def secs(v):
    return f"{v:.1f} s" if v < 120 else f"{v / 60:.1f} min"

def have(v, s):
    return os.path.exists(os.path.join(out, f"{v}-s{s}", "summary.json"))

variants = [v for v in variants if any(have(v, s) for s in seeds)]
if not variants:
    sys.exit(f"no runs in {out} for seeds {' '.join(seeds)}")
def stays_learned(ev, threshold, floor):
    # No greedy eval below `floor` in the last half of the run (by env steps) after the first
    # one that reached the threshold.
    first = next((i for i, (_, m) in enumerate(ev) if m >= threshold), None)
    if first is None:
        return False
    half = ev[-1][0] / 2
    return all(m >= floor for i, (s, m) in enumerate(ev) if i > first and s >= half)

rows, medians, stays = [], {}, []
for v in variants:
    vs = [s for s in seeds if have(v, s)]
    S = [json.load(open(os.path.join(out, f"{v}-s{s}", "summary.json"))) for s in vs]
    E = [evals(f"{v}-s{s}") for s in vs]
    solved = sum(x["first_solved_wall_seconds"] is not None for x in S)
    if suite == "acrobot":
        n = sum(stays_learned(e, x["solved_threshold"], -200) for e, x in zip(E, S))
        stays.append(f"{v} {n}/{len(S)}")
    t = [x["first_solved_wall_seconds"] for x in S]
    medians[v] = statistics.median([x for x in t if x is not None]) if solved else None
    rows.append("| {} | {}/{} | {} | {} | {} | {} | {} | {} |".format(
        v, solved, len(S),
        stat(t, secs),
        stat([x["first_solved_env_steps"] for x in S], lambda v: f"{v/1e6:.2f} M"),
        stat([x["final_eval_mean"] for x in S], lambda v: f"{v:.1f}"),
        stat([x["converged_eval_mean"] for x in S], lambda v: f"{v:.1f}"),
        stat([min(m for _, m in e[-5:]) if e else None for e in E], lambda v: f"{v:.1f}"),
        stat([x["wall_seconds"] for x in S], secs)))
    per = ", ".join(
        f"s{x['seed']}: {secs(x['first_solved_wall_seconds']) if x['first_solved_wall_seconds'] else 'never'}"
        f" / {x['converged_eval_mean']:.1f}" for x in S)
    rows.append(f"|  per seed (time to solve / converged) | {per} | | | | | | |")
s0 = json.load(open(next(os.path.join(out, f"{variants[0]}-s{s}", "summary.json") for s in seeds if have(variants[0], s))))
title = {
    "acrobot": "DQN on Acrobot-v1, `vec-train --envs 4096 --seed S`",
    "lunar": "DDPG on LunarLanderContinuous-v3, `vec-train --config configs/lunar-*.toml --seed S`",
    "lunar-dqn": "DQN + RBE-Softmax on LunarLander-v3, `vec-train --config configs/lunar-dqn.toml --seed S`",
}[suite]
body = f"""<!-- {marker}:begin -->
## Learning: {title}

`SUITE={suite} scripts/bench-learning.sh {' '.join(seeds)}` ({datetime.datetime.now(datetime.timezone.utc):%Y-%m-%d %H:%M} UTC,
{ncpu} cores {arch}, backend `{s0['backend']}` ({s0['adapter']}), {s0['num_envs']} instances;
{s0['eval_cadence']}; {s0['env_steps'] / 1e6:.1f} M env steps per run).
"Solved" = first greedy evaluation with mean return ≥ {s0['solved_threshold']:g} (Gymnasium's threshold); wall
time counts everything from the start of the run (backend start, collection, updates,
evaluations). Median [min, max] over seeds; "last 5, lowest" is the lowest of each run's last five
evaluations.{(' ' + note) if note else ''}

| strategy | solved | wall time to solve | env steps to solve | final eval | converged (last 5 evals) | last 5, lowest | run wall time |
|---|---|---|---|---|---|---|---|
""" + "\n".join(rows) + "\n"
if suite == "acrobot":
    body += (f"\nStays learned (no greedy eval below −200 in the last half of the run after its first "
             f"solve): {', '.join(stays)}.\n")
    body += """
For scale, measured on the same 2-core machine (issue 5): SB3 2.9 DQN with the rl-zoo Acrobot
hyper-parameters (torch, 2 threads, 3 seeds) first reached eval ≥ −100 after 15k–35k env steps and
38–91 s (median 64 s), took ≈ 255 s for its 100k steps and ended at −85.7, −75.9, −73.5.
Published: SB3-zoo DQN −76.6 ± 11.8 (100k steps), CleanRL DQN −91.5 ± 7.2 (500k steps).
"""
if suite == "lunar":
    body += """
Published: RB-DDPG 241.2 ± 19.3, DDPG ε-greedy 210.8 ± 28.6, DDPG Softmax 188.9 ± 39.3 (the
paper's Table 2, 20 runs); SB3-zoo DDPG 230.2 ± 92.4. Stable-Baselines3 DDPG with the RL-Zoo
hyper-parameters first reached eval ≥ 200 after 250k env steps (seed 0, measured on this machine
on an earlier day) and ended unstable (92 ± 129).
"""
    if sb3_sps and medians.get("rbe-softmax"):
        sps = float(sb3_sps)
        sb3_time = 250_000 / sps
        body += (f"\nSide by side in this session: SB3 DDPG ran at {sps:.1f} env steps/s "
                 f"(`../peers/sb3_run.py --algo ddpg --total 14000`, learning from 10k steps on), so its "
                 f"250k steps to ≥ 200 take {sb3_time / 60:.0f} min here; RB-DDPG's median time to "
                 f"≥ 200 is {medians['rbe-softmax'] / 60:.1f} min: **{sb3_time / medians['rbe-softmax']:.1f}×** faster.\n")
body += f"<!-- {marker}:end -->\n"
text = open(md).read() if os.path.exists(md) else "# vec-train benchmarks\n\n"
pat = rf"<!-- {marker}:begin -->.*?<!-- {marker}:end -->\n?"
if f"<!-- {marker}:begin -->" in text:
    text = re.sub(pat, lambda m: body, text, flags=re.S)
else:
    text = text.rstrip("\n") + "\n\n" + body
open(md, "w").write(text)
print(body)
PY
