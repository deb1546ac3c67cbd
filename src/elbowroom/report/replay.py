"""The 3D replay: one self-contained, offline HTML page per run (``replay.html``).

:func:`write_replay` samples every variant's log at ``fps`` frames per second
of simulated time and writes a page that draws, with a small hand-written
canvas renderer (no WebGL, no library, no network request; it works from
``file://``):

- the arm as its collision capsules (what the distances are measured against),
  joints as spheres; the obstacles where they are at that time (spheres,
  capsules, boxes; point clouds as points);
- for each obstacle the closest-point segment (obstacle -> arm), coloured by
  distance (green ``d >= d_safe``, amber ``d_lim < d < d_safe``, red ``d <= d_lim``),
  and the repulsive force ``F_j = f_v(d_j) n_j`` as an arrow at the arm's
  closest point, its length proportional to ``f_v`` (the legend gives the scale);
- the end-effector reference path ``x_d`` and the path the end effector took;
- play/pause, a time slider, playback speed, variants side by side or one at a
  time, layer toggles, and an orbit camera framing the workspace (drag to
  turn, shift-drag to pan, wheel to zoom, double-click to reset).

``f_v`` is the logged force when the controller saw the true obstacles (no
camera); otherwise the law of the run's :class:`~elbowroom.control.config.Avoidance`
applied to the true distances. The page reads ``#t=1.5&variant=A&autoplay=0``
from its URL and exposes ``window.replay`` (``setTime``, ``play``, ``pause``,
``setLayers``, ``setMode``, ``info``) for scripted use.
"""

from __future__ import annotations

import base64
import html
import json
import math
from collections.abc import Mapping, Sequence
from pathlib import Path
from typing import TYPE_CHECKING, Any, NamedTuple, TypeAlias

import numpy as np

from elbowroom.errors import InputError

if TYPE_CHECKING:
    from elbowroom.control.config import Avoidance
    from elbowroom.obstacles import Obstacle
    from elbowroom.robot.model import Robot
    from elbowroom.sim.log import SimLog
    from elbowroom.sim.run import RunResult, VariantRun

__all__ = [
    "DEFAULT_FPS",
    "ReplaySource",
    "replay_data",
    "replay_html",
    "replay_sources",
    "write_replay",
]

#: Frames per second of simulated time (the page interpolates between frames).
DEFAULT_FPS = 30.0
#: At most this many points of a point cloud are drawn (evenly subsampled).
MAX_CLOUD_POINTS = 3000


class ReplaySource(NamedTuple):
    """What one replayed run needs: its log, the robot and obstacles it ran with.

    Attributes:
        log: the run's :class:`~elbowroom.sim.log.SimLog` (``q``, ``t``, ``x``, ``x_d``, ``f_v``, ...).
        robot: the robot whose capsules are drawn.
        obstacles: the true obstacles (their motion is replayed).
        avoidance: the repulsive law's parameters (``d_safe``, ``d_lim``, ``K``), or None.
    """

    log: SimLog
    robot: Robot
    obstacles: tuple[Obstacle, ...] = ()
    avoidance: Avoidance | None = None


#: What :func:`write_replay` takes: a :class:`~elbowroom.sim.run.RunResult`, one
#: :class:`~elbowroom.sim.run.VariantRun`, a :class:`ReplaySource`, or ``{name: either}``.
ReplayInput: TypeAlias = (
    "RunResult | VariantRun | ReplaySource | Mapping[str, VariantRun | ReplaySource]"
)


def _from_variant(run: VariantRun) -> ReplaySource:
    s = run.setup
    return ReplaySource(run.log, s.robot, tuple(s.obstacles), s.control.avoidance)


def _as_source(name: str, item: object) -> ReplaySource:
    from elbowroom.sim.run import VariantRun

    if isinstance(item, ReplaySource):
        return item
    if isinstance(item, VariantRun):
        return _from_variant(item)
    raise InputError(f"runs[{name!r}]", item, "expected a VariantRun or a ReplaySource")


def replay_sources(result_or_runs: ReplayInput) -> dict[str, ReplaySource]:
    """The runs to replay, by name, from any accepted input (see :func:`write_replay`)."""
    from elbowroom.sim.run import RunResult, VariantRun

    item: object = result_or_runs
    if isinstance(item, RunResult):
        item = item.runs
    if isinstance(item, ReplaySource):
        return {"run": item}
    if isinstance(item, VariantRun):
        return {item.name: _from_variant(item)}
    if isinstance(item, Mapping):
        out = {str(k): _as_source(str(k), v) for k, v in item.items()}
        if out:
            return out
    raise InputError(
        "runs",
        result_or_runs,
        "expected a RunResult, a VariantRun, a ReplaySource or a non-empty {name: run} mapping",
    )


# ------------------------------------------------------------------ sampling
def _b64(a: np.ndarray) -> str:
    """Little-endian float32 bytes of ``a``, base64 (NaN and inf kept)."""
    return base64.b64encode(np.ascontiguousarray(a, dtype="<f4").tobytes()).decode("ascii")


def _rows(log: SimLog) -> int:
    """Rows with a finite ``q`` from the start (a run that stopped early keeps the rest)."""
    T = min(int(log.steps) if log.steps else len(log.t), len(log.t), len(log.q))
    if T == 0:
        return 0
    ok = np.isfinite(np.asarray(log.q[:T])).all(axis=1)
    bad = np.flatnonzero(~ok)
    return int(bad[0]) if bad.size else T


def _frame_rows(log: SimLog, rows: int, fps: float) -> np.ndarray:
    t = np.asarray(log.t[:rows], dtype=float)
    t0, t1 = float(t[0]), float(t[-1])
    times = t0 + np.arange(math.floor((t1 - t0) * fps + 1e-9) + 1) / fps
    idx = np.searchsorted(t, times - 0.5 * log.period)
    idx = np.clip(idx, 0, rows - 1)
    if idx[-1] != rows - 1:
        idx = np.append(idx, rows - 1)
    return np.unique(idx)


def _shape_json(obstacle: Obstacle, max_points: int) -> dict[str, Any]:
    from elbowroom.geometry.shapes import Box, Capsule, PointCloud, Sphere

    s = obstacle.shape
    out: dict[str, Any] = {"name": obstacle.name}
    if isinstance(s, Sphere):
        out.update(kind="sphere", center=s.center.tolist(), radius=float(s.radius))
    elif isinstance(s, Capsule):
        out.update(kind="capsule", a=s.a.tolist(), b=s.b.tolist(), radius=float(s.radius))
    elif isinstance(s, Box):
        out.update(
            kind="box", center=s.center.tolist(), half=s.half_extents.tolist(), R=s.R.tolist()
        )
    elif isinstance(s, PointCloud):
        pts = np.asarray(s.points, dtype=float).reshape(-1, 3)
        if len(pts) > max_points:
            pts = pts[np.linspace(0, len(pts) - 1, max_points).astype(int)]
        out.update(kind="cloud", count=len(pts), points=_b64(pts))
    return out


def _shape_extent(obstacle: Obstacle) -> np.ndarray:
    """Points (k, 3) bounding the home shape (for framing the camera)."""
    from elbowroom.geometry.shapes import Box, Capsule, PointCloud, Sphere

    s = obstacle.shape
    if isinstance(s, Sphere):
        return np.array([s.center - s.radius, s.center + s.radius])
    if isinstance(s, Capsule):
        return np.array([np.minimum(s.a, s.b) - s.radius, np.maximum(s.a, s.b) + s.radius])
    if isinstance(s, Box):
        return np.asarray(s.corners())
    if isinstance(s, PointCloud) and len(s.points):
        pts = np.asarray(s.points, dtype=float)
        return np.array([pts.min(axis=0), pts.max(axis=0)])
    return np.zeros((0, 3))


def _joint_spheres(robot: Robot, q0: np.ndarray, q1: np.ndarray) -> tuple[list[int], list[float]]:
    """Links whose frame origin is a distinct joint location, and a radius for each."""
    from elbowroom.proximity import arm_geometry

    geo = arm_geometry(robot)
    P0 = robot.link_poses(q0)[:, :3, 3]
    P1 = robot.link_poses(q1)[:, :3, 3]
    A, B, R = geo.capsules_world(q0)
    keep: list[int] = []
    radii: list[float] = []
    for i in range(len(P0) - 1):  # the last frame is the flange: no joint there
        if any(
            np.linalg.norm(P0[i] - P0[j]) < 1e-6 and np.linalg.norm(P1[i] - P1[j]) < 1e-6
            for j in keep
        ):
            continue
        near = [
            R[c]
            for c in range(len(R))
            if min(np.linalg.norm(A[c] - P0[i]), np.linalg.norm(B[c] - P0[i])) < 0.02
        ]
        if not near:
            continue
        keep.append(i)
        radii.append(1.15 * float(max(near)))
    return keep, radii


def _variant_data(name: str, src: ReplaySource, fps: float, max_points: int) -> dict[str, Any]:
    from elbowroom.obstacles import ObstacleSet
    from elbowroom.proximity import ArmGeometry

    log, robot = src.log, src.robot
    rows = _rows(log)
    if rows == 0:
        raise InputError(f"runs[{name!r}]", name, "has no logged step to replay")
    idx = _frame_rows(log, rows, fps)
    F = len(idx)
    geo = ArmGeometry(robot)
    k = geo.k
    obstacles = tuple(src.obstacles)
    m = len(obstacles)
    oset = ObstacleSet(obstacles) if m else None
    q_all = np.asarray(log.q, dtype=float)
    joint_links, joint_radius = _joint_spheres(robot, q_all[idx[0]], q_all[idx[F // 2]])
    caps = np.zeros((F, k, 6))
    joints = np.zeros((F, len(joint_links), 3))
    offset = np.zeros((F, m, 3))
    pa = np.full((F, m, 3), np.nan)
    po = np.full((F, m, 3), np.nan)
    force = np.zeros((F, m, 3))
    dist = np.full((F, m), np.nan)
    f_v = np.asarray(log.f_v)
    law: Any = None
    force_source = "none"
    if m and f_v.ndim == 2 and f_v.shape[1] == m:
        force_source = "log"
    elif m and src.avoidance is not None and src.avoidance.enabled:
        from elbowroom.control.potential import RepulsiveLaw

        a = src.avoidance
        law = RepulsiveLaw(a.d_safe, a.d_lim, K=a.K, f_max=None if a.K is not None else a.f_max)
        force_source = "law"
    for i, row in enumerate(idx):
        q = q_all[row]
        t = float(log.t[row])
        A, B, _ = geo.capsules_world(q)
        caps[i, :, :3] = A
        caps[i, :, 3:] = B
        if joint_links:
            joints[i] = robot.link_poses(q)[joint_links, :3, 3]
        if oset is None:
            continue
        prox = geo.query(q, oset, t)
        offset[i] = oset.offsets(t)[0]
        pa[i], po[i] = prox.point_arm, prox.point_obstacle
        d = np.asarray(prox.distance, dtype=float)
        dist[i] = np.where(np.isfinite(d), d, np.nan)
        if force_source == "log":
            mag = np.asarray(f_v[row], dtype=float)
        elif law is not None:
            mag = np.asarray(law.force(np.where(np.isfinite(d), d, np.inf)), dtype=float)
        else:
            mag = np.zeros(m)
        vec = np.nan_to_num(mag[:, None] * prox.normal)
        force[i] = vec
    fnorm = np.linalg.norm(force, axis=2).sum(axis=1) if m else np.zeros(F)
    if fnorm.max() > 0:
        peak = int(np.argmax(fnorm))
    elif m and np.isfinite(dist).any():
        peak = int(np.nanargmin(np.where(np.isfinite(dist), dist, np.inf).min(axis=1)))
    else:
        peak = F - 1
    normal = None
    if m and np.isfinite(pa[peak]).all() and np.isfinite(po[peak]).all():
        j = int(np.argmax(np.where(np.isfinite(dist[peak]), -dist[peak], -np.inf)))
        gap = pa[peak, j] - po[peak, j]
        if np.linalg.norm(gap) > 1e-9:
            normal = gap / np.linalg.norm(gap)
    x = np.asarray(log.x, dtype=float)
    x_d = np.asarray(log.x_d, dtype=float)
    ee = x[idx, :3, 3] if x.ndim == 3 else np.full((F, 3), np.nan)
    ref = x_d[idx, :3, 3] if x_d.ndim == 3 else np.full((F, 3), np.nan)
    avoid = src.avoidance
    return {
        "name": name,
        "frames": F,
        "t": _b64(np.asarray(log.t, dtype=float)[idx]),
        "caps": _b64(caps),
        "radius": [float(c.radius) for c in geo.capsules],
        "link": [int(c.link) for c in geo.capsules],
        "joints": _b64(joints),
        "joint_radius": joint_radius,
        "obstacles": [_shape_json(o, max_points) for o in obstacles],
        "offset": _b64(offset),
        "pa": _b64(pa),
        "po": _b64(po),
        "force": _b64(force),
        "d": _b64(dist),
        "ee": _b64(ee),
        "ref": _b64(ref),
        "emergency": _b64(np.asarray(log.emergency, dtype=float)[idx]),
        "d_safe": None if avoid is None else float(avoid.d_safe),
        "d_lim": None if avoid is None else float(avoid.d_lim),
        "force_source": force_source,
        "robot": robot.name,
        "controller": log.controller,
        "plant": log.plant,
        "error": log.error,
        "_fit": _fit_points(caps, np.asarray(geo.radius), obstacles, offset, ee, ref),
        "_fmax": float(np.nanmax(np.linalg.norm(force, axis=2), initial=0.0)),
        "_hint": (caps[peak, :, :3], caps[peak, :, 3:], normal, float(fnorm[peak])),
    }


def _auto_view(hints: Sequence[Any], center: np.ndarray) -> tuple[float, float]:
    """Azimuth, elevation [deg] that show the arm's links broadside and the closest-point
    normal across the screen, the camera on the far side of the workspace from the base."""
    A, B, normal, _ = max(hints, key=lambda h: (h[2] is not None, h[3]))
    el = math.radians(25.0)
    ch = np.asarray(center[:2], dtype=float)
    ch = ch / np.linalg.norm(ch) if np.linalg.norm(ch) > 1e-9 else np.zeros(2)
    best, best_az = -math.inf, -60.0
    spreads = []
    azs = np.arange(-180.0, 180.0, 10.0)
    for az in np.radians(azs):
        back = np.array([math.cos(el) * math.cos(az), math.cos(el) * math.sin(az), math.sin(el)])
        spreads.append(float(np.linalg.norm(np.cross(B - A, back), axis=1).sum()))
    top = max(spreads) or 1.0
    for az_deg, spread in zip(azs, spreads, strict=True):
        az = math.radians(float(az_deg))
        back = np.array([math.cos(el) * math.cos(az), math.cos(el) * math.sin(az), math.sin(el)])
        across = 0.0 if normal is None else math.sqrt(max(0.0, 1.0 - float(normal @ back) ** 2))
        front = max(0.0, float(back[:2] @ ch) / math.cos(el))
        score = 1.5 * spread / top + across + 0.8 * front
        if score > best + 1e-9:
            best, best_az = score, float(az_deg)
    return best_az, 25.0


def _fit_points(
    caps: np.ndarray,
    radius: np.ndarray,
    obstacles: Sequence[Obstacle],
    offset: np.ndarray,
    ee: np.ndarray,
    ref: np.ndarray,
    samples: int = 24,
) -> np.ndarray:
    """Balls ``(x, y, z, r)`` (N, 4) [m] the camera keeps in view: the capsule ends (with
    their joint spheres) at a few frames, the obstacles along their motion, the paths, the base."""
    F = caps.shape[0]
    rows = np.unique(np.linspace(0, F - 1, min(F, samples)).astype(int))
    balls = [np.zeros((1, 4))]

    def add(points: np.ndarray, r: np.ndarray | float) -> None:
        pts = np.asarray(points, dtype=float).reshape(-1, 3)
        rr = np.broadcast_to(np.asarray(r, dtype=float), (len(pts),))
        balls.append(np.column_stack([pts, rr]))

    if caps.size:
        ends = caps[rows].reshape(len(rows), -1, 2, 3)  # (s, k, 2, 3)
        add(ends, np.repeat(np.tile(1.15 * radius, len(rows)), 2))
    for j, o in enumerate(obstacles):
        ext = _shape_extent(o)
        if len(ext):
            c, h = (
                0.5 * (ext.min(axis=0) + ext.max(axis=0)),
                0.5 * (ext.max(axis=0) - ext.min(axis=0)),
            )
            add(c + offset[rows, j], float(np.linalg.norm(h)))
    for p in (ee, ref):
        ok = p[rows][np.isfinite(p[rows]).all(axis=1)]
        if len(ok):
            add(ok, 0.0)
    return np.vstack(balls)


def replay_data(
    result_or_runs: ReplayInput,
    *,
    fps: float = DEFAULT_FPS,
    title: str = "",
    view: tuple[float, float] | None = None,
    max_points: int = MAX_CLOUD_POINTS,
) -> dict[str, Any]:
    """The page's scene as a JSON-ready dict: per variant, frame arrays as base64 float32.

    Frame arrays (``F`` frames; ``k`` capsules, ``m`` obstacles, ``J`` joint spheres):
    ``t`` (F,) [s], ``caps`` (F, k, 6) capsule ends ``a, b`` [m], ``joints`` (F, J, 3),
    ``offset`` (F, m, 3) obstacle translation from its home shape [m], ``pa``/``po``
    (F, m, 3) closest points on the arm / obstacle [m], ``force`` (F, m, 3) ``F_j`` [N],
    ``d`` (F, m) [m], ``ee``/``ref`` (F, 3) actual / desired end-effector position [m],
    ``emergency`` (F,) 0/1.
    """
    if not (isinstance(fps, (int, float)) and math.isfinite(fps) and 1.0 <= fps <= 240.0):
        raise InputError("fps", fps, "expected frames per second of simulated time in [1, 240]")
    sources = replay_sources(result_or_runs)
    variants = [_variant_data(name, src, float(fps), max_points) for name, src in sources.items()]
    fit = np.vstack([v.pop("_fit") for v in variants])
    lo = (fit[:, :3] - fit[:, 3:]).min(axis=0)
    hi = (fit[:, :3] + fit[:, 3:]).max(axis=0)
    fmax = max(float(v.pop("_fmax")) for v in variants)
    hints = [v.pop("_hint") for v in variants]
    size = float(np.linalg.norm(hi - lo))
    from elbowroom import __version__

    az, el = view if view is not None else _auto_view(hints, 0.5 * (lo + hi))
    duration = max(float(np.frombuffer(base64.b64decode(v["t"]), "<f4")[-1]) for v in variants)
    return {
        "title": title,
        "version": __version__,
        "fps": float(fps),
        "duration": duration,
        "bounds": [lo.tolist(), hi.tolist()],
        "fit": np.round(fit, 3).reshape(-1).tolist(),
        "force_peak": fmax,
        # arrow length [m] per newton: the largest force draws 25 % of the scene's diagonal
        "force_scale": 0.25 * size / fmax if fmax > 0 else 0.0,
        "view": [float(az), float(el)],
        "variants": variants,
    }


def replay_html(
    result_or_runs: ReplayInput,
    *,
    fps: float = DEFAULT_FPS,
    title: str = "",
    view: tuple[float, float] | None = None,
) -> str:
    """The replay page as one HTML string (see :func:`write_replay`)."""
    data = replay_data(result_or_runs, fps=fps, title=title, view=view)
    blob = json.dumps(data, separators=(",", ":"), allow_nan=False).replace("</", "<\\/")
    head = html.escape(title or "elbowroom replay")
    return (
        _PAGE.replace("%%TITLE%%", head)
        .replace("%%CSS%%", _CSS)
        .replace("%%JS%%", _JS)
        .replace("%%DATA%%", blob)
    )


def write_replay(
    result_or_runs: ReplayInput,
    path: str | Path,
    *,
    fps: float = DEFAULT_FPS,
    title: str | None = None,
    view: tuple[float, float] | None = None,
) -> Path:
    """Write the self-contained replay page; returns its path.

    Args:
        result_or_runs: a :class:`~elbowroom.sim.run.RunResult` (every variant), one
            :class:`~elbowroom.sim.run.VariantRun`, a :class:`ReplaySource`, or a
            mapping ``{name: VariantRun | ReplaySource}``.
        path: the ``.html`` file to write, or a folder (``<folder>/replay.html``).
        fps: frames per second of simulated time kept in the page, in [1, 240]
            (30: a 9 s run of the seven-joint arm is about 100 kB per variant).
        title: page title (default: the scenario's name for a RunResult).
        view: initial camera ``(azimuth, elevation)`` [deg] about the workspace centre.

    Raises:
        InputError: nothing to replay (no run, or a run without any logged step), or a bad ``fps``.
    """
    p = Path(path)
    if p.is_dir() or not p.suffix:
        p = p / "replay.html"
    if title is None:
        sc = getattr(result_or_runs, "scenario", None)
        title = str(getattr(sc, "name", "") or "") if sc is not None else ""
    text = replay_html(result_or_runs, fps=fps, title=title, view=view)
    p.parent.mkdir(parents=True, exist_ok=True)
    p.write_text(text, encoding="utf-8")
    return p


# ------------------------------------------------------------------- the page
_PAGE = """<!doctype html>
<html lang="en"><head><meta charset="utf-8">
<meta name="viewport" content="width=device-width, initial-scale=1">
<title>%%TITLE%%</title>
<style>%%CSS%%</style></head>
<body>
<div id="top"><b id="title"></b><span id="meta"></span></div>
<div id="views"></div>
<div id="bar">
<button id="play" title="play / pause (space)">&#9654;</button>
<input id="slider" type="range" min="0" max="1000" step="1" value="0" aria-label="time">
<span id="clock"></span>
<select id="speed" title="playback speed"><option value="0.25">0.25&times;</option>
<option value="0.5">0.5&times;</option><option value="1" selected>1&times;</option>
<option value="2">2&times;</option><option value="4">4&times;</option></select>
<select id="mode" title="variants"></select>
<span id="layers"></span>
<button id="reset" title="reset the camera (double-click a view)">reset view</button>
</div>
<div id="legend"></div>
<script type="application/json" id="scene-data">%%DATA%%</script>
<script>%%JS%%</script>
</body></html>
"""

_CSS = """
html,body{margin:0;height:100%;font:13px/1.35 system-ui,-apple-system,"Segoe UI",Roboto,sans-serif;
color:#1d2733;background:#eef1f5}
body{display:flex;flex-direction:column}
#top{padding:6px 12px;display:flex;gap:14px;align-items:baseline}
#top b{font-size:15px}#meta{color:#5b6878}
#views{flex:1;display:grid;gap:6px;padding:0 6px;min-height:240px}
.view{position:relative;background:linear-gradient(#fbfcfe,#dfe5ec);border-radius:6px;
overflow:hidden;box-shadow:0 1px 3px #0002}
.view canvas{position:absolute;inset:0;width:100%;height:100%;cursor:grab;touch-action:none}
.hud{position:absolute;left:10px;top:8px;pointer-events:none;background:#ffffffc8;
padding:4px 8px;border-radius:4px;font-variant-numeric:tabular-nums}
.hud b{font-size:14px;margin-right:6px}
.emg{display:inline-block;margin-left:6px;padding:0 6px;border-radius:3px;background:#d32f2f;
color:#fff;font-weight:600}
#bar{display:flex;flex-wrap:wrap;gap:8px;align-items:center;padding:6px 12px}
#slider{flex:1;min-width:160px}
#clock{font-variant-numeric:tabular-nums;min-width:110px}
#layers label{margin-right:8px;white-space:nowrap}
button,select{font:inherit}
#legend{padding:0 12px 8px;color:#3d4957;display:flex;flex-wrap:wrap;gap:14px}
.sw{display:inline-block;width:14px;height:10px;border-radius:2px;margin-right:4px;
vertical-align:middle}
"""

_JS = r"""
"use strict";
(function(){
const S=JSON.parse(document.getElementById("scene-data").textContent);
function f32(b){const s=atob(b),n=s.length,u=new Uint8Array(n);for(let i=0;i<n;i++)u[i]=s.charCodeAt(i);
return new Float32Array(u.buffer);}
const V=S.variants.map(v=>{const o=Object.assign({},v);
for(const k of["t","caps","joints","offset","pa","po","force","d","ee","ref","emergency"])o[k]=f32(v[k]);
o.k=v.radius.length;o.m=v.obstacles.length;o.J=v.joint_radius.length;
o.clouds=v.obstacles.map(s=>s.kind==="cloud"?f32(s.points):null);return o;});
const ARM=[[74,111,165],[96,125,139],[61,90,140],[120,144,156]],JOINT=[84,96,112],OBST=[232,119,34],
GREEN="#2e7d32",AMBER="#f9a825",RED="#d32f2f",FORCE="#8e24aa",REF="#2f9e8f",TRAIL="#1f4e9c";
const layers={arm:true,obstacles:true,distance:true,force:true,path:true,trail:true,ground:true,hud:true};
let t=0,playing=false,last=null,speed=1,mode="*";
const lo=S.bounds[0],hi=S.bounds[1],center=[0,1,2].map(i=>0.5*(lo[i]+hi[i]));
const diag=Math.hypot(hi[0]-lo[0],hi[1]-lo[1],hi[2]-lo[2])||1;
const FOV=35*Math.PI/180,FIT=[];for(let i=0;i<S.fit.length;i+=4)FIT.push(S.fit.slice(i,i+4));
function home(){return{az:S.view[0]*Math.PI/180,el:S.view[1]*Math.PI/180,zoom:1,pan:[0,0,0]};}
let cam=home();
const $=id=>document.getElementById(id);
$("title").textContent=S.title||"elbowroom replay";
const desc=v=>v.robot+" \u00b7 "+v.controller+" \u00b7 "+v.plant+" plant",same=V.every(v=>desc(v)===desc(V[0]));
$("meta").textContent=(same?desc(V[0]):V.map(v=>v.name+": "+desc(v)).join(" | "))+
V.filter(v=>v.error).map(v=>" | "+v.name+" stopped: "+v.error).join("")+" \u00b7 elbowroom "+S.version;
// ---------------------------------------------------------------- vectors
const sub=(a,b)=>[a[0]-b[0],a[1]-b[1],a[2]-b[2]],add=(a,b)=>[a[0]+b[0],a[1]+b[1],a[2]+b[2]];
const mul=(a,s)=>[a[0]*s,a[1]*s,a[2]*s],dot=(a,b)=>a[0]*b[0]+a[1]*b[1]+a[2]*b[2];
const cross=(a,b)=>[a[1]*b[2]-a[2]*b[1],a[2]*b[0]-a[0]*b[2],a[0]*b[1]-a[1]*b[0]];
const norm=a=>{const n=Math.hypot(a[0],a[1],a[2])||1;return[a[0]/n,a[1]/n,a[2]/n];};
const fin=a=>isFinite(a[0])&&isFinite(a[1])&&isFinite(a[2]);
function rgb(c,s){const f=x=>Math.max(0,Math.min(255,Math.round(s>0?x+(255-x)*s:x*(1+s))));
return"rgb("+f(c[0])+","+f(c[1])+","+f(c[2])+")";}
// --------------------------------------------------------------- sampling
function frameAt(v,time){const T=v.t,F=T.length;if(F<2||time<=T[0])return[0,0];
if(time>=T[F-1])return[F-1,0];let a=0,b=F-1;while(b-a>1){const c=(a+b)>>1;if(T[c]<=time)a=c;else b=c;}
return[a,(time-T[a])/(T[b]-T[a])];}
function vec(arr,stride,off,i,fr,F){const p=i*stride+off,out=[arr[p],arr[p+1],arr[p+2]];
if(fr>0&&i+1<F){const q=p+stride;for(let j=0;j<3;j++)out[j]+=(arr[q+j]-out[j])*fr;}return out;}
function scal(arr,stride,off,i,fr,F){let x=arr[i*stride+off];
if(fr>0&&i+1<F)x+=(arr[(i+1)*stride+off]-x)*fr;return x;}
// ------------------------------------------------------------------ views
const views=[];
function buildViews(){const box=$("views");box.innerHTML="";views.length=0;
const list=mode==="*"?V:V.filter(v=>v.name===mode);
box.style.gridTemplateColumns="repeat("+Math.min(list.length,3)+",1fr)";
for(const v of list){const div=document.createElement("div");div.className="view";
const c=document.createElement("canvas"),hud=document.createElement("div");hud.className="hud";
div.appendChild(c);div.appendChild(hud);box.appendChild(div);views.push({v,c,hud,div});attach(c);}
render();}
function camera(W,H){const ce=Math.cos(cam.el),back=[ce*Math.cos(cam.az),ce*Math.sin(cam.az),Math.sin(cam.el)];
const f=mul(back,-1),r=norm(cross(f,[0,0,1])),u=cross(r,f),tv=Math.tan(FOV/2),th=tv*W/H;
const fitD=tg=>{let D=0;for(const c of FIT){const d=sub(c,tg),z=dot(d,f)-c[3];
D=Math.max(D,(Math.abs(dot(d,r))+c[3])/th-z,(Math.abs(dot(d,u))+c[3])/tv-z);}return D;};
let tg=center,D=fitD(tg);const e0=add(tg,mul(back,D));let x0=1e9,x1=-1e9,y0=1e9,y1=-1e9;
for(const c of FIT){const d=sub(c,e0),z=dot(d,f);if(z<1e-6)continue;const sx=dot(d,r)/z,sy=dot(d,u)/z,sr=c[3]/z;
x0=Math.min(x0,sx-sr);x1=Math.max(x1,sx+sr);y0=Math.min(y0,sy-sr);y1=Math.max(y1,sy+sr);}
if(x1>x0){tg=add(tg,add(mul(r,0.5*(x0+x1)*D),mul(u,0.5*(y0+y1)*D)));D=fitD(tg);}
const dist=1.04*D/cam.zoom,eye=add(add(tg,cam.pan),mul(back,dist)),Fp=0.5*H/tv;
return{eye,f,r,u,W,H,Fp,dist,light:norm(add(add(mul(u,0.6),mul(r,-0.45)),mul(f,-0.65))),
p(x){const d=sub(x,eye),z=dot(d,f);return[W/2+dot(d,r)*Fp/z,H/2-dot(d,u)*Fp/z,z];}};}
// ------------------------------------------------------------ primitives
function capsule(L,C,a,b,rad,col,alpha,pieces){const A=C.p(a),B=C.p(b);if(A[2]<1e-3||B[2]<1e-3)return;
let nx=-(B[1]-A[1]),ny=B[0]-A[0];const nl=Math.hypot(nx,ny);
if(nl<1e-9){nx=-0.7071;ny=-0.7071;}else{nx/=nl;ny/=nl;if(nx+ny>0){nx=-nx;ny=-ny;}}
const n=Math.max(1,pieces);
for(let i=0;i<n;i++){const s0=i===0?0:(i-0.02)/n,s1=i===n-1?1:(i+1.02)/n,capA=i===0,capB=i===n-1;
const pa=add(a,mul(sub(b,a),s0)),pb=add(a,mul(sub(b,a),s1));
const P=C.p(pa),Q=C.p(pb),ra=rad*C.Fp/P[2],rb=rad*C.Fp/Q[2];
L.push({z:0.5*(P[2]+Q[2]),draw(g){const mx=0.5*(P[0]+Q[0]),my=0.5*(P[1]+Q[1]),R=0.5*(ra+rb);
const gr=g.createLinearGradient(mx+nx*R,my+ny*R,mx-nx*R,my-ny*R);
gr.addColorStop(0,rgb(col,0.55));gr.addColorStop(0.4,rgb(col,0));gr.addColorStop(1,rgb(col,-0.5));
g.globalAlpha=alpha;g.fillStyle=gr;g.beginPath();
const q=[[P[0]+nx*ra,P[1]+ny*ra],[Q[0]+nx*rb,Q[1]+ny*rb],[Q[0]-nx*rb,Q[1]-ny*rb],[P[0]-nx*ra,P[1]-ny*ra]];
const area=(q[1][0]-q[0][0])*(q[2][1]-q[0][1])-(q[2][0]-q[0][0])*(q[1][1]-q[0][1]);
if(area<0)q.reverse();g.moveTo(q[0][0],q[0][1]);for(let j=1;j<4;j++)g.lineTo(q[j][0],q[j][1]);g.closePath();
if(capA){g.moveTo(P[0]+ra,P[1]);g.arc(P[0],P[1],ra,0,2*Math.PI);}
if(capB){g.moveTo(Q[0]+rb,Q[1]);g.arc(Q[0],Q[1],rb,0,2*Math.PI);}
g.fill("nonzero");g.globalAlpha=1;}});}}
function sphere(L,C,c,rad,col,alpha,outline){const P=C.p(c);if(P[2]<1e-3)return;const R=rad*C.Fp/P[2];
L.push({z:P[2],draw(g){const gr=g.createRadialGradient(P[0]-0.35*R,P[1]-0.4*R,0.08*R,P[0],P[1],R);
gr.addColorStop(0,rgb(col,0.6));gr.addColorStop(0.55,rgb(col,0));gr.addColorStop(1,rgb(col,-0.45));
g.globalAlpha=alpha;g.fillStyle=gr;g.beginPath();g.arc(P[0],P[1],R,0,2*Math.PI);g.fill();
if(outline){g.strokeStyle=rgb(col,-0.6);g.lineWidth=1;g.stroke();}g.globalAlpha=1;}});}
function box(L,C,s,off,col,alpha){const c=add(s.center,off),R=s.R,h=s.half;
const ax=[0,1,2].map(i=>[R[0][i],R[1][i],R[2][i]]);
for(let i=0;i<3;i++)for(const sg of[-1,1]){const n=mul(ax[i],sg),fc=add(c,mul(n,h[i]));
if(dot(n,sub(C.eye,fc))<=0)continue;const j=(i+1)%3,k=(i+2)%3;
const pts=[[1,1],[1,-1],[-1,-1],[-1,1]].map(([p,q])=>C.p(add(fc,add(mul(ax[j],p*h[j]),mul(ax[k],q*h[k])))));
if(pts.some(P=>P[2]<1e-3))continue;const sh=0.55*Math.max(0,dot(n,C.light))-0.35;
L.push({z:C.p(fc)[2],draw(g){g.globalAlpha=alpha;g.fillStyle=rgb(col,sh);g.beginPath();g.moveTo(pts[0][0],pts[0][1]);
for(let q=1;q<4;q++)g.lineTo(pts[q][0],pts[q][1]);g.closePath();g.fill();g.strokeStyle=rgb(col,-0.55);
g.lineWidth=1;g.stroke();g.globalAlpha=1;}});}}
function seg(L,C,a,b,style,width,dash){const A=C.p(a),B=C.p(b);if(A[2]<1e-3||B[2]<1e-3)return;
L.push({z:0.5*(A[2]+B[2]),draw(g){g.strokeStyle=style;g.lineWidth=width;g.setLineDash(dash||[]);
g.beginPath();g.moveTo(A[0],A[1]);g.lineTo(B[0],B[1]);g.stroke();g.setLineDash([]);}});}
function arrow(g,C,a,vecw,style){const b=add(a,vecw),A=C.p(a),B=C.p(b);if(A[2]<1e-3||B[2]<1e-3)return 0;
let dx=B[0]-A[0],dy=B[1]-A[1];const len=Math.hypot(dx,dy);if(len<1)return 0;dx/=len;dy/=len;
const hl=Math.min(16,0.45*len+5),hw=0.55*hl,bx=B[0]-dx*hl,by=B[1]-dy*hl;
g.lineCap="round";g.strokeStyle="#fff";g.lineWidth=7;g.beginPath();g.moveTo(A[0],A[1]);g.lineTo(bx,by);g.stroke();
g.strokeStyle=style;g.lineWidth=4;g.beginPath();g.moveTo(A[0],A[1]);g.lineTo(bx,by);g.stroke();
g.beginPath();g.moveTo(B[0],B[1]);g.lineTo(bx-dy*hw,by+dx*hw);g.lineTo(bx+dy*hw,by-dx*hw);g.closePath();
g.fillStyle=style;g.fill();g.strokeStyle="#fff";g.lineWidth=1.5;g.stroke();g.lineCap="butt";return len;}
function label(g,x,y,dx,dy,text,color){g.font="600 12px system-ui,sans-serif";const w=g.measureText(text).width+6,h=16;
const n=Math.hypot(dx,dy)||1,ux=dx/n,uy=dy/n,cx=x+ux*(10+w/2),cy=y+uy*(10+h/2);
g.fillStyle="#ffffffd8";g.fillRect(cx-w/2,cy-h/2,w,h);g.fillStyle=color;g.textBaseline="middle";
g.fillText(text,cx-w/2+3,cy+1);g.textBaseline="alphabetic";}
function zone(v,d){if(!isFinite(d))return"#888";if(v.d_lim!==null&&d<=v.d_lim)return RED;
if(v.d_safe!==null&&d<v.d_safe)return AMBER;return GREEN;}
// ----------------------------------------------------------------- ground
function ground(g,C,v){const s=0.1,x0=Math.floor((lo[0]-0.1)/s)*s,x1=Math.ceil((hi[0]+0.1)/s)*s,
y0=Math.floor((lo[1]-0.1)/s)*s,y1=Math.ceil((hi[1]+0.1)/s)*s;g.lineWidth=1;g.strokeStyle="#9aa6b44d";
g.beginPath();for(let x=x0;x<=x1+1e-9;x+=s){const A=C.p([x,y0,0]),B=C.p([x,y1,0]);
if(A[2]>1e-3&&B[2]>1e-3){g.moveTo(A[0],A[1]);g.lineTo(B[0],B[1]);}}
for(let y=y0;y<=y1+1e-9;y+=s){const A=C.p([x0,y,0]),B=C.p([x1,y,0]);
if(A[2]>1e-3&&B[2]>1e-3){g.moveTo(A[0],A[1]);g.lineTo(B[0],B[1]);}}g.stroke();
const r=1.8*(v.radius[0]||0.05);g.fillStyle="#59636e";g.beginPath();
for(let i=0;i<=32;i++){const a=i/32*2*Math.PI,P=C.p([r*Math.cos(a),r*Math.sin(a),0]);
if(i)g.lineTo(P[0],P[1]);else g.moveTo(P[0],P[1]);}g.fill();
const o=[x0,y0,0],cols=["#c62828","#2e7d32","#1565c0"];
for(let i=0;i<3;i++){const e=[0,0,0];e[i]=0.1;const A=C.p(o),B=C.p(add(o,e));g.strokeStyle=cols[i];g.lineWidth=2;
g.beginPath();g.moveTo(A[0],A[1]);g.lineTo(B[0],B[1]);g.stroke();g.fillStyle=cols[i];
g.font="11px system-ui,sans-serif";g.fillText("xyz"[i],B[0]+2,B[1]-2);}}
// ----------------------------------------------------------------- render
let stats={};
function draw(view){const{v,c,hud}=view,dpr=window.devicePixelRatio||1;
const W=Math.max(1,Math.round(c.clientWidth*dpr)),H=Math.max(1,Math.round(c.clientHeight*dpr));
if(c.width!==W||c.height!==H){c.width=W;c.height=H;}const g=c.getContext("2d");
g.setTransform(1,0,0,1,0,0);g.clearRect(0,0,W,H);g.setTransform(dpr,0,0,dpr,0,0);
const C=camera(W/dpr,H/dpr),[i,fr]=frameAt(v,t),F=v.frames,L=[];
const st={arm:0,obstacles:0,forces:0,segments:0};
if(layers.ground)ground(g,C,v);
if(layers.arm)for(let j=0;j<v.k;j++){const a=vec(v.caps,6*v.k,6*j,i,fr,F),b=vec(v.caps,6*v.k,6*j+3,i,fr,F);
if(!fin(a)||!fin(b))continue;const len=Math.hypot(...sub(b,a)),r=v.radius[j];
capsule(L,C,a,b,r,ARM[v.link[j]%ARM.length],1,Math.ceil(len/(1.2*Math.max(r,0.01))));st.arm++;}
if(layers.arm)for(let j=0;j<v.J;j++){const p=vec(v.joints,3*v.J,3*j,i,fr,F);if(fin(p))sphere(L,C,p,v.joint_radius[j],JOINT,1,false);}
if(layers.obstacles)for(let j=0;j<v.m;j++){const s=v.obstacles[j],off=vec(v.offset,3*v.m,3*j,i,fr,F);st.obstacles++;
if(s.kind==="sphere")sphere(L,C,add(s.center,off),s.radius,OBST,0.88,true);
else if(s.kind==="capsule")capsule(L,C,add(s.a,off),add(s.b,off),s.radius,OBST,0.88,1);
else if(s.kind==="box")box(L,C,s,off,OBST,0.88);
else{const P=v.clouds[j],col=rgb(OBST,-0.25);for(let q=0;q<s.count;q++){const x=C.p([P[3*q]+off[0],P[3*q+1]+off[1],P[3*q+2]+off[2]]);
if(x[2]<1e-3)continue;const R=Math.max(1.2,Math.min(3,0.003*C.Fp/x[2]));
L.push({z:x[2],draw(g){g.fillStyle=col;g.fillRect(x[0]-R,x[1]-R,2*R,2*R);}});}}}
if(layers.path)for(let q=0;q+1<F;q++){const a=vec(v.ref,3,0,q,0,F),b=vec(v.ref,3,0,q+1,0,F);
if(fin(a)&&fin(b))seg(L,C,a,b,REF,2,[6,4]);}
if(layers.trail)for(let q=0;q<=i&&q+1<F;q++){const a=vec(v.ee,3,0,q,0,F),b=q<i?vec(v.ee,3,0,q+1,0,F):vec(v.ee,3,0,i,fr,F);
if(fin(a)&&fin(b))seg(L,C,a,b,TRAIL,2.2);}
L.sort((p,q)=>q.z-p.z);for(const p of L)p.draw(g);
let dmin=Infinity,ftot=0;
for(let j=0;j<v.m;j++){const d=scal(v.d,v.m,j,i,fr,F);if(isFinite(d))dmin=Math.min(dmin,d);
const pa=vec(v.pa,3*v.m,3*j,i,fr,F),po=vec(v.po,3*v.m,3*j,i,fr,F),fv=vec(v.force,3*v.m,3*j,i,fr,F);
const fm=Math.hypot(fv[0],fv[1],fv[2]);ftot+=fm;if(!fin(pa)||!fin(po))continue;
if(layers.distance){const A=C.p(po),B=C.p(pa),col=zone(v,d);if(A[2]>1e-3&&B[2]>1e-3){
g.lineCap="round";g.strokeStyle="#fff";g.lineWidth=5;g.beginPath();g.moveTo(A[0],A[1]);g.lineTo(B[0],B[1]);g.stroke();
g.strokeStyle=col;g.lineWidth=2.5;g.stroke();g.lineCap="butt";
for(const P of[A,B]){g.fillStyle=col;g.beginPath();g.arc(P[0],P[1],3.5,0,2*Math.PI);g.fill();
g.strokeStyle="#fff";g.lineWidth=1.2;g.stroke();}st.segments++;
if(layers.hud)label(g,A[0],A[1],A[0]-B[0]||-1,A[1]-B[1]||-1,"d = "+(1e3*d).toFixed(1)+" mm",col);}}
if(layers.force&&fm>0&&S.force_scale>0){const len=arrow(g,C,pa,mul(fv,S.force_scale),FORCE);
if(len>0){st.forces++;if(layers.hud){const T=C.p(add(pa,mul(fv,S.force_scale))),P=C.p(pa);
label(g,T[0],T[1],T[0]-P[0],T[1]-P[1],"f = "+fm.toFixed(fm<10?1:0)+" N",FORCE);}}}}
if(layers.trail||layers.path){const e=vec(v.ee,3,0,i,fr,F),r=vec(v.ref,3,0,i,fr,F);
if(layers.path&&fin(r)){const P=C.p(r);g.strokeStyle=REF;g.lineWidth=2;g.beginPath();g.arc(P[0],P[1],6,0,2*Math.PI);g.stroke();}
if(layers.trail&&fin(e)){const P=C.p(e);g.fillStyle=TRAIL;g.beginPath();g.arc(P[0],P[1],3.5,0,2*Math.PI);g.fill();}}
const em=v.emergency[Math.min(F-1,i+(fr>0.5?1:0))]>0.5;
hud.style.display=layers.hud?"":"none";
hud.innerHTML="<b>"+esc(v.name)+"</b>t = "+t.toFixed(2)+" s"+(v.m?" &middot; d<sub>min</sub> = "+(isFinite(dmin)?(1e3*dmin).toFixed(1)+" mm":"&ndash;")+
" &middot; &Sigma;f<sub>v</sub> = "+ftot.toFixed(1)+" N":"")+(em?"<span class=emg>EMERGENCY</span>":"");
st.dmin=dmin;st.ftot=ftot;st.emergency=em;stats[v.name]=st;}
function esc(s){return String(s).replace(/[&<>"]/g,c=>({"&":"&amp;","<":"&lt;",">":"&gt;",'"':"&quot;"}[c]));}
function render(){for(const w of views)draw(w);$("clock").textContent=t.toFixed(2)+" / "+S.duration.toFixed(2)+" s";
$("slider").value=String(Math.round(1000*t/(S.duration||1)));$("play").innerHTML=playing?"&#10074;&#10074;":"&#9654;";}
// --------------------------------------------------------------- playback
function loop(ts){if(!playing)return;if(last!==null)t+=speed*(ts-last)/1000;last=ts;
if(t>=S.duration){t=S.duration;playing=false;}render();if(playing)requestAnimationFrame(loop);}
function play(){if(t>=S.duration)t=0;playing=true;last=null;requestAnimationFrame(loop);render();}
function pause(){playing=false;render();}
function setTime(x){playing=false;t=Math.max(0,Math.min(S.duration,+x||0));render();return t;}
$("play").onclick=()=>playing?pause():play();
$("slider").oninput=e=>setTime(S.duration*e.target.value/1000);
$("speed").onchange=e=>{speed=+e.target.value;};
$("reset").onclick=()=>{cam=home();render();};
const ms=$("mode");ms.innerHTML=(V.length>1?"<option value='*'>side by side</option>":"")+V.map(v=>"<option>"+esc(v.name)+"</option>").join("");
ms.onchange=e=>{mode=e.target.value;buildViews();};
const names={arm:"arm",obstacles:"obstacles",distance:"closest points",force:"force",path:"reference",trail:"EE path",ground:"floor",hud:"labels"};
$("layers").innerHTML=Object.keys(layers).map(k=>"<label><input type=checkbox data-l="+k+" checked> "+names[k]+"</label>").join("");
for(const el of document.querySelectorAll("#layers input"))el.onchange=e=>{layers[e.target.dataset.l]=e.target.checked;render();};
const fs=S.force_scale,ref=fs>0?Math.pow(10,Math.round(Math.log10(0.1/fs))):0;
$("legend").innerHTML="<span><i class=sw style='background:"+rgb(ARM[0],0)+"'></i>arm (link capsules)</span>"+
"<span><i class=sw style='background:"+rgb(OBST,0)+"'></i>obstacle</span>"+
"<span><i class=sw style='background:"+GREEN+"'></i><i class=sw style='background:"+AMBER+"'></i><i class=sw style='background:"+RED+"'></i>closest points (d &ge; d<sub>safe</sub> / &lt; d<sub>safe</sub> / &le; d<sub>lim</sub>)</span>"+
"<span><i class=sw style='background:"+FORCE+"'></i>force f<sub>v</sub> n ("+(ref?(1e3*ref*fs).toFixed(0)+" mm = "+ref+" N":"&ndash;")+")</span>"+
"<span><i class=sw style='background:"+REF+"'></i>EE reference x<sub>d</sub></span><span><i class=sw style='background:"+TRAIL+"'></i>EE path</span>";
// ----------------------------------------------------------------- camera
let drag=null;
function attach(c){c.addEventListener("pointerdown",e=>{drag={x:e.clientX,y:e.clientY,pan:e.shiftKey||e.button!==0};
c.setPointerCapture(e.pointerId);e.preventDefault();});
c.addEventListener("pointermove",e=>{if(!drag)return;const dx=e.clientX-drag.x,dy=e.clientY-drag.y;drag.x=e.clientX;drag.y=e.clientY;
if(drag.pan){const C=camera(c.clientWidth,c.clientHeight),k=C.dist/C.Fp;cam.pan=add(cam.pan,add(mul(C.r,-dx*k),mul(C.u,dy*k)));}
else{cam.az-=dx*0.008;cam.el=Math.max(-0.2,Math.min(1.5,cam.el+dy*0.008));}render();});
c.addEventListener("pointerup",()=>{drag=null;});c.addEventListener("contextmenu",e=>e.preventDefault());
c.addEventListener("wheel",e=>{cam.zoom*=Math.exp(-0.001*e.deltaY);e.preventDefault();render();},{passive:false});
c.addEventListener("dblclick",()=>{cam=home();render();});}
document.addEventListener("keydown",e=>{if(e.target.tagName==="SELECT")return;
if(e.key===" "){e.preventDefault();playing?pause():play();}
else if(e.key==="ArrowRight")setTime(t+1/S.fps);else if(e.key==="ArrowLeft")setTime(t-1/S.fps);
else if(e.key==="Home")setTime(0);});
window.addEventListener("resize",render);
// ------------------------------------------------------------ scripting
const hp=new URLSearchParams(location.hash.slice(1));
if(hp.has("variant")&&V.some(v=>v.name===hp.get("variant")))mode=hp.get("variant");
ms.value=mode==="*"&&V.length===1?V[0].name:mode;if(V.length===1)mode="*";
buildViews();
window.replay={duration:S.duration,variants:V.map(v=>v.name),setTime,play,pause,
time:()=>t,playing:()=>playing,
setLayers(o){Object.assign(layers,o);for(const el of document.querySelectorAll("#layers input"))el.checked=!!layers[el.dataset.l];render();},
setMode(m){mode=m;ms.value=m;buildViews();},
setView(o){if(o.az!==undefined)cam.az=o.az*Math.PI/180;if(o.el!==undefined)cam.el=o.el*Math.PI/180;
if(o.zoom!==undefined)cam.zoom=o.zoom;render();},
info:()=>JSON.parse(JSON.stringify(stats)),ready:true};
if(hp.has("t"))setTime(parseFloat(hp.get("t")));else if(hp.get("autoplay")!=="0")play();
})();
"""
