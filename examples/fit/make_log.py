"""Make the example's field log: run truth.toml with the ttmr CLI, keep the columns a field log
would have (t, wheel torques, the robot's pose, the hitch angle) and add Gaussian sensor noise
(1 cm on position, 0.5° on heading and hitch angle). Usage, from the repository root:

    python3 examples/fit/make_log.py [path/to/ttmr]

It writes examples/fit/field-log.csv (the bundled one was made this way, seed 2026).
"""

import csv
import pathlib
import random
import subprocess
import sys
import tempfile

HERE = pathlib.Path(__file__).resolve().parent
KEPT = ["t", "x_q", "y_q", "theta_q", "hitch_angle", "tau_1", "tau_2"]
NOISE = {"x_q": 0.01, "y_q": 0.01, "theta_q": 0.0087, "hitch_angle": 0.0087}


def main() -> None:
    ttmr = sys.argv[1] if len(sys.argv) > 1 else "target/release/ttmr"
    rng = random.Random(2026)
    with tempfile.TemporaryDirectory() as out:
        subprocess.run([ttmr, "run", str(HERE / "truth.toml"), "--out", out], check=True,
                       stdout=subprocess.DEVNULL)
        with open(pathlib.Path(out) / "trajectory.csv", newline="") as f:
            rows = list(csv.DictReader(f))
    target = HERE / "field-log.csv"
    with open(target, "w", newline="") as f:
        f.write("# made by examples/fit/make_log.py from truth.toml: pose and hitch angle with noise\n")
        writer = csv.writer(f, lineterminator="\n")
        writer.writerow(KEPT)
        for row in rows:
            values = []
            for name in KEPT:
                value = float(row[name])
                if name in NOISE:
                    value += rng.gauss(0.0, NOISE[name])
                values.append(repr(value))
            writer.writerow(values)
    print(f"wrote {target} ({len(rows)} samples)")


if __name__ == "__main__":
    main()
