#!/usr/bin/env bash
# Which DDPG network size learns LunarLanderContinuous-v3 fastest in wall time on this machine:
# configs/lunar-rb-ddpg.toml with only actor_hidden / critic_hidden changed, one seed, each run
# stopped at its first greedy eval ≥ 200 or after CAP seconds. Prints one line per size: the time
# and env steps of the first eval ≥ 200 (or where the run stood at the cap) and its env steps/s.
#
# Usage: scripts/bench-ddpg-sizes.sh [SIZES...]   (default: 64,64 128,128 256,256 400,300)
# Env: SEED (default 2), CAP (default 360 s), OUT (default runs/bench-ddpg-sizes), BIN (default
# target/release/vec-train, built first). Run it alone: the figures are wall times.
set -euo pipefail
cd "$(dirname "$0")/.."
sizes=("$@")
[ ${#sizes[@]} -eq 0 ] && sizes=(64,64 128,128 256,256 400,300)
seed=${SEED:-2}; cap=${CAP:-360}; out=${OUT:-runs/bench-ddpg-sizes}
if [ -z "${BIN:-}" ]; then cargo build --release --quiet; fi
bin=${BIN:-target/release/vec-train}
mkdir -p "$out"
for size in "${sizes[@]}"; do
  [[ $size =~ ^[0-9]+(,[0-9]+)*$ ]] || { echo "size '$size' is not a comma list of widths" >&2; exit 2; }
  name="size-${size//,/-}"
  cfg="$out/$name.toml"
  sed -e "s/^actor_hidden = \[[0-9, ]*\]/actor_hidden = [$size]/" \
      -e "s/^critic_hidden = \[[0-9, ]*\]/critic_hidden = [$size]/" configs/lunar-rb-ddpg.toml > "$cfg"
  grep -q "^actor_hidden = \[$size\]" "$cfg" || { echo "could not set the sizes in $cfg" >&2; exit 1; }
  "$bin" --config "$cfg" --seed "$seed" --out "$out" --name "$name" --force --quiet &
  pid=$!
  start=$(date +%s); why="cap ${cap} s"
  while kill -0 "$pid" 2>/dev/null; do
    sleep 2
    if [ -f "$out/$name/eval.csv" ] && awk -F, 'NR>1 && $5>=200{f=1} END{exit !f}' "$out/$name/eval.csv"; then
      why="first eval ≥ 200"; kill "$pid"; break
    fi
    if [ $(( $(date +%s) - start )) -ge "$cap" ]; then kill "$pid"; break; fi
  done
  wait "$pid" 2>/dev/null || true
  if [ ! -s "$out/$name/eval.csv" ] || [ "$(wc -l < "$out/$name/eval.csv")" -lt 2 ]; then
    echo "$size: no evaluation within ${cap} s"; continue
  fi
  # eval.csv: eval, env_steps, wall_seconds, gradient_updates, mean, ...
  awk -F, -v size="$size" -v why="$why" 'NR>1{s=$2; t=$3; m=$5} END{
    printf "%-9s %-18s at %.0f s, %.2f M env steps: eval %.1f (%.0f env steps/s)\n", size, why, t, s/1e6, m, s/t}' \
    "$out/$name/eval.csv"
done
