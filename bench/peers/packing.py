#!/usr/bin/python3
"""The benchmark packing of bench/peers (Python 3 standard library only).

  packing.py lattice OUT.data [--n 15000] [--box 0.060] [--seed 2026]
      The loose starting state: N spheres, diameters uniform in [2.5, 3.75] mm, density 2650 kg/m^3,
      on a jittered face-centred cubic lattice (nearest-neighbour distance 3.85 mm > d_max, so no two
      spheres touch) filling the L x L box (x, y in [0, L]) upwards from the floor z = 0, clear of
      the side walls. Seeded: the same arguments give the same file on every machine.
  packing.py convert SETTLED.data OUT.data
      The shared benchmark input from LAMMPS's write_data after the settling run (in.prep): the
      spheres sorted by id, at rest (no Velocities section), the box's top 2 mm above the highest
      sphere. LAMMPS, LIGGGHTS and TriaxDEM (bench/peers/peer_run) all read OUT.data.

Both write LAMMPS data files for atom_style sphere / granular: "id type diameter density x y z" (SI).
"""
import argparse
import math
import random
import sys

D_MIN, D_MAX, DENSITY = 2.5e-3, 3.75e-3, 2650.0
NN = 3.85e-3      # FCC nearest-neighbour distance [m]
JITTER = 2.0e-5   # +- on every coordinate [m]


def write_data(path, title, rows, box, ztop):
    """rows: (diameter, density, x, y, z) in id order."""
    with open(path, "w") as f:
        f.write(title + "\n\n")
        f.write("%d atoms\n1 atom types\n\n" % len(rows))
        f.write("%.6f %.6f xlo xhi\n" % (-0.001, box + 0.001))
        f.write("%.6f %.6f ylo yhi\n" % (-0.001, box + 0.001))
        f.write("%.6f %.6f zlo zhi\n\n" % (-0.001, ztop))
        f.write("Atoms # sphere\n\n")
        for k, (d, rho, x, y, z) in enumerate(rows, start=1):
            f.write("%d 1 %.12e %.1f %.12e %.12e %.12e\n" % (k, d, rho, x, y, z))


def lattice(args):
    rng = random.Random(args.seed)
    h = NN / math.sqrt(2.0)           # simple-cubic spacing; FCC = the sites with i + j + k even
    lo = 0.5 * D_MAX + JITTER         # centres clear of the walls and the floor
    hi = args.box - lo
    m = int(math.floor((hi - lo) / h)) + 1
    sites = []
    k = 0
    while len(sites) < args.n:
        for j in range(m):
            for i in range(m):
                if (i + j + k) % 2 == 0:
                    sites.append((lo + i * h, lo + j * h, lo + k * h))
        k += 1
    sites = sites[:args.n]
    rows = []
    for (x, y, z) in sites:
        x, y, z = (c + rng.uniform(-JITTER, JITTER) for c in (x, y, z))
        rows.append((rng.uniform(D_MIN, D_MAX), DENSITY, x, y, z))
    top = max(z + 0.5 * d for d, _, _, _, z in rows)
    write_data(args.out, "TriaxDEM bench/peers loose FCC lattice, N=%d, L=%g, seed=%d" % (args.n, args.box, args.seed),
               rows, args.box, top + 0.01)
    solid = sum(math.pi / 6 * d ** 3 for d, *_ in rows)
    sys.stderr.write("packing.py: %d spheres on %d lattice layers, top z = %.4f m, solid volume %.4e m^3\n"
                     % (len(rows), k, top, solid))


def convert(args):
    lines = open(args.settled).read().splitlines()
    n = next(int(l.split()[0]) for l in lines if l.split()[1:2] == ["atoms"])
    start = next(i for i, l in enumerate(lines) if l.split("#")[0].strip() == "Atoms") + 1
    atoms = {}
    for l in lines[start:]:
        w = l.split()
        if not w:
            if atoms:
                break
            continue
        atoms[int(w[0])] = tuple(float(v) for v in w[2:7])
    if sorted(atoms) != list(range(1, n + 1)):
        sys.exit("packing.py: %s: expected atom ids 1..%d, found %d atoms" % (args.settled, n, len(atoms)))
    rows = [atoms[i] for i in range(1, n + 1)]
    box = args.box
    top = max(z + 0.5 * d for d, _, _, _, z in rows)
    write_data(args.out, "TriaxDEM bench/peers benchmark packing (settled frictionless in LAMMPS), N=%d" % n,
               rows, box, top + 0.002)
    solid = sum(math.pi / 6 * d ** 3 for d, *_ in rows)
    sys.stderr.write("packing.py: %d spheres, top z = %.5f m, solid fraction (box %g x %g x top) = %.4f\n"
                     % (n, top, box, box, solid / (box * box * top)))


def main():
    ap = argparse.ArgumentParser(description=__doc__, formatter_class=argparse.RawDescriptionHelpFormatter)
    sub = ap.add_subparsers(dest="cmd", required=True)
    a = sub.add_parser("lattice")
    a.add_argument("out")
    a.add_argument("--n", type=int, default=15000)
    a.add_argument("--box", type=float, default=0.060)
    a.add_argument("--seed", type=int, default=2026)
    a.set_defaults(fn=lattice)
    c = sub.add_parser("convert")
    c.add_argument("settled")
    c.add_argument("out")
    c.add_argument("--box", type=float, default=0.060)
    c.set_defaults(fn=convert)
    args = ap.parse_args()
    args.fn(args)


if __name__ == "__main__":
    main()
