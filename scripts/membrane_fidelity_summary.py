#!/usr/bin/env python3
"""One table from TriaxDEM run directories (summary.json, history.csv, config.toml).

Usage: python3 scripts/membrane_fidelity_summary.py DIR [DIR ...]   (or OUT/*, the folders of
scripts/membrane_fidelity_runs.sh OUT); one row per run directory holding a summary.json.

Columns (shear stage rows of history.csv; F = mean of the two platen forces; "post" = rows after
the strain of q_peak):
  run, p [MPa], inter-row bonds (linear | latex c=<interrow_compression_ratio>),
  end: exit code / status, axial strain reached, and for a monitor stop its step and row,
  q_peak [MPa] @ eps_a [%],
  s3 dev sph / con: summary's max |sigma3 - p|/p, measurement spheres / membrane contact traction [%],
  s3c range: min..max of sigma3_membrane_contact / p during shear,
  s3 sph > 2 %: max |sigma3_measured - p| / p for eps_a > 2 % (leaves out the brittle-peak dip),
  imb max/med: |force_imbalance| / F after the peak [%],
  N_ax: membrane_axial_force (mean over the row gaps, compression +) after the peak, min..max [N],
  and max |N_ax| / F and median |N_ax| / F [%],
  N_max/F: largest membrane_axial_force_max / F after the peak [%],
  bulge: bulge_index and bulge_profile_tenths (bottom -> top), band: contrast / dip [deg] / axis height [m],
  eps_v end [%] (compression +), wall [min].
"""
import csv
import glob
import json
import os
import re
import statistics
import sys


def read_cfg(path):
    out, sec = {}, ""
    try:
        with open(path) as f:
            for line in f:
                line = line.split("#", 1)[0].strip()
                if not line:
                    continue
                m = re.match(r"\[(.+)\]", line)
                if m:
                    sec = m.group(1)
                    continue
                if "=" in line:
                    k, v = (s.strip() for s in line.split("=", 1))
                    out[f"{sec}.{k}"] = v.strip('"')
    except OSError:
        pass
    return out


def fnum(x):
    try:
        return float(x)
    except (TypeError, ValueError):
        return float("nan")


def exit_code(d, s):
    rc = d.rstrip("/") + ".rc"
    if os.path.exists(rc):
        return open(rc).read().strip()
    return {"completed": "0", "numerical_failure": "3"}.get(s.get("status", ""), "?")


def row(d):
    s = json.load(open(os.path.join(d, "summary.json")))
    c = read_cfg(os.path.join(d, "config.toml"))
    p = fnum(c.get("loading.confining_pressure", s.get("confining_pressure")))
    ib = c.get("membrane.interrow_bonds", "?")
    bonds = ib if ib != "latex" else f"latex c={fnum(c.get('membrane.interrow_compression_ratio')):g}"
    km = c.get("membrane.kn", "?")
    h = [r for r in csv.DictReader(open(os.path.join(d, "history.csv"))) if r["stage"] == "shear"]
    ea_pk = s.get("axial_strain_at_peak", 0.0)
    post = [r for r in h if fnum(r["axial_strain"]) > ea_pk] or h

    def F(r):
        return 0.5 * (abs(fnum(r["platen_force_top"])) + abs(fnum(r["platen_force_bottom"])))

    imb = [abs(fnum(r["force_imbalance"])) / F(r) for r in post if F(r) > 0]
    nax = [fnum(r["membrane_axial_force"]) for r in post]
    naxf = [abs(fnum(r["membrane_axial_force"])) / F(r) for r in post if F(r) > 0]
    nmaxf = [abs(fnum(r["membrane_axial_force_max"])) / F(r) for r in post if F(r) > 0]
    s3c = [fnum(r["sigma3_membrane_contact"]) / p for r in h]
    s3s_late = [abs(fnum(r["sigma3_measured"]) - p) / p for r in h if fnum(r["axial_strain"]) > 0.02]
    end = s.get("status", "?")
    msg = s.get("message", "")
    m1, m2 = re.search(r"step (\d+)", msg), re.search(r"at row (\d+)", msg)
    what = "completed" if end == "completed" else ("penetration" if "penetration" in msg else end)
    if m1:
        what += f" step {m1.group(1)}"
    if m2:
        what += f" row {m2.group(1)}"
    pct = lambda v: f"{100 * v:.1f}"
    return [
        os.path.basename(d),
        f"{p / 1e6:g}",
        bonds,
        km,
        f"{exit_code(d, s)}: {what}",
        pct(s.get("final_axial_strain", float("nan"))),
        f"{s.get('peak_deviatoric_stress', float('nan')) / 1e6:.2f} @ {100 * ea_pk:.2f}",
        f"{pct(s.get('max_sigma3_deviation', float('nan')))} / {pct(s.get('max_sigma3_contact_deviation', float('nan')))}",
        f"{min(s3c):.3f}..{max(s3c):.3f}" if s3c else "-",
        pct(max(s3s_late)) if s3s_late else "-",
        f"{pct(max(imb))} / {pct(statistics.median(imb))}" if imb else "-",
        f"{min(nax):.0f}..{max(nax):.0f}" if nax else "-",
        f"{pct(max(naxf))} / {pct(statistics.median(naxf))}" if naxf else "-",
        pct(max(nmaxf)) if nmaxf else "-",
        f"{s.get('bulge_index', float('nan')):.3f}",
        " ".join(f"{fnum(x):.3f}" for x in str(s.get("bulge_profile_tenths", "")).split(",") if x),
        (f"{s.get('band_contrast', float('nan')):.2f} / {s.get('band_dip_deg', float('nan')):g}"
         f" / {s.get('band_axis_height', float('nan')):.3f}") if s.get("band_found") else "none",
        pct(s.get("final_volumetric_strain", float("nan"))),
        f"{s.get('wall_seconds', float('nan')) / 60:.1f}",
    ]


HEAD = ["run", "p MPa", "inter-row", "k_m N/m", "exit: end", "ε_a end %", "q_peak MPa @ ε_a %",
        "σ3 dev sph / con %", "σ3c/p range", "σ3 sph dev ε_a>2 % %", "imb max / med %F",
        "N_ax min..max N", "|N_ax| max / med %F", "N_max max %F", "bulge idx",
        "bulge profile (bottom→top)", "band contrast / dip° / z m", "ε_v end %", "wall min"]


def main():
    dirs = [os.path.abspath(a) for a in sys.argv[1:]]
    if not dirs:
        sys.exit(__doc__)
    rows = []
    for d in dirs:
        try:
            rows.append(row(d))
        except (OSError, ValueError, KeyError) as e:
            rows.append([os.path.basename(d), f"unreadable: {e}"] + [""] * (len(HEAD) - 2))
    print("| " + " | ".join(HEAD) + " |")
    print("|" + "---|" * len(HEAD))
    for r in rows:
        print("| " + " | ".join(r) + " |")


if __name__ == "__main__":
    main()
