#!/usr/bin/env python3
"""The failure zone in a snapshot: where the spheres that rotated most since the start of shear lie,
and the band detector of summary.json (scenarios/analysis.cpp detect_band: the same sweep of slabs
over dips 0-85 deg and azimuths every 5 deg, whole windows only, the layers within 1.5 d_max of the
platens and the membrane left out) run on that snapshot, so the band can be followed through a run
(summary.json has it at the end only).

summary.json's settings are the defaults: rank weights (`--top 0.2`), slabs through the axis, scored by
significance (the slab's excess of top-fifth spheres over its expectation in standard errors, the
matched filter) over slabs 2-8 mean diameters thick, the 5 deg grid refined to 1 deg in dip and 2 deg
in direction around its best. `--score contrast --thickness 5 --no-refine` is summary.json's detector
until 2026-12-18 (one 5 d slab scored by its mean weight against the mean; it leans flatter than a
thinner band), with `--top 0 --any-height` the one before it.

Usage: /usr/bin/python3 scripts/band_from_snapshot.py [--d-min 0.002 --d-max 0.004 --diameter 0.05]
       [--top 0.2] [--score significance|contrast] [--thickness 2,3,4,5,6,7,8] [--any-height] SNAP.vtp [...]
(the sizes: the scenario's sample.d_min, d_max, diameter [m]; the defaults are the reference's).
Prints per snapshot: the 10 % most-rotated sample spheres counted by tenth of the height (bottom to
top), and the best slab's significance, contrast, dip, dip direction, thickness, height where it
crosses the axis (fraction of the platen gap, estimated from the spheres' extent), its share of the
weights and of the spheres. Needs numpy; a full-size snapshot takes a few seconds.
"""
import argparse
import math
import re

import numpy as np


def load(path):
    text = open(path).read()

    def arr(name):
        m = re.search(r'Name="%s"[^>]*>(.*?)</DataArray>' % name, text, re.S)
        if not m:
            raise SystemExit("%s: no point array '%s' (a snapshot written before rotation_shear?)" % (path, name))
        return [float(x) for x in m.group(1).split()]

    pts = re.search(r"<Points>.*?>(.*?)</DataArray>", text, re.S).group(1).split()
    return arr("kind"), arr("rotation_shear"), arr("radius"), [float(x) for x in pts]


def best_slab(q, wts, widths, zc_rel, h, through_axis=True, score="significance", refine=True):
    """detect_band's sweep on points q (centred on the sample's mid-height, n x 3) with weights wts:
    slabs of the given widths [m], through the axis (0.1-0.9 H) if asked, scored by significance or
    contrast, the 5 deg grid refined if asked. zc_rel: the mid-height's place in the platen gap, h the
    gap [m]. Returns (significance, contrast, dip, direction, width, height at the axis / H, weight
    share, sphere share) or None."""
    n = len(q)
    w_sum, w_mean, w_var = wts.sum(), wts.mean(), wts.var()
    min_count = max(10, n // 20)
    best, best_score = None, -math.inf

    def try_direction(dip, az):
        nonlocal best, best_score
        sd, cd = math.sin(math.radians(dip)), math.cos(math.radians(dip))
        nv = np.array([sd * math.cos(math.radians(az)), sd * math.sin(math.radians(az)), cd])
        proj = q @ nv
        o = np.argsort(proj, kind="stable")
        sp, cs = proj[o], np.concatenate([[0.0], np.cumsum(wts[o])])
        for t in widths:
            lo = np.searchsorted(sp, sp - t, side="left")
            cnt = np.arange(n) - lo + 1
            acc = cs[1:] - cs[lo]
            z_axis = zc_rel + (sp - 0.5 * t) / cd / h
            ok = (cnt >= min_count) & (sp - sp[0] >= t)
            if through_axis:
                ok &= (z_axis >= 0.1) & (z_axis <= 0.9)
            if not ok.any():
                continue
            if score == "significance":
                sc = np.where(ok, (acc - cnt * w_mean) / np.sqrt(cnt * w_var), -math.inf)
            else:
                sc = np.where(ok, acc / cnt / w_mean, -math.inf)
            k = int(np.argmax(sc))
            if sc[k] > best_score:
                best_score = sc[k]
                sig = (acc[k] - cnt[k] * w_mean) / math.sqrt(cnt[k] * w_var) if w_var > 0 else 0.0
                best = (sig, acc[k] / cnt[k] / w_mean, dip, az, t, z_axis[k], acc[k] / w_sum, cnt[k] / n)

    for dip in range(0, 90, 5):
        for az in range(0, 360, 5) if dip else [0]:
            try_direction(dip, az)
    if best is not None and refine:  # 1 deg in dip, 2 deg in direction around the 5 deg grid's best
        dip0, az0 = best[2], best[3]
        for dip in range(max(1, dip0 - 4), min(85, dip0 + 4) + 1):
            for daz in range(-8, 9, 2):
                try_direction(dip, (az0 + daz + 360) % 360)
    return best


def analyse(path, d_min, d_max, diameter, through_axis=True, top_share=0.2, thicknesses=(2, 3, 4, 5, 6, 7, 8),
            score="significance", refine=True):
    kind, w, r, p = (np.array(x) for x in load(path))
    p = p.reshape(-1, 3)
    s = kind == 0
    zb, zt = (p[s, 2] - r[s]).min(), (p[s, 2] + r[s]).max()
    h, zc = zt - zb, 0.5 * (zb + zt)
    idx = np.flatnonzero(s)
    top = idx[np.argsort(-w[idx], kind="stable")[: len(idx) // 10]]
    tenths = np.bincount(np.minimum(9, ((p[top, 2] - zb) / h * 10).astype(int)), minlength=10)
    ex, r_max, d_mean = 1.5 * d_max, 0.5 * diameter - 1.5 * d_max, 0.5 * (d_min + d_max)
    inner = s & (p[:, 2] >= zb + ex) & (p[:, 2] <= zt - ex) & (p[:, 0] ** 2 + p[:, 1] ** 2 <= r_max**2)
    q, wts = p[inner] - [0, 0, zc], w[inner]
    n = len(q)
    if top_share > 0:  # rank weights: 1 for the top_share most-rotated interior spheres, else 0
        cut = np.sort(wts)[::-1][max(0, int(top_share * n) - 1)]
        wts = (wts >= cut).astype(float)
    best = best_slab(q, wts, [t * d_mean for t in thicknesses], (zc - zb) / h, h, through_axis, score, refine)
    return tenths, best


def main():
    ap = argparse.ArgumentParser(description=__doc__, formatter_class=argparse.RawDescriptionHelpFormatter)
    ap.add_argument("snapshots", nargs="+")
    ap.add_argument("--d-min", type=float, default=0.002)
    ap.add_argument("--d-max", type=float, default=0.004)
    ap.add_argument("--diameter", type=float, default=0.05)
    ap.add_argument("--any-height", action="store_true",
                    help="also slabs whose mid-plane crosses the axis outside 0.1-0.9 of the height")
    ap.add_argument("--top", type=float, default=0.2,
                    help="weigh the spheres by rank: 1 for this share of the most-rotated interior spheres, 0 "
                         "for the rest (0 = by the rotation itself)")
    ap.add_argument("--score", choices=["significance", "contrast"], default="significance")
    ap.add_argument("--thickness", default="2,3,4,5,6,7,8",
                    help="slab thicknesses tried, in mean diameters, comma-separated")
    ap.add_argument("--no-refine", action="store_true", help="the 5 deg grid only")
    a = ap.parse_args()
    for path in a.snapshots:
        tenths, best = analyse(path, a.d_min, a.d_max, a.diameter, not a.any_height, a.top, [float(x) for x in a.thickness.split(',')], a.score,
                             not a.no_refine)
        if best is None:
            print("%s: no slab" % path)
            continue
        sig, c, dip, az, t, z, share, frac = best
        print("%s: 10%% most rotated by tenth (bottom->top) %s; best slab significance %.1f, contrast %.2f, "
              "dip %d deg, direction %d deg, thickness %.1f mm, at the axis %.2f H, weight share %.2f, "
              "sphere share %.2f" % (path, " ".join(str(x) for x in tenths), sig, c, dip, az, 1e3 * t, z, share, frac))


if __name__ == "__main__":
    main()
