#!/usr/bin/env python3
"""Post-peak comparison of triaxial runs (docs/membrane_fidelity.md, "Local damping drags a dilating
sample inwards"): q_peak and its strain, q at 1 % and 2 %, volumetric strain at 2 %, and over the
window 0.5-2 % axial strain the ranges of sigma3 in the measurement spheres (minor principal), their
(sigma_xx + sigma_yy) / 2, the membrane's contact traction (all over p) and the median axial
imbalance |force_imbalance| / platen force, as a Markdown table.

    scripts/post_peak_window.py "LABEL=OUTDIR" ["LABEL=OUTDIR" ...]
"""
import csv
import sys


def row(label, out):
    rows = [r for r in csv.DictReader(open(out + "/history.csv")) if r["stage"] == "shear"]
    p = float(rows[0]["sigma3_applied"])
    q = [float(r["deviatoric_stress"]) for r in rows]
    ea = [float(r["axial_strain"]) for r in rows]
    i = max(range(len(q)), key=lambda j: q[j])

    def at(e, key):
        return float(rows[min(range(len(ea)), key=lambda j: abs(ea[j] - e))][key])

    post = [r for r in rows if 0.005 <= float(r["axial_strain"]) <= 0.02]

    def span(key):
        v = [float(r[key]) / p for r in post]
        return "%.3f–%.3f p" % (min(v), max(v))

    imb = sorted(abs(float(r["force_imbalance"])) / max(1.0, float(r["platen_force_top"])) for r in post)
    return "| %s | %.2f @ %.2f %% | %.2f / %.2f | %.2f %% | %s | %s | %s | %.1f %% |" % (
        label, q[i] / 1e6, 100 * ea[i], at(0.01, "deviatoric_stress") / 1e6, at(0.02, "deviatoric_stress") / 1e6,
        100 * at(0.02, "volumetric_strain"), span("sigma3_measured"), span("sigma_radial_measured"),
        span("sigma3_membrane_contact"), 100 * imb[len(imb) // 2])


if __name__ == "__main__":
    if len(sys.argv) < 2:
        sys.exit(__doc__)
    print("| run | q_peak MPa @ ε_a | q at 1 % / 2 % | ε_v at 2 % | σ3 spheres 0.5–2 % | (σxx+σyy)/2 spheres "
          "| contact traction | imbalance median |")
    print("|---|---|---|---|---|---|---|---|")
    for a in sys.argv[1:]:
        label, out = a.rsplit("=", 1)
        print(row(label, out))
