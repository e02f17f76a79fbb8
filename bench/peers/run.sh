#!/usr/bin/env bash
# bench/peers/run.sh: TriaxDEM side by side with LAMMPS (and LIGGGHTS if installed) on the same packing,
# in one run (issue 18 item 1). From the repository root:
#
#   bash bench/peers/run.sh                      # the full run: 2 rounds, 2000 warm-up + 20,000 timed steps
#   bash bench/peers/run.sh --steps 1000 --rounds 1   # a quick check of the whole chain
#
# Options: --steps N (timed steps, 20000), --warmup N (untimed steps, 2000), --rounds R (2),
#   --threads "1 2" (processes/threads per case), --fresh (rebuild the packing), --no-liggghts (skip it
#   even if installed), --install-liggghts (also install Debian's liggghts), --no-build (use the
#   existing build/bench/bench/peer_run), --out DIR (default bench/peers/out).
#
# What it does:
#  1. installs Debian's lammps, openmpi-bin (and time) when missing (apt-get install -y; never from CI), and
#     TriaxDEM's build dependencies (scripts/install-deps.sh); builds peer_run in the `bench` preset;
#  2. records the machine (lscpu, AVX2/AVX-512 flags, the build's SIMD line, package versions, load);
#  3. once (or with --fresh): a seeded loose lattice (packing.py lattice), settled frictionless in
#     LAMMPS on 2 processes (in.prep, 50,000 steps: ~1 min on an idle 2-core machine, ~5 min with
#     another job on it), written at rest as OUT/bench.data
#     (packing.py convert): the one input that every code reads;
#  4. the timed cases, interleaved: for each round, for each process/thread count: TriaxDEM, LAMMPS,
#     LIGGGHTS (A B C A B C ...). Each reads bench.data, switches friction on, runs the untimed
#     warm-up and the timed steps, and writes its final positions. Logs in OUT/runs/;
#  5. make_table.py: OUT/table.md (throughput, ratios, physics agreement, machine), also printed.
# Never more than 2 processes or threads at a time (the cases run one after the other).
set -euo pipefail

ROOT=$(cd "$(dirname "${BASH_SOURCE[0]}")/../.." && pwd)
HERE=$ROOT/bench/peers
OUT=$HERE/out
STEPS=20000
WARMUP=2000
ROUNDS=2
THREADS="1 2"
FRESH=0
USE_LIGGGHTS=1
INSTALL_LIGGGHTS=0
BUILD=1

usage() { awk 'NR > 1 && !/^#/ {exit} NR > 1 {sub(/^# ?/, ""); print}' "${BASH_SOURCE[0]}"; }
while [ $# -gt 0 ]; do
  case "$1" in
    --steps) STEPS=$2; shift 2 ;;
    --warmup) WARMUP=$2; shift 2 ;;
    --rounds) ROUNDS=$2; shift 2 ;;
    --threads) THREADS=$2; shift 2 ;;
    --out) OUT=$(mkdir -p "$2" && cd "$2" && pwd); shift 2 ;;
    --fresh) FRESH=1; shift ;;
    --no-liggghts) USE_LIGGGHTS=0; shift ;;
    --install-liggghts) INSTALL_LIGGGHTS=1; shift ;;
    --no-build) BUILD=0; shift ;;
    -h|--help) usage; exit 0 ;;
    *) echo "run.sh: unknown option $1 (see --help)" >&2; exit 2 ;;
  esac
done
for v in "$STEPS" "$WARMUP" "$ROUNDS"; do
  [[ "$v" =~ ^[0-9]+$ ]] || { echo "run.sh: --steps, --warmup and --rounds take integers" >&2; exit 2; }
done
[ "$STEPS" -ge 1 ] && [ "$ROUNDS" -ge 1 ] || { echo "run.sh: --steps and --rounds must be >= 1" >&2; exit 2; }
for t in $THREADS; do
  [[ "$t" =~ ^[1-9][0-9]*$ ]] || { echo "run.sh: --threads takes a list of positive integers" >&2; exit 2; }
done

# 1. packages and build ---------------------------------------------------------------------------------
pkgs=(lammps openmpi-bin time)
[ "$INSTALL_LIGGGHTS" = 1 ] && pkgs+=(liggghts)
missing=()
for p in "${pkgs[@]}"; do
  dpkg-query -W -f='${Status}' "$p" 2>/dev/null | grep -q "install ok installed" || missing+=("$p")
done
if [ ${#missing[@]} -gt 0 ]; then
  echo "run.sh: installing ${missing[*]}"
  SUDO=""
  [ "$(id -u)" -ne 0 ] && SUDO="sudo"
  $SUDO apt-get update -qq
  DEBIAN_FRONTEND=noninteractive $SUDO apt-get install -y -qq "${missing[@]}"
fi
PEER_RUN=$ROOT/build/bench/bench/peer_run
if [ "$BUILD" = 1 ]; then
  bash "$ROOT/scripts/install-deps.sh"
  (cd "$ROOT" && cmake --preset bench > /dev/null && cmake --build --preset bench -j 2 --target peer_run > /dev/null) \
    || { echo "run.sh: building peer_run failed (cmake --build --preset bench --target peer_run)" >&2; exit 1; }
fi
[ -x "$PEER_RUN" ] || { echo "run.sh: $PEER_RUN is missing (run without --no-build)" >&2; exit 1; }
HAVE_LIGGGHTS=0
if [ "$USE_LIGGGHTS" = 1 ] && command -v liggghts > /dev/null; then HAVE_LIGGGHTS=1; fi
if [ "$(id -u)" -eq 0 ]; then export OMPI_ALLOW_RUN_AS_ROOT=1 OMPI_ALLOW_RUN_AS_ROOT_CONFIRM=1; fi
export OMP_NUM_THREADS=1

mkdir -p "$OUT"
rm -rf "$OUT/runs"
mkdir -p "$OUT/runs"
cd "$OUT"

# 2. the machine ---------------------------------------------------------------------------------------------
flag() { grep -qw "$1" /proc/cpuinfo && echo yes || echo no; }
{
  echo "date_utc: $(date -u +%FT%TZ)"
  echo "command: bash bench/peers/run.sh --steps $STEPS --warmup $WARMUP --rounds $ROUNDS --threads '$THREADS'"
  echo "git: $(git -C "$ROOT" rev-parse --short=12 HEAD)$(git -C "$ROOT" diff --quiet HEAD -- . 2>/dev/null || echo ' (modified)')"
  echo "cpu_model: $(lscpu | sed -n 's/^Model name: *//p')"
  echo "cpus: $(getconf _NPROCESSORS_ONLN)"
  echo "memory_gib: $(free -g | awk '/^Mem/{print $2}')"
  echo "avx2: $(flag avx2)"
  echo "avx512f: $(flag avx512f)"
  echo "kernel: $(uname -r)"
  echo "triaxdem: $("$PEER_RUN" --version)"
  for tx in "$ROOT/build/bench/triax" "$ROOT/build/release/triax"; do
    if [ -x "$tx" ]; then echo "triax_version: $("$tx" --version) [$tx]"; break; fi
  done
  echo "lammps: $(lmp -h 2>/dev/null | sed -n 's/^Large-scale.*Simulator - //p' | head -1) (Debian $(dpkg-query -W -f='${Version}' lammps))"
  echo "mpi: $(mpirun --version 2>&1 | head -1) (Debian openmpi-bin $(dpkg-query -W -f='${Version}' openmpi-bin))"
  if [ "$HAVE_LIGGGHTS" = 1 ]; then
    echo "liggghts: $(liggghts -h 2>/dev/null | sed -n 's/^LIGGGHTS \(.*\)/\1/p' | head -1 | tr -s ' ') (Debian $(dpkg-query -W -f='${Version}' liggghts 2>/dev/null || echo '?'))"
  fi
  echo "loadavg_start: $(cut -d' ' -f1-3 /proc/loadavg)"
  echo "steps: $STEPS"
  echo "warmup: $WARMUP"
  echo "rounds: $ROUNDS"
  echo "threads: $THREADS"
} > machine.txt
cat machine.txt

# 3. the packing (once) ----------------------------------------------------------------------------------------
# bench.data is rebuilt when packing.py or in.prep changed since it was made (their md5 is kept beside it).
recipe=$(cat "$HERE/packing.py" "$HERE/in.prep" | md5sum | cut -d' ' -f1)
if [ "$FRESH" = 1 ] || [ ! -s bench.data ] || [ "$(cat bench.recipe 2>/dev/null)" != "$recipe" ]; then
  echo "run.sh: building the packing: lattice, then LAMMPS frictionless settling on 2 processes (1-5 min)"
  rm -f bench.data
  /usr/bin/python3 "$HERE/packing.py" lattice lattice.data
  t0=$(date +%s)
  mpirun -np 2 lmp -in "$HERE/in.prep" -var lattice lattice.data -var out settled.data -log prep.log \
    > prep.out 2>&1 || { tail -20 prep.out >&2; echo "run.sh: LAMMPS settling failed (see $OUT/prep.out)" >&2; exit 1; }
  /usr/bin/python3 "$HERE/packing.py" convert settled.data bench.data.tmp
  mv bench.data.tmp bench.data
  echo "$recipe" > bench.recipe
  echo "run.sh: packing settled in $(( $(date +%s) - t0 )) s"
fi
echo "packing_md5: $(md5sum < bench.data | cut -d' ' -f1)" >> machine.txt

# 4. the timed cases, interleaved ------------------------------------------------------------------------------
ncases=0; nfail=0
run_case() {  # code threads round
  local code=$1 t=$2 r=$3
  local base="runs/${code}_${t}_r${r}"
  local rc=0
  cut -d' ' -f1-3 /proc/loadavg > "$base.load"
  echo "run.sh: round $r, $code, $t process(es)/thread(s)"
  case "$code" in
    triaxdem)
      /usr/bin/time -f "%e" -o "$base.time" "$PEER_RUN" --data bench.data --threads "$t" --warmup "$WARMUP" \
        --steps "$STEPS" --positions "$base.pos" > "$base.json" 2> "$base.log" || rc=$? ;;
    lammps|liggghts)
      local exe=lmp input=$HERE/in.lammps
      [ "$code" = liggghts ] && exe=liggghts input=$HERE/in.liggghts
      local launch=()
      [ "$t" -gt 1 ] && launch=(mpirun -np "$t")
      /usr/bin/time -f "%e" -o "$base.time" "${launch[@]}" "$exe" -in "$input" -var data bench.data \
        -var warm "$WARMUP" -var steps "$STEPS" -var dump "$base.dump" -log none > "$base.log" 2>&1 || rc=$? ;;
  esac
  ncases=$((ncases + 1))
  if [ "$rc" -ne 0 ]; then
    nfail=$((nfail + 1))
    echo "run.sh:   FAILED (exit $rc), see $OUT/$base.log" >&2
  else
    echo "run.sh:   done, process wall $(tail -1 "$base.time") s"
  fi
}
codes="triaxdem lammps"
[ "$HAVE_LIGGGHTS" = 1 ] && codes="$codes liggghts"
for r in $(seq 1 "$ROUNDS"); do
  for t in $THREADS; do
    for code in $codes; do run_case "$code" "$t" "$r"; done
  done
done
echo "loadavg_end: $(cut -d' ' -f1-3 /proc/loadavg)" >> machine.txt

# 5. the table ---------------------------------------------------------------------------------------------------
/usr/bin/python3 "$HERE/make_table.py" "$OUT"
echo "run.sh: $ncases cases, $nfail failed; table in $OUT/table.md"
[ "$nfail" -eq 0 ]
