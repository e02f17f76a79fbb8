#!/usr/bin/env bash
# CI-sized paper reproduction (issue 6): runs scenarios/paper/paper.py --ci on a subset of the paper's
# scenarios and checks, with python asserts on its results.json, the qualitative claims of
# de Bono, McDowell & Wanatowski (2012) that hold at CI size (20 x 40 mm sample, ~1100 spheres of
# 1.5-3 mm, ~3900 membrane balls, 2 % axial strain, density scaling 100).
#
# Usage: test_paper_ci.sh TRIAX_EXE SOURCE_DIR [WORK_DIR]
#   ctest registers it as test_paper_ci (label regression). ~1.5 min on an idle 2-core machine.
#   Exit 0 pass, 1 fail, 77 skipped (no /usr/bin/python3 with matplotlib).
#
# Every run is bitwise deterministic (any thread count, any ISA: docs/determinism.md), but each is one
# trajectory of a chaotic system: another seed, or a round-off perturbation of the timestep, sends it
# elsewhere. So only claims that held in EVERY run of the measured spread are asserted, each with its
# spread in a comment (tests/regression/spread.py, 8 runs: seeds 1-6 and timestep_safety
# 0.8 (1 + k 1e-14), k = 1, 2, remeasured on 2026-12-24 with the mixed, consolidated sample, capped ends and
# platen friction 0.01 of docs/model.md D16; rerun it after a physics change). Claims whose spread
# straddles the claim at CI size are reported, not asserted (INFORMATIONAL), and so are the paper's claims
# that do not hold at CI size (KNOWN_FAILURES: a pass is reported as XPASS, never a failure).
set -u
TRIAX=${1:?usage: test_paper_ci.sh TRIAX_EXE SOURCE_DIR [WORK_DIR]}
SRC=${2:?usage: test_paper_ci.sh TRIAX_EXE SOURCE_DIR [WORK_DIR]}
PY=/usr/bin/python3
if ! [ -x "$PY" ] || ! "$PY" -c "import matplotlib" 2>/dev/null; then
  echo "test_paper_ci: SKIPPED: /usr/bin/python3 with matplotlib is needed (apt-get install python3-matplotlib)"
  exit 77
fi
if [ $# -ge 3 ]; then
  WORK=$3
  mkdir -p "$WORK"
else
  WORK=$(mktemp -d "${TMPDIR:-/tmp}/test_paper_ci.XXXXXX")
fi

# One run at a time with one thread: ctest may run other tests beside this one (ctest -j). Only the runs
# that a check below reads: fig6_relief_stiff and fig4b_slide (125 s of this test's 500 s, nothing
# asserted on either at CI size) run in `make paper-fast` and the full-size sweep instead.
"$PY" "$SRC/scenarios/paper/paper.py" --ci --jobs 1 --threads 1 --triax "$TRIAX" \
  --only fig6_relief,fig6_norelief,fig6_noexpand,fig7_p1,fig7_p4,fig7_p12,fig4a "$WORK"
rc=$?
echo "test_paper_ci: paper.py exit $rc"

"$PY" - "$WORK/results.json" "$rc" <<'PYEOF'
import json
import sys

doc = json.load(open(sys.argv[1]))
paper_rc = int(sys.argv[2])
R = doc["runs"]
failures = []


def check(ok, what):
    print("  [%s] %s" % ("ok" if ok else "FAIL", what))
    if not ok:
        failures.append(what)


def g(name, key):
    return R.get(name, {}).get(key)


# --- the runs ended as the paper says ----------------------------------------------------------------
check(paper_rc == 0, "paper.py exit 0 (every run ended with its expected exit code, every figure made): %d" % paper_rc)
reference = ["fig6_relief", "fig6_norelief", "fig6_noexpand", "fig7_p1", "fig7_p4", "fig7_p12"]
for n in reference:
    # the paper runs' membrane (kn = 0.2 MN/m per MPa of p, 4 x the paper's minimum): no monitor may fire,
    # neither as a failure (exit 3) nor as a warning (radial scatter)
    check(g(n, "exit_code") == 0 and g(n, "status") == "completed",
          "%s (reference membrane) completes: exit %s, %s" % (n, g(n, "exit_code"), g(n, "status")))
    check(g(n, "monitor_warnings") == 0, "%s: no membrane monitor warning (%s)" % (n, g(n, "monitor_warnings")))
# Fig. 4a: a membrane 6x below the stiffness rule at 12 MPa must be stopped during confinement by the
# membrane penetration monitor or by the engine's overlap limit (membrane balls entering the sample).
msg = g("fig4a_soft", "message") or ""
check(g("fig4a_soft", "exit_code") == 3 and g("fig4a_soft", "status") == "numerical_failure",
      "fig4a_soft (kn = 1e5 at 12 MPa) exits 3: exit %s, %s" % (g("fig4a_soft", "exit_code"), g("fig4a_soft", "status")))
check("membrane" in msg or "overlap" in msg, "fig4a_soft diagnosis names membrane penetration or overlap: %r" % msg)
check(g("fig4a_soft", "final_axial_strain") is None, "fig4a_soft stopped before shear (during confinement)")
# Fig. 4b (the same 12 MPa with the fig7 membrane stiffness but a tension spring 1000 x softer,
# membrane.tension_ratio = 0.001: the balls come apart and a membrane monitor stops the run, exit 3 in all
# 8 runs of the latex sleeve's spread, 7 of 8 with the linear sleeve before) is not run here: its spread
# never allowed an assertion at CI size (paper.py CI_EXPECT), so it cost 89 s for a report.

# --- Fig. 6: hoop relief -------------------------------------------------------------------------------
# σ3 and q climb without relief (slope fitted over the last 3/4 of the shear, MPa per 1 % strain).
# Spread (8 runs): σ3 slope norelief 0.0037..0.039, noexpand 0.027..0.050; q slope 0.051..0.28 and
# 0.024..0.27: all > 0. fig6_noexpand's σ3 climbs faster than relief-on's by 0.019..0.068 MPa/% in every
# run; fig6_norelief's by -0.004..0.053 (one run of 8 below relief-on's on the D16 sample; 0.005..0.056 on
# the lattice sample before): reported below, not asserted.
on_s3 = g("fig6_relief", "sigma3_slope_MPa_per_pct")
for off in ("fig6_norelief", "fig6_noexpand"):
    s3, q = g(off, "sigma3_slope_MPa_per_pct"), g(off, "q_slope_MPa_per_pct")
    check(s3 is not None and s3 > 0, "%s: σ3 climbs with strain: %s MPa/%%" % (off, s3))
    check(q is not None and q > 0, "%s: q climbs with strain: %s MPa/%%" % (off, q))
s3 = g("fig6_noexpand", "sigma3_slope_MPa_per_pct")
check(s3 is not None and on_s3 is not None and s3 > on_s3,
      "fig6_noexpand: σ3 climbs faster than with relief: %s > %s MPa/%%" % (s3, on_s3))
norelief_s3 = g("fig6_norelief", "sigma3_slope_MPa_per_pct")
# fig6_noexpand starts shear in the relief-on state (the D7 shrink on) and only lacks the expansion
# relief: the paper's mechanism. Its σ3 and q end above the relief-on run's: spread of the ratios
# 1.052..1.117 (σ3) and 1.099..1.225 (q).
a, b = g("fig6_noexpand", "sigma3_measured_final"), g("fig6_relief", "sigma3_measured_final")
check(a is not None and b is not None and a > b, "fig6_noexpand σ3 above relief-on at the end: %s > %s Pa" % (a, b))
a, b = g("fig6_noexpand", "q_final"), g("fig6_relief", "q_final")
check(a is not None and b is not None and a > b, "fig6_noexpand q above relief-on at the end: %s > %s Pa" % (a, b))

# --- Fig. 7: bonded sample at 1, 4, 12 MPa ---------------------------------------------------------------
P = ["fig7_p1", "fig7_p4", "fig7_p12"]
qp = [g(n, "q_peak") for n in P]
# q_peak: 1 MPa 10.9..12.3, 4 MPa 11.6..13.8, 12 MPa 16.1..18.6 MPa; ordered in every run (the narrowest
# 1 vs 4 MPa margin: 0.19 MPa).
check(None not in qp and qp[0] < qp[1] < qp[2], "q_peak increases with p (1, 4, 12 MPa): %s Pa" % qp)
ea = [g(n, "axial_strain_at_q_peak") for n in P]
# ε_a at q_peak: 1 MPa 0.308..0.361 %, 12 MPa 1.64..2.0 % (still rising at the end of the 2 % CI shear);
# 1 < 4 MPa (4 MPa 0.351..0.466 %) held in every run, by 0.022 % strain in the narrowest (by 2e-6 on the
# lattice sample before): informational until more runs say so.
check(None not in ea and ea[0] < ea[2], "axial strain at q_peak higher at 12 MPa than at 1 MPa: %s" % ea)
pr = [g(n, "q_peak_over_q_final") for n in P]
# q_peak / q_final: 1 MPa 3.11..4.21, 4 MPa 1.38..1.97, 12 MPa 1.00..1.10; ordered in every run.
check(None not in pr and pr[0] > pr[1] > pr[2], "the peak becomes less prominent with p (q_peak / q_final): %s" % pr)
ev = [g(n, "volumetric_strain_final") for n in P]
# final ε_v (compression +): 1 MPa -0.85..-0.38 %, 4 MPa 0.50..0.84 %, 12 MPa 1.84..2.06 %; ordered in every run.
check(None not in ev and ev[0] < ev[1] < ev[2], "dilation decreases with p (final ε_v, compression +): %s" % ev)
# Fig. 10: rotation more concentrated at 1 MPa (shear band) than at 12 MPa (share of the total shear-stage
# rotation carried by the most-rotated 10 % of the sample spheres, snapshot nearest the max dilation rate):
# 1 MPa 0.65..0.93, 12 MPa 0.54..0.75; 1 > 12 MPa in every run (narrowest: 0.716 > 0.631).
# Not checked at CI size: the strain at the maximum rate of dilation (paper: 1.0 % at 1 MPa, 7.5 % at
# 12 MPa). The CI samples hardly dilate in 2 % strain and the maximum of -dε_v/dε_a is flat: a round-off
# change in a kernel moved it from 0.6 % to 1.75 % (the end of the window) at 1 MPa. docs/results.md
# reports it from the full-size runs.
l1, l12 = g("fig7_p1", "rotation_localisation_index"), g("fig7_p12", "rotation_localisation_index")
check(l1 is not None and l12 is not None and l1 > l12, "rotation localisation index 1 MPa > 12 MPa: %s > %s" % (l1, l12))

# --- reported, not asserted -------------------------------------------------------------------------------
INFORMATIONAL = {
    "axial strain at q_peak 1 MPa < 4 MPa": None not in ea and ea[0] < ea[1],
    "fig6_norelief: σ3 climbs faster than with relief":
        None not in (norelief_s3, on_s3) and norelief_s3 > on_s3,
}
for what, holds in INFORMATIONAL.items():
    print("  [%s] not asserted at CI size (its spread straddles the claim): %s" % ("holds" if holds else "does not hold", what))
# The paper's claims that do not hold at CI size (reported to the owner). If one holds, it is reported as
# XPASS: better physics never fails the test; move it to the asserted claims once its spread says so.
KNOWN_FAILURES = {
    # 0.053..0.203 on the D16 sample (no run of 8 within 5 %; 0.033..0.156 on the lattice sample with the
    # latex sleeve, 0.049..0.117 before): the paper's expansion relief only acts once a
    # row's mean gap exceeds 1 % r_m, so the membrane carries up to (k_m/2)(0.01 r_m)/(p R_c Δz) of p as hoop
    # tension before it grows (5.4 % on the 20 mm CI sample at 0.2 MN/m), on top of the centre-area
    # convention (R_c / R0 = 1.04 here); the deviation is proportional to k_m / p (docs/results.md).
    "relief-on σ3 within 5 % of p during shear":
        (g("fig6_relief", "max_sigma3_deviation") or 1) <= 0.05,
    # hoop_relief = false also switches the D7 shrink off: the membrane keeps the ring compression of the
    # confinement and starts shear below p; at 2 % strain its σ3 is still below relief-on's.
    "fig6_norelief σ3 above relief-on at the end":
        (g("fig6_norelief", "sigma3_measured_final") or 0) > (g("fig6_relief", "sigma3_measured_final") or 0),
}
for what, holds in KNOWN_FAILURES.items():
    print("  [%s] known CI-size failure: %s" % ("XPASS" if holds else "xfail", what))

print("test_paper_ci: runs: " + ", ".join("%s %.0f s" % (n, R[n]["wall_seconds"] or 0) for n in R))
if failures:
    print("test_paper_ci: FAILED:\n  " + "\n  ".join(failures))
    sys.exit(1)
print("test_paper_ci: all checks passed")
PYEOF
status=$?
if [ $status -eq 0 ] && [ $# -lt 3 ]; then
  rm -rf "$WORK"
else
  echo "test_paper_ci: outputs kept in $WORK (figures in $WORK/figures)"
fi
exit $status
