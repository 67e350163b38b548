#!/usr/bin/env bash
# The bench table (issue 3) on a machine with a real GPU, in well under 5 minutes:
# backend {wgpu, cpu} × policy {random (env-only), mlp (fused act-and-step, 6→64→64→3 + RBE-Softmax)}
# × N ∈ {1024, 4096, 65536} × K ∈ {1, 32, 128}, Acrobot-v1, median of 3 repetitions each; then the
# landers env-only (random actions; the WGSL lander program, shaders/lunar_lander/) on both
# backends at N ∈ {4096, 65536, 262144}; then the fused Acrobot kernel as `sweep --batch-seeds`
# steps it (docs/design.md §M): 1 and 20 runs of N = 4096 at the trainer's K = 8, in one dispatch.
#
# Usage: scripts/gpu-bench.sh [VEC_TRAIN_BINARY] [OUT_DIR]
#   VEC_TRAIN_BINARY  a release build (default target/release/vec-train)
#   OUT_DIR           where bench.jsonl and bench.md go (default ., or $OUT when set)
#
# On a bare machine without the Vulkan loader, unpack the loader .debs from .gl/ first (see the
# device notes: `apt-get download libvulkan1 …` into .gl/); the NVIDIA ICD is picked up from
# /usr/local/nvidia when no VK_ICD_FILENAMES / VK_DRIVER_FILES is set.
set -euo pipefail

BIN=${1:-target/release/vec-train}
DIR=${2:-${OUT:-.}}
mkdir -p "$DIR"
JSONL="$DIR/bench.jsonl"
MD="$DIR/bench.md"
: >"$JSONL"

if ! ldconfig -p 2>/dev/null | grep -q 'libvulkan.so.1'; then
    if compgen -G ".gl/*.deb" >/dev/null; then
        for f in .gl/*.deb; do dpkg -x "$f" /; done
        ldconfig
    else
        echo "warning: no libvulkan.so.1 and no .gl/*.deb to unpack; wgpu may find no adapter" >&2
    fi
fi
NV_ICD=/usr/local/nvidia/share/vulkan/icd.d/nvidia_icd.json
if [[ -z "${VK_ICD_FILENAMES:-}${VK_DRIVER_FILES:-}" && -f $NV_ICD ]]; then
    export VK_DRIVER_FILES=$NV_ICD
fi
export XDG_RUNTIME_DIR=${XDG_RUNTIME_DIR:-/tmp/xdg}
mkdir -p "$XDG_RUNTIME_DIR"

"$BIN" envs || true

run() { # backend policy N K [env]
    local steps=$(( 2097152 / $3 ))
    (( steps < $4 )) && steps=$4
    local env=${5:-Acrobot-v1}
    # The CPU env-only bench is the VecEnv loop, which has no K (bench refuses one).
    local k_flag=(--steps-per-dispatch "$4")
    [[ $1 == cpu && $2 == random ]] && k_flag=()
    if ! timeout 60 "$BIN" bench --env "$env" --backend "$1" --policy "$2" --envs "$3" \
        ${k_flag[@]+"${k_flag[@]}"} --steps "$steps" --repeats 3 --json >>"$JSONL"; then
        echo "bench --env $env --backend $1 --policy $2 --envs $3 --steps-per-dispatch $4 failed or timed out" >&2
    fi
}

run_runs() { # backend runs: the fused kernel, N = 4096 per run, K = 8 (configs/acrobot-*.toml)
    if ! timeout 90 "$BIN" bench --backend "$1" --policy mlp --envs 4096 --runs "$2" \
        --steps-per-dispatch 8 --steps 256 --repeats 3 --json >>"$JSONL"; then
        echo "bench --backend $1 --policy mlp --envs 4096 --runs $2 failed or timed out" >&2
    fi
}

run_lander() { # backend env N: env-only, a few steps (a lander step costs ~100 Acrobot steps)
    if ! timeout 120 "$BIN" bench --env "$2" --backend "$1" --policy random --envs "$3" \
        --steps 16 --repeats 3 --json >>"$JSONL"; then
        echo "bench --env $2 --backend $1 --envs $3 failed or timed out" >&2
    fi
}

start=$(date +%s)
for backend in wgpu cpu; do
    for policy in random mlp; do
        for n in 1024 4096 65536; do
            for k in 1 32 128; do
                # The CPU env-only bench is the VecEnv loop: it has no K, one row per N.
                [[ $backend == cpu && $policy == random && $k != 1 ]] && continue
                run "$backend" "$policy" "$n" "$k"
            done
        done
    done
done

for env in LunarLanderContinuous-v3 LunarLander-v3; do
    for backend in wgpu cpu; do
        for n in 4096 65536 262144; do
            # The CPU lander at 262144 takes minutes per repetition: skip it.
            [[ $backend == cpu && $n == 262144 ]] && continue
            run_lander "$backend" "$env" "$n"
        done
    done
done

for backend in wgpu cpu; do
    for runs in 1 20; do
        run_runs "$backend" "$runs"
    done
done

python3 - "$JSONL" >"$MD" <<'PY'
import json, sys
rows = [json.loads(l) for l in open(sys.argv[1]) if l.strip()]
print("| env | backend | adapter | policy | N | runs | K | M env steps/s |")
print("|---|---|---|---|---|---|---|---|")
for r in rows:
    print(f"| {r.get('env', 'Acrobot-v1')} | {r['backend']} | {r['adapter']} | {r['policy']} | {r['envs']} | "
          f"{r.get('runs', 1)} | {r.get('steps_per_dispatch') or '-'} | {r['steps_per_sec'] / 1e6:.2f} |")
PY
cat "$MD"
echo "took $(( $(date +%s) - start )) s; raw results in $JSONL" >&2
