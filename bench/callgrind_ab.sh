#!/bin/bash
# Instructions per step, before and after a change, by callgrind (deterministic where wall-clock timing
# on a shared VM is not). For each source tree (A, B), with its bench preset already built for AVX2
# (valgrind 3.19 has no AVX-512):
#     cmake -S ROOT -B ROOT/build/bench-avx2 --preset bench -DDEM_SIMD=avx2
#     cmake --build ROOT/build/bench-avx2 --target bm_step bm_membrane
# this builds two fixed-length drivers from the tree's own bench/bm_step.cpp and bench/bm_membrane.cpp
# (their benchmark main replaced by: the bench scene, then exactly N steps in run_fixed()), checks that
# A and B end in the same state (sum of positions, bit for bit), and counts run_fixed() under callgrind.
# The peer packing is read from DEM_BENCH_CACHE_DIR (the same file for A and B).
#
# Usage: bench/callgrind_ab.sh A_ROOT B_ROOT OUT_DIR [STEPS=100]
# Minutes: the triaxial scene is generated under valgrind (~10 min), the peer warm-up ~2 min.
set -euo pipefail
A=$(realpath "$1") B=$(realpath "$2") OUT=$3 N=${4:-100}
mkdir -p "$OUT"
OUT=$(realpath "$OUT")
libs="-lbenchmark -ltbb"

driver() {  # ROOT SRC SCENE_EXPR OUTNAME LIBS...
  local root=$1 src=$2 scene=$3 name=$4
  shift 4
  local bld=$root/build/bench-avx2
  python3 - "$root/bench/$src" "$OUT/$name.cpp" "$scene" <<'EOF'
import re, sys
s = open(sys.argv[1]).read()
s = s.replace("BENCHMARK_MAIN();", "")
m = re.search(r"\nint main\(int argc, char\*\* argv\) \{.*?\n\}\n", s, re.S)
if m:
    s = s[:m.start()] + "\n" + s[m.end():]
scene = sys.argv[3]
s += """
// Fixed-length driver for callgrind (bench/callgrind_ab.sh; not product code).
[[gnu::noinline]] void run_fixed(dem::core::Simulation& sim, int n) {
  for (int k = 0; k < n; ++k) sim.step();
}
int main(int argc, char** argv) {
  tbb::global_control gc(tbb::global_control::max_allowed_parallelism, 1);
  dem::core::Simulation& sim = %s;
  run_fixed(sim, argc > 1 ? std::atoi(argv[1]) : 100);
  const auto& ps = sim.particles();
  double sx = 0, sz = 0;
  for (std::size_t i = 0; i < ps.size(); ++i) sx += ps.x[i], sz += ps.z[i];
  std::printf("state after step %%llu: sum x %%a, sum z %%a\\n", (unsigned long long)sim.step_count(), sx, sz);
  return 0;
}
""" % scene
open(sys.argv[2], "w").write(s)
EOF
  c++ -I"$root/bench" -I"$root/membrane/include" -I"$root/core/include" -I"$root/kernels/include" -I"$bld/generated" \
    -O3 -g1 -DNDEBUG -ffp-contract=off -march=x86-64-v3 -std=c++20 -w -o "$OUT/$name" "$OUT/$name.cpp" "$@" $libs
}

for side in A B; do
  root=$A
  [ $side = B ] && root=$B
  bld=$root/build/bench-avx2
  driver "$root" bm_step.cpp "*dem::bench::peer_scene(dem::bench::Damping::viscous).sim" peer_$side \
    "$bld/bench/libdem_bench_scenes.a" "$bld/core/libdem_core.a"
  driver "$root" bm_membrane.cpp "*scene().sim" triax_$side "$bld/membrane/libdem_membrane.a" "$bld/core/libdem_core.a"
done

for scene in peer triax; do
  for side in A B; do
    valgrind --tool=callgrind --callgrind-out-file="$OUT/cg_${scene}_$side.out" \
      --toggle-collect='run_fixed(dem::core::Simulation&, int)' "$OUT/${scene}_$side" "$N" >"$OUT/${scene}_$side.log" 2>&1 &
  done
  wait
done

for scene in peer triax; do
  sa=$(grep "state after" "$OUT/${scene}_A.log") sb=$(grep "state after" "$OUT/${scene}_B.log")
  ia=$(callgrind_annotate "$OUT/cg_${scene}_A.out" | awk '/PROGRAM TOTALS/ {gsub(",", "", $1); print $1}')
  ib=$(callgrind_annotate "$OUT/cg_${scene}_B.out" | awk '/PROGRAM TOTALS/ {gsub(",", "", $1); print $1}')
  same=$([ "$sa" = "$sb" ] && echo "same state" || echo "STATES DIFFER")
  python3 -c "import sys; a, b, n = int(sys.argv[1]), int(sys.argv[2]), int(sys.argv[3]); \
print('%-5s %d steps: A %.0f, B %.0f instructions per step, B / A = %.4f (%s)' % (sys.argv[4], n, a / n, b / n, b / a, sys.argv[5]))" \
    "$ia" "$ib" "$N" "$scene" "$same"
done
