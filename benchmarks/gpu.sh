#!/usr/bin/env bash
# One-command GPU check of warp_isph on a CUDA machine.
#
#   bash benchmarks/gpu.sh [OUT_DIR]
#
# OUT_DIR defaults to $OUT (the device tool's folder that comes back), else
# benchmarks/results/gpu. Writes there (at most 8 files, none deeper than one
# folder, so all of it comes back from the device tool):
#   gpu.log            everything printed
#   seed_compare.json  seed case, CUDA vs CPU: period of the `left` probe and loads
#   seed_cuda.json     summary.json of the CUDA seed run (steps, particle-steps/s, period check)
#   seed_cpu.json      summary.json of the CPU seed run
#   bench_cuda.json    the benchmark table on CUDA (python -m benchmarks --device cuda)
#
# Steps:
#   1. the seed case (built-in `cosine-sloshing`, coarse: spacing SEED_SPACING,
#      to SEED_END s, ~3 periods) with `python -m warp_isph run` on cuda and on
#      cpu, then `python -m benchmarks --compare-seed` (period and loads equal to
#      float32 round-off: relative period difference <= 1e-4, load differences
#      <= 1e-3 of the largest load);
#   2. `python -m benchmarks --device cuda` at SIZES fluid particles
#      (default 100k,1M), DIMS 2,3, CASES hydrostatic,dam-break, no baseline
#      (BASELINE=1 adds the numpy/scipy baseline at the sizes <= BASELINE_MAX_N
#      particles, on the host CPU).
#
# Knobs (environment): PYTHON (python3), PART (all | seed | bench), SEED_SPACING
# (0.0025), SEED_END (1.2), SIZES, DIMS, CASES, STEPS (5), WARMUP (3),
# RUN_TIMEOUT (s per benchmark run, 240), BASELINE (0), BASELINE_MAX_N (300000).
# The whole script takes about 6-9 minutes on an H100 after the kernels are
# compiled (first CUDA run: about a minute more); with the device tool's 10
# minute limit per command, run PART=seed and PART=bench as two calls if needed.
#
# warp-lang must be importable. On a bare machine without it, put its wheel
# into .whl/ (see benchmarks/README.md); this script installs it from there.

set -uo pipefail
cd "$(dirname "$0")/.."
ROOT=$(pwd)
OUT_DIR=${1:-${OUT:-$ROOT/benchmarks/results/gpu}}
mkdir -p "$OUT_DIR"
OUT_DIR=$(cd "$OUT_DIR" && pwd)
PY=${PYTHON:-python3}
PART=${PART:-all}
SEED_SPACING=${SEED_SPACING:-0.0025}
SEED_END=${SEED_END:-1.2}
SIZES=${SIZES:-100k,1M}
DIMS=${DIMS:-2,3}
CASES=${CASES:-hydrostatic,dam-break}
STEPS=${STEPS:-5}
WARMUP=${WARMUP:-3}
RUN_TIMEOUT=${RUN_TIMEOUT:-240}
BASELINE=${BASELINE:-0}
BASELINE_MAX_N=${BASELINE_MAX_N:-300000}
WORK=$(mktemp -d "${TMPDIR:-/tmp}/warp_isph_gpu.XXXXXX")
LOG="$OUT_DIR/gpu.log"
export PYTHONUNBUFFERED=1
export PYTHONPATH="$ROOT${PYTHONPATH:+:$PYTHONPATH}"

exec > >(tee -a "$LOG") 2>&1
echo "== warp_isph GPU check: $(date -u +%FT%TZ) on $(hostname); out: $OUT_DIR"

if ! "$PY" -c "import warp" 2>/dev/null; then
    if ls "$ROOT"/.whl/warp_lang-*.whl >/dev/null 2>&1; then
        echo "== installing warp-lang from .whl/"
        "$PY" -m pip install -q --no-index --no-deps --no-compile --no-cache-dir --upgrade \
            --target /tmp/site "$ROOT"/.whl/*.whl || { echo "error: installing .whl/*.whl failed"; exit 2; }
        export PYTHONPATH="/tmp/site:$PYTHONPATH"
    else
        echo "error: warp-lang is not installed and no .whl/warp_lang-*.whl to install it from (see benchmarks/README.md)"
        exit 2
    fi
fi

"$PY" - <<'EOF' || exit 2
import sys
import warp as wp
wp.config.quiet = True
if hasattr(wp, "LOG_WARNING"):
    wp.config.log_level = wp.LOG_WARNING
wp.init()
cuda = [d for d in wp.get_devices() if d.is_cuda]
print(f"warp {wp.__version__}; python {sys.version.split()[0]}; devices: " + ", ".join(f"{d} ({d.name})" for d in wp.get_devices()))
if not cuda:
    sys.exit("error: Warp sees no CUDA device")
EOF
command -v nvidia-smi >/dev/null && nvidia-smi --query-gpu=name,memory.total,driver_version --format=csv,noheader

status=0
if [ "$PART" = all ] || [ "$PART" = seed ]; then
    echo "== 1. seed case (cosine-sloshing, spacing $SEED_SPACING m, to $SEED_END s) on cuda and cpu"
    for dev in cuda cpu; do
        t0=$(date +%s)
        # both with the Jacobi CG (the multigrid runs on the CPU only): the same solve
        "$PY" -m warp_isph run cosine-sloshing --device "$dev" --no-progress --out "$WORK/seed_$dev" \
            --set numerics.spacing="$SEED_SPACING" --set numerics.end_time="$SEED_END" \
            --set 'numerics.ppe_preconditioner="jacobi"' || status=1
        echo "   $dev: $(( $(date +%s) - t0 )) s"
        [ -f "$WORK/seed_$dev/summary.json" ] && cp "$WORK/seed_$dev/summary.json" "$OUT_DIR/seed_$dev.json"
    done
    "$PY" -m benchmarks --compare-seed "$WORK/seed_cpu" "$WORK/seed_cuda" --json "$OUT_DIR/seed_compare.json" || status=1
fi

if [ "$PART" = all ] || [ "$PART" = bench ]; then
    echo "== 2. benchmark on cuda: sizes $SIZES, dims $DIMS, cases $CASES"
    extra=(--no-baseline)
    if [ "$BASELINE" = 1 ]; then extra=(--baseline-max-n "$BASELINE_MAX_N"); fi
    "$PY" -m benchmarks --device cuda --sizes "$SIZES" --dims "$DIMS" --cases "$CASES" --steps "$STEPS" \
        --warmup "$WARMUP" --timeout "$RUN_TIMEOUT" --threads 0 "${extra[@]}" --json "$OUT_DIR/bench_cuda.json" || status=1
fi

rm -rf "$WORK"
echo "== done (status $status): $(ls "$OUT_DIR" | tr '\n' ' ')"
exit $status
