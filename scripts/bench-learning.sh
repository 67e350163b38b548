#!/usr/bin/env bash
# Learning benchmark (issue 5): `vec-train --envs 4096 --seed S` for 5 seeds × 3 strategies on
# Acrobot-v1 (release build), then a table of wall time to solve (first eval ≥ −100), env steps
# to solve, and final eval — median and range over seeds — written into BENCHMARKS.md between
# the markers `<!-- bench-learning:begin -->` and `<!-- bench-learning:end -->`.
#
# Usage: scripts/bench-learning.sh [SEEDS...]      (default seeds: 1 2 3 4 5)
# Env: OUT (default runs/bench-learning), BENCH_MD (default BENCHMARKS.md), EXTRA (more flags).
set -euo pipefail
cd "$(dirname "$0")/.."
seeds=("$@")
[ ${#seeds[@]} -eq 0 ] && seeds=(1 2 3 4 5)
out=${OUT:-runs/bench-learning}
md=${BENCH_MD:-BENCHMARKS.md}
cargo build --release --quiet
bin=target/release/vec-train
declare -A cfg=(
  [rbe-softmax]=configs/default.toml
  [epsilon-greedy]=configs/acrobot-dqn-epsilon-greedy.toml
  [softmax]=configs/acrobot-dqn-softmax.toml
)
for strategy in rbe-softmax epsilon-greedy softmax; do
  for s in "${seeds[@]}"; do
    echo "== $strategy seed $s"
    # shellcheck disable=SC2086
    "$bin" --config "${cfg[$strategy]}" --envs 4096 --seed "$s" --out "$out" \
      --name "$strategy-s$s" --force --quiet ${EXTRA:-}
  done
done
python3 - "$out" "$md" "$(nproc)" "$(uname -m)" "${seeds[@]}" <<'PY'
import json, statistics, sys, os, re, datetime
out, md, ncpu, arch, seeds = sys.argv[1], sys.argv[2], sys.argv[3], sys.argv[4], sys.argv[5:]
def stat(xs, fmt):
    xs = [x for x in xs if x is not None]
    if not xs:
        return "never"
    return f"{fmt(statistics.median(xs))} [{fmt(min(xs))}, {fmt(max(xs))}]"
rows = []
for strategy in ["rbe-softmax", "epsilon-greedy", "softmax"]:
    S = [json.load(open(os.path.join(out, f"{strategy}-s{s}", "summary.json"))) for s in seeds]
    solved = sum(x["first_solved_wall_seconds"] is not None for x in S)
    rows.append("| {} | {}/{} | {} | {} | {} | {} | {} |".format(
        strategy, solved, len(S),
        stat([x["first_solved_wall_seconds"] for x in S], lambda v: f"{v:.1f} s"),
        stat([x["first_solved_env_steps"] for x in S], lambda v: f"{v/1e6:.2f} M"),
        stat([x["final_eval_mean"] for x in S], lambda v: f"{v:.1f}"),
        stat([x["converged_eval_mean"] for x in S], lambda v: f"{v:.1f}"),
        stat([x["wall_seconds"] for x in S], lambda v: f"{v:.0f} s")))
    per = ", ".join(f"s{x['seed']}: {x['first_solved_wall_seconds'] and round(x['first_solved_wall_seconds'],1)} s / {x['final_eval_mean']:.1f}" for x in S)
    rows.append(f"|  per seed (solve time / final) | {per} | | | | | |")
s0 = json.load(open(os.path.join(out, f"rbe-softmax-s{seeds[0]}", "summary.json")))
body = f"""<!-- bench-learning:begin -->
## Learning: DQN on Acrobot-v1, `vec-train --envs 4096 --seed S`

`scripts/bench-learning.sh` ({datetime.datetime.utcnow():%Y-%m-%d %H:%M} UTC, {ncpu} cores {arch}, backend
`{s0['backend']}` ({s0['adapter']}), seeds {' '.join(seeds)}; {s0['eval_cadence']}).
"Solved" = first greedy evaluation with mean return ≥ −100 (Gymnasium's threshold); wall time
counts everything from the start of the run (backend start, collection, updates, evaluations).
Median [min, max] over seeds.

| strategy | solved | wall time to solve | env steps to solve | final eval | converged (last 5 evals) | run wall time |
|---|---|---|---|---|---|---|
""" + "\n".join(rows) + """

For scale, measured on the same 2-core machine (issue 5): SB3 2.9 DQN with the rl-zoo Acrobot
hyper-parameters (torch, 2 threads, 3 seeds) first reached eval ≥ −100 after 15k–35k env steps and
38–91 s (median 64 s), took ≈ 255 s for its 100k steps and ended at −85.7, −75.9, −73.5.
Published: SB3-zoo DQN −76.6 ± 11.8 (100k steps), CleanRL DQN −91.5 ± 7.2 (500k steps).
<!-- bench-learning:end -->
"""
text = open(md).read() if os.path.exists(md) else "# vec-train benchmarks\n\n"
if "<!-- bench-learning:begin -->" in text:
    text = re.sub(r"<!-- bench-learning:begin -->.*?<!-- bench-learning:end -->\n?", lambda m: body, text, flags=re.S)
else:
    text = text.rstrip("\n") + "\n\n" + body
open(md, "w").write(text)
print(body)
PY
