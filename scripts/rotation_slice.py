#!/usr/bin/python3
"""Fig. 10-style maps of the rotation since the start of shear, for any snapshots side by side.

Usage: /usr/bin/python3 scripts/rotation_slice.py OUT.png SNAP.vtp [SNAP.vtp ...] [--half H] [--azimuth A]

For each snapshot (snapshots/snap_NNNNN.vtp of a run), the sample spheres whose centres lie within H
(default 4 mm) of the vertical plane through the axis at azimuth A degrees (default 0: the x-z plane)
are drawn at their radii, shaded by `rotation_shear` (dark = most; the top 2 % saturate, as in
paper.py's Fig. 10). Each panel is titled with the run's folder, the snapshot and its axial strain
(from the folder's triax.pvd). Where paper.py's
Fig. 10 shows one run at its maximum dilation rate, this compares runs or strains on one sheet
(docs/membrane_fidelity.md). Needs matplotlib (Debian's python3-matplotlib).
"""
import argparse
import math
import os
import re
import sys

import matplotlib

matplotlib.use("Agg")
import matplotlib.pyplot as plt  # noqa: E402
from matplotlib.collections import PatchCollection  # noqa: E402
from matplotlib.patches import Circle  # noqa: E402

sys.path.insert(0, os.path.dirname(os.path.abspath(__file__)))
from band_from_snapshot import load  # noqa: E402  (the snapshot reader: kind, rotation_shear, radius, points)


def strain_of(path):
    """The axial strain of a snapshot from its folder's triax.pvd (the DataSet's timestep), or None."""
    pvd = os.path.join(os.path.dirname(path), "triax.pvd")
    if not os.path.exists(pvd):
        return None
    m = re.search(r'timestep="([^"]*)"[^>]*file="%s"' % re.escape(os.path.basename(path)), open(pvd).read())
    return float(m.group(1)) if m else None


def main():
    ap = argparse.ArgumentParser(description=__doc__.split("\n\n")[0])
    ap.add_argument("out")
    ap.add_argument("snapshots", nargs="+")
    ap.add_argument("--half", type=float, default=4e-3, help="half thickness of the slab [m]")
    ap.add_argument("--azimuth", type=float, default=0.0, help="azimuth of the plane [deg]")
    a = ap.parse_args()
    ca, sa = math.cos(math.radians(a.azimuth)), math.sin(math.radians(a.azimuth))
    n = len(a.snapshots)
    fig, axes = plt.subplots(1, n, figsize=(3.2 * n, 5.6), squeeze=False)
    for ax, path in zip(axes[0], a.snapshots):
        kind, w, r, p = load(path)
        sample = [i for i in range(len(kind)) if kind[i] == 0]
        ws = sorted(w[i] for i in sample)
        vmax = ws[int(0.98 * (len(ws) - 1))] or 1.0
        cut = []
        for i in sample:
            x, y, z = p[3 * i], p[3 * i + 1], p[3 * i + 2]
            if abs(-sa * x + ca * y) < a.half:
                cut.append((ca * x + sa * y, z, r[i], w[i]))
        pc = PatchCollection([Circle((s * 1e3, z * 1e3), rr * 1e3) for s, z, rr, _ in cut], cmap="Greys",
                             edgecolor="0.7", linewidths=0.2)
        pc.set_array([v for *_, v in cut])
        pc.set_clim(0, vmax)
        ax.add_collection(pc)
        ss = [s * 1e3 for s, *_ in cut]
        zs = [z * 1e3 for _, z, *_ in cut]
        ax.set_xlim(min(ss) - 2, max(ss) + 2)
        ax.set_ylim(min(zs) - 2, max(zs) + 2)
        ax.set_aspect("equal")
        ax.set_xlabel("radial position in the plane [mm]")
        ax.set_ylabel("z [mm]")
        run = os.path.basename(os.path.dirname(os.path.dirname(os.path.abspath(path))))
        e = strain_of(path)
        ax.set_title("%s\n%s%s" % (run, os.path.basename(path), "" if e is None else ", ε_a = %.2f %%" % (100 * e)),
                     fontsize=8)
    fig.tight_layout()
    fig.savefig(a.out, dpi=90)


if __name__ == "__main__":
    main()
