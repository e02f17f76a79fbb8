#!/usr/bin/env bash
# The full-size runs of docs/membrane_fidelity.md (fast preset, one thread each; ~15-40 min per run on a
# 2-core machine). Usage: scripts/membrane_fidelity_runs.sh OUT [TRIAX]   (default TRIAX build/release/triax)
set -u
O=${1:?usage: membrane_fidelity_runs.sh OUT [TRIAX]}
T=${2:-build/release/triax}
mkdir -p "$O"
C="--preset fast --threads 1 --quiet --no-plots --set output.history_every=500"
PAPER="--set sample.layers=bottom_up --set membrane.hoop_relief_mode=radius --set membrane.hoop_trigger=gap \
--set membrane.interrow_bonds=linear --set membrane.area_convention=centre --set loading.servo_platens=top \
--set numerics.damping_frame=absolute --set sample.start_size=0.7 --set sample.jitter=xy --set sample.mixing_steps=0 \
--set sample.max_consolidation_steps=100000 --set bonds.end_strength_factor=1 --set bonds.end_zone=0 --set platens.friction=0"
P=scenarios/paper
# A: the paper's scheme, and D: the defaults (since D16, 2026-12-24, the mixed sample: the tables of
# docs/membrane_fidelity.md predate it), fig7_p1 to 4 %
"$T" run $P/fig7_p1.toml --out "$O/A_paper" $C $PAPER --set loading.target_axial_strain=0.04 --set sample.file="$O/sample_bottomup.bin" &
"$T" run $P/fig7_p1.toml --out "$O/D_4pct" $C --set loading.target_axial_strain=0.04 --set sample.file="$O/sample.bin"
wait
# D to 15 % at 1 and 12 MPa; the latex bonds between rows (C: slack, as in the table)
"$T" run $P/fig7_p1.toml --out "$O/D_p1" $C --set sample.file="$O/sample.bin" &
"$T" run $P/fig7_p12.toml --out "$O/D_p12" $C --set sample.file="$O/sample.bin"
wait
"$T" run $P/fig7_p1.toml --out "$O/latex_p1" $C --set sample.file="$O/sample.bin" --set membrane.interrow_bonds=latex
