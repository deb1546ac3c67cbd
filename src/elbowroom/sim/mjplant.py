"""The MuJoCo plant: the robot from ``robot.to_mjcf()``, obstacles as mocap bodies, real contacts.

The model is the robot's MJCF (same bodies, inertias, limits, armature,
friction; one torque motor per joint limited to ``tau_max``) with the obstacles
added by :func:`elbowroom.sim.mjscene.add_obstacles` and an optional payload
body at the end-effector site. The plant step is ``mj_step`` with
``timestep = dt / substeps`` and the chosen integrator (``"implicitfast"`` by
default; ``"RK4"``, ``"Euler"``, ``"implicit"``). Joint limits are enforced by
MuJoCo; contacts between arm capsules and obstacle geoms produce contact forces
(the controller feels them as a disturbance) and are reported by :meth:`MujocoPlant.contacts`.

Extra friction (:class:`~elbowroom.sim.plant.Friction`) is added to
``dof_damping`` (viscous) and ``dof_frictionloss`` (Coulomb).
"""

from __future__ import annotations

import math
from collections.abc import Sequence
from typing import TYPE_CHECKING, Any

import numpy as np

from elbowroom.sim.mjscene import add_obstacles, add_payload
from elbowroom.sim.plant import Contact, Friction, Payload, Plant, SimulationError
from elbowroom.sim.plants import PLANTS, check_integrator

if TYPE_CHECKING:
    from elbowroom.robot.model import Robot
    from elbowroom.scene.obstacles import Obstacle

__all__ = ["INTEGRATORS", "MujocoPlant"]

#: MuJoCo integrators accepted by the plant (its entry in :data:`~elbowroom.sim.plants.PLANTS`).
INTEGRATORS = PLANTS["mujoco"].integrators


class MujocoPlant(Plant):
    """``robot`` simulated by MuJoCo with ``obstacles`` as mocap bodies (see the module docstring).

    Args:
        robot: the robot.
        obstacles: the true obstacles (spheres, capsules and boxes get bodies).
        integrator: MuJoCo integrator name.
        substeps: ``mj_step`` calls per :meth:`step` call.
        friction: extra friction in the plant only.
        payload: extra end-effector mass in the plant only.
        **servo: ``servo_hz``, ``servo_damping`` (velocity commands).

    Attributes:
        model, data: the ``mujoco.MjModel`` and ``mujoco.MjData``.
    """

    name = "mujoco"

    def __init__(
        self,
        robot: Robot,
        obstacles: Sequence[Obstacle] = (),
        *,
        integrator: str = "implicitfast",
        substeps: int = 1,
        friction: Friction | None = None,
        payload: Payload | None = None,
        **servo: Any,
    ) -> None:
        super().__init__(robot, obstacles, substeps=substeps, **servo)
        check_integrator("mujoco", integrator)
        import mujoco

        self._mj = mujoco
        self.integrator = integrator
        spec = mujoco.MjSpec.from_string(robot.to_mjcf(integrator=integrator))
        self.bodies = add_obstacles(spec, self.obstacles)
        if payload is not None:
            add_payload(spec, payload)
        self.model: Any = spec.compile()
        self.data: Any = mujoco.MjData(self.model)
        m = self.model
        names = robot.joint_names
        self._qadr = np.array([m.joint(nm).qposadr[0] for nm in names], dtype=np.intp)
        self._vadr = np.array([m.joint(nm).dofadr[0] for nm in names], dtype=np.intp)
        self._act = np.array([m.actuator(f"motor_{nm}").id for nm in names], dtype=np.intp)
        if friction is not None:
            extra_v, extra_c = friction.arrays(self.n)
            m.dof_damping[self._vadr] += extra_v
            m.dof_frictionloss[self._vadr] += extra_c
        # geom id -> capsule index (arm) / obstacle index
        self._geom_capsule = np.full(m.ngeom, -1, dtype=np.intp)
        self._geom_obstacle = np.full(m.ngeom, -1, dtype=np.intp)
        for i in range(len(robot.capsules)):
            gid = mujoco.mj_name2id(m, mujoco.mjtObj.mjOBJ_GEOM, f"capsule{i}")
            if gid >= 0:
                self._geom_capsule[gid] = i
        self._mocap: list[tuple[int, Obstacle]] = []
        for b in self.bodies:
            self._geom_obstacle[m.geom(b.geom).id] = b.obstacle
            self._mocap.append((int(m.body(b.body).mocapid[0]), self.obstacles[b.obstacle]))
        self._moving = [(k, o) for k, o in self._mocap if o.moving]
        self._dt = -1.0
        self._contacts: tuple[Contact, ...] = ()
        self._warn = int(mujoco.mjtWarning.mjWARN_BADQACC)
        self._views()

    def _reset(self, q: np.ndarray, dq: np.ndarray) -> None:
        mj = self._mj
        mj.mj_resetData(self.model, self.data)
        self.data.qpos[self._qadr] = q
        self.data.qvel[self._vadr] = dq
        for k, o in self._mocap:
            self.data.mocap_pos[k] = o.position(0.0)
        mj.mj_forward(self.model, self.data)
        self._contacts = ()
        self._views()

    def _views(self) -> None:
        """Views of ``data`` read and written every period (each attribute access of the
        bindings builds a new array), and plain slices where the joints are contiguous."""
        d = self.data
        self._qpos, self._qvel, self._ctrl = d.qpos, d.qvel, d.ctrl
        self._bad_qacc = d.warning[self._warn]
        self._mocap_pos = d.mocap_pos

        def span(idx: np.ndarray) -> slice | np.ndarray:
            lo = int(idx[0]) if idx.size else 0
            same = idx.size and np.array_equal(idx, np.arange(lo, lo + idx.size))
            return slice(lo, lo + idx.size) if same else idx

        self._qs, self._vs, self._as = span(self._qadr), span(self._vadr), span(self._act)

    def state(self) -> tuple[np.ndarray, np.ndarray]:
        return self._qpos[self._qs].copy(), self._qvel[self._vs].copy()

    def _peek(self) -> tuple[np.ndarray, np.ndarray]:
        return self._qpos[self._qs], self._qvel[self._vs]

    def move_obstacles(self, t: float) -> None:
        for k, o in self._moving:
            self._mocap_pos[k] = o.position(t)

    def _advance(self, tau: np.ndarray, h: float, substep: int) -> None:
        if h != self._dt:
            self.model.opt.timestep = h
            self._dt = h
        d = self.data
        if substep == 0:
            self._contacts = ()
        self._ctrl[self._as] = tau
        warning = self._bad_qacc
        before = warning.number
        self._mj.mj_step(self.model, d)
        if warning.number != before or not math.isfinite(sum(self._qvel.tolist())):
            raise SimulationError(
                f"MuJoCo reported an unstable simulation at t = {self.time:.4f} s "
                "(bad accelerations); lower the timestep or use more substeps"
            )
        if d.ncon:
            self._record_contacts()

    def _record_contacts(self) -> None:
        d = self.data
        found = {(c.obstacle, c.capsule): c for c in self._contacts}
        for i in range(d.ncon):
            con = d.contact[i]
            if con.dist > 0.0:
                continue
            g1, g2 = int(con.geom[0]), int(con.geom[1])
            obstacle = max(self._geom_obstacle[g1], self._geom_obstacle[g2])
            capsule = max(self._geom_capsule[g1], self._geom_capsule[g2])
            if obstacle < 0 or capsule < 0:
                continue
            key = (int(obstacle), int(capsule))
            depth = float(-con.dist)
            if key not in found or found[key].depth < depth:
                found[key] = Contact(key[0], key[1], depth, np.array(con.pos, dtype=float))
        self._contacts = tuple(found.values())

    def contacts(self) -> tuple[Contact, ...]:
        return self._contacts
