"""The figures of a run: the seed's Fig. 5-8 and the end-effector error.

- ``<variant>_joint_displacement.png``, ``_velocity.png``, ``_acceleration.png``
  (Fig. 5-7) for each variant;
- ``fig8_distance_force_arm_angle.png``: minimum distance with ``d_safe`` and
  ``d_lim``, total repulsive force, arm angle change, every variant on one figure,
  and what a paper reports for the run as black "paper" markers (:class:`Landmarks`);
- ``ee_error.png``: end-effector position error of every variant, emergency spans shaded.

A legend names each variant with what it changes (``A: M_N = 0.2, D_N = 1``) and
sits right of its axes, where it covers no curve. What the figures know of the
scenario beyond the logs (the variants' descriptions, its ``[paper]`` table) they
read from the run folder's ``scenario.toml``, the effective scenario the run
writes before anything else (:func:`run_notes`); the arguments ``labels`` and
``landmarks`` give them instead.
"""

from __future__ import annotations

import tomllib
from collections.abc import Mapping
from dataclasses import dataclass
from pathlib import Path
from typing import TYPE_CHECKING, Any

import numpy as np

from elbowroom.report.html import own_file
from elbowroom.report.trajectory import _pyplot, plot_joint_motion, save_png

if TYPE_CHECKING:
    from elbowroom.sim.log import SimLog

__all__ = ["Landmarks", "run_notes", "variant_label", "write_run_figures"]

#: Longest variant label in a legend (characters); longer ones end in "...".
MAX_LABEL = 48
#: How the paper's markers look: black diamonds edged white, above every curve.
_MARK = {"marker": "D", "ms": 7, "color": "black", "mec": "white", "mew": 1.0, "zorder": 6}


@dataclass(frozen=True)
class Landmarks:
    """What a paper reports for a run, for Fig. 8 to draw as labelled markers.

    Attributes:
        label: the markers' name in the legends ("paper").
        distance: ``(t [s], d [m])`` points of the minimum distance.
        min_distance: the closest the arm came [m] (a level: the paper gives no time).
        force_final: the settled repulsive force [N] (at the end of the run).
        arm_angle_change: the arm angle's turn [deg] (at the end of the run).
    """

    label: str = "paper"
    distance: tuple[tuple[float, float], ...] = ()
    min_distance: float | None = None
    force_final: float | None = None
    arm_angle_change: float | None = None

    @classmethod
    def from_table(cls, table: Mapping[str, Any]) -> Landmarks:
        """From a scenario's ``[paper]`` table (validated by
        :class:`~elbowroom.scenario.sections.PaperSection`; its keys are the metrics' names)."""

        def value(key: str) -> float | None:
            v = table.get(key)
            return None if v is None else float(v)

        return cls(
            label=str(table.get("label", "paper")),
            distance=tuple((float(t), float(d)) for t, d in table.get("distance_m", ())),
            min_distance=value("min_distance_m"),
            force_final=value("repulsive_force_final_N"),
            arm_angle_change=value("arm_angle_change_deg"),
        )


def _number(v: Any) -> str:
    return f"{v:g}" if isinstance(v, (int, float)) and not isinstance(v, bool) else "..."


def variant_label(name: str, entry: Mapping[str, Any]) -> str:
    """``A: M_N = 0.2, D_N = 1``: a ``[[variants]]`` entry's name and its description, or,
    without one, the keys its ``set`` changes (``avoidance.D_N`` shown as ``D_N``)."""
    text = str(entry.get("description") or "").strip()
    if not text:
        changes = entry.get("set") or {}
        text = ", ".join(f"{k.rsplit('.', 1)[-1]} = {_number(v)}" for k, v in changes.items())
    if not text:
        return name
    if len(text) > MAX_LABEL:
        text = text[: MAX_LABEL - 3].rstrip() + "..."
    return f"{name}: {text}"


def run_notes(run_dir: str | Path) -> tuple[dict[str, str], Landmarks | None]:
    """The variants' legend labels and the ``[paper]`` landmarks of the run folder's own
    ``scenario.toml``; ``({}, None)`` without one (or one that does not read as TOML)."""
    path = own_file(Path(run_dir), "scenario.toml")
    if path is None:
        return {}, None
    try:
        doc = tomllib.loads(path.read_text(encoding="utf-8"))
    except (OSError, UnicodeDecodeError, tomllib.TOMLDecodeError):
        return {}, None
    labels = {}
    for entry in doc.get("variants") or []:
        if isinstance(entry, dict) and isinstance(entry.get("name"), str):
            labels[entry["name"]] = variant_label(entry["name"], entry)
    paper = doc.get("paper")
    return labels, Landmarks.from_table(paper) if isinstance(paper, dict) else None


def _min_distance(log: SimLog) -> np.ndarray:
    d = np.asarray(log.d)
    if d.ndim != 2 or d.shape[1] == 0:
        return np.full(len(log.t), np.nan)
    return np.min(d, axis=1)


def _total_force(log: SimLog) -> np.ndarray:
    f = np.asarray(log.f_v)
    if f.ndim != 2 or f.shape[1] == 0:
        return np.zeros(len(log.t))
    return np.sum(f, axis=1)


def _emergency_spans(ax: Any, t: np.ndarray, flags: np.ndarray, color: str) -> None:
    flags = np.asarray(flags, dtype=bool)
    if not flags.any():
        return
    edges = np.diff(np.concatenate([[0], flags.astype(int), [0]]))
    for a, b in zip(np.where(edges == 1)[0], np.where(edges == -1)[0], strict=True):
        ax.axvspan(t[a], t[min(b, len(t) - 1)], color=color, alpha=0.12, lw=0)


def _legend_outside(ax: Any) -> None:
    """The axes' legend right of it (outside the plot: it covers no curve); none when no
    curve has a label (a run without variants)."""
    if not ax.get_legend_handles_labels()[0]:
        return
    ax.legend(fontsize=8, loc="upper left", bbox_to_anchor=(1.01, 1.0), borderaxespad=0.0)


#: Where a marker's value may be written, tried in order: offset [points], alignment.
_SIDES = (
    ((0, 9), "center", "bottom"),
    ((0, -9), "center", "top"),
    ((9, 6), "left", "bottom"),
    ((9, -6), "left", "top"),
    ((-9, 6), "right", "bottom"),
    ((-9, -6), "right", "top"),
)


def _crossings(ax: Any, box: Any, skip: Any) -> int:
    """How many of the axes' lines (``skip`` aside) pass through ``box`` (display units)."""
    from matplotlib.path import Path as MplPath

    hits = 0
    for line in ax.get_lines():
        if line is skip or len(line.get_xydata()) == 0:
            continue
        xy = line.get_transform().transform(line.get_xydata())
        xy = xy[np.all(np.isfinite(xy), axis=1)]
        if len(xy) > 1 and MplPath(xy).intersects_bbox(box, filled=False):
            hits += 1
    return hits


def _write_value(ax: Any, dot: Any, text: str) -> int:
    """``text`` beside the marker ``dot`` on the first side (:data:`_SIDES`, below first in
    the upper half of the axes) where it crosses no line and stays inside the axes (else
    where it crosses fewest); the number of lines it crosses."""
    renderer = ax.figure.canvas.get_renderer()
    frame = ax.get_window_extent(renderer)
    (t, y) = dot.get_xydata()[0]
    lo, hi = ax.get_ylim()
    sides = _SIDES if y < 0.5 * (lo + hi) else (_SIDES[1], _SIDES[0], *_SIDES[2:])
    best: tuple[int, Any] | None = None
    for offset, ha, va in sides:
        note = ax.annotate(
            text,
            (t, y),
            xytext=offset,
            textcoords="offset points",
            ha=ha,
            va=va,
            fontsize=8,
            zorder=7,
            bbox={"boxstyle": "round,pad=0.15", "fc": "white", "ec": "none", "alpha": 0.85},
        )
        box = note.get_window_extent(renderer)
        inside = (
            frame.x0 <= box.x0 and box.x1 <= frame.x1 and frame.y0 <= box.y0 <= box.y1 <= frame.y1
        )
        hits = _crossings(ax, box, dot) + (0 if inside else 100)
        if best is not None and hits >= best[0]:
            note.remove()
            continue
        if best is not None:
            best[1].remove()
        best = (hits, note)
        if hits == 0:
            break
    return best[0] if best is not None else 0


def _draw_landmarks(axes: Any, marks: Landmarks, t_end: float) -> list[tuple[Any, Any, str]]:
    """The paper's values on Fig. 8: timed distances where they are, the final force and
    arm angle at the end of the run, the closest distance as a level, one legend entry
    per axes naming them; the markers ``(axes, marker, value text)`` still to be labelled
    (:func:`_write_value`, once the figure is laid out)."""
    name = marks.label
    dist, force, angle = axes
    todo: list[tuple[Any, Any, str]] = []

    def dot(ax: Any, t: float, y: float, text: str) -> None:
        (line,) = ax.plot([t], [y], ls="none", **_MARK)
        todo.append((ax, line, text))

    if marks.distance:
        text = ", ".join(f"{1e3 * d:g} mm at {t:g} s" for t, d in marks.distance)
        dist.plot([], [], ls="none", label=f"{name}: {text}", **_MARK)
        for t, d in marks.distance:
            dot(dist, t, 1e3 * d, f"{1e3 * d:g} mm")
    if marks.min_distance is not None:
        level = 1e3 * marks.min_distance
        dist.axhline(level, color="black", ls="-.", lw=1.0, label=f"{name}: closest {level:g} mm")
    if marks.force_final is not None:
        force.plot([], [], ls="none", label=f"{name}: {marks.force_final:g} N at the end", **_MARK)
        dot(force, t_end, marks.force_final, f"{marks.force_final:g} N")
    if marks.arm_angle_change is not None:
        change = marks.arm_angle_change
        angle.plot([], [], ls="none", label=f"{name}: {change:+g}° turn", **_MARK)
        dot(angle, t_end, change, f"{change:+g}°")
    return todo


def write_run_figures(
    logs: Mapping[str, SimLog],
    out_dir: str | Path,
    title: str = "",
    d_safe: float | None = None,
    d_lim: float | None = None,
    *,
    labels: Mapping[str, str] | None = None,
    landmarks: Landmarks | None = None,
) -> list[Path]:
    """Write every figure of a run (one or more variants) into ``out_dir``; the paths.

    ``labels`` (variant -> legend text) and ``landmarks`` (drawn on Fig. 8) default to
    what the folder's ``scenario.toml`` says (:func:`run_notes`).
    """
    plt = _pyplot()
    out = Path(out_dir)
    out.mkdir(parents=True, exist_ok=True)
    if labels is None or landmarks is None:
        noted, marks = run_notes(out)
        labels = noted if labels is None else labels
        landmarks = marks if landmarks is None else landmarks
    paths: list[Path] = []
    for name, log in logs.items():
        prefix = f"{name}_joint" if len(logs) > 1 else "joint"
        paths += plot_joint_motion(
            np.asarray(log.t),
            np.asarray(log.q),
            np.asarray(log.dq),
            np.asarray(log.ddq),
            out,
            prefix=prefix,
            title=f"{title} {name}".strip(),
        )

    colors = plt.rcParams["axes.prop_cycle"].by_key()["color"]
    fig, axes = plt.subplots(3, 1, figsize=(10, 8.4), dpi=120, sharex=True, layout="constrained")
    t_end = 0.0
    for i, (name, log) in enumerate(logs.items()):
        c = colors[i % len(colors)]
        t = np.asarray(log.t)
        t_end = max(t_end, float(t[-1])) if len(t) else t_end
        label = labels.get(name, name)
        axes[0].plot(t, 1e3 * _min_distance(log), color=c, lw=1.6, label=label)
        axes[1].plot(t, _total_force(log), color=c, lw=1.6, label=label)
        psi = np.asarray(log.psi, dtype=float)
        if np.isfinite(psi).any():
            ok = np.isfinite(psi)
            change = np.full(len(t), np.nan)
            change[ok] = np.degrees(np.unwrap(psi[ok]) - psi[ok][0])
            axes[2].plot(t, change, color=c, lw=1.6, label=label)
        _emergency_spans(axes[0], t, np.asarray(log.emergency), c)
    if d_safe is not None:
        axes[0].axhline(1e3 * d_safe, color="0.4", ls="--", lw=1, label="d_safe")
    if d_lim is not None:
        axes[0].axhline(1e3 * d_lim, color="crimson", ls=":", lw=1.2, label="d_lim")
    values = _draw_landmarks(axes, landmarks, t_end) if landmarks is not None else []
    axes[0].set_ylabel("min distance to obstacles [mm]")
    axes[1].set_ylabel("repulsive force Σ f_v [N]")
    axes[2].set_ylabel("arm angle change [deg]")
    axes[2].set_xlabel("time [s]")
    for ax in axes:
        ax.grid(True, alpha=0.3)
        _legend_outside(ax)
    axes[0].set_title(
        f"{title} — distance, repulsive force, arm angle"
        if title
        else "distance, repulsive force, arm angle"
    )
    if values:
        fig.draw_without_rendering()  # the layout, so that the values find their free side
        for ax, dot, text in values:
            _write_value(ax, dot, text)
    paths.append(save_png(fig, out / "fig8_distance_force_arm_angle.png"))
    plt.close(fig)

    fig, ax = plt.subplots(figsize=(10, 3.8), dpi=120, layout="constrained")
    peak = max((float(np.nanmax(log.ee_error)) for log in logs.values() if len(log.t)), default=0.0)
    scale, unit = (1e6, "µm") if peak < 1e-4 else (1e3, "mm")
    for i, (name, log) in enumerate(logs.items()):
        c = colors[i % len(colors)]
        t = np.asarray(log.t)
        ax.plot(t, scale * np.asarray(log.ee_error), color=c, lw=1.6, label=labels.get(name, name))
        _emergency_spans(ax, t, np.asarray(log.emergency), c)
    ax.set_xlabel("time [s]")
    ax.set_ylabel(f"end-effector position error [{unit}]")
    ax.set_title(f"{title} — end-effector error" if title else "end-effector error")
    ax.grid(True, alpha=0.3)
    _legend_outside(ax)
    paths.append(save_png(fig, out / "ee_error.png"))
    plt.close(fig)
    return paths
