#!/usr/bin/env bash
# The platen-friction series of docs/membrane_fidelity.md ("One platen friction for both failure
# modes?"): the consolidated mixed sample, capped ends, fig7_p1 (--preset medium, to 2 %) and fig7_p12
# (--preset fast, to 15 %) at platen friction 0, 0.01, 0.03 and 0.1, seed 1, and seed 2 at 0.01.
# Two runs at a time, one thread each. On a 2-core AMD EPYC VM: each sample ~3 min to generate, a
# 1 MPa run ~6-9 min, a 12 MPa run ~11-15 min; ~1 h in all.
# Usage: scripts/platen_friction_runs.sh OUT [TRIAX]   (default TRIAX build/release/triax)
# Then: scripts/bulge_profile.py OUT/p12_mu0.01; scripts/band_from_snapshot.py OUT/p1_mu0.01/snapshots/snap_0000?.vtp
set -u
O=${1:?usage: platen_friction_runs.sh OUT [TRIAX]}
T=${2:-build/release/triax}
mkdir -p "$O"
P=scenarios/paper
MIX="--set sample.start_size=0.4 --set sample.jitter=xyz --set sample.mixing_steps=5000 \
--set sample.max_consolidation_steps=300000 --set bonds.end_strength_factor=2 --set bonds.end_zone=0.005"
p1() {  # seed mu
  local s="--set sample.file=$O/sample_mix_c300_s$1.bin --set seed=$1"
  "$T" run $P/fig7_p1.toml --preset medium --threads 1 --quiet $s $MIX --set platens.friction="$2" \
    --set loading.target_axial_strain=0.02 --out "$O/p1_mu$2_s$1"
}
p12() {  # seed mu
  local s="--set sample.file=$O/sample_mix_c300_s$1.bin --set seed=$1"
  "$T" run $P/fig7_p12.toml --preset fast --threads 1 --quiet $s $MIX --set platens.friction="$2" \
    --set loading.target_axial_strain=0.15 --out "$O/p12_mu$2_s$1"
}
# each seed's sample is generated (and saved) by its first run, before any other run reads it
p1 1 0 & p1 2 0.01
wait
p1 1 0.01 & p12 1 0.01
wait
p1 1 0.03 & p12 1 0.03
wait
p1 1 0.1 & p12 1 0.1
wait
p12 1 0 & p12 2 0.01
wait
