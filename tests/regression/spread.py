#!/usr/bin/env python3
"""The measured spread of the CI-sized runs that the regression tests assert on (issue 14).

A granular trajectory is chaotic: another sample (seed) or a perturbation at the level of round-off
sends it elsewhere, so a test may only assert what holds for every admissible trajectory, with a bound
taken from the spread measured here. This script runs

  * the small end-to-end scene of test_triax_e2e (hold and shear), and
  * the paper subset of test_paper_ci (paper.py --ci),

over several seeds and over round-off perturbations of the timestep (timestep_safety 0.8 (1 + k 1e-14),
a few tens of ulp), and prints, for every quantity the tests assert, its minimum, maximum and the
margin by which each asserted inequality held (or failed) in every run. The bounds in the tests are set
from this table with a stated margin; rerun it after a physics change and update them on purpose.

Usage: spread.py TRIAX SOURCE_DIR OUT_DIR [--seeds 1,2,3] [--perturb 3] [--only e2e|paper] [--jobs 2]
                [--set KEY=VALUE]...
Takes minutes to an hour (each paper subset ~1 min per core, each e2e run ~10 s); not run in CI.
"""
import argparse
import concurrent.futures as cf
import csv
import json
import os
import re
import subprocess
import sys


def e2e_scenario(src):
    text = open(os.path.join(src, "tests", "regression", "test_triax_e2e.cpp")).read()
    return re.search(r'kScenario = R"\((.*?)\)";', text, re.S).group(1)


def variants(seeds, n_perturb):
    out = [("seed%d" % s, ["seed=%d" % s]) for s in seeds]
    for k in range(1, n_perturb + 1):
        out.append(("dt%d" % k, ["numerics.timestep_safety=%.17g" % (0.8 * (1 + k * 1e-14))]))
    return out


def run_e2e(triax, scen, out, name, sets):
    d = os.path.join(out, "e2e", name)
    os.makedirs(os.path.dirname(d), exist_ok=True)
    if not os.path.exists(os.path.join(d, "summary.json")):
        cmd = [triax, "run", scen, "--out", d, "--threads", "1", "--quiet", "--no-plots"]
        for s in sets:
            cmd += ["--set", s]
        subprocess.run(cmd, check=False, stdout=subprocess.DEVNULL, stderr=subprocess.DEVNULL)
    rows = list(csv.DictReader(open(os.path.join(d, "history.csv"))))
    hold = [r for r in rows if r["stage"] == "hold"]
    shear = [r for r in rows if r["stage"] == "shear"]
    js = json.load(open(os.path.join(d, "summary.json")))
    return {
        "hold_sigma3_dev": abs(float(hold[-1]["sigma3_measured"]) - 1e6) / 1e6,
        "shear_min_q_after_0.2pct": min(float(r["deviatoric_stress"]) for r in shear if float(r["axial_strain"]) > 0.002),
        "status": js.get("status"),
    }


# The runs of test_paper_ci.sh (keep the two lists the same).
PAPER_SUBSET = "fig6_relief,fig6_norelief,fig6_noexpand,fig7_p1,fig7_p4,fig7_p12,fig4a"


def run_paper(triax, src, out, name, sets):
    d = os.path.join(out, "paper", name)
    if not os.path.exists(os.path.join(d, "results.json")):
        cmd = [sys.executable, os.path.join(src, "scenarios", "paper", "paper.py"), "--ci", "--jobs", "1",
               "--threads", "1", "--triax", triax, "--only", PAPER_SUBSET, d]
        for s in sets:
            cmd += ["--set", s]
        subprocess.run(cmd, check=False, stdout=subprocess.DEVNULL, stderr=subprocess.DEVNULL)
    return json.load(open(os.path.join(d, "results.json")))["runs"]


def paper_quantities(R):
    g = lambda n, k: R.get(n, {}).get(k)
    q = {}
    on = g("fig6_relief", "sigma3_slope_MPa_per_pct")
    for off in ("fig6_norelief", "fig6_noexpand"):
        q[off + " s3 slope"] = g(off, "sigma3_slope_MPa_per_pct")
        q[off + " q slope"] = g(off, "q_slope_MPa_per_pct")
        q[off + " s3 slope - relief-on's"] = None if None in (g(off, "sigma3_slope_MPa_per_pct"), on) else g(off, "sigma3_slope_MPa_per_pct") - on
    for key in ("sigma3_measured_final", "q_final"):
        a, b = g("fig6_noexpand", key), g("fig6_relief", key)
        q["noexpand/relief " + key] = None if None in (a, b) else a / b
    P = ["fig7_p1", "fig7_p4", "fig7_p12"]
    for key in ("q_peak", "axial_strain_at_q_peak", "q_peak_over_q_final", "volumetric_strain_final",
                "rotation_localisation_index", "max_sigma3_deviation"):
        for n in P:
            q["%s %s" % (n, key)] = g(n, key)
    for n in ("fig6_relief", "fig6_norelief", "fig6_noexpand") + tuple(P):
        q[n + " max_sigma3_deviation"] = g(n, "max_sigma3_deviation")
        q[n + " exit/monitor"] = "%s/%s" % (g(n, "exit_code"), g(n, "monitor_warnings"))
    for n in ("fig4a_soft",):
        q[n + " exit"] = g(n, "exit_code")
    return q


def table(results):
    keys = []
    for r in results.values():
        for k in r:
            if k not in keys:
                keys.append(k)
    print("%-52s %14s %14s   %s" % ("quantity", "min", "max", "per run"))
    for k in keys:
        vals = [r.get(k) for r in results.values()]
        num = [v for v in vals if isinstance(v, (int, float)) and not isinstance(v, bool)]
        lo = "%.6g" % min(num) if num else "-"
        hi = "%.6g" % max(num) if num else "-"
        print("%-52s %14s %14s   %s" % (k, lo, hi, " ".join("%.4g" % v if isinstance(v, float) else str(v) for v in vals)))


def main():
    ap = argparse.ArgumentParser(description=__doc__, formatter_class=argparse.RawDescriptionHelpFormatter)
    ap.add_argument("triax")
    ap.add_argument("src")
    ap.add_argument("out")
    ap.add_argument("--seeds", default="1,2,3,4,5,6,7,8")
    ap.add_argument("--perturb", type=int, default=3)
    ap.add_argument("--only", default="e2e,paper")
    ap.add_argument("--jobs", type=int, default=2)
    ap.add_argument("--set", action="append", default=[], metavar="KEY=VALUE",
                    help="added to every run (repeatable): the spread of a candidate default, before it lands")
    a = ap.parse_args()
    triax = os.path.abspath(a.triax)
    out = os.path.abspath(a.out)
    os.makedirs(out, exist_ok=True)
    seeds = [int(s) for s in a.seeds.split(",") if s]
    vs = variants(seeds, a.perturb)
    if "e2e" in a.only:
        scen = os.path.join(out, "ci.toml")
        open(scen, "w").write(e2e_scenario(a.src))
        with cf.ThreadPoolExecutor(a.jobs) as ex:
            res = dict(zip([n for n, _ in vs], ex.map(lambda v: run_e2e(triax, scen, out, v[0], a.set + v[1]), vs)))
        print("== test_triax_e2e scene (%d runs)" % len(res))
        table(res)
    if "paper" in a.only:
        with cf.ThreadPoolExecutor(a.jobs) as ex:
            runs = dict(zip([n for n, _ in vs], ex.map(lambda v: run_paper(triax, a.src, out, v[0], a.set + v[1]), vs)))
        res = {n: paper_quantities(R) for n, R in runs.items()}
        print("== test_paper_ci subset (%d runs of paper.py --ci)" % len(res))
        table(res)


if __name__ == "__main__":
    main()
