"""run.mcap (ttmr run --mcap) read back with the `mcap` package, as Foxglove would read it:
topics, schema names, message counts, and poses that compose back to the CSV's."""

from __future__ import annotations

import csv
import json
import math
import subprocess
from pathlib import Path

import numpy as np
import pytest

from support import SCENARIOS, cli_binary

reader = pytest.importorskip("mcap.reader")


def _csv(path: Path) -> dict[str, np.ndarray]:
    with open(path, newline="") as f:
        rows = list(csv.reader(f))
    return {
        name: np.array([float(r[i]) if r[i] else np.nan for r in rows[1:]])
        for i, name in enumerate(rows[0])
    }


@pytest.fixture(scope="module")
def sharp_turns(tmp_path_factory: pytest.TempPathFactory) -> Path:
    binary = cli_binary()
    if binary is None:
        pytest.skip("the ttmr CLI is not built: set TTMR_BIN or build target/release/ttmr")
    out = tmp_path_factory.mktemp("mcap")
    subprocess.run(
        [str(binary), "run", str(SCENARIOS / "paper-sharp-turns.toml"), "--out", str(out), "--mcap"],
        check=True,
        capture_output=True,
    )
    return out


def _yaw(rotation: dict[str, float]) -> float:
    assert rotation["x"] == 0 and rotation["y"] == 0
    return 2.0 * math.atan2(rotation["z"], rotation["w"])


def test_topics_schemas_and_counts(sharp_turns: Path) -> None:
    rows = len(_csv(sharp_turns / "trajectory.csv")["t"])
    with open(sharp_turns / "run.mcap", "rb") as f:
        summary = reader.make_reader(f).get_summary()
    assert summary is not None and summary.statistics is not None
    found = {
        c.topic: (summary.schemas[c.schema_id].name, summary.statistics.channel_message_counts[c.id])
        for c in summary.channels.values()
    }
    # One transform per body per row: robot, trailer, four casters.
    assert found == {
        "/tf": ("foxglove.FrameTransform", 6 * rows),
        "/scene": ("foxglove.SceneUpdate", 1),
        "/ttmr/hitch_angle": ("ttmr.HitchAngle", rows),
        "/ttmr/tau_d": ("ttmr.SwivelDisturbance", rows),
        "/ttmr/torques": ("ttmr.WheelTorques", rows),
        "/ttmr/speeds": ("ttmr.Speeds", rows),
        "/ttmr/tracking_error": ("ttmr.TrackingError", rows),
    }
    for schema in summary.schemas.values():
        assert schema.encoding == "jsonschema"
        assert json.loads(schema.data)["title"] == schema.name


def test_transforms_compose_to_the_csv_poses(sharp_turns: Path) -> None:
    columns = _csv(sharp_turns / "trajectory.csv")
    row = int(np.searchsorted(columns["t"], 37.0))
    t_ns = round(columns["t"][row] * 1e9)
    frames: dict[str, tuple[str, float, float, float]] = {}
    plots: dict[str, dict] = {}
    with open(sharp_turns / "run.mcap", "rb") as f:
        for _, channel, message in reader.make_reader(f).iter_messages():
            if message.log_time != t_ns:
                continue
            data = json.loads(message.data)
            if channel.topic == "/tf":
                tr = data["translation"]
                frames[data["child_frame_id"]] = (
                    data["parent_frame_id"], tr["x"], tr["y"], _yaw(data["rotation"])
                )
            else:
                plots[channel.topic] = data

    def world(name: str) -> tuple[float, float, float]:
        parent, x, y, heading = frames[name]
        if parent == "world":
            return x, y, heading
        px, py, ph = world(parent)
        c, s = math.cos(ph), math.sin(ph)
        return px + c * x - s * y, py + s * x + c * y, ph + heading

    x_q, y_q, theta_q = world("robot")
    assert (x_q, y_q) == pytest.approx((columns["x_q"][row], columns["y_q"][row]), abs=1e-12)
    assert math.remainder(theta_q - columns["theta_q"][row], 2 * math.pi) == pytest.approx(0, abs=1e-12)
    x_n, y_n, theta_n = world("trailer_1")
    assert (x_n, y_n) == pytest.approx((columns["x_n"][row], columns["y_n"][row]), abs=1e-12)
    assert math.remainder(theta_n - columns["theta_n"][row], 2 * math.pi) == pytest.approx(0, abs=1e-12)
    assert frames["trailer_1"][3] == pytest.approx(columns["hitch_angle"][row], abs=1e-12)
    assert sorted(k for k in frames if k.startswith("caster")) == [f"caster_1_{j}" for j in range(1, 5)]
    assert plots["/ttmr/hitch_angle"]["hitch_angle"] == columns["hitch_angle"][row]
    assert plots["/ttmr/torques"]["tau_1"] == columns["tau_1"][row]
    assert plots["/ttmr/tau_d"]["t"] == columns["t"][row]
