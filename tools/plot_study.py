"""Plots the hitch-geometry study (docs/study-hitch-geometry.md) from its runs.csv.

    ttmr sweep studies/hitch-geometry.toml --out out/hitch-geometry
    python3 tools/plot_study.py out/hitch-geometry/runs.csv docs/figures/hitch-geometry.png

One column per caster trail d_cw, one row per metric; each panel is a heat map (log colour scale,
shared along the row) over the robot hitch offset r_qp (x) and the drawbar r_pn (y) with the
value written in each cell. A run that jackknifed is outlined in red and its value starred (its
metrics cover the run up to the fold); a run that failed says so.
"""

import csv
import sys

import math

import matplotlib

matplotlib.use("Agg")
import matplotlib.pyplot as plt  # noqa: E402
from matplotlib.colors import LogNorm  # noqa: E402
from matplotlib.patches import Rectangle  # noqa: E402
from matplotlib.ticker import FuncFormatter  # noqa: E402

R_QP = "vehicle.robot.hitch_offset"
R_PN = "vehicle.trailer.hitch_to_axle"
D_CW = "vehicle.trailer.caster.trail"
METRICS = [
    ("rms_tracking_error", "RMS tracking error of q (mm)", 1000.0, "{:.1f}"),
    ("trailer_path_error_rms", "RMS path error of trailer n (mm)", 1000.0, "{:.0f}"),
    ("max_abs_tau_d_1", "peak |τ̄_d,1| (N)", 1.0, "{:.2f}"),
    ("max_abs_tau_d_2", "peak |τ̄_d,2| (N·m)", 1.0, "{:.2f}"),
]


def main(table: str, output: str) -> None:
    with open(table, newline="") as handle:
        rows = list(csv.DictReader(handle))
    r_qp = sorted({float(r[R_QP]) for r in rows})
    r_pn = sorted({float(r[R_PN]) for r in rows})
    d_cw = sorted({float(r[D_CW]) for r in rows})
    by_point = {(float(r[R_QP]), float(r[R_PN]), float(r[D_CW])): r for r in rows}

    fig, axes = plt.subplots(
        len(METRICS), len(d_cw), figsize=(4.0 * len(d_cw) + 1.0, 3.0 * len(METRICS)), layout="constrained"
    )
    for row, (metric, label, scale, fmt) in enumerate(METRICS):
        cells = [
            [[float(by_point[(q, p, d)][metric] or "nan") * scale for q in r_qp] for p in r_pn] for d in d_cw
        ]
        finite = [v for grid in cells for line in grid for v in line if math.isfinite(v) and v > 0]
        norm = LogNorm(vmin=min(finite), vmax=max(finite))
        for column, d in enumerate(d_cw):
            ax = axes[row][column]
            image = ax.imshow(cells[column], origin="lower", cmap="viridis", norm=norm, aspect="auto")
            for j, p in enumerate(r_pn):
                for i, q in enumerate(r_qp):
                    run = by_point[(q, p, d)]
                    value = cells[column][j][i]
                    text = fmt.format(value) if math.isfinite(value) else "–"
                    if run["error"]:
                        text = "failed"
                    elif run["jackknife_t"]:
                        text += "*"
                        ax.add_patch(Rectangle((i - 0.47, j - 0.47), 0.94, 0.94, fill=False, edgecolor="red", lw=1.5))
                    light = math.isfinite(value) and value > 0 and norm(value) < 0.6
                    ax.text(i, j, text, ha="center", va="center", fontsize=8, color="white" if light else "black")
            ax.set_xticks(range(len(r_qp)), [f"{q:g}" for q in r_qp])
            ax.set_yticks(range(len(r_pn)), [f"{p:g}" for p in r_pn])
            if row == len(METRICS) - 1:
                ax.set_xlabel("r_qp, robot hitch offset (m)")
            if column == 0:
                ax.set_ylabel("r_pn, drawbar (m)")
            if row == 0:
                ax.set_title(f"d_cw = {d:g} m")
        bar = fig.colorbar(image, ax=list(axes[row]), label=label, shrink=0.9)
        bar.ax.yaxis.set_major_formatter(FuncFormatter(lambda v, _: f"{v:g}"))
        bar.ax.yaxis.set_minor_formatter(FuncFormatter(lambda v, _: f"{v:g}" if f"{v:g}"[0] in "25" else ""))
    fig.suptitle(
        "paper-sharp-turns over r_qp × r_pn × d_cw (red, *: jackknifed; metrics up to the fold)"
    )
    fig.savefig(output, dpi=100)


if __name__ == "__main__":
    if len(sys.argv) != 3:
        sys.exit("usage: plot_study.py RUNS_CSV OUTPUT_PNG")
    main(sys.argv[1], sys.argv[2])
