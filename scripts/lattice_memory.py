#!/usr/bin/env python3
"""How much of the generation lattice a sample remembers, from a snapshot (snapshots/snap_*.vtp).

Usage: python3 scripts/lattice_memory.py [--skip 0.015] SNAP.vtp [...]

Prints per snapshot, for the sample spheres (kind 0):
  * the structure factor S(k) = |sum_i exp(i k z_i)|^2 / N, its largest value over the pitches
    1.5-4.5 mm and that pitch, along z (the spheres more than --skip [m] from the ends) and along x
    (|x| < 20 mm): ~1 for a random packing, ~N for centres on lattice planes;
  * the contacts (centre distance <= R_i + R_j + 2 um) per sphere and the fabric tensor's diagonal
    <n_x^2>, <n_y^2>, <n_z^2> (1/3 each when isotropic);
  * the share of contact normals within 15 deg of a lattice axis (x, y or z) against the isotropic
    share of the same solid angle, 3 (1 - cos 15 deg) = 0.102.
numpy only (python3-matplotlib brings it); a full-size snapshot takes a few seconds.
"""
import argparse
import math

import numpy as np

from band_from_snapshot import load as load_snapshot  # this folder's snapshot reader


def load(path):
    kind, _, radius, pts = load_snapshot(path)
    keep = np.array(kind) == 0
    return np.array(pts).reshape(-1, 3)[keep], np.array(radius)[keep]


def structure_peak(u):
    best = (0.0, 0.0)
    for a in np.arange(1.5e-3, 4.5e-3, 0.01e-3):
        s = abs(np.exp(1j * 2 * math.pi / a * u).sum()) ** 2 / len(u)
        best = max(best, (s, a))
    return best


def contact_normals(p, r, tol=2e-6):
    out = []
    for i0 in range(0, len(p), 512):
        d = p[None, :, :] - p[i0:i0 + 512, None, :]
        dist = np.linalg.norm(d, axis=2)
        i, j = np.nonzero(dist <= r[i0:i0 + 512, None] + r[None, :] + tol)
        i = i + i0
        keep = j > i
        i, j = i[keep], j[keep]
        out.append(d[i - i0, j] / dist[i - i0, j][:, None])
    return np.concatenate(out)


def main():
    ap = argparse.ArgumentParser()
    ap.add_argument("--skip", type=float, default=0.015, help="leave out this far from each end [m]")
    ap.add_argument("snapshots", nargs="+")
    a = ap.parse_args()
    for path in a.snapshots:
        p, r = load(path)
        z = p[:, 2]
        zi = z[(z > z.min() + a.skip) & (z < z.max() - a.skip)]
        sz, az = structure_peak(zi)
        sx, ax = structure_peak(p[np.abs(p[:, 0]) < 0.02, 0])
        n = contact_normals(p, r)
        f = (n * n).mean(axis=0)
        near_axis = (np.abs(n) > math.cos(math.radians(15))).any(axis=1).mean()
        print("%s: %d spheres; S_z %.1f at %.2f mm, S_x %.1f at %.2f mm; %.2f contacts per sphere; "
              "fabric <nx2> <ny2> <nz2> = %.3f %.3f %.3f; normals within 15 deg of an axis %.3f (isotropic 0.102)"
              % (path, len(p), sz, az * 1e3, sx, ax * 1e3, 2 * len(n) / len(p), f[0], f[1], f[2], near_axis))


if __name__ == "__main__":
    main()
