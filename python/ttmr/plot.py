"""Matplotlib figures of a run: the same four figures as the CLI's SVGs.

``path`` (q and n with the dashed reference and vehicle outlines every few seconds),
``hitch_angle``, ``swivel_disturbance`` (τ̄_d) and ``torques``; ``figures`` makes all four.
``replay`` writes the CLI's animated replay page (replay.html) and ``animate`` makes a matplotlib
animation of the vehicle (GIF through Pillow, MP4 through ffmpeg) for notebooks.
Needs matplotlib (``pip install 'ttmr[plot]'``). Every number drawn comes from the Result and
from the core's geometry (:meth:`ttmr.Model.outlines`); nothing is computed here.
"""

from __future__ import annotations

import math
import os
import webbrowser
from collections.abc import Sequence
from pathlib import Path
from typing import TYPE_CHECKING, Any, Union, cast

import numpy as np

from ttmr._core import Model, Result, trailer_column

if TYPE_CHECKING:
    from matplotlib.animation import FuncAnimation
    from matplotlib.axes import Axes
    from matplotlib.figure import Figure

__all__ = ["animate", "figures", "hitch_angle", "path", "replay", "swivel_disturbance", "torques"]

ROBOT = "#1f5fbf"
TRAILER = "#d9731a"
REFERENCE = "#777777"
OBSTACLE = "#3d3d3d"
"""The planner's obstacles (the CLI's ``palette::OBSTACLE``)."""
PALETTE = (TRAILER, "#2a9d3c", "#8e44ad", "#c0392b")
SNAPSHOTS = 8.0
"""About this many vehicle outlines are drawn along the path (as in the CLI)."""


def _pyplot() -> Any:
    try:
        import matplotlib.pyplot as plt
    except ImportError as error:
        raise ImportError(
            "ttmr.plot needs matplotlib, which is not installed (pip install 'ttmr[plot]')"
        ) from error
    return plt


def _axes(ax: Axes | None, **figure_options: object) -> Axes:
    if ax is not None:
        return ax
    figure, new_ax = _pyplot().subplots(**figure_options)
    return new_ax  # type: ignore[no-any-return]


def _figure(ax: Axes) -> Figure:
    """The figure (or subfigure) holding ``ax``."""
    return cast("Figure", ax.figure)


def _trailer_count(result: Result) -> int:
    count = 1
    while trailer_column("x_n", count) in result:
        count += 1
    return count


def _title(result: Result, what: str) -> str:
    return f"{result.summary['scenario']}: {what}"


def _events(result: Result, ax: Axes) -> None:
    for event in result.summary["events"]:
        ax.axvline(event["t"], color="#c0392b", linestyle=":", linewidth=1.0)
        ax.annotate(
            f"{event['kind']} t = {event['t']:.2f} s",
            (event["t"], 1.0),
            xycoords=("data", "axes fraction"),
            textcoords="offset points",
            xytext=(3, -12),
            fontsize=8,
            color="#c0392b",
        )


def _nice_step(raw: float) -> float:
    """The 1–2–5 step at or above ``raw`` (as the CLI chooses its outline interval)."""
    if not (math.isfinite(raw) and raw > 0.0):
        return 1.0
    magnitude = 10.0 ** math.floor(math.log10(raw))
    normalized = raw / magnitude
    nice = next((n for n in (1.0, 2.0, 5.0) if normalized <= n), 10.0)
    return nice * magnitude


def _snapshot_rows(t: np.ndarray, every: float) -> list[int]:
    """Sample rows at t = 0, every, 2·every, … and the last sample."""
    rows = []
    k = 0
    while k * every <= t[-1] + 1e-9:
        row = int(np.searchsorted(t, k * every - 1e-9, side="left"))
        rows.append(min(row, len(t) - 1))
        k += 1
    rows.append(len(t) - 1)
    return list(dict.fromkeys(rows))


def _draw_outlines(result: Result, ax: Axes) -> float | None:
    """Draws the vehicle every few seconds; returns the interval (None if nothing drawn)."""
    t = result["t"]
    if len(t) == 0 or not t[-1] > 0.0:
        return None
    model = Model(result.scenario)
    names = model.state_names
    if any(name not in result for name in names):
        return None
    columns = np.column_stack([result[name] for name in names])
    every = _nice_step(float(t[-1]) / SNAPSHOTS)
    for row in _snapshot_rows(t, every):
        state = columns[row]
        if not np.all(np.isfinite(state)):
            continue
        shapes = model.outlines(state)
        robot = shapes["robot"]
        ax.fill(robot[:, 0], robot[:, 1], fill=False, edgecolor=ROBOT, linewidth=0.9)
        for i, outline in enumerate(shapes["trailers"]):
            color = PALETTE[i % len(PALETTE)]
            ax.fill(outline[:, 0], outline[:, 1], fill=False, edgecolor=color, linewidth=0.9)
        for bar in shapes["drawbars"]:
            ax.plot(bar[:, 0], bar[:, 1], color="#444444", linewidth=0.9)
        for caster in shapes["casters"]:
            ax.plot(caster[:, 0], caster[:, 1], color="#222222", linewidth=1.2)
        for wheel in shapes["wheels"]:
            ax.plot(wheel[:, 0], wheel[:, 1], color="#111111", linewidth=2.0)
    return every


def path(result: Result, ax: Axes | None = None) -> Figure:
    """The path of the robot's q and the trailer's n (each trailer's n for a chain), the
    reference dashed, the planner's obstacles filled grey (mppi scenarios), and the vehicle's
    outlines every few seconds; equal axes, metres.
    Draws into ``ax`` if given; returns the figure."""
    ax = _axes(ax, figsize=(7.0, 7.0))
    ax.plot(result["x_q"], result["y_q"], color=ROBOT, linewidth=1.6, label="robot q")
    trailers = _trailer_count(result)
    for i in range(trailers):
        label = "trailer n" if trailers == 1 else f"trailer {i + 1} n"
        ax.plot(
            result[trailer_column("x_n", i)],
            result[trailer_column("y_n", i)],
            color=PALETTE[i % len(PALETTE)],
            linewidth=1.6,
            label=label,
        )
    x_ref, y_ref = result["x_ref"], result["y_ref"]
    if np.any(np.isfinite(x_ref) & np.isfinite(y_ref)):
        ax.plot(x_ref, y_ref, color=REFERENCE, linestyle="--", linewidth=1.4, label="reference")
    for k, polygon in enumerate(result.obstacles):
        ax.fill(
            polygon[:, 0],
            polygon[:, 1],
            facecolor=OBSTACLE,
            alpha=0.3,
            edgecolor=OBSTACLE,
            linewidth=1.0,
            label="obstacles" if k == 0 else None,
        )
    every = _draw_outlines(result, ax)
    if every is not None:
        ax.text(
            0.01, 0.01, f"outlines every {every:g} s", transform=ax.transAxes, fontsize=8
        )
    ax.set_aspect("equal", adjustable="datalim")
    ax.set_xlabel("x [m]")
    ax.set_ylabel("y [m]")
    ax.set_title(_title(result, "path"))
    ax.grid(True, alpha=0.3)
    ax.legend(loc="best", fontsize=8)
    return _figure(ax)


def hitch_angle(result: Result, ax: Axes | None = None) -> Figure:
    """The hitch angle Δθ = θ_n − θ_q (each hitch of a chain) against time, in degrees, with
    events (jackknife) marked. Draws into ``ax`` if given; returns the figure."""
    ax = _axes(ax, figsize=(8.0, 3.6))
    t = result["t"]
    trailers = _trailer_count(result)
    for i in range(trailers):
        label = "Δθ" if trailers == 1 else f"Δθ_{i + 1} (trailer {i + 1} − body in front)"
        angle = result[trailer_column("hitch_angle", i)]
        ax.plot(t, np.degrees(angle), color=PALETTE[i % len(PALETTE)], linewidth=1.6, label=label)
    _events(result, ax)
    ax.set_xlabel("t [s]")
    ax.set_ylabel("hitch angle Δθ = θ_n − θ_q [deg]")
    ax.set_title(_title(result, "hitch angle"))
    ax.grid(True, alpha=0.3)
    ax.legend(loc="best", fontsize=8)
    return _figure(ax)


def swivel_disturbance(
    result: Result, ax: Union[Axes, Sequence[Axes], None] = None
) -> Figure:
    """The casters' swivel disturbance τ̄_d against time: τ̄_d,1 (along v_q, N) and τ̄_d,2
    (along ω_q, N·m) in two panels. ``ax`` may be two axes (one per component) or one axes
    (both components on it); returns the figure."""
    panels: list[Axes]
    if ax is None:
        _, axes = _pyplot().subplots(2, 1, sharex=True, figsize=(8.0, 4.8))
        panels = list(axes)
    elif isinstance(ax, Sequence) or isinstance(ax, np.ndarray):
        panels = list(ax)
    else:
        panels = [ax, ax]
        if len(panels) != 2:
            raise ValueError(f"swivel_disturbance needs 1 or 2 axes, got {len(panels)}")
    t = result["t"]
    lines = (
        ("τ̄_d,1 (along v_q)", "τ̄_d,1 [N]", "tau_d_1", ROBOT),
        ("τ̄_d,2 (along ω_q)", "τ̄_d,2 [N·m]", "tau_d_2", TRAILER),
    )
    for panel, (label, y_label, column, color) in zip(panels, lines):
        panel.plot(t, result[column], color=color, linewidth=1.6, label=label)
        _events(result, panel)
        panel.set_ylabel(y_label if panels[0] is not panels[1] else "τ̄_d [N, N·m]")
        panel.grid(True, alpha=0.3)
        panel.legend(loc="best", fontsize=8)
    panels[-1].set_xlabel("t [s]")
    panels[0].set_title(_title(result, "caster swivel disturbance τ̄_d"))
    return _figure(panels[0])


def torques(result: Result, ax: Axes | None = None) -> Figure:
    """The wheel torques τ_1 (left) and τ_2 (right) against time, N·m (a note instead for a
    kinematic run, whose speeds are prescribed). Draws into ``ax`` if given; returns the
    figure."""
    ax = _axes(ax, figsize=(8.0, 3.6))
    t, left, right = result["t"], result["tau_1"], result["tau_2"]
    ax.set_title(_title(result, "wheel torques"))
    if not (np.any(np.isfinite(left)) or np.any(np.isfinite(right))):
        ax.text(
            0.5,
            0.5,
            "no torques (kinematic): the speeds are prescribed",
            ha="center",
            va="center",
            transform=ax.transAxes,
        )
        ax.set_axis_off()
        return _figure(ax)
    ax.plot(t, left, color=ROBOT, linewidth=1.6, label="τ_1 (left)")
    ax.plot(t, right, color=TRAILER, linewidth=1.6, label="τ_2 (right)")
    _events(result, ax)
    ax.set_xlabel("t [s]")
    ax.set_ylabel("τ [N·m]")
    ax.grid(True, alpha=0.3)
    ax.legend(loc="best", fontsize=8)
    return _figure(ax)


def figures(result: Result) -> dict[str, Figure]:
    """All four figures, keyed like the CLI's SVG files without the extension: ``path``,
    ``hitch_angle``, ``swivel_disturbance`` and ``torques``."""
    return {
        "path": path(result),
        "hitch_angle": hitch_angle(result),
        "swivel_disturbance": swivel_disturbance(result),
        "torques": torques(result),
    }


def replay(
    result: Result, path: str | os.PathLike[str] = "replay.html", open_browser: bool = False
) -> Path:
    """Writes the animated replay page of ``result`` to ``path`` — the same self-contained HTML
    as the CLI's replay.html (docs/replay.md) — atomically (a temporary file renamed), opens it in
    the default browser if ``open_browser``, and returns the path."""
    target = Path(path)
    page = result.replay_html()
    temp = target.with_name(f".{target.name}.ttmr-tmp-{os.getpid()}")
    try:
        temp.write_text(page, encoding="utf-8")
        os.replace(temp, target)
    finally:
        if temp.exists():
            temp.unlink()
    if open_browser:
        webbrowser.open(target.resolve().as_uri())
    return target


def animate(
    result: Result,
    path: str | os.PathLike[str] | None = None,
    fps: int = 20,
    speed: float = 1.0,
    dpi: float = 100.0,
) -> FuncAnimation:
    """A matplotlib animation of the run: the reference dashed, the traces of q and each n up to
    now, and the vehicle (outlines, wheels, drawbars, casters from :meth:`ttmr.Model.outlines`)
    at times ``speed / fps`` apart, with the time in the title. Saved to ``path`` if given:
    ``.gif`` through Pillow, ``.mp4`` through ffmpeg (where installed). In a notebook, show it
    with ``IPython.display.HTML(anim.to_jshtml())``. ``fps`` is a whole number of frames per
    second (as GIF and MP4 writers take it)."""
    if isinstance(fps, bool) or not isinstance(fps, int) or fps < 1:
        raise ValueError(f"fps = {fps!r} must be a whole number >= 1")
    if not (speed > 0 and math.isfinite(speed)):
        raise ValueError(f"speed = {speed} must be finite and > 0")
    plt = _pyplot()
    from matplotlib.animation import FuncAnimation

    model = Model(result.scenario)
    names = model.state_names
    missing = [name for name in names if name not in result]
    if missing:
        raise ValueError(f"the result has no column {missing[0]!r} of this vehicle's state")
    t = result["t"]
    if len(t) == 0:
        raise ValueError("the result has no samples")
    states = np.column_stack([result[name] for name in names])
    count = max(1, int(math.floor((t[-1] - t[0]) * fps / speed)) + 1)
    times = t[0] + np.arange(count) * speed / fps
    rows = np.minimum(np.searchsorted(t, times + 1e-9, side="right") - 1, len(t) - 1)

    # The figure takes the run's aspect (equal axes), within 2.4–6.4 in of height.
    spans = [
        np.nanmax(result["x_q"]) - np.nanmin(result["x_q"]),
        np.nanmax(result["y_q"]) - np.nanmin(result["y_q"]),
    ]
    ratio = (spans[1] + 3.0) / (spans[0] + 3.0) if np.all(np.isfinite(spans)) else 0.8
    fig, ax = plt.subplots(figsize=(6.4, min(6.4, max(2.4, 6.4 * ratio)) + 0.8), dpi=dpi)
    ax.set_aspect("equal")
    ax.set_xlabel("x [m]")
    ax.set_ylabel("y [m]")
    ax.grid(True, color="#eeeeee")
    if "x_ref" in result and np.any(np.isfinite(result["x_ref"])):
        ax.plot(result["x_ref"], result["y_ref"], "--", color=REFERENCE, linewidth=1.0, label="reference")
    traces = [("robot q", result["x_q"], result["y_q"], ROBOT)]
    for i in range(_trailer_count(result)):
        label = "trailer n" if _trailer_count(result) == 1 else f"trailer {i + 1} n"
        traces.append(
            (label, result[trailer_column("x_n", i)], result[trailer_column("y_n", i)], PALETTE[i % 4])
        )
    lines = [ax.plot([], [], color=color, linewidth=1.5, label=label)[0] for label, _, _, color in traces]
    # The whole run fixes the limits (with the vehicle's size as margin).
    xs = np.concatenate([x[np.isfinite(x)] for _, x, _, _ in traces])
    ys = np.concatenate([y[np.isfinite(y)] for _, _, y, _ in traces])
    first = model.outlines(states[0]) if np.all(np.isfinite(states[0])) else None
    margin = 1.0
    if first is not None:
        margin = float(np.ptp(np.vstack([first["robot"], *first["trailers"]]), axis=0).max())
    ax.set_xlim(xs.min() - margin, xs.max() + margin)
    ax.set_ylim(ys.min() - margin, ys.max() + margin)
    ax.legend(loc="upper right", fontsize=8)
    vehicle: list[Any] = []
    events = result.summary.get("events") or []

    def draw(k: int) -> list[Any]:
        row = int(rows[k])
        for artist in vehicle:
            artist.remove()
        vehicle.clear()
        for line, (_, x, y, _) in zip(lines, traces):
            line.set_data(x[: row + 1], y[: row + 1])
        state = states[row]
        if np.all(np.isfinite(state)):
            shapes = model.outlines(state)
            vehicle.extend(ax.fill(*shapes["robot"].T, facecolor=ROBOT, alpha=0.25, edgecolor=ROBOT))
            for i, outline in enumerate(shapes["trailers"]):
                color = PALETTE[i % len(PALETTE)]
                vehicle.extend(ax.fill(*outline.T, facecolor=color, alpha=0.25, edgecolor=color))
            for bar in shapes["drawbars"]:
                vehicle.extend(ax.plot(*bar.T, color="#555555", linewidth=1.5))
            for caster in shapes["casters"]:
                vehicle.extend(ax.plot(*caster.T, color="#555555", linewidth=1.2))
            for wheel in shapes["wheels"]:
                vehicle.extend(ax.plot(*wheel.T, color="#111111", linewidth=2.5))
        title = f"{_title(result, 'replay')}  t = {times[k]:.2f} s"
        passed = [e for e in events if e.get("t", math.inf) <= times[k] + 1e-9]
        if passed:
            title += f"  — {passed[0].get('kind', 'event')} at {passed[0]['t']:.2f} s"
        ax.set_title(title, fontsize=10)
        return [*lines, *vehicle]

    animation = FuncAnimation(fig, draw, frames=count, interval=1000.0 / fps, blit=False)
    if path is not None:
        target = Path(path)
        writer = "ffmpeg" if target.suffix.lower() == ".mp4" else "pillow"
        animation.save(str(target), writer=writer, fps=fps, dpi=dpi)
    return animation
