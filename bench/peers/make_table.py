#!/usr/bin/python3
"""The table of bench/peers/run.sh (Python 3 standard library only).

usage: make_table.py OUT_DIR        (OUT_DIR = bench/peers/out: machine.txt, runs/)
       make_table.py --count FILE...  (the contact count alone, for any positions file)

Reads every case of OUT_DIR/runs/ (CODE_THREADS_rROUND.*), counts the contacts of every code from its
final positions with one function (contacts()), and writes OUT_DIR/table.md (also printed):
throughput per code and process/thread count (median over rounds, every round listed), the ratios
TriaxDEM / LAMMPS and TriaxDEM / LIGGGHTS from the same run, the physics-agreement check and the
machine. Positions files: "x y z r" per line ('#' comments), or a LAMMPS/LIGGGHTS dump whose ATOMS
columns are x y z radius.
"""
import glob
import json
import math
import os
import re
import statistics
import sys

BOX = 0.060           # the side walls at x, y = 0 and BOX, the floor at z = 0
Z_TOL = 0.02          # coordination: relative difference allowed between codes
KE_TOL_DECADES = 1.0  # kinetic energy: |log10(KE_a / KE_b)| allowed between codes
NAMES = {"triaxdem": "TriaxDEM", "lammps": "LAMMPS", "liggghts": "LIGGGHTS"}
UNIT = {"triaxdem": "TBB thread", "lammps": "MPI process", "liggghts": "MPI process"}


def unit(code, t):
    return "%d %s%s" % (t, UNIT[code], "" if t == 1 else ("es" if UNIT[code].endswith("s") else "s"))


# --- contacts ---------------------------------------------------------------------------------------
def read_positions(path):
    pts = []
    with open(path) as f:
        in_atoms = None   # None: plain "x y z r" text; False/True: a dump, before/inside ITEM: ATOMS
        for line in f:
            if line.startswith("ITEM:"):
                in_atoms = line.startswith("ITEM: ATOMS")
                continue
            if in_atoms is False or line.startswith("#"):
                continue
            w = line.split()
            if len(w) >= 4:
                pts.append(tuple(float(v) for v in w[:4]))
    return pts


def contacts(pts):
    """(sphere-sphere contacts with overlap > 0, sphere-wall contacts with overlap > 0)."""
    rmax = max(p[3] for p in pts)
    h = 2 * rmax
    cells = {}
    for k, (x, y, z, _) in enumerate(pts):
        cells.setdefault((int(math.floor(x / h)), int(math.floor(y / h)), int(math.floor(z / h))), []).append(k)
    # half stencil: the cell itself (pairs k < m) and 13 of its 26 neighbours
    half = [(a, b, c) for a in (-1, 0, 1) for b in (-1, 0, 1) for c in (-1, 0, 1) if (a, b, c) > (0, 0, 0)]
    npp = 0
    for (ci, cj, ck), mine in cells.items():
        for n, k in enumerate(mine):
            xk, yk, zk, rk = pts[k]
            for m in mine[n + 1:]:
                x, y, z, r = pts[m]
                s = rk + r
                if (x - xk) ** 2 + (y - yk) ** 2 + (z - zk) ** 2 < s * s:
                    npp += 1
        for a, b, c in half:
            other = cells.get((ci + a, cj + b, ck + c))
            if not other:
                continue
            for k in mine:
                xk, yk, zk, rk = pts[k]
                for m in other:
                    x, y, z, r = pts[m]
                    s = rk + r
                    if (x - xk) ** 2 + (y - yk) ** 2 + (z - zk) ** 2 < s * s:
                        npp += 1
    nw = sum((x < r) + (x > BOX - r) + (y < r) + (y > BOX - r) + (z < r) for x, y, z, r in pts)
    return npp, nw


# --- the cases ------------------------------------------------------------------------------------------
def read_text(path):
    try:
        with open(path) as f:
            return f.read()
    except OSError:
        return ""


def lammps_log(text):
    """Timed run of a LAMMPS/LIGGGHTS log: (loop seconds, procs, steps, atoms, thermo rows, rebuilds)."""
    loops = [m for m in re.finditer(r"Loop time of ([0-9.eE+-]+) on (\d+) procs for (\d+) steps with (\d+) atoms", text)
             if int(m.group(3)) > 0]   # LIGGGHTS ends with a `run 0` for its dump
    if not loops:
        return None
    last = loops[-1]
    rows = {}
    header = None
    for line in text.splitlines():
        w = line.split()
        if w and w[0] == "Step":
            header = w
            continue
        if header and len(w) == len(header):
            try:
                vals = [float(v) for v in w]
            except ValueError:
                header = None
                continue
            rows[int(vals[0])] = dict(zip(header, vals))
        elif header:
            header = None
    builds = re.findall(r"Neighbor list builds = (\d+)", text[last.end():])
    neighs = re.findall(r"Total # of neighbors = (\d+)", text[last.end():])
    return (float(last.group(1)), int(last.group(2)), int(last.group(3)), int(last.group(4)), rows,
            int(builds[0]) if builds else None, int(neighs[0]) if neighs else None)


def load_case(out, base):
    code, threads, rnd = re.match(r"(\w+?)_(\d+)_r(\d+)$", os.path.basename(base)).groups()
    c = dict(code=code, threads=int(threads), round=int(rnd), ok=False, load=read_text(base + ".load").split()[:1])
    c["load"] = float(c["load"][0]) if c["load"] else float("nan")
    t = read_text(base + ".time").split()
    c["process_s"] = float(t[-1]) if t else float("nan")
    if code == "triaxdem":
        js = [l for l in read_text(base + ".json").splitlines() if l.startswith("{")]
        if not js:
            return c
        d = json.loads(js[-1])
        c.update(n=d["n"], steps=d["steps"], warmup=d["warmup_steps"], timed_s=d["timed_seconds"],
                 psps=d["particle_steps_per_second"], rebuilds=d["rebuilds_timed"], ke_t=d["ke_trans"],
                 ke_r=d["ke_rot"], ke_warm=d["ke_trans_after_warmup"] + d["ke_rot_after_warmup"],
                 z_engine=d["z_pp"], zw_engine=d["z_incl_walls"], json=d, pos=base + ".pos",
                 neighbours=d.get("pair_list_entries"))
    else:
        parsed = lammps_log(read_text(base + ".log"))
        if not parsed:
            return c
        loop_s, procs, steps, n, rows, builds, neighs = parsed
        c["neighbours"] = neighs
        if procs != c["threads"] or not rows:
            return c
        end = max(k for k in rows if k <= max(rows))
        erot = next((k for k in rows[end] if k in ("c_erot", "erot")), None)  # LAMMPS / LIGGGHTS header
        warm_step = end - steps
        c.update(n=n, steps=steps, warmup=warm_step, timed_s=loop_s, psps=n * steps / loop_s, rebuilds=builds,
                 ke_t=rows[end].get("KinEng"), ke_r=rows[end].get(erot) if erot else None, pos=base + ".dump")
        if warm_step in rows:
            c["ke_warm"] = rows[warm_step].get("KinEng", 0) + (rows[warm_step].get(erot, 0) if erot else 0)
    if not os.path.exists(c["pos"]):
        return c
    pts = read_positions(c["pos"])
    if len(pts) != c["n"]:
        return c
    npp, nw = contacts(pts)
    c.update(npp=npp, nw=nw, z_pp=2 * npp / c["n"], z_w=(2 * npp + nw) / c["n"], ok=True)
    return c


# --- formatting -----------------------------------------------------------------------------------------
def e3(v, digits=3):
    return "—" if v is None or (isinstance(v, float) and math.isnan(v)) else "%.*g" % (digits, v)


def e4(v):
    return e3(v, 4)


def ke_total(c):
    if c.get("ke_t") is None:
        return None
    return c["ke_t"] + (c.get("ke_r") or 0)


def make(out):
    mach = {}
    for line in read_text(os.path.join(out, "machine.txt")).splitlines():
        if ": " in line:
            k, v = line.split(": ", 1)
            mach[k] = v
    bases = sorted({p.rsplit(".", 1)[0] for p in glob.glob(os.path.join(out, "runs", "*_*_r*.*"))})
    cases = [load_case(out, b) for b in bases]
    codes = [k for k in NAMES if any(c["code"] == k for c in cases)]
    threads = sorted({c["threads"] for c in cases})
    rounds = sorted({c["round"] for c in cases})
    by = {(c["code"], c["threads"], c["round"]): c for c in cases}

    def good(code, t):
        return [by[(code, t, r)] for r in rounds if (code, t, r) in by and by[(code, t, r)]["ok"]]

    def med(code, t):
        v = [c["psps"] for c in good(code, t)]
        return statistics.median(v) if v else None

    L = []
    p = L.append
    steps = sorted({c.get("steps") for c in cases if c["ok"]})
    warm = sorted({c.get("warmup") for c in cases if c["ok"]})
    p("Table from the run of %s (`%s`, git %s): N = %s spheres, %s untimed warm-up steps, %s timed steps, "
      "%d round(s), interleaved." % (mach.get("date_utc", "?"), mach.get("command", "?"), mach.get("git", "?"),
                                     ", ".join(str(c["n"]) for c in cases[:1] if c.get("n")) or "?",
                                     "/".join(map(str, warm)) or "?", "/".join(map(str, steps)) or "?", len(rounds)))
    p("")
    p("**Machine.** %s, %s CPUs, %s GiB; AVX2 %s, AVX-512F %s; kernel %s. TriaxDEM: `%s`. LAMMPS %s. %s%s"
      % (mach.get("cpu_model", "?"), mach.get("cpus", "?"), mach.get("memory_gib", "?"), mach.get("avx2", "?"),
         mach.get("avx512f", "?"), mach.get("kernel", "?"), mach.get("triaxdem", "?"), mach.get("lammps", "?"),
         ("LIGGGHTS %s. " % mach["liggghts"]) if "liggghts" in mach else "", mach.get("mpi", "")))
    if "triax_version" in mach:
        p("`triax --version`: `%s`." % mach["triax_version"])
    p("Load average (1/5/15 min) at the start %s, at the end %s; packing md5 %s."
      % (mach.get("loadavg_start", "?"), mach.get("loadavg_end", "?"), mach.get("packing_md5", "?")))
    p("")

    # throughput
    p("| code | procs/threads | particle-steps/s (median) | every round (1, 2, ...) | timed s (median) "
      "| steps/s (median) | neighbour rebuilds (timed) | 1-min load average before the case, every round |")
    p("|---|---|---|---|---|---|---|---|")
    for code in codes:
        for t in threads:
            g = good(code, t)
            allr = [by.get((code, t, r)) for r in rounds]
            if not g:
                p("| %s | %s | FAILED (see runs/%s_%d_r*.log) | | | | | |" % (NAMES[code], unit(code, t), code, t))
                continue
            each = ", ".join(e3(c["psps"]) if c and c["ok"] else "failed" for c in allr)
            p("| %s | %s | **%s** | %s | %.2f | %.1f | %s | %s |"
              % (NAMES[code], unit(code, t), e3(med(code, t)), each, statistics.median(c["timed_s"] for c in g),
                 statistics.median(c["steps"] / c["timed_s"] for c in g),
                 ", ".join(str(c["rebuilds"]) for c in g),
                 ", ".join("%.2f" % c["load"] for c in allr if c)))
    p("")

    # ratios
    peers = [k for k in codes if k != "triaxdem"]
    if "triaxdem" in codes and peers:
        p("| procs/threads | " + " | ".join("TriaxDEM / %s (medians)" % NAMES[k] for k in peers) + " | "
          + " | ".join("per round, TriaxDEM / %s" % NAMES[k] for k in peers) + " |")
        p("|---|" + "---|" * (2 * len(peers)))
        for t in threads:
            row = ["%d" % t]
            for k in peers:
                a, b = med("triaxdem", t), med(k, t)
                row.append("**%.2f**" % (a / b) if a and b else "—")
            for k in peers:
                per = []
                for r in rounds:
                    a, b = by.get(("triaxdem", t, r)), by.get((k, t, r))
                    per.append("%.2f" % (a["psps"] / b["psps"]) if a and b and a["ok"] and b["ok"] else "—")
                row.append(", ".join(per))
            p("| " + " | ".join(row) + " |")
        p("")
        if len(threads) > 1:
            t0, t1 = threads[0], threads[-1]
            parts = []
            for code in codes:
                a, b = med(code, t0), med(code, t1)
                if a and b:
                    parts.append("%s x%.2f" % (NAMES[code], b / a))
            p("Scaling from %d to %d: %s." % (t0, t1, ", ".join(parts)))
            p("")

    # agreement
    p("**Physics agreement** (every case starts from the same packing and runs the same warm-up + timed steps; "
      "contacts counted from each code's final positions by `make_table.py`, overlap > 0; Z pp = 2 sphere-sphere "
      "contacts / N, Z incl. walls adds sphere-wall contacts; KE = translational + rotational at the end).")
    p("")
    p("| code | procs/threads | round | Z pp | Z incl. walls | KE trans [J] | KE rot [J] | KE total [J] "
      "| KE after warm-up [J] |")
    p("|---|---|---|---|---|---|---|---|---|")
    for code in codes:
        for t in threads:
            for r in rounds:
                c = by.get((code, t, r))
                if not c or not c["ok"]:
                    continue
                p("| %s | %d | %d | %.4f | %.4f | %s | %s | %s | %s |"
                  % (NAMES[code], t, r, c["z_pp"], c["z_w"], e4(c.get("ke_t")), e4(c.get("ke_r")), e4(ke_total(c)),
                     e4(c.get("ke_warm"))))
    p("")
    checks = []
    ref = "lammps" if "lammps" in codes else None
    if ref:
        worst_z, worst_ke, n_pairs = 0.0, 0.0, 0
        for k in [c for c in codes if c != ref]:
            for t in threads:
                for r in rounds:
                    a, b = by.get((k, t, r)), by.get((ref, t, r))
                    if not (a and b and a["ok"] and b["ok"]):
                        continue
                    n_pairs += 1
                    dz = max(abs(a["z_pp"] - b["z_pp"]) / b["z_pp"], abs(a["z_w"] - b["z_w"]) / b["z_w"])
                    worst_z = max(worst_z, dz)
                    ka, kb = ke_total(a), ke_total(b)
                    if ka and kb and ka > 0 and kb > 0:
                        worst_ke = max(worst_ke, abs(math.log10(ka / kb)))
                    else:
                        worst_ke = float("inf")
        if n_pairs:
            checks.append("Coordination: largest relative difference from LAMMPS at the same process/thread count "
                          "and round, Z pp or Z incl. walls, %.2f %% (tolerance %.0f %%): **%s**."
                          % (100 * worst_z, 100 * Z_TOL, "PASS" if worst_z <= Z_TOL else "FAIL"))
            checks.append("Kinetic energy: largest |log10(KE / KE_LAMMPS)| %.2f decades (tolerance %.0f decade, a "
                          "factor %g: the residual rattling of a settled packing is below 1e-6 of M g d and chaotic, "
                          "so only its magnitude is comparable): **%s**."
                          % (worst_ke, KE_TOL_DECADES, 10 ** KE_TOL_DECADES,
                             "PASS" if worst_ke <= KE_TOL_DECADES else "FAIL"))
        # the peers' own spread: the same code at another process count, a different summation order
        own = []
        for k in codes:
            if k == "triaxdem" or len(threads) < 2:
                continue
            for r in rounds:
                a, b = by.get((k, threads[0], r)), by.get((k, threads[-1], r))
                if a and b and a["ok"] and b["ok"] and ke_total(a) and ke_total(b):
                    own.append("%s %d vs %d procs, round %d: KE ratio %.4g, Z pp %.4f vs %.4f"
                               % (NAMES[k], threads[0], threads[-1], r, ke_total(b) / ke_total(a), a["z_pp"], b["z_pp"]))
        if own:
            checks.append("The peers' own spread (only the summation order differs): " + "; ".join(own) + ".")
    # TriaxDEM's thread invariance: final positions byte-identical at every thread count
    tx = [by[k] for k in sorted(by) if k[0] == "triaxdem" and by[k]["ok"]]
    if len(tx) > 1:
        same = len({read_text(c["pos"]) for c in tx}) == 1
        checks.append("TriaxDEM's final positions at %s threads, every round: **%s**."
                      % ("/".join(map(str, threads)), "byte-identical" if same else "DIFFERENT (a determinism bug)"))
    if tx:
        c = tx[0]
        checks.append("TriaxDEM's own count at its last force evaluation (pair list, overlap > 0): Z pp %.4f, Z incl. "
                      "walls %.4f (script: %.4f, %.4f)." % (c["z_engine"], c["zw_engine"], c["z_pp"], c["z_w"]))
        lm = [by[k] for k in sorted(by) if k[0] == "lammps" and by[k]["ok"] and by[k].get("neighbours")]
        if c.get("neighbours") and lm:
            checks.append("Neighbour lists at the end (skin 0.3 mm in both): TriaxDEM %d sphere-sphere entries, "
                          "LAMMPS %s (%s; with newton off, 2 processes list the pairs across their cut on both "
                          "sides)." % (c["neighbours"], ", ".join(str(x["neighbours"]) for x in lm),
                                               ", ".join(unit("lammps", x["threads"]) for x in lm)))
        j = c["json"]
        if j.get("lammps_beta_pp_mean") is not None and j.get("lammps_beta_wall_mean") is not None:
                checks.append("Dashpots: TriaxDEM uses one fraction of critical damping, beta_n = %.2f, on every contact; "
                          "LAMMPS's gamma_n m_eff is, on the touching contacts after the warm-up, %.2f on average "
                          "(%.2f-%.2f) for sphere-sphere and %.2f (%.2f-%.2f) for sphere-wall contacts."
                          % (j["beta_n"], j["lammps_beta_pp_mean"], j["lammps_beta_pp_min"], j["lammps_beta_pp_max"],
                             j["lammps_beta_wall_mean"], j["lammps_beta_wall_min"], j["lammps_beta_wall_max"]))
    for s in checks:
        p("- " + s)
    failed = [c for c in cases if not c["ok"]]
    if failed:
        p("- Failed or unreadable cases: " + ", ".join("%s_%d_r%d" % (c["code"], c["threads"], c["round"]) for c in failed)
          + " (see runs/*.log).")
    text = "\n".join(L) + "\n"
    with open(os.path.join(out, "table.md"), "w") as f:
        f.write(text)
    sys.stdout.write(text)


def main():
    if len(sys.argv) >= 2 and sys.argv[1] == "--count":
        for fn in sys.argv[2:]:
            pts = read_positions(fn)
            npp, nw = contacts(pts)
            print("%s: N=%d sphere-sphere=%d sphere-wall=%d Z_pp=%.4f Z_incl_walls=%.4f"
                  % (fn, len(pts), npp, nw, 2 * npp / len(pts), (2 * npp + nw) / len(pts)))
        return
    if len(sys.argv) != 2:
        sys.exit(__doc__)
    make(sys.argv[1])


if __name__ == "__main__":
    main()
