#!/usr/bin/env bash
# Issue 18's figures in one run, for an idle machine; writes docs/issue18-results.md.
#
#   benchmarks/run_issue18.sh [--quick] [--out FILE] [--only "planner memory lidar ray ddp"]
#
# In order: the planner cycle (1 and 3 clouds, torch and ONNX, its stages beside the fixed
# reference workload), the planner-only peak memory (ONNX), the lidar simulator's scans/s, the
# dataset build on Ray with 1 and 2 workers on 3 worlds (its id against the local build's) and
# on 4 worlds (the speed-up: one task per world, so 3 worlds on 2 workers cannot beat 1.5 x),
# and DDP training throughput with 1 and 2 processes. --only runs the named parts alone. About 8 minutes on the 2-core development
# machine when it is idle; --quick (a check that everything runs) takes about 4 minutes with
# fewer cycles, frames and steps, and its figures are not the results. Each benchmark's output
# goes into the results file as it printed it; the file is written to a temporary name and
# moved into place at the end, so an interrupted run leaves the previous results.
set -euo pipefail

cd "$(dirname "$0")/.."
QUICK=0
OUT=docs/issue18-results.md
ONLY="planner memory lidar ray ddp"
while [ $# -gt 0 ]; do
    case "$1" in
        --quick) QUICK=1 ;;
        --out) OUT="$2"; shift ;;
        --only) ONLY="$2"; shift ;;
        *) echo "usage: $0 [--quick] [--out FILE] [--only PARTS]" >&2; exit 2 ;;
    esac
    shift
done
PY=${PYTHON:-.venv/bin/python}
export PYTHONPATH=${PYTHONPATH:-src}
export OMP_NUM_THREADS=1 MKL_NUM_THREADS=1 NUMBA_NUM_THREADS=1
if [ "$QUICK" = 1 ]; then
    CALLS=20; FRAMES=3; STEPS=4
else
    CALLS=200; FRAMES=10; STEPS=20
fi

TMP="$OUT.tmp.$$"
trap 'rm -f "$TMP"' EXIT
START=$(date +%s)
{
    echo "# Issue 18: measured results"
    echo
    echo "Written by \`benchmarks/run_issue18.sh$([ "$QUICK" = 1 ] && echo " --quick")\` on"
    echo "$(date -u '+%Y-%m-%d %H:%M UTC'), commit \`$(git rev-parse --short HEAD)\`,"
    echo "$(getconf _NPROCESSORS_ONLN) cores, load average $(cut -d' ' -f1-3 /proc/loadavg) at the start."
    [ "$QUICK" = 1 ] && echo "A **--quick** run: a check that the script works, not the results."
    echo "What each figure means: [planner-speed.md](planner-speed.md), [scale.md](scale.md)."
} > "$TMP"

section() {  # section PART TITLE COMMAND...: run COMMAND, its output as a code block
    case " $ONLY " in *" $1 "*) ;; *) return 0 ;; esac
    local title="$2"; shift 2
    local t0=$(date +%s)
    echo "== $title" >&2
    {
        echo
        echo "## $title"
        echo
        echo "\`$*\`"
        echo
        echo '```'
    } >> "$TMP"
    local rc=0
    "$@" >> "$TMP" 2>&1 || rc=$?
    {
        echo '```'
        echo
        echo "($(( $(date +%s) - t0 )) s, exit status $rc)"
    } >> "$TMP"
}

section planner "Planner cycle: stages beside the reference workload" \
    "$PY" benchmarks/bench_planner_cycle.py --calls "$CALLS"
section memory "Planner-only peak memory (ONNX)" "$PY" benchmarks/bench_memory.py
section lidar "Lidar simulator (1 and 2 numba threads)" \
    env -u NUMBA_NUM_THREADS "$PY" benchmarks/bench_lidar.py
section ray "Dataset build on Ray: 3 worlds, the id against the local build's" \
    "$PY" benchmarks/bench_ray_build.py --workers 1 2 --worlds 3 --frames "$FRAMES"
section ray "Dataset build on Ray: 1 vs 2 workers, 4 worlds (the speed-up)" \
    "$PY" benchmarks/bench_ray_build.py --workers 1 2 --worlds 4 --frames "$FRAMES" --no-local
section ddp "DDP training throughput: 1 vs 2 processes" \
    "$PY" benchmarks/bench_ddp.py --procs 1 2 --steps "$STEPS"

{
    echo
    echo "Total $(( $(date +%s) - START )) s; load average $(cut -d' ' -f1-3 /proc/loadavg) at the end."
} >> "$TMP"
mv "$TMP" "$OUT"
trap - EXIT
echo "wrote $OUT" >&2
