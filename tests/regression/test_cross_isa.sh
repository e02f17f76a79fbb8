#!/usr/bin/env bash
# The same answer on every machine (issue 14): the small end-to-end scene of test_triax_e2e, run with
# triax built for several instruction sets, must give byte-identical history.csv and summary.json
# (apart from its timing and machine fields); so must its Hertz-Mindlin + rolling-resistance variant
# (issue 17: sample.contact_law = hertz_mindlin, Tsuji dashpots, mu_r = 0.1). Builds: the suite's own (DEM_SIMD=native), scalar (no
# SIMD at all: every kernel on its T = Real path) and, where this CPU runs it and native is not
# already it, AVX2. The extra builds use the test-scalar / test-avx2 presets (only the triax target;
# `make build-test` makes them first, so this test normally only runs the scene).
#
# Usage: test_cross_isa.sh TRIAX_NATIVE SOURCE_DIR [WORK_DIR]
# Exit 0 pass, 1 fail. ~2 min when the builds are up to date (the scalar runs are ~3x slower).
set -euo pipefail
NATIVE=${1:?usage: test_cross_isa.sh TRIAX_NATIVE SOURCE_DIR [WORK_DIR]}
SRC=${2:?usage: test_cross_isa.sh TRIAX_NATIVE SOURCE_DIR [WORK_DIR]}
WORK=${3:-$(mktemp -d "${TMPDIR:-/tmp}/test_cross_isa.XXXXXX")}
mkdir -p "$WORK"

isas=(scalar)
native_arch=$("$NATIVE" --version)
if grep -qw avx2 /proc/cpuinfo 2>/dev/null && [[ "$native_arch" != *"SIMD native: fma3+avx2"* ]] &&
   [[ "$native_arch" != *"SIMD avx2"* ]]; then
  isas+=(avx2)
fi

# The e2e scene, taken from the test source so that the two never drift apart.
/usr/bin/env python3 - "$SRC/tests/regression/test_triax_e2e.cpp" "$WORK/ci.toml" <<'EOF'
import re, sys
text = open(sys.argv[1]).read()
open(sys.argv[2], "w").write(re.search(r'kScenario = R"\((.*?)\)";', text, re.S).group(1))
EOF

# The scenes: the e2e scene, and the same with the Hertz-Mindlin law and rolling resistance. The latter
# on the lattice generation of before docs/model.md D16: with rolling resistance the mixed generation
# does not settle at this size within the cap: it packed to porosity 0.546, not 0.48, 13 % too tall, and
# was refused (measured 2026-12-24). This test is about the law's bits on every ISA, not the fabric.
scenes=(linear hertz)
scene_args() {
  if [ "$1" = hertz ]; then
    echo "--set sample.contact_law=hertz_mindlin --set sample.restitution=0.5 --set sample.rolling_friction=0.1 --set sample.porosity=0.48 --set sample.start_size=0.7 --set sample.jitter=xy --set sample.mixing_steps=0"
  fi
}
run_scene() {  # binary, out dir, threads, scene
  rm -rf "$2"
  # shellcheck disable=SC2046
  "$1" run "$WORK/ci.toml" --out "$2" --threads "$3" --quiet --no-plots $(scene_args "$4")
}
summary_core() {  # summary.json without timing and machine fields
  grep -v -e wall_seconds -e particle_steps_per_second -e '"threads"' -e '"version"' -e '"timing_' -e '"simd"' "$1"
}

echo "test_cross_isa: native: $native_arch"
for sc in "${scenes[@]}"; do run_scene "$NATIVE" "$WORK/native_$sc" 2 "$sc"; done
fail=0
for isa in "${isas[@]}"; do
  preset="test-$isa"
  echo "test_cross_isa: building triax for $isa (preset $preset)"
  (cd "$SRC" && cmake --preset "$preset" > "$WORK/configure_$isa.log" 2>&1 &&
     cmake --build --preset "$preset" --target triax -j "$(nproc)" > "$WORK/build_$isa.log" 2>&1) || {
    echo "test_cross_isa: FAILED: the $isa build failed (log in $WORK/build_$isa.log)"
    tail -30 "$WORK/build_$isa.log" || true
    exit 1
  }
  bin="$SRC/build/$preset/triax"
  echo "test_cross_isa: $isa: $("$bin" --version)"
  for sc in "${scenes[@]}"; do
    nat="$WORK/native_$sc" out="$WORK/${isa}_$sc"
    run_scene "$bin" "$out" 1 "$sc"
    if cmp -s "$nat/history.csv" "$out/history.csv"; then
      echo "  [ok] $sc: history.csv byte-identical to native ($(wc -l < "$out/history.csv") lines)"
    else
      echo "  [FAIL] $sc: history.csv differs from native:"
      diff "$nat/history.csv" "$out/history.csv" | head -6
      fail=1
    fi
    if diff <(summary_core "$nat/summary.json") <(summary_core "$out/summary.json") > "$WORK/summary_${isa}_$sc.diff"; then
      echo "  [ok] $sc: summary.json identical to native (timing and machine fields aside)"
    else
      echo "  [FAIL] $sc: summary.json differs from native:"
      head -10 "$WORK/summary_${isa}_$sc.diff"
      fail=1
    fi
  done
done
if [ $fail -eq 0 ] && [ $# -lt 3 ]; then
  rm -rf "$WORK"
else
  echo "test_cross_isa: outputs kept in $WORK"
fi
[ $fail -eq 0 ] && echo "test_cross_isa: passed (${isas[*]} == native)"
exit $fail
