"""The URDF path: export round trip, a hand-written URDF, SRS frames on a URDF arm."""

from __future__ import annotations

import itertools
import math
import xml.etree.ElementTree as ET
from pathlib import Path

import numpy as np
import pytest

import elbowroom as er
from elbowroom import Robot, load_robot
from elbowroom.robot.urdf import to_urdf
from elbowroom.scene.proximity import arm_geometry

DATA = Path(__file__).parent / "data"
ARM3 = DATA / "arm3.urdf"
BUILTIN_NAMES = ("seed7", "seed5", "panda", "iiwa14")
FINGERS = ("finger_left", "finger_right")
N_SAMPLES = 20


# ------------------------------------------------------------------- helpers
def _rpy(roll: float, pitch: float, yaw: float) -> np.ndarray:
    """URDF fixed-axis roll-pitch-yaw: Rz(yaw) Ry(pitch) Rx(roll)."""
    cr, sr = math.cos(roll), math.sin(roll)
    cp, sp = math.cos(pitch), math.sin(pitch)
    cy, sy = math.cos(yaw), math.sin(yaw)
    rx = np.array([[1, 0, 0], [0, cr, -sr], [0, sr, cr]])
    ry = np.array([[cp, 0, sp], [0, 1, 0], [-sp, 0, cp]])
    rz = np.array([[cy, -sy, 0], [sy, cy, 0], [0, 0, 1]])
    return rz @ ry @ rx


def _axis_angle(axis: np.ndarray, angle: float) -> np.ndarray:
    """Rodrigues' rotation about a (not necessarily unit) axis."""
    k = np.asarray(axis, dtype=float) / np.linalg.norm(axis)
    K = np.array([[0, -k[2], k[1]], [k[2], 0, -k[0]], [-k[1], k[0], 0]])
    return np.eye(3) + math.sin(angle) * K + (1 - math.cos(angle)) * K @ K


def _homogeneous(R: np.ndarray, p: np.ndarray) -> np.ndarray:
    T = np.eye(4)
    T[:3, :3] = R
    T[:3, 3] = p
    return T


def _vec(text: str | None, default: str = "0 0 0") -> np.ndarray:
    return np.array([float(x) for x in (text or default).split()])


def _origin(elem: ET.Element) -> np.ndarray:
    """The (4, 4) transform of an element's <origin> child (identity if absent)."""
    o = elem.find("origin")
    if o is None:
        return np.eye(4)
    return _homogeneous(_rpy(*_vec(o.get("rpy"))), _vec(o.get("xyz")))


class HandURDF:
    """A tiny independent URDF reader: chain transforms and collision shapes."""

    def __init__(self, path: Path) -> None:
        root = ET.parse(path).getroot()
        self.links = {link.get("name"): link for link in root.iter("link")}
        self.joint_of_child: dict[str, ET.Element] = {}
        for joint in root.iter("joint"):
            self.joint_of_child[joint.find("child").get("link")] = joint

    def link_pose(self, link: str, q: dict[str, float]) -> np.ndarray:
        """World pose of ``link`` with joint values ``q`` by name (missing joints at 0)."""
        chain = []
        while link in self.joint_of_child:
            joint = self.joint_of_child[link]
            chain.append(joint)
            link = joint.find("parent").get("link")
        T = np.eye(4)
        for joint in reversed(chain):
            T = T @ _origin(joint)
            kind = joint.get("type")
            value = q.get(joint.get("name"), 0.0)
            axis_el = joint.find("axis")
            axis = _vec(axis_el.get("xyz") if axis_el is not None else None, "1 0 0")
            if kind in ("revolute", "continuous"):
                T = T @ _homogeneous(_axis_angle(axis, value), np.zeros(3))
            elif kind == "prismatic":
                T = T @ _homogeneous(np.eye(3), value * axis / np.linalg.norm(axis))
        return T

    def shapes(self, link: str) -> list[tuple[str, np.ndarray, ET.Element]]:
        """(tag, transform in the link frame, geometry element) of each collision shape."""
        out = []
        for col in self.links[link].iter("collision"):
            shape = next(iter(col.find("geometry")))
            out.append((shape.tag, _origin(col), shape))
        return out


def _point_segment_distance(p: np.ndarray, a: np.ndarray, b: np.ndarray) -> float:
    ab = b - a
    t = 0.0 if ab @ ab < 1e-300 else float(np.clip((p - a) @ ab / (ab @ ab), 0.0, 1.0))
    return float(np.linalg.norm(p - (a + t * ab)))


def _segments_equal(a1, b1, a2, b2, tol: float) -> bool:
    """Same segment, in either direction."""
    same = np.allclose(a1, a2, rtol=0, atol=tol) and np.allclose(b1, b2, rtol=0, atol=tol)
    flipped = np.allclose(a1, b2, rtol=0, atol=tol) and np.allclose(b1, a2, rtol=0, atol=tol)
    return same or flipped


def _assert_capsule_sets_equal(caps1, caps2, tol: float) -> None:
    """Two (a, b, radius) triples describe the same set of capsules (any order)."""
    a1, b1, r1 = caps1
    a2, b2, r2 = caps2
    assert len(r1) == len(r2)
    unmatched = list(range(len(r2)))
    for i in range(len(r1)):
        hit = next(
            (
                j
                for j in unmatched
                if abs(r1[i] - r2[j]) <= tol and _segments_equal(a1[i], b1[i], a2[j], b2[j], tol)
            ),
            None,
        )
        assert hit is not None, f"capsule {i} ({a1[i]}, {b1[i]}, r={r1[i]}) has no match"
        unmatched.remove(hit)


def _rel_close(actual: np.ndarray, expected: np.ndarray, rtol: float) -> None:
    scale = max(float(np.max(np.abs(expected))), 1e-12)
    np.testing.assert_allclose(actual, expected, rtol=0, atol=rtol * scale)


# ---------------------------------------------------------------- round trip
@pytest.fixture(scope="module", params=BUILTIN_NAMES)
def round_trip(request, tmp_path_factory):
    robot = load_robot(request.param)
    path = tmp_path_factory.mktemp("urdf") / f"{request.param}.urdf"
    path.write_text(to_urdf(robot))
    return robot, Robot.from_urdf(path, ee_frame="ee")


def test_round_trip_kinematics_and_dynamics(round_trip):
    robot, urdf = round_trip
    assert urdf.n == robot.n
    assert urdf.model.nq == urdf.model.nv == robot.n
    np.testing.assert_array_equal(urdf.q_min, robot.q_min)
    np.testing.assert_array_equal(urdf.q_max, robot.q_max)
    rng = np.random.default_rng(1234)
    for _ in range(N_SAMPLES):
        q = robot.random_configuration(rng)
        dq = rng.uniform(-2.0, 2.0, robot.n)
        np.testing.assert_allclose(urdf.fk(q), robot.fk(q), rtol=0, atol=1e-10)
        np.testing.assert_allclose(urdf.jacobian(q), robot.jacobian(q), rtol=0, atol=1e-10)
        _rel_close(urdf.mass_matrix(q), robot.mass_matrix(q), 1e-10)
        _rel_close(urdf.bias(q, dq), robot.bias(q, dq), 1e-10)
        for k, name in enumerate(robot.link_names):
            np.testing.assert_allclose(
                urdf.link_pose(q, name), robot.link_pose(q, k), rtol=0, atol=1e-12
            )


def test_a_second_round_trip_writes_each_link_once(round_trip, tmp_path):
    """A robot read back from an export already has its end effector as the link ``ee``:
    exporting it again writes that link once (URDF parsers refuse a repeated link), and
    the second round trip is the same robot."""
    robot, urdf = round_trip
    text = to_urdf(urdf)
    root = ET.fromstring(text)
    links = [e.get("name") for e in root.iter("link")]
    joints = [e.get("name") for e in root.iter("joint")]
    assert len(links) == len(set(links)) and len(joints) == len(set(joints))
    assert links.count("ee") == 1
    path = tmp_path / "again.urdf"
    path.write_text(text)
    again = Robot.from_urdf(path, ee_frame="ee")
    rng = np.random.default_rng(7)
    for _ in range(N_SAMPLES):
        q = robot.random_configuration(rng)
        np.testing.assert_allclose(again.fk(q), robot.fk(q), rtol=0, atol=1e-10)
        _rel_close(again.mass_matrix(q), robot.mass_matrix(q), 1e-10)


def test_round_trip_capsules(round_trip):
    robot, urdf = round_trip
    assert len(urdf.capsules) == len(robot.capsules)
    rng = np.random.default_rng(99)
    for _ in range(N_SAMPLES):
        q = robot.random_configuration(rng)
        _assert_capsule_sets_equal(
            arm_geometry(urdf).capsules_world(q), arm_geometry(robot).capsules_world(q), 1e-12
        )


# ------------------------------------------------------- hand-written URDF
@pytest.fixture(scope="module")
def hand() -> HandURDF:
    return HandURDF(ARM3)


@pytest.fixture(scope="module")
def arm3() -> Robot:
    return Robot.from_urdf(ARM3, ee_frame="tool", locked_joints=list(FINGERS))


def test_arm3_joints_unlocked():
    robot = Robot.from_urdf(ARM3, ee_frame="tool")
    # 3 revolute + 1 continuous + 2 prismatic fingers; the fixed tool joint is no DoF.
    assert robot.n == 6
    assert robot.model.nq == robot.model.nv == 6
    assert robot.joint_names == ("joint1", "joint2", "joint3", "joint4", *FINGERS)
    for j in range(1, robot.model.njoints):
        assert robot.model.joints[j].nq == robot.model.joints[j].nv == 1
    np.testing.assert_allclose(robot.q_min[4:], [0.0, 0.0])
    np.testing.assert_allclose(robot.q_max[4:], [0.04, 0.04])


def test_arm3_continuous_joint_is_revolute(arm3):
    i = arm3.joint_names.index("joint4")
    joint = arm3.model.joints[i + 1]
    assert joint.nq == joint.nv == 1
    kind = joint.shortname()
    assert kind.startswith(("JointModelR", "JointModelRevolute")), kind
    assert "Unbounded" not in kind and not kind.startswith("JointModelRUB"), kind
    np.testing.assert_allclose(arm3.q_min[:3], [-2.9, -1.8, -2.5])
    np.testing.assert_allclose(arm3.q_max[:3], [2.9, 1.8, 2.5])
    np.testing.assert_allclose(arm3.dq_max, [2.0, 2.0, 2.5, 3.0])
    np.testing.assert_allclose(arm3.tau_max, [50.0, 40.0, 30.0, 10.0])
    # It turns: a full turn is the identity, half a turn is not.
    q = np.array([0.3, -0.4, 0.5, 0.7])
    q_turn = q.copy()
    q_turn[i] += 2 * math.pi
    np.testing.assert_allclose(arm3.fk(q_turn), arm3.fk(q), atol=1e-12)
    q_half = q.copy()
    q_half[i] += math.pi
    assert not np.allclose(arm3.fk(q_half), arm3.fk(q), atol=1e-6)


def test_arm3_continuous_joint_has_no_limits(arm3):
    # Without limits means -inf/inf (as for an unbounded DH joint), not a huge finite number.
    i = arm3.joint_names.index("joint4")
    assert arm3.q_min[i] == -math.inf, arm3.q_min
    assert arm3.q_max[i] == math.inf, arm3.q_max


def test_arm3_continuous_joint_samples_in_pi_range(arm3):
    # Robot.random_configuration: "unbounded joints in [-pi, pi]".
    i = arm3.joint_names.index("joint4")
    qs = np.array([arm3.random_configuration(seed) for seed in range(10)])
    assert np.all(np.abs(qs[:, i]) <= math.pi), qs[:, i]


def test_arm3_joint_dynamics_read(arm3):
    # <dynamics damping friction> of the four arm joints (one of them continuous).
    np.testing.assert_allclose(arm3.viscous, [0.5, 0.4, 0.3, 0.2])
    np.testing.assert_allclose(arm3.coulomb, [0.1, 0.1, 0.05, 0.02])


@pytest.mark.parametrize(
    "locked",
    [list(FINGERS), dict.fromkeys(FINGERS, 0.0), {"finger_left": 0.02, "finger_right": 0.03}],
    ids=["names", "dict-zero", "dict-values"],
)
def test_arm3_locked_fingers(locked, hand):
    robot = Robot.from_urdf(ARM3, ee_frame="tool", locked_joints=locked)
    assert robot.n == 4
    assert robot.model.nq == robot.model.nv == 4
    assert robot.joint_names == ("joint1", "joint2", "joint3", "joint4")
    values = dict(locked) if isinstance(locked, dict) else dict.fromkeys(locked, 0.0)
    q = np.array([0.4, -0.7, 1.1, 2.3])
    qd = {"joint1": 0.4, "joint2": -0.7, "joint3": 1.1, "joint4": 2.3, **values}
    for link in ("tool", "finger_left_link", "finger_right_link"):
        np.testing.assert_allclose(
            robot.link_pose(q, link), hand.link_pose(link, qd), rtol=0, atol=1e-12
        )
    # The fingers' boxes ride on the locked fingers: their capsule midpoints move with them.
    a, b, _ = arm_geometry(robot).capsules_world(q)
    mids = 0.5 * (a + b)
    for finger in ("finger_left_link", "finger_right_link"):
        k = robot.link_names.index(finger)
        caps = [i for i, c in enumerate(robot.capsules) if c.link == k]
        assert len(caps) == 1
        _, T_col, _ = hand.shapes(finger)[0]
        centre = (hand.link_pose(finger, qd) @ T_col)[:3, 3]
        np.testing.assert_allclose(mids[caps[0]], centre, rtol=0, atol=1e-12)


def test_arm3_locked_dict_equals_list_at_zero():
    by_name = Robot.from_urdf(ARM3, ee_frame="tool", locked_joints=list(FINGERS))
    by_dict = Robot.from_urdf(ARM3, ee_frame="tool", locked_joints=dict.fromkeys(FINGERS, 0.0))
    q = np.array([0.1, 0.2, -0.3, 0.4])
    np.testing.assert_allclose(by_dict.fk(q), by_name.fk(q), atol=1e-15)
    np.testing.assert_allclose(by_dict.mass_matrix(q), by_name.mass_matrix(q), atol=1e-15)


@pytest.mark.parametrize(
    "q", [[0.0, 0.0, 0.0, 0.0], [0.4, -0.7, 1.1, 2.3], [-2.5, 1.3, -2.0, -5.0]]
)
def test_arm3_ee_pose_by_hand(arm3, hand, q):
    qd = dict(zip(("joint1", "joint2", "joint3", "joint4"), q, strict=True))
    np.testing.assert_allclose(arm3.fk(q), hand.link_pose("tool", qd), rtol=0, atol=1e-12)


def test_arm3_ee_pose_literal(arm3):
    # At q = 0 the tool pose is the product of the joint origins, written out here.
    T = np.eye(4)
    for xyz, rpy in (
        ((0, 0, 0.05), (0, 0, 0)),
        ((0, 0, 0.2), (0.1, -0.2, 0.3)),
        ((0.25, 0, 0), (0, 0, 0.2)),
        ((0.2, 0, 0), (0, 0.4, 0)),
        ((0.08, 0, 0.01), (0.5, 0, -0.25)),
    ):
        T = T @ _homogeneous(_rpy(*rpy), np.array(xyz, dtype=float))
    np.testing.assert_allclose(arm3.fk(np.zeros(4)), T, rtol=0, atol=1e-12)


ARM3_Q = np.array([0.4, -0.7, 1.1, 2.3])


def _match_shapes(robot: Robot, hand: HandURDF, q: np.ndarray) -> list[tuple[str, str, int]]:
    """Match every non-mesh collision shape of the URDF to one capsule of ``robot``.

    Cylinders: the same segment (axis, +-length/2 about the centre) and radius.
    Spheres: a zero-length capsule at the centre, same radius. Boxes: a capsule centred
    on the box, along its longest side, not longer than that side. Returns
    (link, tag, capsule index) per shape.
    """
    qd = dict(zip(robot.joint_names, q, strict=True))
    a, b, radius = arm_geometry(robot).capsules_world(q)
    links = [robot.link_names[c.link] for c in robot.capsules]
    used: list[tuple[str, str, int]] = []
    taken: set[int] = set()
    for link in hand.links:
        for tag, T_col, shape in hand.shapes(link):
            if tag == "mesh":
                continue
            T = hand.link_pose(link, qd) @ T_col
            centre, R = T[:3, 3], T[:3, :3]
            mine = [i for i, name in enumerate(links) if name == link and i not in taken]
            if tag == "cylinder":
                r, half = float(shape.get("radius")), 0.5 * float(shape.get("length"))
                ends = (centre - half * R[:, 2], centre + half * R[:, 2])
                hit = [
                    i
                    for i in mine
                    if abs(radius[i] - r) < 1e-12 and _segments_equal(a[i], b[i], *ends, 1e-12)
                ]
            elif tag == "sphere":
                r = float(shape.get("radius"))
                hit = [
                    i
                    for i in mine
                    if abs(radius[i] - r) < 1e-12
                    and _segments_equal(a[i], b[i], centre, centre, 1e-12)
                ]
            else:
                assert tag == "box"
                size = _vec(shape.get("size"))
                k = int(np.argmax(size))
                hit = []
                for i in mine:
                    seg = b[i] - a[i]
                    centred = np.allclose(0.5 * (a[i] + b[i]), centre, rtol=0, atol=1e-12)
                    along = (
                        np.linalg.norm(seg) < 1e-12
                        or np.linalg.norm(np.cross(seg, R[:, k])) < 1e-12
                    )
                    if centred and along and np.linalg.norm(seg) <= size[k] + 1e-12:
                        hit.append(i)
            assert len(hit) == 1, f"no capsule for the {tag} of {link}"
            taken.add(hit[0])
            used.append((link, tag, hit[0]))
    return used


def test_arm3_capsules_from_collision_shapes(arm3, hand):
    links = [arm3.link_names[c.link] for c in arm3.capsules]
    # Meshes (on base_link, link3 and tool) are skipped: 7 shapes remain.
    assert sorted(links) == sorted(
        ["link1", "link2", "link3", "link3", "link4", "finger_left_link", "finger_right_link"]
    )
    assert "base_link" not in links and "tool" not in links
    matched = _match_shapes(arm3, hand, ARM3_Q)
    assert sorted(tag for _, tag, _ in matched) == ["box"] * 4 + ["cylinder"] * 2 + ["sphere"]
    assert sorted(i for _, _, i in matched) == list(range(len(arm3.capsules)))
    # Capsules are attached to the joint that moves their link.
    for link, _, i in matched:
        parent = arm3.model.frames[arm3.model.getFrameId(link)].parentJoint
        assert arm3.capsules[i].joint == parent


def test_arm3_box_capsules_bound_their_boxes(arm3, hand):
    # robot/urdf.py: boxes become "their bounding capsule along the longest side".
    qd = dict(zip(arm3.joint_names, ARM3_Q, strict=True))
    a, b, radius = arm_geometry(arm3).capsules_world(ARM3_Q)
    problems = []
    for link, tag, i in _match_shapes(arm3, hand, ARM3_Q):
        if tag != "box":
            continue
        _, T_col, shape = next(s for s in hand.shapes(link) if s[0] == "box")
        T = hand.link_pose(link, qd) @ T_col
        size = _vec(shape.get("size"))
        corners = [
            T[:3, 3] + T[:3, :3] @ (0.5 * size * np.array(signs))
            for signs in itertools.product((-1.0, 1.0), repeat=3)
        ]
        worst = max(_point_segment_distance(c, a[i], b[i]) for c in corners)
        if worst > radius[i] + 1e-12:
            problems.append(
                f"{link}: a box corner is {worst:.6f} m from the capsule's "
                f"segment, radius {radius[i]:.6f} m"
            )
    assert not problems, "capsules do not bound their boxes: " + "; ".join(problems)


# ------------------------------------------------------- SRS frames on a URDF
# The exported URDF keeps the DH link frames under their names (standard-DH frames
# become fixed child links), so shoulder, elbow and wrist are link1, link3, link5
# as on the DH robot.
IIWA_SRS_FRAMES = ("link1", "link3", "link5")


@pytest.fixture(scope="module")
def iiwa_pair(tmp_path_factory):
    dh = load_robot("iiwa14")
    path = tmp_path_factory.mktemp("srs") / "iiwa14.urdf"
    path.write_text(to_urdf(dh))
    return dh, Robot.from_urdf(path, ee_frame="ee", srs_frames=IIWA_SRS_FRAMES)


def test_srs_frames_arm_angle(iiwa_pair):
    dh, urdf = iiwa_pair
    assert urdf.srs is not None
    rng = np.random.default_rng(7)
    for _ in range(N_SAMPLES):
        q = dh.random_configuration(rng)
        for p_urdf, p_dh in zip(urdf.srs_points(q), dh.srs_points(q), strict=True):
            np.testing.assert_allclose(p_urdf, p_dh, rtol=0, atol=1e-12)
        assert abs(math.remainder(urdf.arm_angle(q) - dh.arm_angle(q), 2 * math.pi)) < 1e-12
        np.testing.assert_allclose(
            urdf.arm_angle_jacobian(q), dh.arm_angle_jacobian(q), rtol=0, atol=1e-10
        )


def test_srs_frames_numerical_ik_with_arm_angle(iiwa_pair):
    dh, urdf = iiwa_pair
    rng = np.random.default_rng(11)
    for _ in range(4):
        q = dh.random_configuration(rng, margin=0.2)
        T = dh.fk(q)
        psi = dh.arm_angle(q)
        sol = urdf.ik(T, arm_angle=psi)
        assert sol.method == "numerical"
        assert urdf.within_limits(sol.q)
        T_sol = urdf.fk(sol.q)
        assert np.linalg.norm(T_sol[:3, 3] - T[:3, 3]) < 1e-9
        np.testing.assert_allclose(T_sol[:3, :3], T[:3, :3], rtol=0, atol=1e-9)
        assert abs(math.remainder(urdf.arm_angle(sol.q) - psi, 2 * math.pi)) < 1e-9
        assert abs(math.remainder(sol.arm_angle - psi, 2 * math.pi)) < 1e-9


def test_base_and_tool_mount_a_urdf_arm(tmp_path: Path) -> None:
    """``base`` places the URDF's root in the world and ``tool`` offsets the end effector,
    as 4x4 matrices or {xyz, rpy} alike: FK = B FK_0 T, the Jacobian turned by B, the
    same dynamics about the joints, the capsules (the fixed base's too) carried along,
    and a ball moved with the arm at the same distance."""
    import pinocchio as pin

    panda = er.load_robot("panda")
    path = tmp_path / "panda.urdf"
    path.write_text(panda.to_urdf())
    ee = panda.model.frames[panda.ee_frame_id].name
    B = np.eye(4)
    B[:3, :3], B[:3, 3] = pin.rpy.rpyToMatrix(0.1, -0.2, 0.3), [0.4, -0.2, 0.7]
    T = np.eye(4)
    T[:3, 3] = [0.0, 0.0, 0.12]
    plain = er.load_robot(path, ee_frame=ee)
    mounted = er.load_robot(path, ee_frame=ee, base=B, tool=T)
    spec = er.load_robot(
        path,
        ee_frame=ee,
        base={"xyz": [0.4, -0.2, 0.7], "rpy": [0.1, -0.2, 0.3]},
        tool={"xyz": [0.0, 0.0, 0.12]},
    )
    assert np.allclose(mounted.base, B) and np.allclose(mounted.tool, T)
    rng = np.random.default_rng(5)
    geo0, geo = arm_geometry(plain), arm_geometry(mounted)
    for _ in range(5):
        q = plain.random_configuration(rng)
        assert np.allclose(mounted.fk(q), B @ plain.fk(q) @ T, atol=1e-12)
        assert np.allclose(spec.fk(q), mounted.fk(q), atol=1e-12)
        J0 = er.load_robot(path, ee_frame=ee, tool=T).jacobian(q)
        R = B[:3, :3]
        assert np.allclose(mounted.jacobian(q), np.vstack([R @ J0[:3], R @ J0[3:]]), atol=1e-12)
        assert np.allclose(mounted.mass_matrix(q), plain.mass_matrix(q), atol=1e-12)
        centre = plain.link_pose(q, 3)[:3, 3] + rng.normal(0.0, 0.1, 3)
        moved = B[:3, :3] @ centre + B[:3, 3]
        d0 = geo0.proximity(q, er.ObstacleSet([er.Obstacle(er.Sphere(centre, 0.03))]), 0.0)
        d1 = geo.proximity(q, er.ObstacleSet([er.Obstacle(er.Sphere(moved, 0.03))]), 0.0)
        assert math.isclose(d0[0].distance, d1[0].distance, abs_tol=1e-12)
    base_caps = [c for c in mounted.capsules if c.joint == 0]
    assert base_caps and all(
        np.allclose(c.a, B[:3, :3] @ c0.a + B[:3, 3])
        for c, c0 in zip(base_caps, [c for c in plain.capsules if c.joint == 0], strict=True)
    )
    with pytest.raises(er.ElbowroomError, match=r"^base"):
        er.load_robot(path, ee_frame=ee, base=np.ones((4, 4)))


def test_a_scenario_robot_table_mounts_a_urdf(tmp_path: Path) -> None:
    from elbowroom.robot.loader import robot_from_table

    panda = er.load_robot("panda")
    (tmp_path / "panda.urdf").write_text(panda.to_urdf())
    ee = panda.model.frames[panda.ee_frame_id].name
    table = {"urdf": "panda.urdf", "ee_frame": ee, "base": {"xyz": [0.0, 0.0, 0.8]}}
    mounted = robot_from_table(table, base_dir=tmp_path)
    plain = robot_from_table({"urdf": "panda.urdf", "ee_frame": ee}, base_dir=tmp_path)
    q = np.zeros(7)
    assert np.allclose(mounted.fk(q)[:3, 3], plain.fk(q)[:3, 3] + [0.0, 0.0, 0.8])
    matrix = {**table, "base": [[1, 0, 0, 0], [0, 1, 0, 0], [0, 0, 1, 0.8], [0, 0, 0, 1]]}
    assert np.allclose(robot_from_table(matrix, base_dir=tmp_path).fk(q), mounted.fk(q))
    with pytest.raises(er.ElbowroomError, match=r"^robot\.tool"):
        robot_from_table({**table, "tool": {"xyz": [0, 0]}}, base_dir=tmp_path)
