#!/usr/bin/python3
"""Reproduce de Bono, McDowell & Wanatowski (2012) with TriaxDEM: runs, figures, numbers (issue 6).

Usage (from anywhere; paths are resolved before triax starts):
  /usr/bin/python3 scenarios/paper/paper.py [--fast] [--ci] [--only fig6,fig7,...] [--jobs N]
                                           [--threads T] [--triax PATH] [--figures-only]
                                           [--set KEY=VALUE]... OUTROOT

  --fast          the documented fast preset (`triax run --preset fast`, README "Fast preset")
  --ci            CI size: 20 x 40 mm sample of 1.5-3 mm spheres (~1100), 2 % axial strain, short
                  ramps and holds, density scaling 100 (CI_OVERRIDES below). Minutes, not hours.
  --only LIST     comma-separated scenario names or groups: fig6, fig7, fig10 (= fig7_p1, fig7_p12),
                  fig4 (= fig4a_soft, fig4b_slide, fig4b_large), fig4a, fig4b (= fig4b_slide),
                  hard; or full names (fig7_p4, fig4b_large).
                  Default: every scenario.
  --jobs N        runs at the same time (default 1). Each run gets --threads (default: all cores
                  divided by N).
  --figures-only  do not run anything: remake figures/ and results.json from existing run folders.
  --set KEY=VALUE passed to every run (`triax run --set`, repeatable; applied after the size presets).

One run per scenario into OUTROOT/<name> (the folder is emptied first), its log in
OUTROOT/logs/<name>.log; every run's sample.file is redirected into OUTROOT (OUTROOT/sample_ref.bin,
OUTROOT/sample_64mpa.bin) so that one OUTROOT is self-contained and the runs of a sweep share one
numerical sample, as in the paper. A run that needs a sample another run is still generating waits
for it. Then the figures go to OUTROOT/figures/ and every number to OUTROOT/results.json.

Exit code: 0 when every run ended as expected (exit 0; fig4a_soft and fig4b_slide: exit 3, the
monitor firing; fig4b_large and hard_64mpa: 0 or 3, both are results); 1 otherwise (a run exited 2, 130, crashed, or
a figure could not be made); 2 bad command line.

Only the standard library and matplotlib (Debian's python3-matplotlib) are used.
"""
import argparse
import json
import math
import os
import platform
import re
import shutil
import subprocess
import sys
import time

HERE = os.path.dirname(os.path.abspath(__file__))
REPO = os.path.dirname(os.path.dirname(HERE))
sys.path.insert(0, os.path.join(REPO, "scenarios"))
import plot_history  # noqa: E402  (History: the history.csv reader of the project)

try:
    import tomllib
except ImportError:  # Python < 3.11: only sample.file is needed, a regex does
    tomllib = None

# name, scenario file, expected exit codes, figure group
SCENARIOS = [
    ("fig6_relief", "fig6_relief.toml", (0,)),
    ("fig6_relief_stiff", "fig6_relief_stiff.toml", (0,)),
    ("fig6_norelief", "fig6_norelief.toml", (0,)),
    ("fig6_noexpand", "fig6_noexpand.toml", (0,)),
    ("fig7_p1", "fig7_p1.toml", (0,)),
    ("fig7_p4", "fig7_p4.toml", (0,)),
    ("fig7_p8", "fig7_p8.toml", (0,)),
    ("fig7_p12", "fig7_p12.toml", (0,)),
    ("fig4a_soft", "fig4a_soft.toml", (3,)),
    ("fig4b_slide", "fig4b_slide.toml", (3,)),
    ("fig4b_large", "fig4b_large.toml", (0, 3)),
    ("hard_64mpa", "hard_64mpa.toml", (0, 3)),
]
GROUPS = {
    "fig6": ["fig6_relief", "fig6_relief_stiff", "fig6_norelief", "fig6_noexpand"],
    "fig7": ["fig7_p1", "fig7_p4", "fig7_p8", "fig7_p12"],
    "fig10": ["fig7_p1", "fig7_p12"],
    "fig4": ["fig4a_soft", "fig4b_slide", "fig4b_large"],
    "fig4a": ["fig4a_soft"],
    "fig4b": ["fig4b_slide"],
    "hard": ["hard_64mpa"],
}

# CI size (the sizes of tests/regression/test_triax_e2e.cpp): ~1100 sample spheres and ~3900
# membrane balls, 2 % axial strain. Snapshots every 0.25 % so that Fig. 10 has a snapshot near the
# maximum dilation rate.
CI_OVERRIDES = [
    "sample.diameter=0.02", "sample.height=0.04", "sample.d_min=0.0015", "sample.d_max=0.003",
    "sample.n_particles=0", "sample.max_consolidation_steps=200000",
    "loading.target_axial_strain=0.02", "loading.confine_ramp_steps=2000", "loading.max_hold_steps=3000",
    "loading.ramp_steps=1000", "numerics.density_scaling=100", "output.history_every=200",
    "output.snapshot_every_strain=0.0025",
]
# Per-scenario additions (after CI_OVERRIDES and the preset). hard_64mpa: its timestep is ~3 x smaller (kn 1e8), so its step-counted
# confinement ramp and hold cap are 3 x those of the other runs in every mode (the fast preset would
# otherwise overwrite the file's 150000 / 600000 with the reference-stiffness values). "fast": 3 x the
# preset's loading.confine_ramp_steps = 5000 and loading.max_hold_steps = 20000 (scenarios/triax.cpp
# fast_preset(), density scaling x100); update them with the preset.
# Exit codes allowed at CI size where the full-size run's is not robust there: fig4b_slide's balls come
# apart by 5 % strain in 7 of 8 runs of the measured spread (seeds 1-6, 2 round-off perturbations of dt;
# tests/regression/spread.py), not in the eighth.
CI_EXPECT = {"fig4b_slide": (0, 3)}
EXTRA = {
    # fig4b_slide at CI size: the balls come apart at 2.8 % strain (full size: 2.8 % too), past the
    # CI runs' 2 %, so it shears on to 5 % (stopped there by the penetration monitor at 2.8 %, 22 s).
    "ci": {"hard_64mpa": ["loading.confine_ramp_steps=6000", "loading.max_hold_steps=9000"],
           "fig4b_slide": ["loading.target_axial_strain=0.05"]},
    "fast": {"hard_64mpa": ["loading.confine_ramp_steps=15000", "loading.max_hold_steps=60000"]},
    "reference": {},
}
SLOPE_FROM = 0.25  # slopes of σ3 and q are fitted over ε_a in [SLOPE_FROM x ε_final, ε_final]


def log(msg):
    print("paper.py: " + msg, flush=True)


# ------------------------------------------------------------------------------------------------
# scenario selection and runs
# ------------------------------------------------------------------------------------------------

def select(only):
    names = [s[0] for s in SCENARIOS]
    if not only:
        return names
    chosen = []
    for tok in [t.strip() for t in only.split(",") if t.strip()]:
        if tok in GROUPS:
            add = GROUPS[tok]
        elif tok in names:
            add = [tok]
        else:
            raise SystemExit("paper.py: --only: unknown scenario or group '%s' (allowed: %s)"
                             % (tok, ", ".join(sorted(GROUPS) + names)))
        chosen += [n for n in add if n not in chosen]
    return [n for n in names if n in chosen]  # the registry's order: samples are made first by fig6/fig7


def sample_file_of(toml_path):
    with open(toml_path, "rb") as f:
        raw = f.read()
    if tomllib is not None:
        return tomllib.loads(raw.decode()).get("sample", {}).get("file", "")
    m = re.search(r'^\s*file\s*=\s*"([^"]*)"', raw.decode(), re.M)
    return m.group(1) if m else ""


class Run:
    def __init__(self, name, toml, expect, outroot, mode, args):
        self.name, self.toml, self.expect = name, toml, expect
        if args.ci:
            self.expect = CI_EXPECT.get(name, expect)
        self.out = os.path.join(outroot, name)
        self.log_path = os.path.join(outroot, "logs", name + ".log")
        sf = sample_file_of(toml)
        self.sample = os.path.join(outroot, os.path.basename(sf)) if sf else ""
        sets = list(CI_OVERRIDES) if args.ci else []
        sets += EXTRA["ci" if args.ci else ("fast" if args.fast else "reference")].get(name, [])
        if self.sample:
            sets.append("sample.file=" + self.sample)
        sets += args.set  # the user's, last: they override the scenario file and the size presets
        self.cmd = [args.triax, "run", toml, "--out", self.out, "--threads", str(args.threads)]
        if args.fast:
            self.cmd += ["--preset", "fast"]
        for s in sets:
            self.cmd += ["--set", s]
        if args.ci:
            self.cmd.append("--no-plots")  # per-run plots cost ~2 s each; figures/ has what CI checks
        self.proc = None
        self.t0 = None
        self.rc = None
        self.wall = None

    def start(self):
        if os.path.isdir(self.out):
            shutil.rmtree(self.out)  # stale snapshots of an earlier, longer run would be picked up
        os.makedirs(os.path.dirname(self.log_path), exist_ok=True)
        if self.sample:
            os.makedirs(os.path.dirname(self.sample), exist_ok=True)  # triax does not create it
        self.logf = open(self.log_path, "w")
        self.logf.write("$ " + " ".join(self.cmd) + "\n")
        self.logf.flush()
        self.t0 = time.monotonic()
        self.proc = subprocess.Popen(self.cmd, stdout=self.logf, stderr=subprocess.STDOUT,
                                     stdin=subprocess.DEVNULL, cwd=REPO)

    def poll(self):
        if self.proc is None or self.rc is not None:
            return self.rc
        rc = self.proc.poll()
        if rc is not None:
            self.rc = rc
            self.wall = time.monotonic() - self.t0
            self.logf.close()
        return self.rc


def run_all(runs, jobs):
    """At most `jobs` runs at a time; a run whose sample file is being generated by a running (or
    earlier) run waits until that run has finished (two runs writing one sample file would race on
    its temporary file)."""
    pending = list(runs)
    running = []
    producers = {}  # sample path -> run that generates it
    for r in runs:
        if r.sample and not os.path.exists(r.sample) and r.sample not in producers:
            producers[r.sample] = r
    while pending or running:
        for r in list(running):
            if r.poll() is not None:
                running.remove(r)
                log("%-14s exit %d after %.1f s (log %s)" % (r.name, r.rc, r.wall, r.log_path))
        for r in list(pending):
            if len(running) >= jobs:
                break
            prod = producers.get(r.sample)
            if prod is not None and prod is not r and prod.rc is None:
                continue  # its sample is not made yet
            pending.remove(r)
            log("%-14s start: %s" % (r.name, " ".join(r.cmd)))
            r.start()
            running.append(r)
        time.sleep(0.2)


# ------------------------------------------------------------------------------------------------
# reading the outputs
# ------------------------------------------------------------------------------------------------

def read_json(path):
    try:
        with open(path) as f:
            return json.load(f)
    except (OSError, ValueError):
        return None


def shear_series(outdir):
    """(ea, ev, q, s3m, s3a, broken) lists of the shear rows of history.csv, or None."""
    p = os.path.join(outdir, "history.csv")
    if not os.path.isfile(p):
        return None
    h = plot_history.History(p)
    rows = h.shear_rows()
    out = {}
    for key, col in (("ea", "axial_strain"), ("ev", "volumetric_strain"), ("q", "deviatoric_stress"),
                     ("s3m", "sigma3_measured"), ("s3a", "sigma3_applied"), ("broken", "n_bonds_broken"),
                     ("s3c", "sigma3_membrane_contact")):
        out[key] = h.col(col, rows) or []
    out["all"] = h
    return out


def linfit_slope(x, y):
    n = len(x)
    if n < 3:
        return None
    mx, my = sum(x) / n, sum(y) / n
    sxx = sum((a - mx) ** 2 for a in x)
    if sxx <= 0:
        return None
    return sum((a - mx) * (b - my) for a, b in zip(x, y)) / sxx


def read_pvd(outdir):
    p = os.path.join(outdir, "snapshots", "triax.pvd")
    if not os.path.isfile(p):
        return []
    text = open(p).read()
    out = []
    for m in re.finditer(r'<DataSet\s+timestep="([^"]+)"[^>]*file="([^"]+)"', text):
        out.append((float(m.group(1)), os.path.join(outdir, "snapshots", m.group(2))))
    return out


class Snapshot:
    """One ASCII .vtp of scenarios/output.cpp: Points and the PointData arrays, keyed by name."""

    def __init__(self, path):
        text = open(path).read()
        self.path = path
        self.arrays = {}
        for m in re.finditer(r'<DataArray[^>]*Name="([^"]+)"[^>]*>(.*?)</DataArray>', text, re.S):
            self.arrays[m.group(1)] = m.group(2).split()
        pts = [float(v) for v in self.arrays["Points"]]
        self.x, self.y, self.z = pts[0::3], pts[1::3], pts[2::3]
        self.n = len(self.x)
        self.radius = [float(v) for v in self.arrays["radius"]]
        self.kind = [int(v) for v in self.arrays["kind"]]
        self.id = [int(v) for v in self.arrays["id"]]
        rot = [float(v) for v in self.arrays["rotation"]]
        self.rot = list(zip(rot[0::3], rot[1::3], rot[2::3]))
        self.bonds = [int(v) for v in self.arrays.get("bonds_intact", ["0"] * self.n)]
        self.index = {pid: i for i, pid in enumerate(self.id)}

    def of_kind(self, k):
        return [i for i in range(self.n) if self.kind[i] == k]


def rotation_since(snap, ref):
    """|accumulated rotation now − at the reference snapshot| per particle (shear-stage rotation: the
    accumulated rotation also holds the generation's, tens of radians)."""
    out = []
    for i in range(snap.n):
        j = ref.index.get(snap.id[i]) if ref is not None else None
        a = snap.rot[i]
        b = ref.rot[j] if j is not None else (0.0, 0.0, 0.0)
        out.append(math.sqrt(sum((a[k] - b[k]) ** 2 for k in range(3))))
    return out


def bonds_lost_since(snap, ref):
    out = []
    for i in range(snap.n):
        j = ref.index.get(snap.id[i]) if ref is not None else None
        out.append(max(0, (ref.bonds[j] if j is not None else snap.bonds[i]) - snap.bonds[i]))
    return out


def localisation_index(values, top=0.10):
    """Share of the total carried by the largest `top` fraction of values (0.1 for a uniform field)."""
    v = sorted(values, reverse=True)
    tot = sum(v)
    if not v or tot <= 0:
        return None
    k = max(1, int(round(top * len(v))))
    return sum(v[:k]) / tot


def sample_extent(snap):
    s = snap.of_kind(0)
    if not s:
        return None
    zb = min(snap.z[i] - snap.radius[i] for i in s)
    zt = max(snap.z[i] + snap.radius[i] for i in s)
    return zb, zt


def membrane_rows(snap, ref=None):
    """The membrane's rows as lists of particle indices. The ring array is row-major by id (one
    contiguous block): the number of columns is the run of leading balls (by id) at the first ball's
    height in the reference snapshot (the start of shear: rows still straight)."""
    base = ref if ref is not None else snap
    mem_ids = sorted(base.id[i] for i in base.of_kind(1))
    if not mem_ids:
        return []
    z0 = base.z[base.index[mem_ids[0]]]
    rm = base.radius[base.index[mem_ids[0]]]
    cols = 0
    for pid in mem_ids:
        if abs(base.z[base.index[pid]] - z0) < 0.25 * rm:
            cols += 1
        else:
            break
    if cols < 3 or len(mem_ids) % cols:
        return []
    rows = []
    for r0 in range(0, len(mem_ids), cols):
        idx = [snap.index.get(pid) for pid in mem_ids[r0:r0 + cols]]
        if any(i is None for i in idx):
            return []
        rows.append(idx)
    return rows


def row_geometry(snap, row):
    n = len(row)
    cx = sum(snap.x[i] for i in row) / n
    cy = sum(snap.y[i] for i in row) / n
    z = sum(snap.z[i] for i in row) / n
    r = sum(math.hypot(snap.x[i] - cx, snap.y[i] - cy) for i in row) / n
    gaps = []
    for a, b in zip(row, row[1:] + row[:1]):
        d = math.sqrt((snap.x[a] - snap.x[b]) ** 2 + (snap.y[a] - snap.y[b]) ** 2 + (snap.z[a] - snap.z[b]) ** 2)
        gaps.append(d - snap.radius[a] - snap.radius[b])
    rmean = sum(snap.radius[i] for i in row) / n
    return {"cx": cx, "cy": cy, "z": z, "r": r, "max_gap": max(gaps), "r_ball": rmean}


def bulge_index(snap, ref=None):
    """max row radius in the middle third of the sample height / mean row radius of the rows 5 % to
    20 % of the height from either platen (row radius: mean distance of its ball centres from the row
    centroid; the platens from the sample's z extent). 1 for a cylinder, > 1 for a barrel. The rows
    right at the platens are left out: the skirts hold them at the platen radius while the rest of the
    membrane settles into the sample's surface voids (~0.4 r_m at 1 MPa)."""
    rows = membrane_rows(snap, ref)
    ext = sample_extent(snap)
    if not rows or ext is None:
        return None, []
    zb, zt = ext
    h = zt - zb
    geo = [row_geometry(snap, r) for r in rows]
    mid = [g["r"] for g in geo if abs(g["z"] - 0.5 * (zb + zt)) <= h / 6]
    ends = [g["r"] for g in geo if 0.05 * h <= g["z"] - zb <= 0.2 * h or 0.05 * h <= zt - g["z"] <= 0.2 * h]
    if not mid or not ends:
        return None, geo
    return max(mid) / (sum(ends) / len(ends)), geo


def inside_polygon(x, y, px, py):
    """Even-odd crossing test of (x, y) against the closed polygon (px, py) (the C++ monitor's)."""
    inside = False
    n = len(px)
    q = n - 1
    for j in range(n):
        if (py[j] > y) != (py[q] > y) and x < (px[q] - px[j]) * (y - py[j]) / (py[q] - py[j]) + px[j]:
            inside = not inside
        q = j
    return inside


def membrane_integrity(snap, ref=None):
    """Fig. 4 numbers from a snapshot: the largest in-row gap / ball diameter (the gap monitor fires
    above 1), and the sample spheres between the platens whose centre lies outside the polygon of
    the nearest membrane row at the sphere's azimuth (poking through; the penetration monitor's test,
    Membrane::check_health).
    (Before 2026-12-15 this counted centres beyond the row's mean radius, which a sphere in a locally
    bulged stretch of a row can be while inside the polygon: fig4b_large's "19 outside" was that.)"""
    rows = membrane_rows(snap, ref)
    ext = sample_extent(snap)
    if not rows or ext is None:
        return {}
    geo = [row_geometry(snap, r) for r in rows]
    max_gap = max(g["max_gap"] / (2 * g["r_ball"]) for g in geo)
    zs = [g["z"] for g in geo]
    outside = 0
    zb, zt = ext
    for i in snap.of_kind(0):
        if not zb + snap.radius[i] <= snap.z[i] <= zt - snap.radius[i]:
            continue  # a sphere at the platens, where the rows wrap the platen corner
        k = min(range(len(zs)), key=lambda j: abs(zs[j] - snap.z[i]))
        # the nearest row at the sphere's azimuth (rows tilt and slope in shear), among k +- 3:
        # the C++ monitor's choice
        best = None
        for r in range(max(0, k - 3), min(len(rows), k + 4)):
            g = geo[r]
            ux, uy = snap.x[i] - g["cx"], snap.y[i] - g["cy"]
            jb = max(rows[r], key=lambda j: (ux * (snap.x[j] - g["cx"]) + uy * (snap.y[j] - g["cy"]))
                     / (math.hypot(snap.x[j] - g["cx"], snap.y[j] - g["cy"]) + 1e-300))
            dz = abs(snap.z[jb] - snap.z[i])
            if best is None or dz < best[0]:
                best = (dz, r)
        row = rows[best[1]]
        if not inside_polygon(snap.x[i], snap.y[i], [snap.x[j] for j in row], [snap.y[j] for j in row]):
            outside += 1
    return {"max_in_row_gap_over_ball_diameter": max_gap, "sample_spheres_outside_membrane": outside}


# ------------------------------------------------------------------------------------------------
# numbers per run
# ------------------------------------------------------------------------------------------------

def analyse(run_dir, name, rc, wall):
    s = read_json(os.path.join(run_dir, "summary.json")) or {}
    res = {"exit_code": rc, "status": s.get("status", "missing summary.json" if rc is not None else "not run"),
           "wall_seconds": wall if wall is not None else s.get("wall_seconds"),
           "wall_seconds_triax": s.get("wall_seconds"),
           "particle_steps_per_second": s.get("particle_steps_per_second"),
           "threads": s.get("threads"), "steps": s.get("steps"), "version": s.get("version"),
           "n_sample": s.get("n_sample"), "n_membrane": s.get("n_membrane"),
           "confining_pressure": s.get("confining_pressure"), "density_scaling": s.get("density_scaling")}
    # triax before this fix counted a loaded sample's generation steps as run (sample spheres only):
    # recompute from the log, which says whether the sample was loaded
    logp = os.path.join(os.path.dirname(run_dir), "logs", name + ".log")
    try:
        loaded = "[generate] loaded the sample" in open(logp, errors="replace").read()
    except OSError:
        loaded = False
    if loaded and s.get("steps") and s.get("wall_seconds") and s.get("n_sample") is not None:
        n_all = (s.get("n_sample") or 0) + (s.get("n_membrane") or 0)
        res["particle_steps_per_second"] = (s["steps"] - (s.get("steps_generation") or 0)) * n_all / s["wall_seconds"]
    if s.get("message"):
        res["message"] = s["message"]
    ser = shear_series(run_dir)
    p = s.get("confining_pressure")
    if ser and ser["ea"]:
        ea, q, s3m, ev = ser["ea"], ser["q"], ser["s3m"], ser["ev"]
        ef = ea[-1]
        sel = [k for k in range(len(ea)) if ea[k] >= SLOPE_FROM * ef]
        sl_s3 = linfit_slope([ea[k] for k in sel], [s3m[k] for k in sel])
        sl_q = linfit_slope([ea[k] for k in sel], [q[k] for k in sel])
        qpk = max(q)
        res.update({
            "max_sigma3_deviation": s.get("max_sigma3_deviation"),
            # the boundary traction: the membrane-sample contact forces' radial sum over 2 pi R0 h
            # (history.csv sigma3_membrane_contact), where the measurement spheres see the interior
            "max_sigma3_membrane_contact_deviation":
                max(abs(v / p - 1) for v in ser["s3c"]) if p and ser.get("s3c") else None,
            "sigma3_measured_final": s3m[-1],
            "sigma3_final_over_p": s3m[-1] / p if p else None,
            "sigma3_slope_MPa_per_pct": None if sl_s3 is None else sl_s3 * 1e-6 / 100,
            "q_slope_MPa_per_pct": None if sl_q is None else sl_q * 1e-6 / 100,
            "slope_fit_range": [SLOPE_FROM * ef, ef],
            "q_peak": s.get("peak_deviatoric_stress", qpk),
            "axial_strain_at_q_peak": s.get("axial_strain_at_peak"),
            "q_final": q[-1],
            "final_axial_strain": ef,
            "q_peak_over_q_final": qpk / q[-1] if q[-1] > 0 else None,
            "volumetric_strain_final": ev[-1],
            "axial_strain_at_max_dilation_rate": s.get("axial_strain_at_max_dilation_rate"),
        })
    res["bonds_initial"] = s.get("bonds_initial")
    res["bonds_broken_confinement"] = s.get("bonds_broken_confinement")
    res["bonds_broken_shear"] = s.get("bonds_broken_shear")
    res["hoop_growth_events"] = s.get("hoop_growth_events")
    res["monitor_warnings"] = s.get("monitor_warnings")
    # snapshots: the one nearest the maximum dilation rate, and the last one
    snaps = read_pvd(run_dir)
    res["n_snapshots"] = len(snaps)
    if snaps:
        ref = Snapshot(snaps[0][1])
        target = s.get("axial_strain_at_max_dilation_rate")
        if target is not None:
            t, path = min(snaps, key=lambda e: abs(e[0] - target))
            snap = ref if path == snaps[0][1] else Snapshot(path)
            rot = rotation_since(snap, ref)
            samp = snap.of_kind(0)
            res["rotation_snapshot"] = os.path.relpath(path, run_dir)
            res["rotation_snapshot_axial_strain"] = t
            res["rotation_localisation_index"] = localisation_index([rot[i] for i in samp])
            res["bulge_index_at_max_dilation"] = bulge_index(snap, ref)[0]
        last = Snapshot(snaps[-1][1]) if len(snaps) > 1 else ref
        res["bulge_index_start_of_shear"] = b0 = bulge_index(ref, ref)[0]
        res["bulge_index_final"] = b1 = bulge_index(last, ref)[0]
        res["bulge_growth_in_shear"] = b1 / b0 if b0 and b1 else None
        res.update(membrane_integrity(last, ref))
        res.update(platen_escape(snaps, ref, last))
    return res


def platen_escape(snaps, ref, last):
    """Sample spheres whose centre has passed a platen face (squeezed out past the platen rim into the
    unloaded membrane beyond it; found 2026-12-15): the count at the last snapshot, the axial strain of
    the first snapshot (every second one scanned) with one, and their solid volume as a fraction of the
    sample volume at the start of shear (they leave the membrane's volume between the platens, so
    they read as contraction: a sample of porosity n loses about that fraction / (1 - n) of volume).
    The faces: the sample's z extent at the start of shear, the top one moved by ε_a times the height."""
    ext = sample_extent(ref)
    if ext is None:
        return {}
    zb0, zt0 = ext
    h0 = zt0 - zb0
    r0 = max(math.hypot(ref.x[i], ref.y[i]) + ref.radius[i] for i in ref.of_kind(0))
    v0 = math.pi * r0 * r0 * h0

    def escaped(snap, ea):
        zt = zt0 - h0 * ea
        return [i for i in snap.of_kind(0) if snap.z[i] > zt or snap.z[i] < zb0]

    onset = None
    for ea, path in snaps[1::2]:
        if escaped(Snapshot(path), ea):
            onset = ea
            break
    esc = escaped(last, snaps[-1][0])
    vol = sum(4.0 / 3.0 * math.pi * last.radius[i] ** 3 for i in esc)
    solid = sum(4.0 / 3.0 * math.pi * ref.radius[i] ** 3 for i in ref.of_kind(0))
    f = vol / v0 if v0 > 0 else None
    # as a volumetric strain: the escaped solid with its share of voids, (V_esc / V0) / (1 - n0)
    eq = f / (solid / v0) if f is not None and solid > 0 else None
    return {"sample_spheres_past_platens": len(esc), "sample_spheres_past_top_platen":
            sum(1 for i in esc if last.z[i] > zb0 + 0.5 * h0), "platen_escape_onset_axial_strain": onset,
            "platen_escape_solid_volume_fraction": f, "platen_escape_equivalent_volumetric_strain": eq}


# ------------------------------------------------------------------------------------------------
# figures
# ------------------------------------------------------------------------------------------------

def pyplot():
    import matplotlib
    matplotlib.use("Agg")
    import matplotlib.pyplot as plt
    return plt


def save(fig, path, made):
    fig.savefig(path, dpi=120)
    made.append(path)


def fig6(plt, root, results, made, label):
    fig, (a1, a2) = plt.subplots(2, 1, figsize=(6.4, 7.2), sharex=True)
    drawn = 0
    for name, lab, col in (("fig6_relief", "hoop relief on", "C0"),
                           ("fig6_relief_stiff", "hoop relief on, membrane 5 x stiffer", "C2"),
                           ("fig6_norelief", "hoop relief off", "C3"),
                           ("fig6_noexpand", "expansion relief off, shrink on", "C1")):
        ser = shear_series(os.path.join(root, name))
        if not ser or not ser["ea"]:
            continue
        x = [100 * v for v in ser["ea"]]
        a1.plot(x, [1e-6 * v for v in ser["s3m"]], color=col, label=lab)
        a2.plot(x, [1e-6 * v for v in ser["q"]], color=col, label=lab)
        p = (results.get(name) or {}).get("confining_pressure")
        drawn += 1
    if drawn:
        pm = 1e-6 * (p or 1e6)
        a1.axhline(pm, color="k", ls="--", lw=0.8, label="applied p")
        a1.axhspan(0.95 * pm, 1.05 * pm, color="0.85", zorder=0, label="p ± 5 %")
    a1.set_ylabel("σ3 measured [MPa]")
    a2.set_ylabel("q = σ1 − σ3 [MPa]")
    a2.set_xlabel("axial strain [%]")
    a1.set_title("Fig. 6: unbonded sample at 1 MPa, hoop relief on/off%s" % label, fontsize=9)
    for a in (a1, a2):
        a.grid(alpha=0.3)
        a.legend(fontsize=8)
    fig.tight_layout()
    save(fig, os.path.join(root, "figures", "fig6.png"), made)
    plt.close(fig)


def fig7(plt, root, results, made, label):
    names = GROUPS["fig7"]
    for what, fname, ylabel in (("q", "fig7_q.png", "q = σ1 − σ3 [MPa]"),
                                ("ev", "fig7_ev.png", "volumetric strain [%] (compression +, negative: dilation)")):
        fig, ax = plt.subplots(figsize=(6.4, 4.8))
        for k, name in enumerate(names):
            ser = shear_series(os.path.join(root, name))
            if not ser or not ser["ea"]:
                continue
            r = results.get(name) or {}
            p = r.get("confining_pressure") or 0
            x = [100 * v for v in ser["ea"]]
            col = "C%d" % k
            if what == "q":
                ax.plot(x, [1e-6 * v for v in ser["q"]], color=col, label="%g MPa" % (p * 1e-6))
                if r.get("axial_strain_at_q_peak") is not None:
                    ax.plot([100 * r["axial_strain_at_q_peak"]], [1e-6 * r["q_peak"]], "o", color=col, ms=4)
            else:
                ax.plot(x, [100 * v for v in ser["ev"]], color=col, label="%g MPa" % (p * 1e-6))
                e = r.get("axial_strain_at_max_dilation_rate")
                if e is not None:
                    ax.axvline(100 * e, color=col, ls=":", lw=0.8)
        ax.set_xlabel("axial strain [%]")
        ax.set_ylabel(ylabel)
        ax.set_title("Fig. 7: bonded sample, 1/4/8/12 MPa%s%s" % (
            " (dots: q_peak)" if what == "q" else " (dotted: max dilation rate)", label), fontsize=9)
        ax.grid(alpha=0.3)
        if ax.lines:
            ax.legend(fontsize=8)
        fig.tight_layout()
        save(fig, os.path.join(root, "figures", fname), made)
        plt.close(fig)


def slice_circles(snap, kinds, half=None):
    """Particles cut by the plane y = 0 (the vertical plane through the axis): (index, x, z, radius
    of the cut circle). With `half`, a slab |y| < half with the full radii instead."""
    out = []
    for i in range(snap.n):
        if snap.kind[i] not in kinds:
            continue
        y, r = snap.y[i], snap.radius[i]
        if half is not None:
            if abs(y) < half:
                out.append((i, snap.x[i], snap.z[i], r))
        elif abs(y) < r:
            out.append((i, snap.x[i], snap.z[i], math.sqrt(r * r - y * y)))
    return out


def fig10(plt, root, name, results, made, label):
    from matplotlib.collections import PatchCollection
    from matplotlib.patches import Circle
    run_dir = os.path.join(root, name)
    snaps = read_pvd(run_dir)
    r = results.get(name) or {}
    if not snaps or "rotation_snapshot" not in r:
        return
    ref = Snapshot(snaps[0][1])
    path = os.path.join(run_dir, r["rotation_snapshot"])
    snap = Snapshot(path)
    rot = rotation_since(snap, ref)
    lost = bonds_lost_since(snap, ref)
    cut = slice_circles(snap, (0,))
    if not cut:
        return
    vals = sorted(rot[i] for i, *_ in cut)
    vmax = vals[int(0.98 * (len(vals) - 1))] or 1.0  # the top 2 % saturate: contrast like the paper's
    fig, axes = plt.subplots(1, 2, figsize=(8.4, 6.4))
    patches = [Circle((x * 1e3, z * 1e3), rr * 1e3) for i, x, z, rr in cut]
    pc = PatchCollection(patches, cmap="Greys", edgecolor="0.6", linewidths=0.2)
    pc.set_array([rot[i] for i, *_ in cut])
    pc.set_clim(0, vmax)
    axes[0].add_collection(pc)
    fig.colorbar(pc, ax=axes[0], shrink=0.6, label="rotation since the start of shear [rad]")
    axes[0].set_title("rotation (dark = most)", fontsize=9)
    pb = PatchCollection([Circle((x * 1e3, z * 1e3), rr * 1e3) for i, x, z, rr in cut], cmap="Reds",
                         edgecolor="0.6", linewidths=0.2)
    pb.set_array([lost[i] for i, *_ in cut])
    pb.set_clim(0, max(1, max(lost[i] for i, *_ in cut)))
    axes[1].add_collection(pb)
    fig.colorbar(pb, ax=axes[1], shrink=0.6, label="parallel bonds lost since the start of shear")
    axes[1].set_title("bond breakage in shear (per sphere)", fontsize=9)
    xs = [x * 1e3 for _, x, _, _ in cut]
    zs = [z * 1e3 for _, _, z, _ in cut]
    for a in axes:
        a.set_xlim(min(xs) - 3, max(xs) + 3)
        a.set_ylim(min(zs) - 3, max(zs) + 3)
        a.set_aspect("equal")
        a.set_xlabel("x [mm]")
        a.set_ylabel("z [mm]")
    li = r.get("rotation_localisation_index")
    fig.suptitle("Fig. 10: %s at ε_a = %.2f %% (max dilation rate %.2f %%), slice y = 0%s\n"
                 "rotation localisation index (share of the top 10 %%) = %s, bulge index = %s" % (
                     name, 100 * r["rotation_snapshot_axial_strain"],
                     100 * (r.get("axial_strain_at_max_dilation_rate") or 0), label,
                     "%.3f" % li if li is not None else "n/a",
                     "%.3f" % r["bulge_index_at_max_dilation"] if r.get("bulge_index_at_max_dilation") else "n/a"),
                 fontsize=9)
    fig.tight_layout()
    save(fig, os.path.join(root, "figures", "%s.png" % name.replace("fig7_", "fig10_")), made)
    plt.close(fig)


def fig10_profiles(plt, root, results, made, label):
    """Membrane row radius against height at the last snapshot of every Fig. 7 run (barrelling)."""
    fig, ax = plt.subplots(figsize=(5.2, 6.4))
    for k, name in enumerate(GROUPS["fig7"]):
        snaps = read_pvd(os.path.join(root, name))
        if len(snaps) < 1:
            continue
        ref = Snapshot(snaps[0][1])
        last = Snapshot(snaps[-1][1])
        for snap, ls, t in ((ref, ":", None), (last, "-", snaps[-1][0])):
            bi, geo = bulge_index(snap, ref)
            ext = sample_extent(snap)
            if not geo or ext is None:
                continue
            zb, zt = ext
            g = [e for e in geo if zb <= e["z"] <= zt]
            p = (results.get(name) or {}).get("confining_pressure") or 0
            lab = None if t is None else "%g MPa, ε_a = %.1f %%, bulge %.3f" % (p * 1e-6, 100 * t, bi or float("nan"))
            ax.plot([e["r"] * 1e3 for e in g], [(e["z"] - zb) * 1e3 for e in g], color="C%d" % k, ls=ls, label=lab)
    ax.set_xlabel("membrane row radius [mm] (ball centres)")
    ax.set_ylabel("height above the bottom platen [mm]")
    ax.set_title("membrane profile: last snapshot (solid), start of shear (dotted)%s" % label, fontsize=9)
    ax.grid(alpha=0.3)
    if ax.lines:
        ax.legend(fontsize=7)
    fig.tight_layout()
    save(fig, os.path.join(root, "figures", "fig10_membrane_profile.png"), made)
    plt.close(fig)


def fig4(plt, root, name, tag, results, made, label):
    from matplotlib.collections import PatchCollection
    from matplotlib.patches import Circle
    run_dir = os.path.join(root, name)
    r = results.get(name) or {}
    snaps = read_pvd(run_dir)
    out = os.path.join(root, "figures", "%s.png" % tag)
    head = "Fig. %s: %s (exit %s, %s)%s" % (tag[3:], name, r.get("exit_code"), r.get("status"), label)
    failure = os.path.join(run_dir, "snapshots", "failure.vtp")
    if os.path.isfile(failure):
        fig4_failure(plt, failure, r, head, out, made)
        return
    if not snaps:
        # stopped before the first snapshot (written at the start of shear): the confinement history
        # up to the stop, and the diagnosis
        fig, ax = plt.subplots(figsize=(7.2, 5.4))
        h = plot_history.History(os.path.join(run_dir, "history.csv")) if os.path.isfile(
            os.path.join(run_dir, "history.csv")) else None
        if h and h.n:
            rows = list(range(h.n))
            x = h.col("step", rows)
            for col, lab, st in (("sigma3_applied", "σ3 applied (membrane pressure)", "--"),
                                 ("sigma3_measured", "σ3 measured (measurement spheres)", "-"),
                                 ("sigma3_membrane_contact", "membrane-sample contact stress", "-.")):
                y = h.col(col, rows)
                if y:
                    ax.plot(x, [1e-6 * v for v in y], ls=st, label=lab)
            ax.legend(fontsize=8, loc="upper left")
        ax.set_xlabel("step")
        ax.set_ylabel("stress [MPa]")
        msg = r.get("message", "(no diagnosis in summary.json)")
        ax.set_title(head + "\nstopped before the first snapshot (start of shear): no particle picture;"
                     " the confinement up to the stop", fontsize=8)
        ax.grid(alpha=0.3)
        fig.tight_layout(rect=(0, 0.12, 1, 1))
        fig.text(0.02, 0.02, "diagnosis (summary.json):\n" + "\n".join(msg[k:k + 110] for k in range(0, len(msg), 110)),
                 va="bottom", fontsize=7, family="monospace",
                 bbox=dict(facecolor="white", edgecolor="0.7"))
        save(fig, out, made)
        plt.close(fig)
        return
    ref = Snapshot(snaps[0][1])
    snap = Snapshot(snaps[-1][1])
    fig, (a1, a2) = plt.subplots(1, 2, figsize=(10, 6.4), gridspec_kw={"width_ratios": [1, 1.3]})
    # vertical slice through the axis: cut circles, sample grey, membrane blue
    for kinds, col in (((0,), "0.75"), ((1,), "C0")):
        cut = slice_circles(snap, kinds)
        a1.add_collection(PatchCollection([Circle((x * 1e3, z * 1e3), rr * 1e3) for _, x, z, rr in cut],
                                          facecolor=col, edgecolor="0.3", linewidths=0.2))
    ext = sample_extent(snap)
    zc = 0.5 * (ext[0] + ext[1]) if ext else 0.0
    # horizontal slice at mid-height, zoomed on a quarter of the circumference
    for kinds, col in (((0,), "0.75"), ((1,), "C0")):
        cir = []
        for i in range(snap.n):
            if snap.kind[i] in kinds and abs(snap.z[i] - zc) < snap.radius[i]:
                rr = math.sqrt(snap.radius[i] ** 2 - (snap.z[i] - zc) ** 2)
                cir.append(Circle((snap.x[i] * 1e3, snap.y[i] * 1e3), rr * 1e3))
        a2.add_collection(PatchCollection(cir, facecolor=col, edgecolor="0.3", linewidths=0.2))
    xs = [snap.x[i] * 1e3 for i in snap.of_kind(1)] or [0.0]
    zs = [snap.z[i] * 1e3 for i in snap.of_kind(1)] or [0.0]
    a1.set_xlim(min(xs) - 2, max(xs) + 2)
    a1.set_ylim(min(zs) - 2, max(zs) + 2)
    a2.set_xlim(min(xs) - 2, max(xs) + 2)
    a2.set_ylim(min(xs) - 2, max(xs) + 2)
    for a, t, yl in ((a1, "vertical slice y = 0", "z [mm]"), (a2, "horizontal slice at mid-height", "y [mm]")):
        a.set_aspect("equal")
        a.set_title(t + " (grey: sample, blue: membrane)", fontsize=8)
        a.set_xlabel("x [mm]")
        a.set_ylabel(yl)
    g = r.get("max_in_row_gap_over_ball_diameter")
    fig.suptitle("%s\nlast snapshot ε_a = %.2f %%; largest in-row gap / d_m = %s; sample spheres outside the "
                 "membrane: %s; monitor warnings: %s" % (
                     head, 100 * snaps[-1][0], "%.3f" % g if g is not None else "n/a",
                     r.get("sample_spheres_outside_membrane"), r.get("monitor_warnings")), fontsize=8)
    fig.tight_layout()
    save(fig, out, made)
    plt.close(fig)


def fig4_failure(plt, path, r, head, out, made):
    """The state a monitor stopped (snapshots/failure.vtp), around the particle the diagnosis names:
    a vertical slab through the axis and that particle (seen from outside, the slab rotated onto the
    x-z plane), and a horizontal slab at its height, zoomed on it; the particle in red."""
    from matplotlib.collections import PatchCollection
    from matplotlib.patches import Circle
    snap = Snapshot(path)
    msg = r.get("message") or ""
    m = re.search(r"particle id (\d+)", msg)
    k = snap.index.get(int(m.group(1))) if m else None
    if k is None:  # no particle named: the membrane ball farthest from the axis
        mem = snap.of_kind(1) or list(range(snap.n))
        k = max(mem, key=lambda i: math.hypot(snap.x[i], snap.y[i]))
    xf, yf, zf = snap.x[k], snap.y[k], snap.z[k]
    th = math.atan2(yf, xf)
    c, s_ = math.cos(th), math.sin(th)
    rf = snap.radius[k]
    fig, (a1, a2) = plt.subplots(1, 2, figsize=(10.5, 6.2))
    # vertical: coordinates (u along the particle's azimuth, z), slab |v| < radius (cut circles)
    for kinds, col in (((0,), "0.75"), ((1,), "C0")):
        cir = []
        for i in range(snap.n):
            if snap.kind[i] not in kinds:
                continue
            u = c * snap.x[i] + s_ * snap.y[i]
            v = -s_ * snap.x[i] + c * snap.y[i]
            rr = snap.radius[i]
            if abs(v) < rr and u > 0 and abs(snap.z[i] - zf) < 0.012:
                cir.append(Circle((u * 1e3, snap.z[i] * 1e3), math.sqrt(rr * rr - v * v) * 1e3))
        a1.add_collection(PatchCollection(cir, facecolor=col, edgecolor="0.3", linewidths=0.2))
    uf = c * xf + s_ * yf
    a1.add_patch(Circle((uf * 1e3, zf * 1e3), rf * 1e3, facecolor="red", edgecolor="k", linewidth=0.5))
    a1.set_xlim(uf * 1e3 - 12, uf * 1e3 + 6)
    a1.set_ylim(zf * 1e3 - 12, zf * 1e3 + 12)
    # horizontal: slab at the particle's height (cut circles), zoomed on it
    for kinds, col in (((0,), "0.75"), ((1,), "C0")):
        cir = []
        for i in range(snap.n):
            if snap.kind[i] in kinds and abs(snap.z[i] - zf) < snap.radius[i] and \
                    math.hypot(snap.x[i] - xf, snap.y[i] - yf) < 0.02:
                rr = math.sqrt(snap.radius[i] ** 2 - (snap.z[i] - zf) ** 2)
                cir.append(Circle((snap.x[i] * 1e3, snap.y[i] * 1e3), rr * 1e3))
        a2.add_collection(PatchCollection(cir, facecolor=col, edgecolor="0.3", linewidths=0.2))
    a2.add_patch(Circle((xf * 1e3, yf * 1e3), rf * 1e3, facecolor="red", edgecolor="k", linewidth=0.5))
    a2.set_xlim(xf * 1e3 - 9, xf * 1e3 + 9)
    a2.set_ylim(yf * 1e3 - 9, yf * 1e3 + 9)
    for a, t, xl, yl in ((a1, "vertical slab through the axis and the red ball (outside to the right)", "radius [mm]",
                          "z [mm]"),
                         (a2, "horizontal slab at the red ball's height", "x [mm]", "y [mm]")):
        a.set_aspect("equal")
        a.set_title(t + "\ngrey: sample, blue: membrane", fontsize=8)
        a.set_xlabel(xl)
        a.set_ylabel(yl)
    fig.suptitle(head + "\nthe state the monitor stopped (snapshots/failure.vtp); red: the particle of the diagnosis\n"
                 + "\n".join(msg[j:j + 130] for j in range(0, len(msg), 130)), fontsize=7.5)
    fig.tight_layout()
    save(fig, out, made)
    plt.close(fig)


def fig_hard(plt, root, results, made, label):
    ser = shear_series(os.path.join(root, "hard_64mpa"))
    r = results.get("hard_64mpa") or {}
    fig, (a1, a2) = plt.subplots(2, 1, figsize=(6.4, 7.2), sharex=True)
    if ser and ser["ea"]:
        x = [100 * v for v in ser["ea"]]
        pm = 1e-6 * (r.get("confining_pressure") or 64e6)
        a1.plot(x, [1e-6 * v for v in ser["s3m"]], label="σ3 measured")
        a1.axhline(pm, color="k", ls="--", lw=0.8, label="applied p")
        a1.axhspan(0.95 * pm, 1.05 * pm, color="0.85", zorder=0, label="p ± 5 %")
        a2.plot(x, [1e-6 * v for v in ser["q"]])
        a1.legend(fontsize=8)
    a1.set_ylabel("σ3 [MPa]")
    a2.set_ylabel("q [MPa]")
    a2.set_xlabel("axial strain [%]")
    a1.set_title("hard case: 64 MPa, stiffness scaled (exit %s, %s)%s\nmax σ3 deviation %s, bonds broken in "
                 "confinement %s of %s" % (r.get("exit_code"), r.get("status"), label,
                                           "%.3f" % r["max_sigma3_deviation"] if r.get("max_sigma3_deviation") is not None else "n/a",
                                           r.get("bonds_broken_confinement"), r.get("bonds_initial")), fontsize=8)
    for a in (a1, a2):
        a.grid(alpha=0.3)
    fig.tight_layout()
    save(fig, os.path.join(root, "figures", "hard_64mpa.png"), made)
    plt.close(fig)


# ------------------------------------------------------------------------------------------------
# claims
# ------------------------------------------------------------------------------------------------

def claims(res):
    """The paper's claims (issue 6, docs/model.md §6 case 19) as numbers; holds = None when a run is
    missing. Thresholds are the paper's (5 %) or plain orderings."""
    out = []

    def g(name, key):
        return (res.get(name) or {}).get(key)

    def add(claim, holds, **numbers):
        out.append({"claim": claim, "holds": holds, **numbers})

    d = g("fig6_relief", "max_sigma3_deviation")
    add("fig6: with hoop relief σ3 stays within 5 % of p throughout shear",
        None if d is None else d <= 0.05, max_sigma3_deviation=d)
    d = g("fig6_relief_stiff", "max_sigma3_deviation")
    add("fig6: with hoop relief and the 5 x stiffer membrane (fig6_relief_stiff) σ3 stays within 5 % of p",
        None if d is None else d <= 0.05, max_sigma3_deviation=d)
    a, b = g("fig6_relief_stiff", "q_peak"), g("fig6_relief", "q_peak")
    add("fig6: with hoop relief a 5 x stiffer membrane changes q_peak by < 5 % (paper: 'negligible effect')",
        None if a is None or b is None else abs(a / b - 1) < 0.05, stiff=a, reference=b,
        ratio=None if a is None or b is None else a / b)
    for off in ("fig6_norelief", "fig6_noexpand"):
        s_s3, s_q = g(off, "sigma3_slope_MPa_per_pct"), g(off, "q_slope_MPa_per_pct")
        add("fig6: without relief (%s) σ3 climbs with strain" % off, None if s_s3 is None else s_s3 > 0,
            sigma3_slope_MPa_per_pct=s_s3, relief_on_sigma3_slope_MPa_per_pct=g("fig6_relief", "sigma3_slope_MPa_per_pct"))
        add("fig6: without relief (%s) q climbs with strain" % off, None if s_q is None else s_q > 0,
            q_slope_MPa_per_pct=s_q, relief_on_q_slope_MPa_per_pct=g("fig6_relief", "q_slope_MPa_per_pct"))
        s_on = g("fig6_relief", "sigma3_slope_MPa_per_pct")
        add("fig6: σ3 climbs faster without relief (%s) than with it" % off,
            None if s_s3 is None or s_on is None else s_s3 > s_on, relief_off=s_s3, relief_on=s_on)
        a, b = g(off, "sigma3_measured_final"), g("fig6_relief", "sigma3_measured_final")
        add("fig6: relief-off (%s) σ3 above relief-on σ3 at the final strain" % off,
            None if a is None or b is None else a > b, relief_off=a, relief_on=b)
        a, b = g(off, "q_final"), g("fig6_relief", "q_final")
        add("fig6: relief-off (%s) q above relief-on q at the final strain" % off,
            None if a is None or b is None else a > b, relief_off=a, relief_on=b)
    have = [n for n in GROUPS["fig7"] if g(n, "q_peak") is not None]

    def increasing(key):
        v = [g(n, key) for n in have]
        return (None if len(v) < 2 or any(x is None for x in v) else all(x < y for x, y in zip(v, v[1:]))), v

    v = [g(n, "max_sigma3_deviation") for n in have]
    add("fig7: σ3 within 5 % of p throughout shear at every pressure (paper: 'never deviated more than 5 %')",
        None if not v or None in v else max(v) <= 0.05, max_sigma3_deviation=v)
    h, v = increasing("q_peak")
    add("fig7: q_peak increases with p", h, pressures_MPa=[1e-6 * g(n, "confining_pressure") for n in have], q_peak=v)
    h, v = increasing("axial_strain_at_q_peak")
    add("fig7: axial strain at q_peak increases with p", h, axial_strain_at_q_peak=v)
    v = [g(n, "q_peak_over_q_final") for n in have]
    add("fig7: the peak becomes less prominent with p (q_peak / q_final decreases)",
        None if len(v) < 2 or None in v else all(x > y for x, y in zip(v, v[1:])), q_peak_over_q_final=v,
        final_axial_strain=[g(n, "final_axial_strain") for n in have])
    v = [g(n, "volumetric_strain_final") for n in have]
    add("fig7: dilation decreases with p (final ε_v increases, compression +)",
        None if len(v) < 2 or None in v else all(x < y for x, y in zip(v, v[1:])), volumetric_strain_final=v)
    # The spheres squeezed out past the top platen leave the membrane's volume between the platens
    # (platen_escape): the same ordering with their equivalent volume taken out (an estimate, not a
    # measurement of the sample: see docs/results.md).
    esc = [g(n, "platen_escape_equivalent_volumetric_strain") for n in have]
    vc = None if None in v or None in esc else [a - b for a, b in zip(v, esc)]
    add("fig7 (estimate): dilation decreases with p once the spheres squeezed past the top platen are taken out "
        "(final ε_v − their equivalent volumetric strain)",
        None if vc is None or len(vc) < 2 else all(x < y for x, y in zip(vc, vc[1:])),
        volumetric_strain_final_corrected=vc, escape_equivalent_volumetric_strain=esc)
    ok = [n for n in GROUPS["fig6"] + GROUPS["fig7"] if g(n, "sample_spheres_past_platens") is not None]
    add("the sample stays between the platens: no sphere squeezed out past a platen rim (reference membrane runs)",
        None if not ok else all(g(n, "sample_spheres_past_platens") == 0 for n in ok),
        spheres_past_platens={n: g(n, "sample_spheres_past_platens") for n in ok},
        onset_axial_strain={n: g(n, "platen_escape_onset_axial_strain") for n in ok})
    for n, e in (("fig7_p1", 0.010), ("fig7_p12", 0.075)):
        x = g(n, "axial_strain_at_max_dilation_rate")
        add("fig7/10: max dilation rate of %s near %.1f %% axial strain (paper)" % (n, 100 * e),
            None if x is None else abs(x - e) <= 0.5 * e, ours=x, paper=e, tolerance="±50 %")
    l1, l12 = g("fig7_p1", "rotation_localisation_index"), g("fig7_p12", "rotation_localisation_index")
    add("fig10: rotation more localised at 1 MPa (shear plane) than at 12 MPa",
        None if l1 is None or l12 is None else l1 > l12, p1=l1, p12=l12)
    b1, b12 = g("fig7_p1", "bulge_growth_in_shear"), g("fig7_p12", "bulge_growth_in_shear")
    add("fig10: more barrelling at 12 MPa than at 1 MPa (bulge index final / start of shear, > 1 = barrel)",
        None if b1 is None or b12 is None else b12 > b1 and b12 > 1, p1=b1, p12=b12,
        bulge_index_final_p1=g("fig7_p1", "bulge_index_final"), bulge_index_final_p12=g("fig7_p12", "bulge_index_final"))
    rc = g("fig4a_soft", "exit_code")
    add("fig4a: the soft membrane at 12 MPa is stopped by a monitor (exit 3)", None if rc is None else rc == 3,
        exit_code=rc, message=g("fig4a_soft", "message"))
    rc, msg = g("fig4b_slide", "exit_code"), g("fig4b_slide", "message") or ""
    add("fig4b: low tensile stiffness (tension_ratio 0.001) at 12 MPa: the membrane balls come apart and a membrane "
        "monitor stops the run (exit 3: the in-row gap monitor, 'sliding apart', or, once apart, penetration)",
        None if rc is None else (rc == 3 and "membrane monitor" in msg),
        exit_code=rc, monitor="sliding apart (in-row gap)" if "sliding apart" in msg else
        ("penetration" if "penetration" in msg else None), message=g("fig4b_slide", "message"))
    rc = g("fig4b_large", "exit_code")
    add("fig4b (supplementary): large membrane balls (d_m = d_min) at 12 MPa: a monitor fires (exit 3 or warnings)",
        None if rc is None else (rc == 3 or (g("fig4b_large", "monitor_warnings") or 0) > 0),
        exit_code=rc, monitor_warnings=g("fig4b_large", "monitor_warnings"),
        max_in_row_gap_over_ball_diameter=g("fig4b_large", "max_in_row_gap_over_ball_diameter"),
        sample_spheres_outside_membrane=g("fig4b_large", "sample_spheres_outside_membrane"))
    ok = [n for n in GROUPS["fig6"] + GROUPS["fig7"] if g(n, "exit_code") is not None]
    add("reference membrane runs: no monitor fires (exit 0)", None if not ok else all(g(n, "exit_code") == 0 for n in ok),
        exit_codes={n: g(n, "exit_code") for n in ok})
    rc, d = g("hard_64mpa", "exit_code"), g("hard_64mpa", "max_sigma3_deviation")
    add("hard case 64 MPa: completes with σ3 within 5 % and no monitor firing",
        None if rc is None else (rc == 0 and d is not None and d <= 0.05 and not g("hard_64mpa", "monitor_warnings")),
        exit_code=rc, max_sigma3_deviation=d, message=g("hard_64mpa", "message"),
        bonds_broken_confinement=g("hard_64mpa", "bonds_broken_confinement"), bonds_initial=g("hard_64mpa", "bonds_initial"))
    return out


def machine(triax):
    cpu = ""
    try:
        for line in open("/proc/cpuinfo"):
            if line.startswith("model name"):
                cpu = line.split(":", 1)[1].strip()
                break
    except OSError:
        pass
    try:
        ver = subprocess.run([triax, "--version"], capture_output=True, text=True, timeout=30).stdout.strip()
    except (OSError, subprocess.SubprocessError):
        ver = ""
    return {"host": platform.node(), "cpu": cpu, "cores": os.cpu_count(), "python": platform.python_version(),
            "triax_version": ver}


# ------------------------------------------------------------------------------------------------

def main(argv):
    ap = argparse.ArgumentParser(description=__doc__.split("\n\n")[0], epilog=__doc__,
                                 formatter_class=argparse.RawDescriptionHelpFormatter)
    ap.add_argument("outroot", metavar="OUTROOT")
    ap.add_argument("--fast", action="store_true", help="the fast preset")
    ap.add_argument("--ci", action="store_true", help="CI-sized runs")
    ap.add_argument("--only", default="", help="comma-separated scenarios or groups")
    # Default 1 run at a time with all threads: the machine has 2 cores and each run already uses
    # both (bitwise thread-invariant results, so the numbers do not depend on the choice). Two 1-thread
    # runs at once would give more total throughput where the 2-thread speed-up is poor (README
    # benchmarks: 1.5x on the reference scene), but every run's wall time and particle-steps/s (the
    # issue asks for them) would then be measured with a neighbour competing for cores and memory
    # bandwidth, and the sweep runs depend on one sample that the first run must generate. --jobs 2
    # gives the parallel schedule (see the README text in the report for the measured comparison).
    ap.add_argument("--jobs", type=int, default=1, help="runs at the same time (default 1)")
    ap.add_argument("--threads", type=int, default=None, help="threads per run (default: cores / jobs)")
    ap.add_argument("--triax", default=os.path.join(REPO, "build", "release", "triax"), help="the triax binary")
    ap.add_argument("--figures-only", action="store_true", help="only remake figures/ and results.json")
    ap.add_argument("--set", action="append", default=[], metavar="KEY=VALUE",
                    help="passed to every run as triax run --set KEY=VALUE (repeatable)")
    a = ap.parse_args(argv)
    if a.jobs < 1:
        ap.error("--jobs must be >= 1")
    ncores = os.cpu_count() or 1
    if a.threads is None:
        a.threads = max(1, ncores // a.jobs)
    a.triax = os.path.abspath(a.triax)
    root = os.path.abspath(a.outroot)
    names = select(a.only)
    if not a.figures_only and not os.access(a.triax, os.X_OK):
        sys.stderr.write("paper.py: %s not found or not executable (build it: make release)\n" % a.triax)
        return 2
    os.makedirs(root, exist_ok=True)
    mode = "ci" if a.ci else ("fast" if a.fast else "reference")
    label = {"ci": " [CI size]", "fast": " [fast preset]", "reference": ""}[mode]
    if a.ci and a.fast:
        label = " [CI size, fast preset]"
    reg = {n: (f, e) for n, f, e in SCENARIOS}
    runs = [Run(n, os.path.join(HERE, reg[n][0]), reg[n][1], root, mode, a) for n in names]
    t0 = time.monotonic()
    old = read_json(os.path.join(root, "results.json")) or {}
    if not a.figures_only:
        log("%d run(s) into %s, %d at a time, %d thread(s) each (%s)" % (len(runs), root, a.jobs, a.threads, mode))
        run_all(runs, a.jobs)
    # Runs of an earlier sweep into the same OUTROOT that this call did not repeat (--only) are kept:
    # re-analysed from their folders, with their exit code, wall time and command from results.json.
    old_runs = dict(old.get("runs") or {})
    # a sweep that was interrupted before it wrote results.json: its finished runs are known by their
    # summary.json (status completed -> exit 0, numerical_failure -> 3; triax's own wall time)
    for n, _, _ in SCENARIOS:
        sm = read_json(os.path.join(root, n, "summary.json"))
        if n not in old_runs and sm and sm.get("status") in ("completed", "numerical_failure"):
            old_runs[n] = {"exit_code": 0 if sm["status"] == "completed" else 3, "wall_seconds": sm.get("wall_seconds")}
    if not a.figures_only:
        kept = [n for n, _, _ in SCENARIOS if n not in names and n in old_runs and os.path.isdir(os.path.join(root, n))]
        if kept:
            log("kept from the earlier sweep in %s: %s" % (root, ", ".join(kept)))
        runs += [Run(n, os.path.join(HERE, reg[n][0]), reg[n][1], root, mode, a) for n in kept]
        runs.sort(key=lambda r: [n for n, _, _ in SCENARIOS].index(r.name))
        names = [r.name for r in runs]
    results = {}
    for r in runs:
        rc, wall, cmd = r.rc, r.wall, " ".join(r.cmd)
        if a.figures_only or r.proc is None:
            prev = old_runs.get(r.name) or {}
            rc, wall, cmd = prev.get("exit_code"), prev.get("wall_seconds"), prev.get("command", cmd)
        results[r.name] = analyse(r.out, r.name, rc, wall)
        results[r.name]["expected_exit_codes"] = list(r.expect)
        results[r.name]["command"] = cmd
    figdir = os.path.join(root, "figures")
    os.makedirs(figdir, exist_ok=True)
    made = []
    fig_errors = []
    try:
        plt = pyplot()
    except ImportError as e:
        plt = None
        fig_errors.append("matplotlib missing (%s): no figures; install python3-matplotlib" % e)
    if plt is not None:
        jobs = []
        if any(n in names for n in GROUPS["fig6"]):
            jobs.append(("fig6", lambda: fig6(plt, root, results, made, label)))
        if any(n in names for n in GROUPS["fig7"]):
            jobs.append(("fig7", lambda: fig7(plt, root, results, made, label)))
            jobs.append(("fig10 profile", lambda: fig10_profiles(plt, root, results, made, label)))
        for n in GROUPS["fig10"]:
            if n in names:
                jobs.append(("fig10 " + n, lambda n=n: fig10(plt, root, n, results, made, label)))
        for n, tag in (("fig4a_soft", "fig4a"), ("fig4b_slide", "fig4b"), ("fig4b_large", "fig4b_large")):
            if n in names:
                jobs.append((tag, lambda n=n, tag=tag: fig4(plt, root, n, tag, results, made, label)))
        if "hard_64mpa" in names:
            jobs.append(("hard", lambda: fig_hard(plt, root, results, made, label)))
        for what, fn in jobs:
            try:
                fn()
            except Exception as e:  # a figure must not lose results.json
                fig_errors.append("%s: %s: %s" % (what, type(e).__name__, e))
    unexpected = [n for n in names if results[n]["exit_code"] not in runs[names.index(n)].expect]
    doc = {"mode": mode, "outroot": root, "machine": machine(a.triax), "jobs": a.jobs, "threads": a.threads,
           "total_wall_seconds": time.monotonic() - t0 if not a.figures_only else old.get("total_wall_seconds"),
           "sum_run_wall_seconds": sum(r.get("wall_seconds") or 0 for r in results.values()),
           "runs": results, "claims": claims(results), "figures": [os.path.relpath(p, root) for p in made],
           "figure_errors": fig_errors, "unexpected_exit": unexpected}
    tmp = os.path.join(root, "results.json.tmp")
    with open(tmp, "w") as f:
        json.dump(doc, f, indent=2)
        f.write("\n")
    os.replace(tmp, os.path.join(root, "results.json"))
    # report
    print()
    print("%-14s %4s %-18s %9s %12s" % ("run", "exit", "status", "wall [s]", "p-steps/s"))
    for n in names:
        r = results[n]
        print("%-14s %4s %-18s %9s %12s" % (n, r["exit_code"], r["status"],
                                            "%.1f" % r["wall_seconds"] if r["wall_seconds"] is not None else "-",
                                            "%.3g" % r["particle_steps_per_second"] if r["particle_steps_per_second"] else "-"))
    print()
    for c in doc["claims"]:
        if c["holds"] is not None:
            print("  [%s] %s" % ("holds" if c["holds"] else "FAILS", c["claim"]))
    for e in fig_errors:
        print("paper.py: figure error: " + e)
    if unexpected:
        print("paper.py: unexpected exit codes: " + ", ".join("%s (%s)" % (n, results[n]["exit_code"]) for n in unexpected))
    print("\npaper.py: numbers in %s" % os.path.join(root, "results.json"))
    print("paper.py: pictures in %s/:" % figdir)
    for p in made:
        print("  " + p)
    return 1 if unexpected or fig_errors else 0


if __name__ == "__main__":
    sys.exit(main(sys.argv[1:]))
