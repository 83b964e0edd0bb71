"""Plots the τ̄_d time series written by the `paper_vs_exact` example (docs/model.md).

    cargo run --release -p ttmr-core --example paper_vs_exact -- out/paper-vs-exact
    python3 tools/plot_paper_vs_exact.py out/paper-vs-exact docs/figures/paper_vs_exact.png
"""

import csv
import sys
from pathlib import Path

import matplotlib

matplotlib.use("Agg")
import matplotlib.pyplot as plt  # noqa: E402

CASES = [("circle", "circle R = 23.5 m"), ("sharp", "sharp turns"), ("pivot", "pivot turn"), ("reversing", "reversing from rest")]


def main(folder: str, output: str) -> None:
    fig, axes = plt.subplots(2, 4, figsize=(16, 6), sharex="col")
    for column, (stem, title) in enumerate(CASES):
        with open(Path(folder) / f"{stem}.csv", newline="") as handle:
            rows = list(csv.DictReader(handle))
        t = [float(r["t"]) for r in rows]
        for row, (component, unit) in enumerate([("1", "N"), ("2", "N·m")]):
            ax = axes[row][column]
            ax.plot(t, [float(r[f"paper_tau_d_{component}"]) for r in rows], label="paper (Ψ̈ neglected)")
            ax.plot(t, [float(r[f"exact_tau_d_{component}"]) for r in rows], label="exact", alpha=0.8)
            ax.set_ylabel(f"τ̄_d,{component} ({unit})")
            ax.grid(True, alpha=0.3)
            if row == 0:
                ax.set_title(title)
            else:
                ax.set_xlabel("t (s)")
    axes[0][0].legend()
    fig.tight_layout()
    fig.savefig(output, dpi=110)


if __name__ == "__main__":
    main(sys.argv[1], sys.argv[2])
