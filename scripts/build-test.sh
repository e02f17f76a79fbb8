#!/usr/bin/env bash
# `make build-test`: the test preset, and triax for the other instruction sets that test_cross_isa
# compares with (scalar; AVX2 where this CPU runs it and native is something else, i.e. AVX-512), built
# at the same time. Each build alone leaves a core idle while one long translation unit or a link holds
# its target (ring_bonds.cpp ~75 s, simulation.cpp ~50 s, Catch's runner ~45 s); side by side they fill
# those gaps. The extra builds' output goes to build/<preset>.log, shown if they fail.
# Usage: scripts/build-test.sh [JOBS]
set -euo pipefail
cd "$(dirname "$0")/.."
jobs=${1:-$(nproc)}
extra=(test-scalar)
# native is AVX2 itself on a CPU with AVX2 and without AVX-512 (test_cross_isa.sh asks triax instead,
# and builds what it needs if this guessed wrong)
if grep -qw avx2 /proc/cpuinfo && grep -qw avx512f /proc/cpuinfo; then extra+=(test-avx2); fi
cmake --preset test > /dev/null
for p in "${extra[@]}"; do cmake --preset "$p" > /dev/null; done
pids=()
for p in "${extra[@]}"; do
  cmake --build --preset "$p" --target triax -j "$jobs" > "build/$p.log" 2>&1 &
  pids+=($!)
done
fail=0
cmake --build --preset test -j "$jobs" || fail=1
for k in "${!extra[@]}"; do
  if ! wait "${pids[$k]}"; then
    echo "build-test: the ${extra[$k]} build of triax failed (build/${extra[$k]}.log):"
    tail -40 "build/${extra[$k]}.log"
    fail=1
  fi
done
exit $fail
