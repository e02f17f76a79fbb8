#!/usr/bin/env python3
"""The sample's stress per tenth of its height through shear, from a run directory's
snapshots/stress_NNNNN.csv (written beside every snapshot; docs/model.md §4.10, slab stress).

Usage: scripts/stress_profile.py OUT [--field s_h|s3|t_membrane|szz|sxz|syz] [--csv FILE]
Prints one line per snapshot: the axial strain, the chosen field of each tenth (bottom first) over p,
and the volume-weighted mean of the ten over p. s_h = (sxx + syy) / 2, the tenth's horizontal stress.
"""
import argparse
import csv
import json
import os
import re
import sys


def snapshots(out):
    """(strain, stress csv path) in snapshot order, from triax.pvd."""
    pvd = open(os.path.join(out, "snapshots", "triax.pvd")).read()
    rows = []
    for t, f in re.findall(r'timestep="([^"]+)"[^>]*file="([^"]+)"', pvd):
        m = re.match(r"snap_(\d+)\.vtp", os.path.basename(f))
        if not m:
            continue
        path = os.path.join(out, "snapshots", "stress_%s.csv" % m.group(1))
        if os.path.isfile(path):
            rows.append((float(t), path))
    return rows


def main():
    ap = argparse.ArgumentParser(description=__doc__, formatter_class=argparse.RawDescriptionHelpFormatter)
    ap.add_argument("out")
    ap.add_argument("--field", default="s_h")
    ap.add_argument("--csv", help="also write the table as CSV")
    a = ap.parse_args()
    p = json.load(open(os.path.join(a.out, "summary.json")))["confining_pressure"]
    table = []
    for strain, path in snapshots(a.out):
        slabs = list(csv.DictReader(open(path)))
        vals = [float(s[a.field]) / p for s in slabs]
        vol = [float(s["volume"]) for s in slabs]
        mean = sum(v * w for v, w in zip(vals, vol)) / sum(vol)
        table.append([strain] + vals + [mean])
    if not table:
        sys.exit("no snapshots/stress_NNNNN.csv in " + a.out)
    print("%s / p per tenth of the height (bottom first), p = %g Pa" % (a.field, p))
    print("strain %   " + " ".join("   t%d" % k for k in range(len(table[0]) - 2)) + "   mean")
    for r in table:
        print("%7.3f   " % (100 * r[0]) + " ".join("%5.3f" % v for v in r[1:-1]) + "  %5.3f" % r[-1])
    if a.csv:
        with open(a.csv, "w", newline="") as f:
            w = csv.writer(f)
            w.writerow(["axial_strain"] + ["tenth_%d" % k for k in range(len(table[0]) - 2)] + ["mean"])
            w.writerows(table)


if __name__ == "__main__":
    main()
