#!/usr/bin/env python3
"""Speed against error (issue 18 item 4): one numerical setting varied at a time on the bonded triaxial
test, each run's wall time against its error relative to a reference run.

The reference: the paper scenario (scenarios/paper/fig7_p1.toml, fig7_p12.toml) at density x1, the
smallest timestep safety of the sweep, the exact membrane shear rotation, the paper's platen velocity.
Its own sensitivity (the trajectory's chaos) is the same reference with the platen velocity x (1 + 1e-9):
an error below that is no error. Every run reads the same saved sample (generated once per pressure).

Usage:
  bench/speed_vs_error.py --out DIR [--triax build/release/triax] [--pressures 1,12] [--strain 0.05]
                          [--jobs 2] [--threads 1] [--only NAME,...] [--scenario FILE_WITH_{p}]
                          [--reference-set KEY=VALUE ...]
A quick check of the script itself (minutes, not a measurement):
  bench/speed_vs_error.py --out /tmp/sve --scenario SMALL.toml --pressures 1 --strain 0.002 \
      --only fast_preset,sensitivity --reference-set numerics.density_scaling=100
Comparing runs that already exist (any strains; every measure is taken over the shear up to the
smallest final strain among them, so a fast run to 15 % compares with a reference run to 8 %):
  bench/speed_vs_error.py --compare REF_DIR RUN_DIR [RUN_DIR ...] [--markdown] [--plot PNG]
  (cost: shear steps to that strain x bodies, and the shear's wall time scaled to it)
Writes DIR/speed_vs_error.csv, DIR/speed_vs_error.md (the table) and DIR/speed_vs_error_pP.png per
pressure (plot_pareto: cost in shear steps against the error in q_peak and in the q-eps_a curve). Runs already complete in DIR are reused (delete one to redo
it). Not in CI: hours (the reference at density x1 dominates).
"""
import argparse
import concurrent.futures as cf
import csv
import json
import math
import os
import subprocess
import sys

HERE = os.path.dirname(os.path.abspath(__file__))
ROOT = os.path.dirname(HERE)

# name -> the --set overrides on top of the reference (one setting each)
REFERENCE = ["numerics.density_scaling=1", "numerics.timestep_safety=0.3", "membrane.shear_rotation=exact",
             "output.history_every=500", "output.snapshot_every_strain=0"]
VARIANTS = {  # in order of cost (the cheap ones first, so that an interrupted sweep has them)
    "reference": [],
    "density_1000": ["numerics.density_scaling=1000"],
    # the fast preset as shipped (density x100, safety 0.8, first-order rotation)
    "fast_preset": ["numerics.density_scaling=100", "numerics.timestep_safety=0.8",
                    "membrane.shear_rotation=first_order"],
    "density_100": ["numerics.density_scaling=100"],
    "density_10": ["numerics.density_scaling=10"],
    "dt_safety_0.95": ["numerics.timestep_safety=0.95"],
    "dt_safety_0.8": ["numerics.timestep_safety=0.8"],
    "sensitivity": ["loading.platen_velocity=0.05000000005"],  # the trajectory's own spread
    "dt_safety_0.5": ["numerics.timestep_safety=0.5"],
    "velocity_x2": ["loading.platen_velocity=0.1"],
    "shear_rotation_first_order": ["membrane.shear_rotation=first_order"],
    "history_every_5000": ["output.history_every=5000"],
    "velocity_x0.5": ["loading.platen_velocity=0.025"],
}


# The step-counted ramps and hold cap (loading.ramp_steps, confine_ramp_steps, max_hold_steps) are
# scaled in every run by dt_scenario / dt_run = (safety_scenario / safety_run) / sqrt(density_run /
# density_scenario), the scenario's own values read from `triax check` (its resolved configuration), so
# that their PHYSICAL durations are the scenario's in every run and a variant changes one numerical
# setting only (as `--preset fast` scales them by 1 / sqrt(100)); otherwise safety 0.3 would ramp the
# platen 2.7x faster in time than the scenario's 0.8.
RAMP_KEYS = (("loading", "ramp_steps"), ("loading", "confine_ramp_steps"), ("loading", "max_hold_steps"))


def scenario_base(triax, scenario):
    """The scenario's resolved ramps, hold cap, timestep safety and density scaling (`triax check`)."""
    import tomllib
    out = subprocess.run([triax, "check", scenario], capture_output=True, text=True, check=True).stdout
    cfg = tomllib.loads(out[out.index("# TriaxDEM scenario"):])
    return {"ramps": {"%s.%s" % k: cfg[k[0]][k[1]] for k in RAMP_KEYS},
            "safety": cfg["numerics"]["timestep_safety"], "density": cfg["numerics"]["density_scaling"]}


def value_of(sets, key, default):
    v = default
    for s in sets:
        k, _, x = s.partition("=")
        if k == key:
            v = float(x)
    return v


def ramp_sets(base, sets):
    factor = (base["safety"] / value_of(sets, "numerics.timestep_safety", base["safety"])) / math.sqrt(
        value_of(sets, "numerics.density_scaling", base["density"]) / base["density"])
    return ["%s=%d" % (k, max(1, round(v * factor))) for k, v in base["ramps"].items()]


def run(triax, scenario, base, outdir, sets, threads, strain, sample):
    if os.path.isfile(os.path.join(outdir, "summary.json")):
        with open(os.path.join(outdir, "summary.json")) as f:
            if json.load(f).get("status") == "completed":
                return outdir
    cmd = [triax, "run", scenario, "--out", outdir, "--overwrite", "--threads", str(threads), "--quiet",
           "--no-plots", "--set", "sample.file=" + sample, "--set", "loading.target_axial_strain=%g" % strain]
    for s in ramp_sets(base, REFERENCE + sets) + REFERENCE + sets:
        cmd += ["--set", s]
    with open(outdir + ".log", "w") as log:
        subprocess.run(cmd, stdout=log, stderr=subprocess.STDOUT, check=False)
    return outdir


def shear_curve(outdir):
    ea, q, ev = [], [], []
    with open(os.path.join(outdir, "history.csv"), newline="") as f:
        for r in csv.DictReader(f):
            if r["stage"] == "shear":
                ea.append(float(r["axial_strain"]))
                q.append(float(r["deviatoric_stress"]))
                ev.append(float(r["volumetric_strain"]))
    return ea, q, ev


def interp(x, xs, ys):
    if not xs:
        return math.nan
    if x <= xs[0]:
        return ys[0]
    for k in range(1, len(xs)):
        if xs[k] >= x:
            t = (x - xs[k - 1]) / (xs[k] - xs[k - 1]) if xs[k] > xs[k - 1] else 0.0
            return ys[k - 1] + t * (ys[k] - ys[k - 1])
    return ys[-1]


def metrics(outdir, strain):
    p = os.path.join(outdir, "summary.json")
    if not os.path.isfile(p):
        return None
    with open(p) as f:
        s = json.load(f)
    m = {"status": s.get("status"), "wall_s": s.get("wall_seconds", math.nan),
         "shear_wall_s": s.get("timing_shear_step_seconds", math.nan),
         "q_peak": s.get("peak_deviatoric_stress", math.nan), "ea_peak": s.get("axial_strain_at_peak", math.nan),
         "s3_dev": max(s.get("max_sigma3_deviation", 0), s.get("max_sigma3_contact_deviation", 0)),
         "band_contrast": s.get("band_contrast", math.nan), "band_dip": s.get("band_dip_deg", math.nan),
         "bulge": s.get("bulge_index", math.nan)}
    ea, q, ev = shear_curve(outdir)
    m["curve"] = (ea, q)
    # shear steps from history.csv, as --compare counts them (summary.json's timing_shear_steps counts
    # only the steps of the last process, so a resumed run would look cheaper)
    m["shear_steps"] = truncated_metrics(outdir, strain)["steps"]
    m["ev_at"] = interp(min(0.10, strain), ea, ev)
    return m


def rms_difference(a, b, strain):
    grid = [strain * k / 200 for k in range(1, 201)]
    d = [(interp(e, *a) - interp(e, *b)) ** 2 for e in grid]
    return math.sqrt(sum(d) / len(d))


def history_rows(outdir):
    with open(os.path.join(outdir, "history.csv"), newline="") as f:
        return [r for r in csv.DictReader(f) if r["stage"] == "shear"]


def truncated_metrics(outdir, strain):
    """The measures over the shear up to `strain`, from history.csv (summary.json's are over the whole run)."""
    with open(os.path.join(outdir, "summary.json")) as f:
        s = json.load(f)
    rows = [r for r in history_rows(outdir) if float(r["axial_strain"]) <= strain * (1 + 1e-6)]
    ea = [float(r["axial_strain"]) for r in rows]
    q = [float(r["deviatoric_stress"]) for r in rows]
    ev = [float(r["volumetric_strain"]) for r in rows]
    p = s["confining_pressure"]
    k = max(range(len(q)), key=lambda i: q[i])
    dev = lambda col: max(abs(float(r[col]) - p) / p for r in rows)  # noqa: E731
    steps = int(rows[-1]["step"]) - int(rows[0]["step"])
    wall = s.get("timing_shear_step_seconds", math.nan) * steps / max(1, s.get("timing_shear_steps", 1))
    return {"q_peak": q[k], "ea_peak": ea[k], "ev_at": interp(min(0.10, strain), ea, ev),
            "s3_sph": dev("sigma3_measured"), "s3_con": dev("sigma3_membrane_contact"),
            "curve": (ea, q), "steps": steps, "bodies": s["n_sample"] + s["n_membrane"], "wall": wall,
            "density": s.get("density_scaling", math.nan)}


def compare(ref_dir, run_dirs, markdown, plot=None):
    strain = min(max(float(r["axial_strain"]) for r in history_rows(d)) for d in [ref_dir] + run_dirs)
    ref = truncated_metrics(ref_dir, strain)
    cols = ["run", "density", "shear steps", "particle-steps", "shear wall s", "cost / ref", "q_peak MPa",
            "d q_peak %", "ea_peak %", "d ea_peak (points)", "ev at %.0f %% (points from ref)" % (100 * min(0.1, strain)),
            "s3 dev sph / con %", "RMS q diff MPa"]
    out = []
    for d in [ref_dir] + run_dirs:
        m = truncated_metrics(d, strain)
        out.append([os.path.basename(os.path.normpath(d)), "%g" % m["density"], "%d" % m["steps"],
                    "%.3g" % (m["steps"] * m["bodies"]), "%.0f" % m["wall"], "%.3f" % (m["steps"] / ref["steps"]),
                    "%.2f" % (1e-6 * m["q_peak"]), "%+.1f" % (100 * (m["q_peak"] / ref["q_peak"] - 1)),
                    "%.2f" % (100 * m["ea_peak"]), "%+.2f" % (100 * (m["ea_peak"] - ref["ea_peak"])),
                    "%+.2f" % (100 * (m["ev_at"] - ref["ev_at"])),
                    "%.1f / %.1f" % (100 * m["s3_sph"], 100 * m["s3_con"]),
                    "%.3f" % (1e-6 * rms_difference(m["curve"], ref["curve"], strain))])
    print("common strain %.2f %%, reference %s" % (100 * strain, ref_dir))
    if markdown:
        print("| " + " | ".join(cols) + " |\n|" + "---|" * len(cols))
        for r in out:
            print("| " + " | ".join(r) + " |")
    else:
        w = csv.writer(sys.stdout)
        w.writerow(cols)
        w.writerows(out)
    if plot:
        plot_pareto(plot, ref_dir, run_dirs, strain, ref)


def plot_pareto(path, ref_dir, run_dirs, strain, ref):
    """Cost (shear steps / the reference's) against the error in q_peak and in the q(eps_a) curve; a run
    named *sensitivity* (the reference with the platen velocity x (1 + 1e-9)) is drawn as the level
    below which an error is the trajectory's own chaos."""
    import matplotlib
    matplotlib.use("Agg")
    import matplotlib.pyplot as plt
    fig, axes = plt.subplots(1, 2, figsize=(11, 4.5))
    for d in run_dirs:
        m = truncated_metrics(d, strain)
        name = os.path.basename(os.path.normpath(d))
        cost = m["steps"] / ref["steps"]
        errs = (abs(100 * (m["q_peak"] / ref["q_peak"] - 1)), 1e-6 * rms_difference(m["curve"], ref["curve"], strain))
        for ax, e in zip(axes, errs):
            if "sensitivity" in name:
                ax.axhline(max(e, 1e-3), color="grey", ls="--", lw=1)
                ax.annotate("trajectory's own spread", (0.03, max(e, 1e-3)), fontsize=7, color="grey")
            else:
                ax.scatter([cost], [max(e, 1e-3)], color="C3" if "fast" in name else "C0")
                ax.annotate(name.split("_", 1)[-1], (cost, max(e, 1e-3)), fontsize=7)
    for ax, lab in zip(axes, ("|q_peak - reference| [%]", "RMS of q(eps_a) - reference [MPa]")):
        ax.set_xscale("log"), ax.set_yscale("log")
        ax.set_xlabel("cost: shear steps / the reference's")
        ax.set_ylabel(lab)
    fig.suptitle("speed against error, to %.2g %% axial strain (reference %s)" % (100 * strain, os.path.basename(
        os.path.normpath(ref_dir))), fontsize=9)
    fig.tight_layout()
    fig.savefig(path, dpi=110)


def main():
    ap = argparse.ArgumentParser(description=__doc__, formatter_class=argparse.RawDescriptionHelpFormatter)
    ap.add_argument("--compare", nargs="+", metavar="DIR",
                    help="REF_DIR RUN_DIR...: compare existing runs (no runs made)")
    ap.add_argument("--markdown", action="store_true", help="with --compare: a Markdown table")
    ap.add_argument("--plot", help="with --compare: write the Pareto plot (cost against error) to this PNG")
    ap.add_argument("--out")
    ap.add_argument("--triax", default=os.path.join(ROOT, "build", "release", "triax"))
    ap.add_argument("--pressures", default="1,12")
    ap.add_argument("--strain", type=float, default=0.05)
    ap.add_argument("--jobs", type=int, default=2)
    ap.add_argument("--threads", type=int, default=1)
    ap.add_argument("--only", default="")
    ap.add_argument("--reference-set", action="append", default=[],
                    help="KEY=VALUE added to the reference settings (and so to every variant); for a quick check")
    ap.add_argument("--scenario", default=os.path.join(ROOT, "scenarios", "paper", "fig7_p{p}.toml"),
                    help="scenario file, {p} = the pressure in MPa (default: the paper's fig7_p{p}.toml)")
    a = ap.parse_args()
    if a.compare:
        if len(a.compare) < 2:
            ap.error("--compare needs REF_DIR and at least one RUN_DIR")
        return compare(a.compare[0], a.compare[1:], a.markdown, a.plot)
    if not a.out:
        ap.error("--out is required (or --compare)")
    REFERENCE.extend(a.reference_set)
    os.makedirs(a.out, exist_ok=True)
    names = [n for n in VARIANTS if not a.only or n in a.only.split(",") or n == "reference"]
    rows = []
    runs_by_pressure = {}
    for p in a.pressures.split(","):
        scen = a.scenario.replace("{p}", p)
        sample = os.path.join(a.out, "sample_p%s.bin" % p)
        # the sample first (the reference run generates and saves it), then the rest in parallel
        dirs = {n: os.path.join(a.out, "p%s_%s" % (p, n)) for n in names}
        runs_by_pressure[p] = dirs
        base = scenario_base(a.triax, scen)
        run(a.triax, scen, base, dirs["reference"], VARIANTS["reference"], a.threads, a.strain, sample)
        with cf.ThreadPoolExecutor(max_workers=a.jobs) as ex:
            list(ex.map(lambda n: run(a.triax, scen, base, dirs[n], VARIANTS[n], a.threads, a.strain, sample),
                        [n for n in names if n != "reference"]))
        ref = metrics(dirs["reference"], a.strain)
        if not ref or ref["status"] != "completed":
            sys.exit("speed_vs_error: the reference run at %s MPa did not complete (see %s.log)" % (p, dirs["reference"]))
        for n in names:
            m = metrics(dirs[n], a.strain)
            if not m:
                continue
            rows.append({"pressure_MPa": p, "variant": n, "status": m["status"], "wall_s": m["wall_s"],
                         "shear_steps": m["shear_steps"], "shear_wall_s": m["shear_wall_s"],
                         # cost in shear steps: the machine's load does not move it (wall times do)
                         "cost_vs_ref": m["shear_steps"] / ref["shear_steps"] if ref["shear_steps"] else math.nan,
                         "q_peak_MPa": m["q_peak"] * 1e-6,
                         "d_q_peak_pct": 100 * (m["q_peak"] - ref["q_peak"]) / ref["q_peak"],
                         "d_ea_peak_pct": 100 * (m["ea_peak"] - ref["ea_peak"]),
                         "d_ev_pct": 100 * (m["ev_at"] - ref["ev_at"]),
                         "max_s3_dev_pct": 100 * m["s3_dev"],
                         "rms_q_curve_MPa": 1e-6 * rms_difference(m["curve"], ref["curve"], a.strain),
                         "band_contrast": m["band_contrast"], "band_dip_deg": m["band_dip"], "bulge_index": m["bulge"]})
    keys = list(rows[0].keys()) if rows else []
    with open(os.path.join(a.out, "speed_vs_error.csv"), "w", newline="") as f:
        w = csv.DictWriter(f, fieldnames=keys)
        w.writeheader()
        w.writerows(rows)
    with open(os.path.join(a.out, "speed_vs_error.md"), "w") as f:
        f.write("| " + " | ".join(keys) + " |\n|" + "---|" * len(keys) + "\n")
        for r in rows:
            f.write("| " + " | ".join(("%.4g" % v) if isinstance(v, float) else str(v) for v in r.values()) + " |\n")
    try:
        for p, dirs in runs_by_pressure.items():
            done = [dirs[n] for n in names if n != "reference" and metrics(dirs[n], a.strain)]
            plot_pareto(os.path.join(a.out, "speed_vs_error_p%s.png" % p), dirs["reference"], done, a.strain,
                        truncated_metrics(dirs["reference"], a.strain))
    except ImportError:
        sys.stderr.write("speed_vs_error: matplotlib missing, no plot\n")
    print(open(os.path.join(a.out, "speed_vs_error.md")).read())


if __name__ == "__main__":
    main()
