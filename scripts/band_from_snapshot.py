#!/usr/bin/env python3
"""The failure zone in a snapshot: where the spheres that rotated most since the start of shear lie,
and the band detector of summary.json (scenarios/analysis.cpp detect_band, the same sweep of slabs
over dips 0-85 deg and azimuths every 5 deg, 5 mean diameters thick, whole windows only, the layers
within 1.5 d_max of the platens and the membrane left out) run on that snapshot, so the band can be
followed through a run (summary.json has it at the end only). summary.json's settings are
`--top 0.2 --through-axis`; without them the script gives the detector weighed by the rotation itself
(summary.json's before 2026-12-18).

Usage: scripts/band_from_snapshot.py [--d-min 0.002 --d-max 0.004 --diameter 0.05] [--top 0.2] [--through-axis] SNAP.vtp [...]
(the sizes: the scenario's sample.d_min, d_max, diameter [m]; the defaults are the reference's).
Prints per snapshot: the 10 % most-rotated sample spheres counted by tenth of the height (bottom to
top), and the best slab's contrast, dip, dip direction, height where it crosses the axis (fraction of
the platen gap, estimated from the spheres' extent), its share of the rotation and of the spheres.
Standard library only; a full-size snapshot takes ~10 s.
"""
import argparse
import math
import re


def load(path):
    text = open(path).read()

    def arr(name):
        m = re.search(r'Name="%s"[^>]*>(.*?)</DataArray>' % name, text, re.S)
        if not m:
            raise SystemExit("%s: no point array '%s' (a snapshot written before rotation_shear?)" % (path, name))
        return [float(x) for x in m.group(1).split()]

    pts = re.search(r"<Points>.*?>(.*?)</DataArray>", text, re.S).group(1).split()
    return arr("kind"), arr("rotation_shear"), arr("radius"), [float(x) for x in pts]


def analyse(path, d_min, d_max, diameter, through_axis=False, top_share=0.0):
    kind, w, r, p = load(path)
    sample = [i for i in range(len(kind)) if kind[i] == 0]
    zb = min(p[3 * i + 2] - r[i] for i in sample)
    zt = max(p[3 * i + 2] + r[i] for i in sample)
    h, zc = zt - zb, 0.5 * (zb + zt)
    top = sorted(sample, key=lambda i: -w[i])[: len(sample) // 10]
    tenths = [0] * 10
    for i in top:
        tenths[min(9, int(10 * (p[3 * i + 2] - zb) / h))] += 1
    ex, r_max, thick = 1.5 * d_max, 0.5 * diameter - 1.5 * d_max, 5 * 0.5 * (d_min + d_max)
    inner = [i for i in sample if zb + ex <= p[3 * i + 2] <= zt - ex and p[3 * i] ** 2 + p[3 * i + 1] ** 2 <= r_max**2]
    n = len(inner)
    wts = [w[i] for i in inner]
    if top_share > 0:  # rank weights: 1 for the top_share most-rotated interior spheres, else 0
        cut = sorted(wts, reverse=True)[max(0, int(top_share * n) - 1)]
        wts = [1.0 if x >= cut else 0.0 for x in wts]
    w_sum = sum(wts)
    w_mean = w_sum / n
    min_count = max(10, n // 20)
    xyz = [(p[3 * i], p[3 * i + 1], p[3 * i + 2] - zc) for i in inner]
    best = (0.0, 0, 0, 0.0, 0.0, 0.0)
    for dip in range(0, 90, 5):
        sd, cd = math.sin(math.radians(dip)), math.cos(math.radians(dip))
        for az in range(0, 360, 5) if dip else [0]:
            nx, ny = sd * math.cos(math.radians(az)), sd * math.sin(math.radians(az))
            sw = sorted((nx * x + ny * y + cd * z, wts[q]) for q, (x, y, z) in enumerate(xyz))
            lo, acc = 0, 0.0
            for hi in range(n):
                acc += sw[hi][1]
                while sw[hi][0] - sw[lo][0] > thick:
                    acc -= sw[lo][1]
                    lo += 1
                cnt = hi - lo + 1
                if cnt < min_count or sw[hi][0] - sw[0][0] < thick:  # whole windows only (analysis.cpp)
                    continue
                c = acc / cnt / w_mean
                if c > best[0]:
                    s_mid = sw[hi][0] - 0.5 * thick
                    z_axis = (zc + s_mid / cd - zb) / h
                    if through_axis and not 0.1 <= z_axis <= 0.9:
                        continue
                    best = (c, dip, az, z_axis, acc / w_sum, cnt / n)
    return tenths, best


def main():
    ap = argparse.ArgumentParser(description=__doc__, formatter_class=argparse.RawDescriptionHelpFormatter)
    ap.add_argument("snapshots", nargs="+")
    ap.add_argument("--d-min", type=float, default=0.002)
    ap.add_argument("--d-max", type=float, default=0.004)
    ap.add_argument("--diameter", type=float, default=0.05)
    ap.add_argument("--through-axis", action="store_true",
                    help="only slabs whose mid-plane crosses the axis between 0.1 and 0.9 of the height "
                         "(a band through the middle; without it a thin slab at one side can win)")
    ap.add_argument("--top", type=float, default=0.0,
                    help="weigh the spheres by rank: 1 for this share of the most-rotated interior spheres, 0 "
                         "for the rest (0 = by the rotation itself; a few fast rollers then weigh as much as a band; "
                         "summary.json uses 0.2)")
    a = ap.parse_args()
    for path in a.snapshots:
        tenths, (c, dip, az, z, share, frac) = analyse(path, a.d_min, a.d_max, a.diameter, a.through_axis, a.top)
        print("%s: 10%% most rotated by tenth (bottom->top) %s; best slab contrast %.2f, dip %d deg, "
              "direction %d deg, at the axis %.2f H, rotation share %.2f, sphere share %.2f"
              % (path, " ".join(str(t) for t in tenths), c, dip, az, z, share, frac))


if __name__ == "__main__":
    main()
