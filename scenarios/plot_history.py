#!/usr/bin/env python3
"""Plots of a `triax run` output directory (issue 5).

Usage:
  plot_history.py OUTDIR
      reads OUTDIR/history.csv and writes OUTDIR/plots/{q_vs_strain,volumetric_strain,sigma3,
      bonds_broken}.png. Only the rows of the shear stage (stage == "shear") are plotted, against
      axial strain; if there are none, every row is plotted against step (the titles say so).
  plot_history.py --compare OUT.png LABEL1=DIR1 [LABEL2=DIR2 ...] [--y q|ev|sigma3|bonds]
      one plot with one curve per run (shear rows against axial strain), for paper figures.

history.csv is SI with compression positive: stresses in Pa, strains as fractions. Plots show MPa
and %. Exit codes: 0 success, 1 matplotlib missing, 2 bad input (no history.csv, bad arguments).
"""
import argparse
import csv
import json
import math
import os
import sys

PLOT_NAMES = ("q_vs_strain.png", "volumetric_strain.png", "sigma3.png", "bonds_broken.png")
NUMERIC = ("step", "time", "axial_strain", "volumetric_strain", "deviatoric_stress", "sigma1",
           "sigma3_applied", "sigma3_measured", "n_bonds_broken")


def import_pyplot():
    try:
        import matplotlib
        matplotlib.use("Agg")
        import matplotlib.pyplot as plt
    except ImportError as e:
        sys.stderr.write("plot_history.py: matplotlib not found (%s); install python3-matplotlib\n" % e)
        sys.exit(1)
    return plt


def to_float(s):
    try:
        return float(s)
    except (TypeError, ValueError):
        return math.nan


def read_sidecar(path):
    """The column table triax writes beside history.csv (history.json: index, type, unit, description
    per column), or {} for a history written before it existed."""
    p = os.path.join(os.path.dirname(os.path.abspath(path)), "history.json")
    try:
        with open(p) as f:
            return json.load(f).get("columns", {})
    except (OSError, ValueError):
        return {}


class History:
    """The columns of one history.csv: numeric columns as lists of floats, text columns (`stage`) as
    strings; units from the sidecar history.json when it is there."""

    def __init__(self, path):
        self.path = path
        self.columns = {}
        self.text = {}
        self.stage = []
        self.n = 0
        self.schema = read_sidecar(path)
        with open(path, newline="") as f:
            rows = [r for r in csv.reader(f) if r and any(c.strip() for c in r)]
        if not rows:
            return
        header = [h.strip() for h in rows[0]]
        data = rows[1:]
        self.n = len(data)
        for k, name in enumerate(header):
            raw = [r[k].strip() if k < len(r) else "" for r in data]
            if self.schema.get(name, {}).get("type") == "text" or name == "stage":
                self.text[name] = raw
            else:
                self.columns[name] = [to_float(v) for v in raw]
        self.stage = self.text.get("stage", [""] * self.n)

    def unit(self, name):
        """The column's unit from history.json ("" if unknown)."""
        return self.schema.get(name, {}).get("unit", "")

    def has(self, name):
        return name in self.columns

    def col(self, name, rows):
        c = self.columns.get(name)
        if c is None:
            return None
        return [c[i] for i in rows]

    def shear_rows(self):
        return [i for i in range(self.n) if self.stage[i].strip().lower() == "shear"]


def save(fig, path):
    tmp = path + ".tmp.png"
    fig.savefig(tmp, dpi=120, format="png")
    os.replace(tmp, path)


def line(ax, x, y, **kw):
    """Plots y(x) skipping nothing (NaN breaks the line); markers when there are few points."""
    if len(x) < 3:
        kw.setdefault("marker", "o")
    ax.plot(x, y, **kw)


def scaled(values, factor):
    return None if values is None else [v * factor for v in values]


def plot_outdir(outdir):
    csv_path = os.path.join(outdir, "history.csv")
    if not os.path.isfile(csv_path):
        sys.stderr.write("plot_history.py: %s not found\n" % csv_path)
        return 2
    plt = import_pyplot()
    h = History(csv_path)
    rows = h.shear_rows()
    if rows:
        x = scaled(h.col("axial_strain", rows), 100.0)
        if x is None:
            x = list(range(len(rows)))
            xlabel, note = "row", " (shear stage; no axial_strain column)"
        else:
            xlabel, note = "axial strain [%]", ""
    else:
        rows = list(range(h.n))
        x = h.col("step", rows)
        if x is None:
            x = [float(i) for i in rows]
        xlabel = "step"
        note = " (no shear-stage rows: all rows against step)" if h.n else " (history.csv has no data)"

    plots_dir = os.path.join(outdir, "plots")
    os.makedirs(plots_dir, exist_ok=True)
    name = os.path.basename(os.path.normpath(os.path.abspath(outdir)))

    def figure(title, ylabel, series, filename, legend=False):
        """series: (label, column, factor, linestyle) per curve."""
        fig, ax = plt.subplots(figsize=(6.4, 4.8))
        drawn = 0
        missing = []
        for label, column, factor, style in series:
            y = scaled(h.col(column, rows), factor)
            if y is None:
                missing.append(column)
                continue
            line(ax, x, y, label=label, linestyle=style)
            drawn += 1
        t = "%s: %s%s" % (name, title, note)
        if missing and h.n:
            t += "\n(missing column: %s)" % ", ".join(missing)
        ax.set_title(t, fontsize=9)
        ax.set_xlabel(xlabel)
        ax.set_ylabel(ylabel)
        ax.grid(True, alpha=0.3)
        if legend and drawn:
            ax.legend()
        fig.tight_layout()
        save(fig, os.path.join(plots_dir, filename))
        plt.close(fig)

    figure("deviatoric stress", "q = σ1 − σ3 [MPa]", [("q", "deviatoric_stress", 1e-6, "-")], PLOT_NAMES[0])
    figure("volumetric strain", "volumetric strain (compression +) [%]",
           [("ε_v", "volumetric_strain", 100.0, "-")], PLOT_NAMES[1])
    figure("confining stress", "σ3 [MPa]",
           [("σ3 applied", "sigma3_applied", 1e-6, "--"), ("σ3 measured", "sigma3_measured", 1e-6, "-")],
           PLOT_NAMES[2], legend=True)
    figure("broken bonds", "bonds broken", [("bonds broken", "n_bonds_broken", 1.0, "-")], PLOT_NAMES[3])
    print("plot_history.py: wrote %d plots to %s" % (len(PLOT_NAMES), plots_dir))
    return 0


COMPARE_Y = {
    "q": ("deviatoric stress q = σ1 − σ3 [MPa]", [("deviatoric_stress", 1e-6, "-")]),
    "ev": ("volumetric strain (compression +) [%]", [("volumetric_strain", 100.0, "-")]),
    "sigma3": ("σ3 [MPa] (solid: measured, dashed: applied)",
               [("sigma3_measured", 1e-6, "-"), ("sigma3_applied", 1e-6, "--")]),
    "bonds": ("bonds broken", [("n_bonds_broken", 1.0, "-")]),
}


def plot_compare(out_png, runs, y):
    ylabel, series = COMPARE_Y[y]
    parsed = []
    for item in runs:
        label, sep, d = item.partition("=")
        if not sep:
            d = item
            label = os.path.basename(os.path.normpath(d))
        csv_path = os.path.join(d, "history.csv")
        if not os.path.isfile(csv_path):
            sys.stderr.write("plot_history.py: %s not found\n" % csv_path)
            return 2
        parsed.append((label, csv_path))
    plt = import_pyplot()
    fig, ax = plt.subplots(figsize=(6.4, 4.8))
    drawn = 0
    skipped = []
    for k, (label, csv_path) in enumerate(parsed):
        h = History(csv_path)
        rows = h.shear_rows()
        x = scaled(h.col("axial_strain", rows), 100.0)
        if not rows or x is None:
            skipped.append(label)
            sys.stderr.write("plot_history.py: %s: no shear-stage rows with axial_strain, skipped\n" % label)
            continue
        colour = "C%d" % (k % 10)
        for j, (column, factor, style) in enumerate(series):
            yv = scaled(h.col(column, rows), factor)
            if yv is None:
                continue
            line(ax, x, yv, color=colour, linestyle=style, label=label if j == 0 else None)
            drawn += 1
    title = {"q": "deviatoric stress", "ev": "volumetric strain", "sigma3": "confining stress",
             "bonds": "broken bonds"}[y]
    if skipped:
        title += "\n(no shear data: %s)" % ", ".join(skipped)
    ax.set_title(title, fontsize=9)
    ax.set_xlabel("axial strain [%]")
    ax.set_ylabel(ylabel)
    ax.grid(True, alpha=0.3)
    if drawn:
        ax.legend()
    fig.tight_layout()
    d = os.path.dirname(os.path.abspath(out_png))
    os.makedirs(d, exist_ok=True)
    save(fig, out_png)
    plt.close(fig)
    print("plot_history.py: wrote %s (%d curves)" % (out_png, drawn))
    return 0


def main(argv):
    p = argparse.ArgumentParser(description=__doc__.split("\n\n")[0],
                                formatter_class=argparse.RawDescriptionHelpFormatter, epilog=__doc__)
    p.add_argument("args", nargs="*", metavar="OUTDIR",
                   help="a triax run output directory (contains history.csv)")
    p.add_argument("--compare", nargs="+", metavar="ARG",
                   help="OUT.png LABEL1=DIR1 [LABEL2=DIR2 ...]: several runs on one plot")
    p.add_argument("--y", choices=sorted(COMPARE_Y), default="q", help="quantity of --compare (default q)")
    a = p.parse_args(argv)
    if a.compare:
        items = a.compare + a.args  # `--compare OUT.png --y q A=dir ...` leaves the runs positional
        if len(items) < 2:
            p.error("--compare needs OUT.png and at least one LABEL=DIR")
        return plot_compare(items[0], items[1:], a.y)
    if len(a.args) != 1:
        p.error("exactly one OUTDIR is required (or --compare OUT.png LABEL=DIR ...)")
    return plot_outdir(a.args[0])

if __name__ == "__main__":
    sys.exit(main(sys.argv[1:]))
