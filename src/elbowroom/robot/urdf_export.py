"""Any :class:`~elbowroom.robot.model.Robot` as URDF text (:func:`to_urdf`): one link per
joint body, capsules as collision cylinders. Reading a URDF is :mod:`elbowroom.robot.urdf`."""

from __future__ import annotations

import math
from typing import TYPE_CHECKING

import numpy as np
import pinocchio as pin

if TYPE_CHECKING:
    from elbowroom.robot.model import Robot

__all__ = ["to_urdf"]


def _origin(M: pin.SE3) -> str:
    rpy = pin.rpy.matrixToRpy(M.rotation)
    return (
        f'<origin xyz="{" ".join(repr(float(x)) for x in M.translation)}" '
        f'rpy="{" ".join(repr(float(x)) for x in rpy)}"/>'
    )


def to_urdf(robot: Robot) -> str:
    """URDF text of ``robot``: one link per joint body, capsules as collision cylinders.

    A link frame that coincides with its joint's frame names that joint's body;
    any other (a standard-DH frame sits at the far end of its link) becomes a
    fixed child link of the same name, so that ``link_pose(q, name)`` is the same
    after a round trip. The end effector is a fixed child link ``ee``. Inertia is
    written about the COM in the joint frame. URDF has no field for rotor
    inertia: ``armature`` is not written.
    """
    model = robot.model
    jname = {j: model.names[j] for j in range(model.njoints)}
    lname: dict[int, str] = {}
    extra: list[tuple[int, str, pin.SE3]] = []
    for k, fid in enumerate(robot.link_frame_ids):
        f = model.frames[fid]
        if f.parentJoint not in lname and f.placement.isIdentity(1e-15):
            lname[f.parentJoint] = robot.link_names[k]
        else:
            extra.append((int(f.parentJoint), robot.link_names[k], f.placement))
    taken = set(lname.values()) | {name for _, name, _ in extra}
    for j in range(model.njoints):
        if j not in lname:
            base = "base" if j == 0 else f"body{j}"
            lname[j] = base if base not in taken else f"{base}_{robot.name}"
    out = [f'<?xml version="1.0"?>\n<robot name="{robot.name}">']

    def link_xml(j: int) -> str:
        parts = [f'  <link name="{lname[j]}">']
        if j > 0:
            I = model.inertias[j]
            c = I.inertia
            parts.append(
                f'    <inertial><origin xyz="{" ".join(repr(float(x)) for x in I.lever)}" '
                f'rpy="0 0 0"/><mass value="{float(I.mass)!r}"/>'
                f'<inertia ixx="{float(c[0, 0])!r}" ixy="{float(c[0, 1])!r}" ixz="{float(c[0, 2])!r}" '
                f'iyy="{float(c[1, 1])!r}" iyz="{float(c[1, 2])!r}" izz="{float(c[2, 2])!r}"/></inertial>'
            )
        for cap in robot.capsules:
            if cap.joint != j:
                continue
            axis = cap.b - cap.a
            length = float(np.linalg.norm(axis))
            z = axis / length if length > 1e-12 else np.array([0.0, 0.0, 1.0])
            x = np.cross(z, [1.0, 0.0, 0.0])
            if np.linalg.norm(x) < 1e-6:
                x = np.cross(z, [0.0, 1.0, 0.0])
            x /= np.linalg.norm(x)
            R = np.column_stack([x, np.cross(z, x), z])
            origin = _origin(pin.SE3(R, 0.5 * (cap.a + cap.b)))
            parts.append(
                f'    <collision>{origin}<geometry><cylinder radius="{float(cap.radius)!r}" '
                f'length="{float(length)!r}"/></geometry></collision>'
            )
        parts.append("  </link>")
        return "\n".join(parts)

    out.append(link_xml(0))
    from elbowroom.robot.mujoco_export import _axis

    for j in range(1, model.njoints):
        kind, axis = _axis(model.joints[j])
        i = model.joints[j].idx_v
        jtype = "prismatic" if kind == "slide" else "revolute"
        lo, hi = robot.q_min[i], robot.q_max[i]
        if jtype == "revolute" and not (math.isfinite(lo) and math.isfinite(hi)):
            jtype = "continuous"
        limit = (
            f'<limit lower="{float(lo)!r}" upper="{float(hi)!r}" '
            if math.isfinite(lo) and math.isfinite(hi)
            else "<limit "
        )
        eff = robot.tau_max[i] if math.isfinite(robot.tau_max[i]) else 0.0
        vel = robot.dq_max[i] if math.isfinite(robot.dq_max[i]) else 0.0
        out.append(link_xml(j))
        out.append(
            f'  <joint name="{jname[j]}" type="{jtype}"><parent link="{lname[model.parents[j]]}"/>'
            f'<child link="{lname[j]}"/>{_origin(model.jointPlacements[j])}'
            f'<axis xyz="{" ".join(repr(float(x)) for x in axis)}"/>'
            f'{limit}effort="{float(eff)!r}" velocity="{float(vel)!r}"/>'
            f'<dynamics damping="{float(robot.viscous[i])!r}" friction="{float(robot.coulomb[i])!r}"/></joint>'
        )
    for j, name, placement in extra:
        out.append(f'  <link name="{name}"/>')
        out.append(
            f'  <joint name="{name}_fixed" type="fixed"><parent link="{lname[j]}"/>'
            f'<child link="{name}"/>{_origin(placement)}</joint>'
        )
    ee = model.frames[robot.ee_frame_id]
    written = set(lname.values()) | {name for _, name, _ in extra}
    ee_link = robot.link_names[-1] if robot.link_frame_ids[-1] == robot.ee_frame_id else None
    if ee_link != "ee":
        # The end effector is not already a link named "ee" (a robot read back from an
        # export is): add it, under a name no other link has.
        name = "ee"
        while name in written:
            name = f"{name}_{robot.name}" if name == "ee" else f"{name}_"
        out.append(f'  <link name="{name}"/>')
        out.append(
            f'  <joint name="{name}_joint" type="fixed"><parent link="{lname[ee.parentJoint]}"/>'
            f'<child link="{name}"/>{_origin(ee.placement)}</joint>'
        )
    out.append("</robot>")
    return "\n".join(out) + "\n"
