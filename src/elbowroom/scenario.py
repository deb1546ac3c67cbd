"""Scenario files: TOML, validated by pydantic, every error naming its key path.

A scenario says which robot, where it starts, what the end effector does,
which obstacles move how, what the controller is told and how the plant is
simulated (``docs/scenarios.md`` documents every key)::

    scenario = load_scenario("seed", ["sim.plant=ideal", "avoidance.d_safe=0.06"])
    scenario.variant_names            # ("A", "B", "C")
    a = scenario.variant("A")         # the scenario with variant A's overrides applied

:func:`load_scenario` reads a built-in name (``elbowroom scenarios`` lists them)
or a path, applies ``--set``-style overrides (``key.path=value``, the value in
TOML syntax, or a bare word as a string) to the raw table, then validates.
Unknown keys are errors. Every error is an :class:`~elbowroom.errors.InputError`
(or a :class:`~elbowroom.errors.ModelError` from the ``[robot]`` table) whose
message starts with the key path: ``obstacles[1].radius: must be > 0, got -0.1``.

With ``check=True`` (the default) the scenario is also built (robot, initial
configuration, trajectory, obstacles, controller options: see
:func:`elbowroom.sim.setup.build_setup`) for every variant, so that an
impossible scenario (unreachable initial pose, trajectory out of reach, arm
starting in collision) is reported before anything is simulated.
"""

from __future__ import annotations

import copy
import math
import re
import tomllib
import types
from collections.abc import Iterable, Mapping
from importlib import resources
from pathlib import Path
from typing import TYPE_CHECKING, Annotated, Any, Literal, Union, get_args, get_origin

from pydantic import (
    AfterValidator,
    BaseModel,
    BeforeValidator,
    ConfigDict,
    Field,
    PrivateAttr,
    ValidationError,
    model_validator,
)

from elbowroom.control.config import (
    Avoidance,
    ControlOptions,
    Emergency,
    JointLimitOptions,
    TaskGains,
)
from elbowroom.errors import InputError, UnknownNameError
from elbowroom.robot.description import TransformSpec
from elbowroom.sim.plants import PLANTS
from elbowroom.tracker import TrackerOptions
from elbowroom.trajectory.entries import TrajectoryEntry

__all__ = [
    "DEFAULT_CONTROLLER",
    "Scenario",
    "apply_overrides",
    "builtin_scenarios",
    "load_scenario",
    "parse_scenario",
    "scenario_path",
]

#: Controller used when ``[control] controller`` is not given.
DEFAULT_CONTROLLER = "inverse_dynamics"


# ----------------------------------------------------------------- value types
def _number(v: Any) -> float:
    if isinstance(v, bool) or not isinstance(v, (int, float)):
        raise ValueError("expected a number")
    if not math.isfinite(v):
        raise ValueError("must be a finite number")
    return float(v)


def _integer(v: Any) -> int:
    if isinstance(v, bool) or not isinstance(v, int):
        raise ValueError("expected an integer")
    return v


def _vec3(v: Any) -> tuple[float, float, float]:
    if not isinstance(v, (list, tuple)) or len(v) != 3:
        raise ValueError("expected 3 numbers [x, y, z]")
    x, y, z = (_number(c) for c in v)
    return (x, y, z)


def _positive_vec3(v: tuple[float, float, float]) -> tuple[float, float, float]:
    if min(v) <= 0:
        raise ValueError("every component must be > 0")
    return v


def _scalar_or_list(v: Any) -> float | tuple[float, ...]:
    if isinstance(v, (list, tuple)):
        if not v:
            raise ValueError("expected a number or a non-empty list of numbers")
        return tuple(_number(x) for x in v)
    return _number(v)


def _nonneg_scalar_or_list(v: Any) -> float | tuple[float, ...]:
    out = _scalar_or_list(v)
    if min(out if isinstance(out, tuple) else (out,)) < 0:
        raise ValueError("must be >= 0")
    return out


def _matrix(v: Any) -> float | tuple[Any, ...]:
    if isinstance(v, (list, tuple)) and v and isinstance(v[0], (list, tuple)):
        return tuple(tuple(_number(x) for x in row) for row in v)
    return _scalar_or_list(v)


Number = Annotated[float, BeforeValidator(_number)]
Positive = Annotated[float, BeforeValidator(_number), Field(gt=0)]
NonNegative = Annotated[float, BeforeValidator(_number), Field(ge=0)]
Integer = Annotated[int, BeforeValidator(_integer)]
Vec3 = Annotated[tuple[float, float, float], BeforeValidator(_vec3)]
PositiveVec3 = Annotated[
    tuple[float, float, float], BeforeValidator(_vec3), AfterValidator(_positive_vec3)
]
Gains = Annotated[Any, BeforeValidator(_nonneg_scalar_or_list)]
PerJoint = Annotated[Any, BeforeValidator(_nonneg_scalar_or_list)]
Matrix = Annotated[Any, BeforeValidator(_matrix)]
Name = Annotated[str, Field(pattern=r"^[A-Za-z0-9_.-]+$", max_length=64)]


def _issue(key: str, message: str) -> ValueError:
    """A model-level error that belongs to ``key`` (a dotted path below the model)."""
    return ValueError(f"[[{key}]] {message}")


class _Section(BaseModel):
    model_config = ConfigDict(extra="forbid", frozen=True)


# --------------------------------------------------------------------- sections
class TaskSection(_Section):
    """``[task]``: ``space`` = ``"pose"`` or ``"position"`` (default: the robot's)."""

    space: Literal["pose", "position"] | None = None


class InitialSection(_Section):
    """``[initial]``: ``q`` (joint values), or ``pose`` ``{xyz, rpy}`` (+ ``arm_angle``); ``dq``."""

    q: list[Number] | None = None
    pose: TransformSpec | None = None
    arm_angle: Number | None = None
    dq: list[Number] | None = None
    angles: Literal["rad", "deg"] = "rad"

    @model_validator(mode="after")
    def _one_of(self) -> InitialSection:
        if self.q is not None and self.pose is not None:
            raise _issue("q", "give the initial joint values q or an end-effector pose, not both")
        if self.q is None and self.pose is None:
            raise _issue("q", "give the initial joint values q, or an end-effector pose")
        if self.arm_angle is not None and self.pose is None:
            raise _issue("arm_angle", "only with an initial pose")
        return self


class StaticMotion(_Section):
    """Not moving (at ``position``, default the shape's own)."""

    kind: Literal["static"]
    position: Vec3 | None = None


class ConstantVelocityMotion(_Section):
    """``p(t) = start + velocity (t - t0)``."""

    kind: Literal["constant_velocity"]
    velocity: Vec3
    start: Vec3 | None = None
    t0: Number = 0.0


class WaypointsMotion(_Section):
    """A clamped cubic spline through ``positions`` at ``times``."""

    kind: Literal["waypoints"]
    times: Annotated[list[Number], Field(min_length=2)]
    positions: list[Vec3]

    @model_validator(mode="after")
    def _consistent(self) -> WaypointsMotion:
        if len(self.positions) != len(self.times):
            raise _issue("positions", f"expected {len(self.times)} positions, one per time")
        for i in range(1, len(self.times)):
            if self.times[i] <= self.times[i - 1]:
                raise _issue(f"times[{i}]", "times must be strictly increasing")
        return self


class CircleMotion(_Section):
    """``p(t) = center + radius (cos(w t + phase) u + sin(w t + phase) v)``, ``w = 2 pi / period``."""

    kind: Literal["circle"]
    center: Vec3
    radius: NonNegative
    period: Positive
    axis: Vec3 = (0.0, 0.0, 1.0)
    phase: Number = 0.0


Motion = Annotated[
    Union[StaticMotion, ConstantVelocityMotion, WaypointsMotion, CircleMotion],  # noqa: UP007
    Field(discriminator="kind"),
]


class _ObstacleBase(_Section):
    name: str = ""
    motion: Motion | None = None


class SphereObstacle(_ObstacleBase):
    """A sphere: ``center`` [m], ``radius`` [m]."""

    shape: Literal["sphere"]
    center: Vec3
    radius: Positive


class CapsuleObstacle(_ObstacleBase):
    """A capsule: segment ``a`` -> ``b`` [m], ``radius`` [m]."""

    shape: Literal["capsule"]
    a: Vec3
    b: Vec3
    radius: Positive


class BoxObstacle(_ObstacleBase):
    """An oriented box: ``center``, ``half_extents`` [m], ``rpy`` [rad] (``Rz Ry Rx``)."""

    shape: Literal["box"]
    center: Vec3
    half_extents: PositiveVec3
    rpy: Vec3 = (0.0, 0.0, 0.0)


class PointCloudObstacle(_ObstacleBase):
    """Points [m]: inline ``points`` or a ``file`` (``.npy``, or text with 3 columns)."""

    shape: Literal["point_cloud"]
    points: list[Vec3] | None = None
    file: str | None = None

    @model_validator(mode="after")
    def _one_source(self) -> PointCloudObstacle:
        if (self.points is None) == (self.file is None):
            raise _issue("points", "give points or a file, not both")
        return self


ObstacleSpec = Annotated[
    Union[SphereObstacle, CapsuleObstacle, BoxObstacle, PointCloudObstacle],  # noqa: UP007
    Field(discriminator="shape"),
]


_TR = TrackerOptions()


class TrackerSection(_Section):
    """``[sensor.tracker]``: the options of :class:`elbowroom.tracker.ObstacleTracker`
    (see :class:`elbowroom.tracker.TrackerOptions`; lengths [m], times [s])."""

    self_margin: NonNegative = _TR.self_margin
    cluster_tolerance: Positive = _TR.cluster_tolerance
    min_points: Annotated[Integer, Field(ge=1)] = _TR.min_points
    fit_min_points: Annotated[Integer, Field(ge=1)] = _TR.fit_min_points
    max_radius: Positive = _TR.max_radius
    accel_std: NonNegative = _TR.accel_std
    measurement_std: Positive | None = _TR.measurement_std
    min_measurement_std: Positive = _TR.min_measurement_std
    initial_velocity_std: Positive = _TR.initial_velocity_std
    gate: Positive = _TR.gate
    gate_distance: NonNegative = _TR.gate_distance
    timeout: Positive = _TR.timeout
    k_sigma: Positive = _TR.k_sigma

    def options(self) -> TrackerOptions:
        """The section as :class:`~elbowroom.tracker.TrackerOptions`."""
        return TrackerOptions(**self.model_dump())


class CameraSection(_Section):
    """``[sensor]``: a depth camera looking from ``eye`` at ``target`` (see :class:`elbowroom.camera.Camera`);
    ``track``: give the controller tracked balls (``[sensor.tracker]``) instead of the raw cloud;
    ``max_age`` / ``stop_age`` [s]: sensing age that degrades / sensor silence that stops the controller;
    ``degraded_speed``: the reference's speed factor while degraded."""

    kind: Literal["camera"] = "camera"
    eye: Vec3
    target: Vec3
    up: Vec3 = (0.0, 0.0, 1.0)
    width: Annotated[Integer, Field(ge=1, le=4096)] = 160
    height: Annotated[Integer, Field(ge=1, le=4096)] = 120
    fov_deg: Annotated[float, BeforeValidator(_number), Field(gt=0, lt=180)] = 60.0
    rate_hz: Positive = 30.0
    latency: NonNegative = 0.0
    latency_jitter: NonNegative = 0.0
    dropout: Annotated[float, BeforeValidator(_number), Field(ge=0, lt=1)] = 0.0
    noise_std: NonNegative = 0.0
    min_range: NonNegative = 0.05
    max_range: Positive = 5.0
    seed: Annotated[Integer, Field(ge=0)] | None = None
    self_filter: bool = True
    track: bool = True
    max_age: Positive = 0.2
    stop_age: Positive = 0.5
    degraded_speed: Annotated[float, BeforeValidator(_number), Field(gt=0, le=1)] = 0.3
    tracker: TrackerSection = TrackerSection()

    @model_validator(mode="after")
    def _ages(self) -> CameraSection:
        if self.stop_age < self.max_age:
            raise _issue(
                "stop_age",
                f"must be >= max_age = {self.max_age} [s] (degrade first, then stop)",
            )
        return self


_AV, _EM, _CO = Avoidance(), Emergency(), ControlOptions()


class AvoidanceSection(_Section):
    """``[avoidance]``: repulsion ``K`` or ``f_max``, ``d_safe``, ``d_lim``; self-motion ``M_N``, ``D_N``, ``K_N``, ``k_v``."""

    enabled: bool = _AV.enabled
    K: Positive | None = None
    f_max: Positive | None = None
    d_safe: Positive = _AV.d_safe
    d_lim: Positive = _AV.d_lim
    M_N: Matrix = _AV.M_N
    D_N: Matrix = _AV.D_N
    K_N: Matrix = _AV.K_N
    k_v: Positive = _AV.k_v

    @model_validator(mode="after")
    def _consistent(self) -> AvoidanceSection:
        if self.K is not None and self.f_max is not None:
            raise _issue("f_max", "give K or f_max, never both (the other follows from continuity)")
        if self.d_lim >= self.d_safe:
            raise _issue("d_lim", f"must be < d_safe = {self.d_safe} [m]")
        return self


class EmergencySection(_Section):
    """``[emergency]``: the emergency state (SPEC §6)."""

    enabled: bool = _EM.enabled
    stop_time: Positive = _EM.stop_time
    gain_scale: Annotated[float, BeforeValidator(_number), Field(ge=0, le=1)] = _EM.gain_scale
    hysteresis: NonNegative = _EM.hysteresis
    hold_time: NonNegative = _EM.hold_time
    joint_space_repulsion: bool = _EM.joint_space_repulsion
    ssm: bool = _EM.ssm
    margin: NonNegative = _EM.margin
    resume_horizon: NonNegative = _EM.resume_horizon
    closing_tolerance: NonNegative = _EM.closing_tolerance
    rejoin_time: NonNegative = _EM.rejoin_time


_JL = JointLimitOptions()


class JointLimitsSection(_Section):
    """``[joint_limits]``: the joint-limit potential (``margin`` [rad], ``K`` [N m rad]) and
    the guard's deceleration ``a_max`` [rad/s^2] (a number or one per joint; default from
    the torque limits) (SPEC §9)."""

    enabled: bool = _JL.enabled
    margin: Positive = _JL.margin
    K: NonNegative = _JL.K
    a_max: PerJoint | None = None


class GainsSection(_Section):
    """``[control.gains]``: ``kp`` [1/s^2], ``kd`` [1/s]: a number or one per task row."""

    kp: Gains = TaskGains().kp
    kd: Gains = TaskGains().kd


class ObserverSection(_Section):
    """``[control.observer]``: the momentum disturbance observer of the torque-level
    controllers: ``enabled``, ``bandwidth`` ``K_O`` [1/s] (at most ``1 / period``),
    ``max_fraction`` of ``tau_max`` bounding each joint's estimate, in (0, 1]."""

    enabled: bool = _CO.observer.enabled
    bandwidth: Positive = _CO.observer.bandwidth
    max_fraction: Annotated[float, BeforeValidator(_number), Field(gt=0, le=1)] = (
        _CO.observer.max_fraction
    )


class ControlSection(_Section):
    """``[control]``: controller name, period [s], gains, disturbance observer and numerical options."""

    controller: Annotated[str, Field(pattern=r"^[A-Za-z][A-Za-z0-9_]*$")] = DEFAULT_CONTROLLER
    period: Positive = _CO.period
    gains: GainsSection = GainsSection()
    observer: ObserverSection = ObserverSection()
    damping_threshold: Positive = _CO.damping_threshold
    damping_max: NonNegative = _CO.damping_max
    saturate: bool = _CO.saturate
    hold_damping: NonNegative = _CO.hold_damping


class FrictionSection(_Section):
    """``[sim.friction]``: extra viscous [N m s/rad] and Coulomb [N m] friction, plant only."""

    viscous: PerJoint = 0.0
    coulomb: PerJoint = 0.0


class PayloadSection(_Section):
    """``[sim.payload]``: extra mass [kg] at ``com`` [m] (end-effector frame), plant only."""

    mass: Positive
    com: Vec3 = (0.0, 0.0, 0.0)
    inertia: PositiveVec3 | None = None


class NoiseSection(_Section):
    """``[sim.noise]``: measurement noise standard deviations ``q`` [rad], ``dq`` [rad/s]."""

    q: NonNegative = 0.0
    dq: NonNegative = 0.0


# Plant names and integrators from the plants' own table (sim/plants.py).
_PLANT_INTEGRATORS = {name: kind.integrators for name, kind in PLANTS.items()}
if TYPE_CHECKING:  # built from the table at run time; plain strings to the type checker
    _PlantName = str
    _Integrator = str
else:
    _PlantName = Literal[tuple(PLANTS)]
    _Integrator = Literal[tuple(dict.fromkeys(i for k in PLANTS.values() for i in k.integrators))]


class SimSection(_Section):
    """``[sim]``: duration, plant, integrator, substeps or timestep, realism options, seed."""

    duration: Positive | None = None
    plant: _PlantName = "mujoco"
    integrator: _Integrator | None = None
    substeps: Annotated[Integer, Field(ge=1, le=1000)] | None = None
    timestep: Positive | None = None
    seed: Annotated[Integer, Field(ge=0)] = 0
    delay: Annotated[Integer, Field(ge=0, le=1000)] = 0
    servo_hz: Positive = 20.0
    servo_damping: Positive = 1.0
    friction: FrictionSection | None = None
    payload: PayloadSection | None = None
    noise: NoiseSection | None = None

    @model_validator(mode="after")
    def _consistent(self) -> SimSection:
        if self.integrator is not None and self.integrator not in _PLANT_INTEGRATORS[self.plant]:
            known = ", ".join(_PLANT_INTEGRATORS[self.plant])
            raise _issue("integrator", f"the {self.plant} plant integrates with one of {known}")
        if self.substeps is not None and self.timestep is not None:
            raise _issue("timestep", "give substeps or timestep, not both")
        return self

    @property
    def integrator_name(self) -> str:
        """The integrator, or the plant's default (``implicitfast`` for MuJoCo, ``RK4`` ideal)."""
        return self.integrator or _PLANT_INTEGRATORS[self.plant][0]


class VariantSection(_Section):
    """``[[variants]]``: a ``name`` and dotted-key overrides ``set = {"avoidance.M_N" = 0.2}``."""

    name: Name
    description: str = ""
    set: dict[str, Any] = Field(default_factory=dict)


class Scenario(_Section):
    """A validated scenario (the TOML file's tables as fields; see ``docs/scenarios.md``)."""

    name: str = ""
    description: str = ""
    robot: dict[str, Any]
    task: TaskSection = TaskSection()
    initial: InitialSection
    trajectory: Annotated[list[TrajectoryEntry], Field(min_length=1)]
    obstacles: list[ObstacleSpec] = Field(default_factory=list)
    sensor: CameraSection | None = None
    avoidance: AvoidanceSection = AvoidanceSection()
    emergency: EmergencySection = EmergencySection()
    joint_limits: JointLimitsSection = JointLimitsSection()
    control: ControlSection = ControlSection()
    sim: SimSection = SimSection()
    variants: list[VariantSection] = Field(default_factory=list)

    _raw: dict[str, Any] = PrivateAttr(default_factory=dict)
    _base_dir: Path | None = PrivateAttr(default=None)
    _source: str = PrivateAttr(default="")
    _variant: str | None = PrivateAttr(default=None)
    _overrides: tuple[str, ...] = PrivateAttr(default=())

    @model_validator(mode="after")
    def _consistent(self) -> Scenario:
        if not self.robot:
            raise _issue("robot", "expected builtin = NAME, urdf = PATH or a DH table")
        if self.sim.timestep is not None:
            ratio = self.control.period / self.sim.timestep
            if abs(ratio - round(ratio)) > 1e-6 or round(ratio) < 1:
                raise _issue(
                    "sim.timestep",
                    f"must divide the control period {self.control.period} s into whole substeps",
                )
        names = [v.name for v in self.variants]
        for i, name in enumerate(names):
            if name in names[:i]:
                raise _issue(f"variants[{i}].name", f"variant {name!r} is defined twice")
        return self

    # ---------------------------------------------------------------- access
    @property
    def base_dir(self) -> Path | None:
        """Folder relative paths in the file (URDF, point-cloud files) are resolved from."""
        return self._base_dir

    @property
    def source(self) -> str:
        """Where the scenario came from (a path or ``builtin:NAME``)."""
        return self._source

    @property
    def variant_name(self) -> str | None:
        """The variant this scenario is (after :meth:`variant`), else None."""
        return self._variant

    @property
    def raw(self) -> dict[str, Any]:
        """A copy of the raw table (after overrides) this scenario was validated from."""
        return copy.deepcopy(self._raw)

    @property
    def variant_names(self) -> tuple[str, ...]:
        """Names of the ``[[variants]]``, in file order."""
        return tuple(v.name for v in self.variants)

    @property
    def substeps(self) -> int:
        """Plant steps per control period (from ``sim.substeps`` or ``sim.timestep``; default 1)."""
        if self.sim.substeps is not None:
            return int(self.sim.substeps)
        if self.sim.timestep is not None:
            return max(1, round(self.control.period / self.sim.timestep))
        return 1

    def variant(self, name: str) -> Scenario:
        """This scenario with variant ``name``'s overrides applied (validated; no variants left)."""
        for i, v in enumerate(self.variants):
            if v.name == name:
                raw = self.raw
                raw.pop("variants", None)
                items = list(v.set.items())
                for key, _ in items:
                    if key.split(".")[0].split("[")[0] in ("variants", "name"):
                        raise InputError(
                            f"variants[{i}].set", key, "a variant cannot change this key"
                        )
                try:
                    late = [o for o in self._overrides if not _touches_variants(o)]
                    raw = apply_overrides(apply_overrides(raw, items), late)
                    out = parse_scenario(raw, base_dir=self._base_dir, source=self._source)
                except InputError as exc:
                    raise InputError(
                        f"variant {name!r}: {exc.field}", exc.value, exc.expected
                    ) from None
                out._variant = name
                return out
        raise UnknownNameError("variant", name, self.variant_names)

    def runs(self) -> list[tuple[str, Scenario]]:
        """``(name, scenario)`` to simulate: every variant, or the scenario itself (named after it)."""
        if not self.variants:
            return [(self.name or "run", self)]
        return [(v.name, self.variant(v.name)) for v in self.variants]


# ------------------------------------------------------------- error messages
_TAG_CHOICES = {
    "shape": "'sphere', 'capsule', 'box', 'point_cloud'",
    "kind": "'static', 'constant_velocity', 'waypoints', 'circle'",
}
_TAGS = {t.strip(" '") for choices in _TAG_CHOICES.values() for t in choices.split(",")}


def _members(tp: Any) -> list[Any]:
    origin = get_origin(tp)
    if origin is Annotated:
        return _members(get_args(tp)[0])
    if origin in (Union, types.UnionType):
        return [m for a in get_args(tp) if a is not type(None) for m in _members(a)]
    return [tp]


def _walk(loc: Iterable[Any], extra_key: bool) -> tuple[list[str | int], list[type[BaseModel]]]:
    """The displayed key path of a pydantic ``loc`` and the models at its end."""
    parts = list(loc)
    shown: list[str | int] = []
    current: list[Any] = [Scenario]
    for i, part in enumerate(parts):
        nxt: list[Any] = []
        is_field = False
        for tp in current:
            for m in _members(tp):
                if isinstance(part, int) and get_origin(m) is list:
                    nxt.append(get_args(m)[0])
                    is_field = True
                elif isinstance(m, type) and issubclass(m, BaseModel) and isinstance(part, str):
                    if part in m.model_fields:
                        nxt.append(m.model_fields[part].annotation)
                        is_field = True
                    elif part in _TAGS and _tag_of(m) == part:
                        nxt.append(m)
        last = i == len(parts) - 1
        if is_field or (last and extra_key):
            shown.append(part)
        if nxt:
            current = nxt
    models = [m for tp in current for m in _members(tp) if isinstance(m, type)]
    return shown, [m for m in models if issubclass(m, BaseModel)]


def _tag_of(model: type[BaseModel]) -> str | None:
    for name in ("shape", "kind"):
        f = model.model_fields.get(name)
        if f is not None and get_origin(f.annotation) is Literal:
            args = get_args(f.annotation)
            if len(args) == 1:
                return str(args[0])
    return None


def key_path(parts: Iterable[str | int], prefix: str = "") -> str:
    """``("obstacles", 1, "radius")`` -> ``obstacles[1].radius``."""
    out = prefix
    for p in parts:
        if isinstance(p, int):
            out += f"[{p}]"
        else:
            out += f".{p}" if out else str(p)
    return out


def _message(err: Mapping[str, Any], parents: list[type[BaseModel]]) -> str:
    kind = err["type"]
    ctx = err.get("ctx") or {}
    if kind == "extra_forbidden":
        known = sorted({k for m in parents for k in m.model_fields})
        return "unknown key" + (f"; known: {', '.join(known)}" if known else "")
    if kind == "missing":
        return "required key is missing"  # the caller shows no value
    bounds = {
        "greater_than": "must be > {gt}",
        "greater_than_equal": "must be >= {ge}",
        "less_than": "must be < {lt}",
        "less_than_equal": "must be <= {le}",
    }
    if kind in bounds:
        return bounds[kind].format(**{k: _fmt_number(v) for k, v in ctx.items()})
    if kind == "literal_error":
        return f"expected {ctx.get('expected', 'one of the listed values')}"
    if kind == "union_tag_invalid":
        return f"expected one of {ctx.get('expected_tags', '')}"
    if kind == "union_tag_not_found":
        disc = str(ctx.get("discriminator", "")).strip("'")
        return f"required key is missing; expected one of {_TAG_CHOICES.get(disc, '')}"
    if kind == "too_short":
        return f"expected at least {ctx.get('min_length')} entries"
    if kind in ("model_type", "dict_type", "model_attributes_type"):
        return "expected a table"
    if kind in ("list_type", "tuple_type"):
        return "expected a list"
    if kind in ("bool_type", "bool_parsing"):
        return "expected true or false"
    if kind in ("string_type",):
        return "expected a string"
    if kind == "string_pattern_mismatch":
        return "expected letters, digits, '_', '-' or '.' only"
    if kind in ("float_type", "float_parsing", "int_type", "int_parsing", "finite_number"):
        return "expected a finite number"
    return str(err["msg"]).removeprefix("Value error, ")


def _fmt_number(v: Any) -> str:
    return f"{v:g}" if isinstance(v, float) else str(v)


def _dig(value: Any, parts: list[str | int]) -> Any:
    """``value[p0][p1]...`` through tables and lists, None where the path ends."""
    for p in parts:
        if isinstance(value, Mapping):
            value = value.get(p)
        elif isinstance(value, list) and isinstance(p, int) and p < len(value):
            value = value[p]
        else:
            return None
    return value


def _validation_error(exc: ValidationError, prefix: str = "") -> InputError:
    """The most useful pydantic error as an InputError naming its key path."""
    errors = exc.errors()
    # A union member mismatch ("to" as list vs table) is noise next to a real error.
    err = next((e for e in errors if e["type"] not in ("model_type", "list_type")), errors[0])
    loc = list(err["loc"])
    value = err.get("input")
    msg = _message(err, [])
    if err["type"] in ("union_tag_invalid", "union_tag_not_found"):
        disc = str((err.get("ctx") or {}).get("discriminator", "")).strip("'")
        loc.append(disc)
        value = value.get(disc) if isinstance(value, Mapping) else value
    match = re.match(r"^\[\[(.+?)\]\] (.*)$", msg, re.DOTALL)
    if match:
        key, msg = match.groups()
        sub = [int(p) if p.isdigit() else p for p in re.split(r"\.|\[|\]", key) if p]
        value = _dig(value, sub) if isinstance(value, Mapping) else value
        loc += sub
    if err["type"] == "missing":
        if loc and isinstance(loc[-1], int):  # a short fixed-length list
            msg, loc = "too few values", loc[:-1]
        else:
            value = None
    shown, _ = _walk(loc, err["type"] == "extra_forbidden")
    if err["type"] == "extra_forbidden":
        _, parents = _walk(loc[:-1], False)
        msg = _message(err, parents)
    return InputError(key_path(shown, prefix) or prefix or "scenario", value, msg)


# ------------------------------------------------------------------ overrides
def _touches_variants(override: str) -> bool:
    head = override.split("=", 1)[0].strip().split(".")[0].split("[")[0]
    return head in ("variants", "name")


_KEY = re.compile(r"^[A-Za-z_][A-Za-z0-9_-]*(\[\d+\])*(\.[A-Za-z_][A-Za-z0-9_-]*(\[\d+\])*)*$")


def _parse_key(key: str) -> list[str | int]:
    if not _KEY.match(key):
        raise InputError(
            "--set", key, "expected a dotted key such as sim.duration or obstacles[0].radius"
        )
    parts: list[str | int] = []
    for token in key.split("."):
        name, *idx = re.split(r"\[", token)
        parts.append(name)
        parts += [int(i.rstrip("]")) for i in idx]
    return parts


def _parse_value(text: str) -> Any:
    try:
        return tomllib.loads(f"v = {text}")["v"]
    except tomllib.TOMLDecodeError:
        return text.strip()


def apply_overrides(
    raw: Mapping[str, Any], overrides: Iterable[str | tuple[str, Any]]
) -> dict[str, Any]:
    """A copy of ``raw`` with ``key.path=value`` overrides (or ``(key, value)`` pairs) applied.

    Tables on the path are created as needed; list entries must exist.
    """
    out = copy.deepcopy(dict(raw))
    for item in overrides:
        if isinstance(item, str):
            if "=" not in item:
                raise InputError("--set", item, "expected key.path=value")
            key, text = item.split("=", 1)
            key, value = key.strip(), _parse_value(text)
        else:
            key, value = item
        parts = _parse_key(key)
        node: Any = out
        for i, part in enumerate(parts[:-1]):
            nxt = parts[i + 1]
            where = key_path(parts[: i + 1])
            if isinstance(part, int):
                if not isinstance(node, list) or part >= len(node):
                    size = len(node) if isinstance(node, list) else 0
                    raise InputError(key, value, f"{where} does not exist ({size} entries)")
                node = node[part]
                continue
            if not isinstance(node, dict):
                raise InputError(key, value, f"{where} is not inside a table")
            if part not in node:
                if isinstance(nxt, int):
                    raise InputError(key, value, f"{where} does not exist")
                node[part] = {}
            node = node[part]
        last = parts[-1]
        if isinstance(last, int):
            if not isinstance(node, list) or last >= len(node):
                raise InputError(key, value, f"{key_path(parts)} does not exist")
            node[last] = value
        elif isinstance(node, dict):
            node[last] = value
        else:
            raise InputError(key, value, f"{key_path(parts[:-1])} is not a table")
    return out


# -------------------------------------------------------------------- loading
def parse_scenario(
    raw: Mapping[str, Any], *, base_dir: Path | None = None, source: str = ""
) -> Scenario:
    """Validate a raw table (a parsed TOML document) into a :class:`Scenario` (schema only)."""
    try:
        scenario = Scenario.model_validate(dict(raw))
    except ValidationError as exc:
        raise _validation_error(exc) from None
    scenario._raw = copy.deepcopy(dict(raw))
    scenario._base_dir = base_dir
    scenario._source = source
    return scenario


def builtin_scenarios() -> dict[str, str]:
    """Built-in scenario names and their one-line descriptions."""
    out = {}
    folder = resources.files("elbowroom") / "scenarios"
    for entry in sorted(folder.iterdir(), key=lambda e: e.name):
        if entry.name.endswith(".toml"):
            doc = tomllib.loads(entry.read_text())
            out[entry.name[:-5]] = str(doc.get("description", "")).strip().splitlines()[0:1]
    return {k: (v[0] if v else "") for k, v in out.items()}


def scenario_path(name: str) -> Path:
    """Path of the built-in scenario ``name``."""
    path = Path(str(resources.files("elbowroom") / "scenarios" / f"{name}.toml"))
    if not path.is_file():
        raise UnknownNameError("scenario", name, builtin_scenarios())
    return path


def load_scenario(
    name_or_path: str | Path,
    overrides: Iterable[str] = (),
    *,
    check: bool = True,
) -> Scenario:
    """A scenario by built-in name or file path, with ``key.path=value`` overrides, validated.

    With ``check`` every variant is also built (see the module docstring).

    Raises:
        InputError: a bad key or value (the message names its key path), a file
            that is missing or not valid TOML, an impossible scenario.
        UnknownNameError: neither a built-in name nor an existing file.
    """
    text = str(name_or_path)
    path = Path(text)
    if not path.suffix and text in builtin_scenarios():
        path, source = scenario_path(text), f"builtin:{text}"
    elif path.is_file():
        source = str(path)
    elif path.suffix:
        raise InputError("scenario", text, "file not found")
    else:
        raise UnknownNameError("scenario", text, [*builtin_scenarios(), "<file>.toml"])
    try:
        doc = tomllib.loads(path.read_text())
    except tomllib.TOMLDecodeError as exc:
        raise InputError(path.name, text, f"is not valid TOML ({exc})") from None
    doc.setdefault("name", path.stem)
    overrides = tuple(overrides)
    raw = apply_overrides(doc, overrides)
    scenario = parse_scenario(raw, base_dir=path.parent.resolve(), source=source)
    scenario._overrides = overrides
    if check:
        from elbowroom.sim.setup import build_runs

        build_runs(scenario)
    return scenario
