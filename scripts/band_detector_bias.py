#!/usr/bin/env python3
"""The band detector on constructed bands (docs/membrane_fidelity.md, "The dip against the slab's
thickness"): 7,000 spheres at random in the reference cylinder (the detector's interior: radius 19 mm,
86 mm tall), weights exponential with mean 1, x6 inside a band through mid-height of the given
thickness and dip; rank weights (the top fifth), slabs through the axis, the 5 deg grid. Prints the
dip found for true dips 30 / 45 / 60 deg by one slab scored by contrast and by the thickness scan
scored by significance (scenarios/analysis.cpp detect_band's two scores, through
band_from_snapshot.py's copy of its sweep).

Usage: /usr/bin/python3 scripts/band_detector_bias.py   (needs numpy; ~1 min)
"""
import math
import os
import sys

import numpy as np

sys.path.insert(0, os.path.dirname(os.path.abspath(__file__)))
from band_from_snapshot import best_slab  # noqa: E402  (the detector's sweep)

R, H, N = 0.019, 0.086, 7000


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
            b = best_slab(P, rank, thicks, 0.5, H, True, score, refine=False)
            found.append("%d -> %d (slab %.0f mm)" % (true, b[2], 1e3 * b[4]))
        print("band %2.0f mm, slabs %s mm, %s: %s" % (1e3 * band, "/".join("%.0f" % (1e3 * t) for t in thicks),
                                                     score, ", ".join(found)))


if __name__ == "__main__":
    main()
