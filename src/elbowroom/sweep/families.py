"""The families of generated sweep cases: random obstacles around a random motion.

Each family draws, from one ``numpy.random.Generator``, a start and an
end-effector motion (:func:`~elbowroom.sweep.motions.draw_plan`) and obstacles
placed against the planned path (:class:`~elbowroom.sweep.motions.Plan`), and
returns the scenario table without its name (:func:`draw`). Every obstacle
starts at least ``d_safe`` + :data:`START_MARGIN` from every link; in the
avoidable families no obstacle comes within ``d_safe`` + :data:`RIGID_MARGIN`
of the arm's rigid part (the base, and the link the task fixes) at any time;
balls may rest on or cross the planned arm elsewhere (then only self-motion
avoids them, which is what the sweep measures).

Families (radii, speeds, distances in m, m/s, s):

- ``approach``: a ball (radius 0.03-0.08) heading at 0.05-0.3 for a random
  point of a link (at the start or where the planned motion has it when the
  ball arrives), either stopping at a gap of -0.6 R to 0.045 from the link's
  surface (``waypoints``) or passing by at that gap (``constant_velocity``): a
  negative gap puts the ball on the planned arm, so that only self-motion avoids it;
- ``crossing``: 1-3 balls (0.03-0.07) crossing the arm's workspace on straight
  lines at 0.05-0.3, each passing at a gap of -0.6 R to 0.08 from a link (through
  the planned arm below zero);
- ``pincer``: two balls (0.03-0.06) closing at 0.05-0.2 on a link from
  opposite sides along the link's self-motion direction, stopping 0.025-0.045 from it;
- ``clutter``: 3-6 balls (0.03-0.06) on circles (radius 0.03-0.1, period 3-8)
  or on splines through 3-5 waypoints near the arm (0.05-0.25 on average, at most 0.35);
- ``reach_in``: a forearm (capsule of radius 0.04-0.05, 0.25-0.35 long)
  reaching in at 0.1-0.4 toward a link, its tip stopping 0.02-0.045 from it,
  holding 0.3-1.5, withdrawing;
- ``sensed``: ``approach`` seen only through a 30 Hz camera (tracked) whose
  frames arrive 0-0.15 late, the ball's speed capped so that it covers at most
  0.03 within the latency;
- ``unavoidable``: a ball (0.03-0.06) waiting on the end effector's own path
  (on the link the task fixes, where the planned motion has it 60-90 % of the
  way), leaving 0.5-1.5 after the arm would have reached it, 0.35 away at
  0.2-0.4; ``sim.duration`` leaves 2.5 s beyond the remaining motion.
"""

from __future__ import annotations

import itertools
import math
from collections.abc import Callable
from typing import Any

import numpy as np

from elbowroom.sweep.case import Label
from elbowroom.sweep.motions import ROBOTS, Plan, draw_plan, perpendicular, rnd, unit
from elbowroom.sweep.placement import (
    AWAY,
    D_LIM,
    D_SAFE,
    REST_CLEARANCE,
    RIGID_MARGIN,
    START_MARGIN,
    ball_entry,
    fits,
    motion_params,
    obstacle_of,
    scenario_table,
    sim_duration,
    squeeze_free,
    uniform,
    waypoints,
)

__all__ = ["D_LIM", "D_SAFE", "FAMILIES", "Family", "draw", "obstacle_of"]

#: Fastest a clutter ball may move along its spline [m/s].
CLUTTER_PEAK_SPEED = 0.35

Draft = tuple[dict[str, Any], dict[str, Any]]
Draw = Callable[[Plan, np.random.Generator], "Draft | None"]


class Family:
    """A family: its label, the robots it applies to, its drawing function."""

    def __init__(
        self, name: str, label: Label, fn: Draw, robots: tuple[str, ...] = tuple(ROBOTS)
    ) -> None:
        self.name = name
        self.label: Label = label
        self.fn = fn
        self.robots = robots


# ------------------------------------------------------------------ approach


def _approach_ball(
    plan: Plan, rng: np.random.Generator, t_end: float, v_max: float = 0.3
) -> tuple[dict[str, Any], dict[str, Any]] | None:
    T = plan.duration
    R, v = uniform(rng, 0.03, 0.08), uniform(rng, 0.05, v_max)
    stop = bool(rng.random() < 0.6)
    at_start = bool(rng.random() < 0.5)
    # The gap to the link's surface where the ball rests or passes, inside d_safe; below
    # zero (down to -0.6 R) the ball ends on or crosses the planned arm, which only
    # self-motion then keeps clear (never the rigid part: fits() refuses that).
    d = uniform(rng, -0.6 * R, D_SAFE - 0.005)
    if stop:
        L = min(uniform(rng, 0.1, 0.25), v * 0.9 * T)
        if L < 0.07:
            return None
        t_hit = uniform(rng, max(L / v, 0.3 * T), max(L / v, 0.9 * T))
    else:
        t_hit = uniform(rng, 0.3 * T, T)
    tg = plan.target(rng, 0.0 if at_start else min(t_hit, T))
    if tg is None:
        return None
    c = tg.outside(d + R)
    if stop:
        c0 = c + tg.normal * L
        motion = waypoints([t_hit - L / v, t_hit], [c0, c])
        entry = ball_entry("ball", c0, R, motion)
    else:
        w = perpendicular(rng, tg.normal)
        c0 = c - w * v * t_hit
        entry = ball_entry("ball", c0, R, {"kind": "constant_velocity", "velocity": rnd(w * v)})
    if not fits(plan, entry, t_end):
        return None
    params = {
        "radius": rnd(R),
        "speed": rnd(v),
        "kind": "stop" if stop else "pass",
        "aim": "start" if at_start else "planned",
        "link": tg.link,
        "distance": rnd(d),
        "t_hit": rnd(t_hit),
    }
    return entry, params


def _approach(plan: Plan, rng: np.random.Generator) -> Draft | None:
    t_end = sim_duration(plan, rng)
    got = _approach_ball(plan, rng, t_end)
    if got is None:
        return None
    entry, p = got
    what = "stops" if p["kind"] == "stop" else "passes"
    desc = f"approach: a {p['radius']:.3f} m ball at {p['speed']:.2f} m/s {what} {p['distance']:.3f} m from {p['link']}"
    return scenario_table(plan, desc, [entry], t_end), {**motion_params(plan), **p}


def _sensed(plan: Plan, rng: np.random.Generator) -> Draft | None:
    t_end = sim_duration(plan, rng)
    latency = uniform(rng, 0.0, 0.15)
    got = _approach_ball(plan, rng, t_end, v_max=min(0.3, 0.03 / max(latency, 1e-3)))
    if got is None:
        return None
    entry, p = got
    obs = obstacle_of(entry)
    target = 0.5 * (obs.position(0.0) + obs.position(p["t_hit"]))
    up = np.array([0.0, 0.0, 1.0])
    view = unit(rng.normal(size=3) * np.array([1.0, 1.0, 0.3]) + up * 0.6)
    eye = target + view * uniform(rng, 1.0, 1.6)
    table = scenario_table(plan, "", [entry], t_end)
    table["sensor"] = {
        "kind": "camera",
        "eye": rnd(eye),
        "target": rnd(target),
        "fov_deg": 60.0,
        "rate_hz": 30.0,
        "latency": rnd(latency),
        "noise_std": 0.001,
        "track": True,
    }
    table["description"] = (
        f"sensed: a {p['radius']:.3f} m ball at {p['speed']:.2f} m/s toward {p['link']}, "
        f"seen by a 30 Hz camera {1000 * latency:.0f} ms late"
    )
    return table, {**motion_params(plan), **p, "latency": rnd(latency)}


# ------------------------------------------------------------------ crossing


def _crossing(plan: Plan, rng: np.random.Generator) -> Draft | None:
    T = plan.duration
    t_end = sim_duration(plan, rng)
    k = int(rng.integers(1, 4))
    balls: list[dict[str, Any]] = []
    radii: list[float] = []
    speeds: list[float] = []
    for i in range(k):
        for _ in range(8):
            R, v = uniform(rng, 0.03, 0.07), uniform(rng, 0.05, 0.3)
            t_c = uniform(rng, 0.2 * T, T)
            tg = plan.target(rng, t_c, min_mobility=0.05)
            if tg is None:
                continue
            c = tg.outside(uniform(rng, -0.6 * R, 0.08) + R)  # below 0: through the planned arm
            w = perpendicular(rng, tg.normal)
            vel = {"kind": "constant_velocity", "velocity": rnd(w * v)}
            entry = ball_entry(f"ball{i}", c - w * v * t_c, R, vel)
            if fits(plan, entry, t_end) and squeeze_free(plan, [*balls, entry], t_end):
                balls.append(entry)
                radii.append(rnd(R))
                speeds.append(rnd(v))
                break
        else:
            return None
    desc = f"crossing: {k} ball_entry(s) crossing the workspace at {', '.join(f'{v:.2f}' for v in speeds)} m/s"
    params = {**motion_params(plan), "balls": k, "radius": radii, "speed": speeds}
    return scenario_table(plan, desc, balls, t_end), params


# ------------------------------------------------------------------ pincer


def _pincer(plan: Plan, rng: np.random.Generator) -> Draft | None:
    T = plan.duration
    t_end = sim_duration(plan, rng)
    v = uniform(rng, 0.05, 0.2)
    L = min(uniform(rng, 0.1, 0.2), v * 0.9 * T)
    if L < 0.07:
        return None
    t_hit = uniform(rng, max(L / v, 0.3 * T), max(L / v, 0.9 * T))
    tg = plan.escape_target(rng, min(t_hit, T) if rng.random() < 0.5 else 0.0)
    if tg is None:
        return None
    balls, ds = [], []
    for i, sign in enumerate((1.0, -1.0)):
        R, d = uniform(rng, 0.03, 0.06), uniform(rng, 0.025, D_SAFE - 0.005)
        n = sign * tg.normal
        c = tg.axis_point + n * (tg.radius + d + R)
        c0 = c + n * L
        entry = ball_entry(f"ball{i}", c0, R, waypoints([t_hit - L / v, t_hit], [c0, c]))
        if not fits(plan, entry, t_end):
            return None
        if plan.distance([obstacle_of(entry)], t_hit) < REST_CLEARANCE:
            return None
        balls.append(entry)
        ds.append(rnd(d))
    desc = f"pincer: two balls close at {v:.2f} m/s on {tg.link} from both sides, stopping {ds[0]:.3f} / {ds[1]:.3f} m away"
    params = {**motion_params(plan), "speed": rnd(v), "link": tg.link, "distance": ds}
    return scenario_table(plan, desc, balls, t_end), params


# ------------------------------------------------------------------ clutter


def _clutter_ball(plan: Plan, rng: np.random.Generator, i: int, t_end: float) -> dict | None:
    R = uniform(rng, 0.03, 0.06)
    if rng.random() < 0.5:
        tg = plan.target(rng, uniform(rng, 0.0, plan.duration), min_mobility=0.05)
        if tg is None:
            return None
        motion = {
            "kind": "circle",
            "center": rnd(tg.outside(R + uniform(rng, 0.05, 0.15))),
            "radius": rnd(uniform(rng, 0.03, 0.1)),
            "period": rnd(uniform(rng, 3.0, 8.0)),
            "axis": rnd(unit(rng.normal(size=3))),
            "phase": rnd(uniform(rng, 0.0, 2.0 * math.pi)),
        }
        center = obstacle_of(
            {"shape": "sphere", "center": [0.0, 0.0, 0.0], "radius": R, "motion": motion}
        ).position(0.0)
        return ball_entry(f"ball{i}", center, R, motion)
    m = int(rng.integers(3, 6))
    points = []
    for t in np.sort(rng.uniform(0.0, t_end, m)):
        tg = plan.target(rng, float(t), min_mobility=0.05)
        if tg is None:
            return None
        points.append(tg.outside(R + uniform(rng, 0.02, 0.12)))
    v = uniform(rng, 0.05, 0.25)
    times = [uniform(rng, 0.0, 0.5 * plan.duration)]
    for p, q in itertools.pairwise(points):
        times.append(times[-1] + max(float(np.linalg.norm(q - p)) / v, 0.3))
    entry = ball_entry(f"ball{i}", points[0], R, waypoints(times, points))
    obs = obstacle_of(entry)
    peak = max(float(np.linalg.norm(obs.velocity(float(t)))) for t in np.linspace(0, t_end, 60))
    return entry if peak <= CLUTTER_PEAK_SPEED else None


def _clutter(plan: Plan, rng: np.random.Generator) -> Draft | None:
    t_end = sim_duration(plan, rng)
    k = int(rng.integers(3, 7))
    balls: list[dict[str, Any]] = []
    for i in range(k):
        for _ in range(10):
            entry = _clutter_ball(plan, rng, i, t_end)
            if (
                entry is not None
                and fits(plan, entry, t_end)
                and squeeze_free(plan, [*balls, entry], t_end)
            ):
                balls.append(entry)
                break
        else:
            return None
    kinds = [b["motion"]["kind"] for b in balls]
    desc = f"clutter: {k} balls on {kinds.count('circle')} circle(s) and {kinds.count('waypoints')} spline(s)"
    return scenario_table(plan, desc, balls, t_end), {
        **motion_params(plan),
        "balls": k,
        "kinds": kinds,
    }


# ------------------------------------------------------------------ reach_in


def _reach_in(plan: Plan, rng: np.random.Generator) -> Draft | None:
    T = plan.duration
    t_end = sim_duration(plan, rng)
    R, length, v = uniform(rng, 0.04, 0.05), uniform(rng, 0.25, 0.35), uniform(rng, 0.1, 0.4)
    d, L, hold = (
        uniform(rng, D_LIM + 0.01, D_SAFE - 0.005),
        uniform(rng, 0.15, 0.3),
        uniform(rng, 0.3, 1.5),
    )
    t_hit = uniform(rng, max(L / v, 0.3 * T), max(L / v, 0.9 * T))
    tg = plan.target(rng, min(t_hit, T))
    if tg is None or tg.normal[2] < -0.2:
        return None
    mid = tg.outside(d + R + 0.5 * length)
    mid0 = mid + tg.normal * L
    half = tg.normal * (0.5 * length)
    times = [t_hit - L / v, t_hit, t_hit + hold, t_hit + hold + L / v]
    entry = {
        "name": "forearm",
        "shape": "capsule",
        "a": rnd(mid0 - half),
        "b": rnd(mid0 + half),
        "radius": rnd(R),
        "motion": waypoints(times, [mid0, mid, mid, mid0]),
    }
    if not fits(plan, entry, t_end):
        return None
    obs = [obstacle_of(entry)]
    closest = min(plan.distance(obs, float(t)) for t in np.linspace(t_hit, t_hit + hold, 12))
    if closest < REST_CLEARANCE:
        return None
    desc = f"reach_in: a forearm reaches in at {v:.2f} m/s toward {tg.link}, holds {hold:.1f} s, withdraws"
    params = {
        **motion_params(plan),
        "radius": rnd(R),
        "length": rnd(length),
        "speed": rnd(v),
        "link": tg.link,
        "distance": rnd(d),
        "hold": rnd(hold),
        "closest": rnd(closest),
    }
    return scenario_table(plan, desc, [entry], t_end), params


# ------------------------------------------------------------------ unavoidable


def _unavoidable(plan: Plan, rng: np.random.Generator) -> Draft | None:
    T = plan.duration
    t_c = uniform(rng, 0.6 * T, 0.9 * T)
    points = plan.rigid_points(t_c)
    if not points:
        return None
    p, _ = points[int(rng.integers(len(points)))]
    R = uniform(rng, 0.03, 0.06)
    c = p + unit(rng.normal(size=3)) * uniform(rng, 0.0, 0.3 * R)
    ball = [obstacle_of(ball_entry("b", c, R, {"kind": "static"}))]
    if plan.distance(ball, 0.0) < D_SAFE + START_MARGIN:
        return None
    if plan.distance(ball, t_c, rigid=True) >= 0.0:
        return None
    # Where the arm stops: the last planned sample still 30 mm clear of the ball.
    times = [float(t) for t in plan.check_times(t_c) if plan.distance(ball, float(t)) >= 0.03]
    t_s = times[-1] if times else 0.0
    q_stop_t = t_s
    d0 = plan.distance(ball, q_stop_t)
    best, best_w = -math.inf, None
    for _ in range(8):
        w = unit(rng.normal(size=3))
        if w[2] < -0.2:
            continue
        path = [
            obstacle_of(ball_entry("b", c + s * w, R, {"kind": "static"}))
            for s in (0.05, 0.15, AWAY)
        ]
        score = min(plan.distance([o], q_stop_t) for o in path)
        if score > best:
            best, best_w = score, w
    if best_w is None or best < d0 - 0.005:
        return None
    c_end = c + AWAY * best_w
    end = [obstacle_of(ball_entry("b", c_end, R, {"kind": "static"}))]
    if plan.least(end, T, t0=t_s) < D_SAFE + RIGID_MARGIN or c_end[2] < 0.0:
        return None
    t_leave = t_c + uniform(rng, 0.3, 1.0)
    v = uniform(rng, 0.25, 0.5)
    t_gone = t_leave + AWAY / v
    duration = round(t_gone + (T - t_s) + 1.5, 1)
    entry = ball_entry("ball in the way", c, R, waypoints([t_leave, t_gone], [c, c_end]))
    desc = f"unavoidable: a {R:.3f} m ball on the end effector's path, leaving at {t_leave:.1f} s"
    params = {
        **motion_params(plan),
        "radius": rnd(R),
        "t_path": rnd(t_c),
        "t_leave": rnd(t_leave),
        "speed": rnd(v),
    }
    return scenario_table(plan, desc, [entry], duration), params


#: The families by name, in suite order.
FAMILIES: dict[str, Family] = {
    f.name: f
    for f in (
        Family("approach", "avoidable", _approach),
        Family("crossing", "avoidable", _crossing),
        Family("pincer", "avoidable", _pincer),
        Family("clutter", "avoidable", _clutter),
        Family("reach_in", "avoidable", _reach_in),
        Family("sensed", "avoidable", _sensed),
        Family("unavoidable", "unavoidable", _unavoidable),
    )
}


def draw(
    family: Family, robot: str, rng: np.random.Generator, *, short: bool = False, tries: int = 6
) -> Draft | None:
    """One draw of ``family`` on ``robot``: a plan, then up to ``tries`` obstacle draws on it."""
    length = (0.2, 0.35) if family.name == "unavoidable" else None
    if short and length is not None:
        length = (0.15, 0.25)
    plan = draw_plan(robot, rng, short=short, length=length)
    if plan is None:
        return None
    for _ in range(tries):
        got = family.fn(plan, rng)
        if got is not None:
            return got
    return None
