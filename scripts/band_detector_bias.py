#!/usr/bin/env python3
"""The band detector on constructed bands (docs/membrane_fidelity.md, "The dip against the slab's
thickness"): 7,000 spheres at random in the reference cylinder (the detector's interior: radius 19 mm,
86 mm tall), weights exponential with mean 1, x6 inside a band through mid-height of the given
thickness and dip; rank weights (the top fifth), slabs through the axis, the 5 deg grid. Prints the
dip found for true dips 30 / 45 / 60 deg by one slab scored by contrast and by the thickness scan
scored by significance (scenarios/analysis.cpp detect_band's two scores).

Usage: /usr/bin/python3 scripts/band_detector_bias.py   (needs numpy; ~1 min)
"""
import math

import numpy as np

R, H, N = 0.019, 0.086, 7000


def detect(P, wts, thicks, score):
    n, p = len(P), wts.mean()
    best, min_count = (-math.inf, 0, 0, 0), max(10, n // 20)
    for thick in thicks:
        for dip in range(0, 90, 5):
            sd, cd = math.sin(math.radians(dip)), math.cos(math.radians(dip))
            for az in range(0, 360, 5) if dip else [0]:
                nv = np.array([sd * math.cos(math.radians(az)), sd * math.sin(math.radians(az)), cd])
                s = P @ nv
                o = np.argsort(s)
                s, cs = s[o], np.concatenate([[0.0], np.cumsum(wts[o])])
                lo = np.searchsorted(s, s - thick, side="left")
                cnt, acc = np.arange(n) - lo + 1, None
                acc = cs[1:] - cs[lo]
                z_axis = ((s - thick / 2) / cd + H / 2) / H
                ok = (cnt >= min_count) & (s - s[0] >= thick) & (z_axis >= 0.1) & (z_axis <= 0.9)
                if score == "contrast":
                    c = np.where(ok, acc / cnt / p, -math.inf)
                else:
                    c = np.where(ok, (acc - cnt * p) / np.sqrt(cnt * p * (1 - p)), -math.inf)
                k = int(np.argmax(c))
                if c[k] > best[0]:
                    best = (c[k], dip, az, thick)
    return best


def main():
    rng = np.random.default_rng(1)
    runs = [(0.006, [0.015], "contrast"), (0.009, [0.015], "contrast"), (0.015, [0.015], "contrast"),
            (0.006, [0.009], "contrast"), (0.015, [0.009], "contrast")]
    runs += [(b, [0.006, 0.009, 0.012, 0.015], "significance") for b in (0.006, 0.009, 0.015)]
    for band, thicks, score in runs:
        found = []
        for true in (30, 45, 60):
            z = rng.uniform(-H / 2, H / 2, N)
            rr, th = R * np.sqrt(rng.uniform(0, 1, N)), rng.uniform(0, 2 * np.pi, N)
            P = np.c_[rr * np.cos(th), rr * np.sin(th), z]
            n = np.array([math.sin(math.radians(true)), 0, math.cos(math.radians(true))])
            w = rng.exponential(1, N) * np.where(np.abs(P @ n) < band / 2, 6.0, 1.0)
            rank = (w >= np.quantile(w, 0.8)).astype(float)
            b = detect(P, rank, thicks, score)
            found.append("%d -> %d (slab %.0f mm)" % (true, b[1], 1e3 * b[3]))
        print("band %2.0f mm, slabs %s mm, %s: %s" % (1e3 * band, "/".join("%.0f" % (1e3 * t) for t in thicks),
                                                     score, ", ".join(found)))


if __name__ == "__main__":
    main()
