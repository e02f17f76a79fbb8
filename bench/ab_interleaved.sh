#!/usr/bin/env bash
# Interleaved before/after timing of the step benchmarks (docs/performance.md, "Before and after the
# architecture work"): A then B, ROUNDS rounds, each BM_triax_step (bm_membrane) and
# BM_step_peer/viscous (bm_step) with 3 repetitions, JSON into OUT. Stop other jobs on the machine
# first (kill -STOP); the VM's speed still drifts, so read the per-round ratios, and prefer callgrind's
# instruction counts for small differences.
#   bench/ab_interleaved.sh A_BENCH_DIR B_BENCH_DIR OUT [ROUNDS]
#   e.g. bench/ab_interleaved.sh /tmp/old/build/bench/bench build/bench/bench /tmp/ab 4
set -euo pipefail
A=$1 B=$2 OUT=$3 ROUNDS=${4:-4}
mkdir -p "$OUT"
for round in $(seq 1 "$ROUNDS"); do
  for v in A B; do
    dir=$A; [ "$v" = B ] && dir=$B
    "$dir/bm_membrane" --benchmark_filter='BM_triax_step/' --benchmark_repetitions=3 --benchmark_format=json \
      > "$OUT/m_${v}_$round.json" 2> "$OUT/m_${v}_$round.err"
    "$dir/bm_step" --benchmark_filter='BM_step_peer/viscous' --benchmark_repetitions=3 --benchmark_format=json \
      > "$OUT/s_${v}_$round.json" 2> "$OUT/s_${v}_$round.err"
    echo "$v round $round $(date +%T)"
  done
done
# per round: the median of the 3 repetitions, B / A
python3 - "$OUT" "$ROUNDS" <<'PY'
import collections, glob, json, statistics, sys
out, rounds = sys.argv[1], int(sys.argv[2])
t = collections.defaultdict(list)
for f in glob.glob(out + "/*_*_*.json"):
    _, v, r = f.rsplit("/", 1)[1][:-5].split("_")
    for b in json.load(open(f))["benchmarks"]:
        if b.get("run_type") == "iteration":
            t[(b["run_name"].split("/min_time")[0], v, r)].append(b["real_time"])
for name in sorted({k[0] for k in t}):
    ratios = [statistics.median(t[(name, "B", str(r))]) / statistics.median(t[(name, "A", str(r))])
              for r in range(1, rounds + 1)]
    print(f"{name:40s} B/A per round: " + " ".join(f"{x:.3f}" for x in ratios))
PY
