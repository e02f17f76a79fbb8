#!/usr/bin/env python3
"""The bulge index through shear, from a run directory's snapshots (written beside every snapshot):
membrane_NNNNN.csv gives each sleeve row's height and radius, stress_NNNNN.csv the platens' heights
(its first slab's z_lo, its last slab's z_hi).

Usage: scripts/bulge_profile.py OUT [--csv FILE]

The definition is summary.json's (scenarios/analysis.cpp, bulge_profile): the largest row radius in
the middle third of the height between the platens over the mean radius of the rows 5-20 % of the
height from either platen; the barrel index the same over the wider of the two end windows (above 1
only when the middle is wider than both ends); the tenths are each tenth's mean row radius over the
end radius. One
difference: the row radius here is the csv's r_centre, sqrt(|A| / pi) of the row's centre polygon,
where summary.json takes the mean distance of the row's balls from its centre; the two agree to
about 1e-3 in the index (a wrinkled row's polygon area is a little smaller than its mean radius
gives). Usable while a run is going: it reads only the snapshots written so far.
"""
import argparse
import csv
import os
import sys

sys.path.insert(0, os.path.dirname(os.path.abspath(__file__)))
from stress_profile import snapshots as stress_snapshots  # noqa: E402  ((strain, stress csv) from triax.pvd)


def snapshots(out):
    """(strain, membrane csv, stress csv) in snapshot order: each stress_NNNNN.csv with its membrane_NNNNN.csv."""
    rows = []
    for t, stress in stress_snapshots(out):
        mem = os.path.join(os.path.dirname(stress), os.path.basename(stress).replace("stress_", "membrane_", 1))
        if os.path.isfile(mem):
            rows.append((t, mem, stress))
    return rows


def bulge(mem_rows, z_bot, z_top):
    """(index, barrel index, tenths) as summary.json defines them (bulge_index, barrel_index)."""
    h = z_top - z_bot
    mid, ends, n_ends = 0.0, 0.0, 0
    lo, n_lo, hi, n_hi = 0.0, 0, 0.0, 0
    s, n = [0.0] * 10, [0] * 10
    for r in mem_rows:
        z, rad = float(r["z_mean"]), float(r["r_centre"])
        if z < z_bot or z > z_top:
            continue
        zr = (z - z_bot) / h
        if abs(zr - 0.5) <= 1.0 / 6:
            mid = max(mid, rad)
        if 0.05 <= zr <= 0.2 or 0.8 <= zr <= 0.95:
            ends, n_ends = ends + rad, n_ends + 1
        if 0.05 <= zr <= 0.2:
            lo, n_lo = lo + rad, n_lo + 1
        if 0.8 <= zr <= 0.95:
            hi, n_hi = hi + rad, n_hi + 1
        t = min(9, int(zr * 10))
        s[t], n[t] = s[t] + rad, n[t] + 1
    r_end = ends / n_ends if n_ends else 0.0
    r_wide = max(lo / n_lo if n_lo else 0.0, hi / n_hi if n_hi else 0.0)
    index = mid / r_end if r_end > 0 else 0.0
    barrel = mid / r_wide if r_wide > 0 else 0.0
    tenths = [s[t] / n[t] / r_end if n[t] and r_end > 0 else 0.0 for t in range(10)]
    return index, barrel, tenths


def main():
    ap = argparse.ArgumentParser(description=__doc__, formatter_class=argparse.RawDescriptionHelpFormatter)
    ap.add_argument("out")
    ap.add_argument("--csv", help="also write the table as CSV")
    a = ap.parse_args()
    table = []
    for strain, mem, stress in snapshots(a.out):
        slabs = list(csv.DictReader(open(stress)))
        index, barrel, tenths = bulge(list(csv.DictReader(open(mem))), float(slabs[0]["z_lo"]), float(slabs[-1]["z_hi"]))
        table.append([strain, index, barrel] + tenths)
    if not table:
        sys.exit("no snapshots/membrane_NNNNN.csv with its stress_NNNNN.csv in " + a.out)
    print("bulge index, barrel index, and each tenth's mean row radius over the end radius (bottom first)")
    print("strain %   index  barrel   " + " ".join("   t%d" % k for k in range(10)))
    for r in table:
        print("%7.3f   %5.3f   %5.3f   " % (100 * r[0], r[1], r[2]) + " ".join("%5.3f" % v for v in r[3:]))
    if a.csv:
        with open(a.csv, "w", newline="") as f:
            w = csv.writer(f)
            w.writerow(["axial_strain", "bulge_index", "barrel_index"] + ["tenth_%d" % k for k in range(10)])
            w.writerows(table)


if __name__ == "__main__":
    main()
