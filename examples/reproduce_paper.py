"""Reproduces Figs 3–8 of the paper (Amezcua-Semprun, Del Rosario & Chen) as PNGs.

Runs the paper's two experiments, ``scenarios/paper-circle.toml`` (trajectory #1, Figs 3–5) and
``scenarios/paper-sharp-turns.toml`` (trajectory #2, Figs 6–8), in parallel, and writes

    fig3-path-1.png                fig6-path-2.png
    fig4-hitch-angle-1.png         fig7-hitch-angle-2.png
    fig5-swivel-disturbance-1.png  fig8-swivel-disturbance-2.png

into the folder given on the command line (default ``out/paper-figures/``). Needs
``pip install 'ttmr[plot]'``.

    python examples/reproduce_paper.py [OUT_DIR]
"""

from __future__ import annotations

import argparse
import sys
from pathlib import Path

import matplotlib

matplotlib.use("Agg")  # files only, no window

import matplotlib.pyplot as plt  # noqa: E402

import ttmr  # noqa: E402
from ttmr import plot  # noqa: E402

SCENARIOS = Path(__file__).resolve().parent.parent / "scenarios"

# (scenario file, trajectory number, first figure number), as in the paper's Sec. V.
EXPERIMENTS = [
    ("paper-circle.toml", 1, 3),
    ("paper-sharp-turns.toml", 2, 6),
]

# The paper's captions (Figs 3–8), after its figure number.
CAPTIONS = {
    "path": "TTMR prescribed trajectory #{n}",
    "hitch-angle": "TTMR and pivot angle (tractor-trailer angle in p) for trajectory #{n}",
    "swivel-disturbance": "Caster wheels' swivel movement dynamic effect for trajectory #{n}",
}


def main(argv: list[str] | None = None) -> int:
    """Runs both experiments and writes the six figures; returns the exit status."""
    parser = argparse.ArgumentParser(description=__doc__.splitlines()[0])
    parser.add_argument(
        "out", nargs="?", type=Path, default=Path("out/paper-figures"), help="output folder"
    )
    args = parser.parse_args(argv)
    args.out.mkdir(parents=True, exist_ok=True)

    scenarios = [ttmr.Scenario.from_file(SCENARIOS / file) for file, _, _ in EXPERIMENTS]
    results = ttmr.run_batch(scenarios)

    for (_, trajectory, first), result in zip(EXPERIMENTS, results):
        drawings = [
            ("path", plot.path),
            ("hitch-angle", plot.hitch_angle),
            ("swivel-disturbance", plot.swivel_disturbance),
        ]
        for offset, (what, draw) in enumerate(drawings):
            number = first + offset
            figure = draw(result)
            caption = CAPTIONS[what].format(n=trajectory)
            figure.suptitle(f"Fig. {number}. {caption}", fontsize=10)
            figure.tight_layout()
            target = args.out / f"fig{number}-{what}-{trajectory}.png"
            figure.savefig(target, dpi=120)
            plt.close(figure)
            print(target)
        summary = result.summary
        print(
            f"  {summary['scenario']}: max |hitch angle| = {summary['max_abs_hitch_angle']:.4f} rad,"
            f" max |tau_d| = {summary['max_abs_tau_d']}"
        )
    return 0


if __name__ == "__main__":
    sys.exit(main())
