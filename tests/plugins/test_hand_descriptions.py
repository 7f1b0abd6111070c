"""Every hand description (plugins/grippers/hands/*/hand.yaml) against its URDF and both engines.

The descriptions are read here with a small reader (yaml + xml.etree) written for the test, so
the checks do not lean on the core loader they will later feed. For each hand: every name it
uses exists in the URDF; the eigengrasp basis has the right shape, keeps the mimic couplings and
keeps q within the joint limits over the whole amplitude box; the fingers are chains hanging
off the palm; forward kinematics agree between a numpy implementation of the URDF, PyBullet and
MuJoCo (0.1 mm); the listed position servos close the hand in both engines. For the
BarrettHand: link masses and inertias against Barrett's data and the collision meshes.
"""

from __future__ import annotations

import functools
import importlib
import itertools
import math
import xml.etree.ElementTree as ET
from dataclasses import dataclass, field
from pathlib import Path

import numpy as np
import pytest
import yaml

import taskgrasp_plugins.grippers as grippers_pkg

HANDS_DIR = Path(grippers_pkg.__file__).resolve().parent / "hands"
HAND_NAMES = sorted(p.parent.name for p in HANDS_DIR.glob("*/hand.yaml"))
FK_TOL_M = 1e-4  # the 0.1 mm
FK_TOL_RAD = 1e-4
LIMIT_TOL = 1e-9


# --------------------------------------------------------------------------------------------
# A small reader: the description, its URDF, the hand's subtree
# --------------------------------------------------------------------------------------------


@dataclass
class Joint:
    name: str
    type: str
    parent: str
    child: str
    xyz: np.ndarray
    rpy: np.ndarray
    axis: np.ndarray
    lower: float
    upper: float
    mimic: tuple[str, float, float] | None


@dataclass
class Link:
    name: str
    mass_kg: float
    com: np.ndarray
    inertial_rpy: np.ndarray
    principal_kg_m2: np.ndarray
    off_diagonal_kg_m2: np.ndarray
    collision_meshes: list[Path] = field(default_factory=list)


@dataclass
class Hand:
    name: str
    desc: dict
    urdf_path: Path
    links: dict[str, Link]  # the hand's subtree only
    joints: dict[str, Joint]  # the hand's subtree only

    @property
    def joint_names(self) -> list[str]:
        return [j["name"] for j in self.desc["joints"]]

    def limits(self) -> tuple[np.ndarray, np.ndarray]:
        lo = np.array([self.joints[n].lower for n in self.joint_names])
        hi = np.array([self.joints[n].upper for n in self.joint_names])
        return lo, hi

    def eigen(self) -> tuple[np.ndarray, np.ndarray, np.ndarray]:
        e = self.desc["eigengrasps"]
        return (
            np.asarray(e["origin"], dtype=float),
            np.asarray(e["basis"], dtype=float),
            np.asarray(e["amplitude_range"], dtype=float),
        )

    def q_from_actuated(self, values: dict[str, float]) -> np.ndarray:
        """The joint vector with actuated joints set and mimic joints following them."""
        q = {}
        for j in self.desc["joints"]:
            if j["actuated"]:
                q[j["name"]] = values[j["name"]]
        for j in self.desc["joints"]:
            if not j["actuated"]:
                m = j["mimic"]
                q[j["name"]] = m["multiplier"] * q[m["joint"]] + m["offset"]
        return np.array([q[n] for n in self.joint_names])


def _floats(text: str | None, n: int = 3) -> np.ndarray:
    return np.zeros(n) if text is None else np.array([float(v) for v in text.split()])


def _resolve_mesh(filename: str, urdf_dir: Path) -> Path:
    return (urdf_dir / filename.removeprefix("package://")).resolve()


def load_hand(name: str) -> Hand:
    """Read ``hands/<name>/hand.yaml`` and the subtree of its URDF under ``root_link``."""
    yaml_path = HANDS_DIR / name / "hand.yaml"
    desc = yaml.safe_load(yaml_path.read_text())
    if "urdf_package" in desc:
        package = importlib.import_module(desc["urdf_package"])
        base = Path(package.__file__).resolve().parent
    else:
        base = yaml_path.parent
    urdf_path = (base / desc["urdf"]).resolve()
    root = ET.parse(urdf_path).getroot()
    all_joints = {}
    for j in root.findall("joint"):
        origin, axis, limit, mimic = (j.find(t) for t in ("origin", "axis", "limit", "mimic"))
        all_joints[j.get("name")] = Joint(
            name=j.get("name"),
            type=j.get("type"),
            parent=j.find("parent").get("link"),
            child=j.find("child").get("link"),
            xyz=_floats(None if origin is None else origin.get("xyz")),
            rpy=_floats(None if origin is None else origin.get("rpy")),
            axis=_floats("1 0 0" if axis is None else axis.get("xyz")),
            lower=-math.inf if limit is None else float(limit.get("lower", "0")),
            upper=math.inf if limit is None else float(limit.get("upper", "0")),
            mimic=None
            if mimic is None
            else (
                mimic.get("joint"),
                float(mimic.get("multiplier", "1")),
                float(mimic.get("offset", "0")),
            ),
        )
    all_links = {}
    for link in root.findall("link"):
        inertial = link.find("inertial")
        if inertial is None:
            mass, com, rpy, diag, off = 0.0, np.zeros(3), np.zeros(3), np.zeros(3), np.zeros(3)
        else:
            origin, inertia = inertial.find("origin"), inertial.find("inertia")
            mass = float(inertial.find("mass").get("value"))
            com = _floats(None if origin is None else origin.get("xyz"))
            rpy = _floats(None if origin is None else origin.get("rpy"))
            diag = np.array([float(inertia.get(k)) for k in ("ixx", "iyy", "izz")])
            off = np.array([float(inertia.get(k, "0")) for k in ("ixy", "ixz", "iyz")])
        meshes = [
            _resolve_mesh(m.get("filename"), urdf_path.parent)
            for m in link.findall("collision/geometry/mesh")
        ]
        all_links[link.get("name")] = Link(link.get("name"), mass, com, rpy, diag, off, meshes)
    # the subtree under root_link
    keep_links, keep_joints, frontier = {desc["root_link"]}, {}, [desc["root_link"]]
    while frontier:
        parent = frontier.pop()
        for j in all_joints.values():
            if j.parent == parent:
                keep_joints[j.name] = j
                keep_links.add(j.child)
                frontier.append(j.child)
    links = {n: all_links[n] for n in keep_links if n in all_links}
    return Hand(name, desc, urdf_path, links, keep_joints)


def hand_only_urdf(hand: Hand, out_dir: Path) -> Path:
    """The hand's subtree as a standalone URDF with absolute mesh paths (for both engines)."""
    root = ET.parse(hand.urdf_path).getroot()
    for el in list(root):
        foreign_link = el.tag == "link" and el.get("name") not in hand.links
        foreign_joint = el.tag == "joint" and el.get("name") not in hand.joints
        if foreign_link or foreign_joint or el.tag == "transmission":
            root.remove(el)
    for mesh in root.iter("mesh"):
        mesh.set("filename", str(_resolve_mesh(mesh.get("filename"), hand.urdf_path.parent)))
    out = out_dir / f"{hand.name}_hand_only.urdf"
    out.write_text(ET.tostring(root, encoding="unicode"))
    return out


# --------------------------------------------------------------------------------------------
# Forward kinematics in numpy, from the URDF
# --------------------------------------------------------------------------------------------


def rot_rpy(rpy: np.ndarray) -> np.ndarray:
    """URDF fixed-axis roll-pitch-yaw: R = Rz(yaw) @ Ry(pitch) @ Rx(roll)."""
    r, p, y = rpy
    cr, sr, cp, sp, cy, sy = np.cos(r), np.sin(r), np.cos(p), np.sin(p), np.cos(y), np.sin(y)
    Rx = np.array([[1, 0, 0], [0, cr, -sr], [0, sr, cr]])
    Ry = np.array([[cp, 0, sp], [0, 1, 0], [-sp, 0, cp]])
    Rz = np.array([[cy, -sy, 0], [sy, cy, 0], [0, 0, 1]])
    return Rz @ Ry @ Rx


def rot_axis_angle(axis: np.ndarray, angle_rad: float) -> np.ndarray:
    """Rodrigues' formula for a unit axis."""
    k = axis / np.linalg.norm(axis)
    K = np.array([[0, -k[2], k[1]], [k[2], 0, -k[0]], [-k[1], k[0], 0]])
    return np.eye(3) + np.sin(angle_rad) * K + (1 - np.cos(angle_rad)) * K @ K


def fk_numpy(hand: Hand, q: np.ndarray) -> dict[str, np.ndarray]:
    """``{link: T_root_link}`` (4x4) for joint vector ``q`` (the description's joint order)."""
    value = dict(zip(hand.joint_names, q, strict=True))
    T = {hand.desc["root_link"]: np.eye(4)}
    pending = list(hand.joints.values())
    while pending:
        for j in list(pending):
            if j.parent not in T:
                continue
            T_origin = np.eye(4)
            T_origin[:3, :3] = rot_rpy(j.rpy)
            T_origin[:3, 3] = j.xyz
            T_motion = np.eye(4)
            if j.type in ("revolute", "continuous"):
                T_motion[:3, :3] = rot_axis_angle(j.axis, value[j.name])
            elif j.type == "prismatic":
                T_motion[:3, 3] = j.axis / np.linalg.norm(j.axis) * value[j.name]
            T[j.child] = T[j.parent] @ T_origin @ T_motion
            pending.remove(j)
    return T


def fk_pybullet(hand: Hand, urdf: Path, postures: list[np.ndarray]) -> list[dict[str, np.ndarray]]:
    """``{link: T_root_link}`` from PyBullet's link frames, one dict per posture."""
    import pybullet as p

    cid = p.connect(p.DIRECT)
    try:
        body = p.loadURDF(str(urdf), useFixedBase=True, physicsClientId=cid)
        index = {}
        for i in range(p.getNumJoints(body, physicsClientId=cid)):
            info = p.getJointInfo(body, i, physicsClientId=cid)
            index[info[1].decode()] = i
            index[info[12].decode()] = i
        frames = []
        for q in postures:
            for name, v in zip(hand.joint_names, q, strict=True):
                p.resetJointState(body, index[name], float(v), physicsClientId=cid)
            out = {hand.desc["root_link"]: np.eye(4)}
            for link in hand.links:
                if link == hand.desc["root_link"]:
                    continue
                state = p.getLinkState(
                    body, index[link], computeForwardKinematics=True, physicsClientId=cid
                )
                T = np.eye(4)
                T[:3, :3] = np.array(p.getMatrixFromQuaternion(state[5])).reshape(3, 3)
                T[:3, 3] = state[4]  # the URDF link frame, not the inertial frame
                out[link] = T
            frames.append(out)
        return frames
    finally:
        p.disconnect(cid)


def mujoco_spec(hand: Hand, urdf: Path, *, actuators: bool = False):
    """The hand alone in MuJoCo from its URDF; optionally with the description's servos.

    Contacts between the palm and its children are excluded, as MuJoCo's parent filter does
    once the palm hangs on an arm (it does not filter bodies welded to the world).
    """
    import mujoco

    text = urdf.read_text()
    block = (
        '<mujoco><compiler strippath="false" discardvisual="true" fusestatic="false"'
        ' balanceinertia="false"/></mujoco>'
    )
    head = text.index(">", text.index("<robot")) + 1
    spec = mujoco.MjSpec.from_string(text[:head] + block + text[head:])
    root = hand.desc["root_link"]
    for body in spec.bodies:
        if body.parent is not None and body.parent.name == root:
            spec.add_exclude(bodyname1=root, bodyname2=body.name)
    if actuators:
        spec.option.gravity = [0.0, 0.0, 0.0]
        spec.option.timestep = 0.002
        spec.option.integrator = mujoco.mjtIntegrator.mjINT_IMPLICITFAST
        for joint, a in hand.desc["actuators"].items():
            act = spec.add_actuator()
            act.name = f"servo_{joint}"
            act.trntype = mujoco.mjtTrn.mjTRN_JOINT
            act.target = joint
            act.gainprm[0] = a["kp"]
            act.biastype = mujoco.mjtBias.mjBIAS_AFFINE
            act.biasprm[0:3] = [0.0, -a["kp"], -a["kv"]]
            act.forcelimited = mujoco.mjtLimited.mjLIMITED_TRUE
            act.forcerange = [-a["force_limit"], a["force_limit"]]
    return spec


def fk_mujoco(hand: Hand, model, q: np.ndarray) -> dict[str, np.ndarray]:
    """``{link: T_root_link}`` from MuJoCo's body frames of ``model`` (compiled from the URDF)."""
    import mujoco

    data = mujoco.MjData(model)
    for name, v in zip(hand.joint_names, q, strict=True):
        data.qpos[model.jnt_qposadr[model.joint(name).id]] = v
    mujoco.mj_kinematics(model, data)
    out = {}
    for link in hand.links:
        T = np.eye(4)
        T[:3, :3] = data.body(link).xmat.reshape(3, 3)
        T[:3, 3] = data.body(link).xpos
        out[link] = T
    return out


def pose_errors(A: dict, B: dict) -> tuple[float, float]:
    """Largest position (m) and rotation (rad) difference over the links of ``A``."""
    dp = max(np.linalg.norm(A[k][:3, 3] - B[k][:3, 3]) for k in A)
    dr = 0.0
    for k in A:
        c = (np.trace(A[k][:3, :3].T @ B[k][:3, :3]) - 1.0) / 2.0
        dr = max(dr, math.acos(min(1.0, max(-1.0, c))))
    return dp, dr


def random_postures(hand: Hand, n: int, seed: int) -> list[np.ndarray]:
    """Actuated joints uniform within their limits, mimic joints following them."""
    rng = np.random.default_rng(seed)
    out = []
    for _ in range(n):
        values = {
            j["name"]: rng.uniform(hand.joints[j["name"]].lower, hand.joints[j["name"]].upper)
            for j in hand.desc["joints"]
            if j["actuated"]
        }
        out.append(hand.q_from_actuated(values))
    return out


@pytest.fixture(params=HAND_NAMES)
def hand(request) -> Hand:
    return load_hand(request.param)


def test_both_hands_are_described():
    assert {"barrett", "panda"} <= set(HAND_NAMES)


# --------------------------------------------------------------------------------------------
# The description against its URDF
# --------------------------------------------------------------------------------------------


def test_header_and_frames(hand):
    d = hand.desc
    assert (d["format"], d["version"], d["name"]) == ("taskgrasp-hand", 1, hand.name)
    assert hand.urdf_path.is_file()
    for key in ("mount", "tcp"):
        assert np.asarray(d[key]["xyz"], dtype=float).shape == (3,), key
        assert np.asarray(d[key]["rpy"], dtype=float).shape == (3,), key
    assert d["max_force_n"] > 0
    assert isinstance(d["source"], str) and d["source"]


def test_every_name_exists_and_every_driven_joint_is_listed(hand):
    d = hand.desc
    assert d["root_link"] in hand.links
    driven = {n for n, j in hand.joints.items() if j.type != "fixed"}
    assert set(hand.joint_names) == driven, "joints must list every driven URDF joint once"
    assert len(hand.joint_names) == len(set(hand.joint_names))
    for finger in d["fingers"]:
        assert set(finger["joints"]) <= driven, finger["name"]
        assert set(finger["links"]) <= set(hand.links), finger["name"]
        assert set(finger["contact_links"]) <= set(finger["links"]), finger["name"]
    assert set(d["palm_links"]) <= set(hand.links)
    assert {n for f in d["fingers"] for n in f["joints"]} == driven


def test_mimic_and_actuators_agree_with_the_urdf(hand):
    d = hand.desc
    actuated = [j["name"] for j in d["joints"] if j["actuated"]]
    assert sorted(d["actuators"]) == sorted(actuated)
    for a in d["actuators"].values():
        assert a["kp"] > 0 and a["kv"] >= 0 and a["force_limit"] > 0
    for j in d["joints"]:
        urdf_mimic = hand.joints[j["name"]].mimic
        if j["actuated"]:
            assert "mimic" not in j and urdf_mimic is None, j["name"]
        else:
            m = j["mimic"]
            assert m["joint"] in actuated, j["name"]
            assert urdf_mimic is not None, f"{j['name']}: the URDF has no <mimic>"
            assert urdf_mimic == pytest.approx((m["joint"], m["multiplier"], m["offset"]))


def test_eigengrasp_shapes_limits_and_couplings(hand):
    e = hand.desc["eigengrasps"]
    origin, basis, amp = hand.eigen()
    n_eig, n_dof = len(e["names"]), len(hand.joint_names)
    assert basis.shape == (n_eig, n_dof)
    assert origin.shape == (n_dof,)
    assert amp.shape == (n_eig, 2) and np.all(amp[:, 0] < amp[:, 1])
    assert e["close"] in e["names"]
    lo, hi = hand.limits()
    assert np.all(origin >= lo - LIMIT_TOL) and np.all(origin <= hi + LIMIT_TOL)
    # q is affine in a, so the corners of the amplitude box bound it
    for corner in itertools.product(*amp):
        q = origin + basis.T @ np.asarray(corner)
        assert np.all(q >= lo - LIMIT_TOL) and np.all(q <= hi + LIMIT_TOL), corner
    # every eigengrasp posture satisfies the mimic couplings
    rng = np.random.default_rng(0)
    for _ in range(20):
        q = origin + basis.T @ rng.uniform(amp[:, 0], amp[:, 1])
        values = {n: v for n, v in zip(hand.joint_names, q, strict=True)}
        np.testing.assert_allclose(q, hand.q_from_actuated(values), atol=1e-8)


def test_the_closing_eigengrasp_curls_every_finger_toward_the_approach_axis(hand):
    """Closing moves every fingertip-side contact link toward the palm's axis (TCP z)."""
    e = hand.desc["eigengrasps"]
    origin, basis, amp = hand.eigen()
    k = e["names"].index(e["close"])
    T_root_tcp = np.eye(4)
    T_root_tcp[:3, :3] = rot_rpy(np.asarray(hand.desc["tcp"]["rpy"], dtype=float))
    T_root_tcp[:3, 3] = hand.desc["tcp"]["xyz"]
    a_open, a_shut = np.zeros(len(e["names"])), np.zeros(len(e["names"]))
    a_open[k], a_shut[k] = 0.0, 0.5 * amp[k, 1]
    T_open = fk_numpy(hand, origin + basis.T @ a_open)
    T_shut = fk_numpy(hand, origin + basis.T @ a_shut)
    for finger in hand.desc["fingers"]:
        tip = finger["contact_links"][-1]
        r_open = np.linalg.norm((np.linalg.inv(T_root_tcp) @ T_open[tip])[:2, 3])
        r_shut = np.linalg.norm((np.linalg.inv(T_root_tcp) @ T_shut[tip])[:2, 3])
        assert r_shut < r_open - 0.005, finger["name"]


def test_fingers_are_chains_hanging_off_the_palm(hand):
    d = hand.desc
    parent_joint = {j.child: j for j in hand.joints.values()}
    for finger in d["fingers"]:
        links, joints = finger["links"], finger["joints"]
        assert len(links) == len(joints), finger["name"]
        assert parent_joint[links[0]].parent in d["palm_links"], finger["name"]
        for i, link in enumerate(links):
            assert parent_joint[link].name == joints[i], (finger["name"], link)
            if i:
                assert parent_joint[link].parent == links[i - 1], (finger["name"], link)
    all_finger_links = [n for f in d["fingers"] for n in f["links"]]
    assert len(all_finger_links) == len(set(all_finger_links)), "a link in two fingers"


# --------------------------------------------------------------------------------------------
# Forward kinematics: numpy, PyBullet and MuJoCo agree
# --------------------------------------------------------------------------------------------


def test_numpy_fk_reproduces_a_joint_by_hand():
    """The reference FK itself, against positions worked out by hand from the URDFs."""
    panda = load_hand("panda")
    T = fk_numpy(panda, np.array([0.03, 0.03]))
    np.testing.assert_allclose(T["panda_leftfinger"][:3, 3], [0.0, 0.03, 0.0584], atol=1e-12)
    np.testing.assert_allclose(T["panda_rightfinger"][:3, 3], [0.0, -0.03, 0.0584], atol=1e-12)
    # The BarrettHand's F3: its proximal joint sits at (0, -50, 75.4) mm with rpy (pi/2, 0, pi/2)
    # (URDF's 1.5708), so the distal joint (-69.936, 3, 0) mm along the link lies flat outward at
    # q = 0 and straight up (towards the approach, +z) at q = pi/2 about the joint's -z axis.
    barrett = load_hand("barrett")
    distal = barrett.joint_names.index("bh_j33_joint")
    for q32, expected in ((0.0, [0.0, -0.119936, 0.0784]), (math.pi / 2, [0.0, -0.047, 0.145336])):
        q = np.zeros(len(barrett.joint_names))
        q[barrett.joint_names.index("bh_j32_joint")] = q32
        q[distal] = q32 / 3
        p33 = fk_numpy(barrett, q)["bh_finger_33_link"][:3, 3]
        np.testing.assert_allclose(p33, expected, atol=2e-5)  # 1.5708 vs pi/2: < 20 um here


def test_forward_kinematics_agree_between_numpy_pybullet_and_mujoco(hand, tmp_path):
    urdf = hand_only_urdf(hand, tmp_path)
    model = mujoco_spec(hand, urdf).compile()
    origin, basis, amp = hand.eigen()
    postures = random_postures(hand, 6, seed=1) + [origin, origin + basis.T @ amp[:, 1]]
    for q, T_pybullet in zip(postures, fk_pybullet(hand, urdf, postures), strict=True):
        ref = fk_numpy(hand, q)
        for engine, T in (("pybullet", T_pybullet), ("mujoco", fk_mujoco(hand, model, q))):
            dp, dr = pose_errors(ref, T)
            assert dp <= FK_TOL_M and dr <= FK_TOL_RAD, (engine, q, dp, dr)


# --------------------------------------------------------------------------------------------
# The servos close the hand in both engines
# --------------------------------------------------------------------------------------------


def closing_target(hand: Hand) -> tuple[np.ndarray, np.ndarray]:
    """Start at the pre-shape; target a third of the way along the closing eigengrasp, with
    the other eigengrasps moved back by a quarter of their range.

    A third keeps the fingertips of the three-finger hand apart (they meet near 0.45), so the
    servos, not contacts between fingers, decide where the hand stops.
    """
    e = hand.desc["eigengrasps"]
    origin, basis, amp = hand.eigen()
    a = np.where(np.array(e["names"]) == e["close"], 0.35 * amp[:, 1], 0.25 * amp[:, 0])
    return origin, origin + basis.T @ a


def test_mujoco_position_servos_close_the_hand(hand, tmp_path):
    import mujoco

    model = mujoco_spec(hand, hand_only_urdf(hand, tmp_path), actuators=True).compile()
    data = mujoco.MjData(model)
    start, target = closing_target(hand)
    adr = [model.jnt_qposadr[model.joint(n).id] for n in hand.joint_names]
    data.qpos[adr] = start
    for joint in hand.desc["actuators"]:
        data.ctrl[model.actuator(f"servo_{joint}").id] = target[hand.joint_names.index(joint)]
    peak = np.zeros(model.nu)
    for _ in range(750):  # 1.5 s
        mujoco.mj_step(model, data)
        peak = np.maximum(peak, np.abs(data.actuator_force))
    assert data.ncon == 0, "the hand touched itself"
    np.testing.assert_allclose(data.qpos[adr], target, atol=2e-3)
    limits = np.array(
        [hand.desc["actuators"][model.actuator(i).name[6:]]["force_limit"] for i in range(model.nu)]
    )
    assert np.all(peak <= limits + 1e-9)
    assert np.any(peak >= limits - 1e-9), "the force limits never bound: the test is too gentle"


def test_pybullet_position_control_closes_the_hand(hand, tmp_path):
    import pybullet as p

    start, target = closing_target(hand)
    cid = p.connect(p.DIRECT)
    try:
        body = p.loadURDF(
            str(hand_only_urdf(hand, tmp_path)),
            useFixedBase=True,
            flags=p.URDF_USE_INERTIA_FROM_FILE,
            physicsClientId=cid,
        )
        p.setGravity(0, 0, 0, physicsClientId=cid)
        index = {
            p.getJointInfo(body, i, physicsClientId=cid)[1].decode(): i
            for i in range(p.getNumJoints(body, physicsClientId=cid))
        }
        for name, v in zip(hand.joint_names, start, strict=True):
            p.resetJointState(body, index[name], float(v), physicsClientId=cid)
        # PyBullet ignores <mimic>: a mimic joint is driven to its coupled target with its
        # master's force limit (docs/hands.md)
        for j, v in zip(hand.desc["joints"], target, strict=True):
            master = j["name"] if j["actuated"] else j["mimic"]["joint"]
            p.setJointMotorControl2(
                body,
                index[j["name"]],
                p.POSITION_CONTROL,
                targetPosition=float(v),
                force=hand.desc["actuators"][master]["force_limit"],
                physicsClientId=cid,
            )
        joints = [index[n] for n in hand.joint_names]
        peak = np.zeros(len(joints))
        for _ in range(360):  # 1.5 s at 240 Hz
            p.stepSimulation(physicsClientId=cid)
            states = p.getJointStates(body, joints, physicsClientId=cid)
            peak = np.maximum(peak, [abs(s[3]) for s in states])  # applied motor torque
        q = np.array(
            [p.getJointState(body, index[n], physicsClientId=cid)[0] for n in hand.joint_names]
        )
    finally:
        p.disconnect(cid)
    np.testing.assert_allclose(q, target, atol=2e-3)
    limits = np.array(
        [
            hand.desc["actuators"][j["name"] if j["actuated"] else j["mimic"]["joint"]][
                "force_limit"
            ]
            for j in hand.desc["joints"]
        ]
    )
    # PyBullet's velocity-level position motor keeps its own gains (positionGain 0.1): here it
    # stays below the limits (about 1.5 of 2.3 N m for the BarrettHand), which only cap it
    assert np.all(peak <= limits * (1 + 1e-6))
    assert np.all(peak > 0)


# --------------------------------------------------------------------------------------------
# The BarrettHand against Barrett's data, and the Panda against panda_spec
# --------------------------------------------------------------------------------------------

# Barrett BH8-280 (docs/hands.md gives the sources): total 1.2 kg; per-link masses.
BH8_TOTAL_KG = 1.2
BH8_LINK_KG = {
    "bh_base_link": 0.60858,
    "bh_finger_11_link": 0.14109,
    "bh_finger_21_link": 0.14109,
    "bh_finger_12_link": 0.062139,
    "bh_finger_22_link": 0.062139,
    "bh_finger_32_link": 0.062139,
    "bh_finger_13_link": 0.041377,
    "bh_finger_23_link": 0.041377,
    "bh_finger_33_link": 0.041377,
}


def test_barrett_masses_match_the_bh8_data():
    hand = load_hand("barrett")
    masses = {n: link.mass_kg for n, link in hand.links.items()}
    assert masses == pytest.approx(BH8_LINK_KG, rel=1e-4)
    assert sum(masses.values()) == pytest.approx(BH8_TOTAL_KG, rel=0.02)
    # Barrett's CAD gives the palm's principal moments 4.75e-4, 6.51e-4, 6.99e-4 kg m^2 (frame W
    # with palm pad); the uniform-density palm must be of that size
    palm = hand.links["bh_base_link"]
    np.testing.assert_allclose(
        np.sort(palm.principal_kg_m2), [4.7536e-4, 6.507e-4, 6.9861e-4], rtol=0.25
    )


@functools.cache
def _union_of_pieces(paths: tuple[Path, ...]):
    """The union of a link's convex collision pieces (links with the same meshes share it)."""
    import trimesh

    pieces = [trimesh.load(m, force="mesh", process=False) for m in paths]
    return trimesh.boolean.union(pieces, engine="manifold")


def test_barrett_inertias_are_the_collision_meshes_at_uniform_density():
    hand = load_hand("barrett")
    for name, link in hand.links.items():
        assert np.all(link.off_diagonal_kg_m2 == 0), name  # principal axes: PyBullet reads diag
        union = _union_of_pieces(tuple(link.collision_meshes)).copy()
        union.density = link.mass_kg / union.volume
        np.testing.assert_allclose(link.com, union.center_mass, atol=1e-6, err_msg=name)
        R = rot_rpy(link.inertial_rpy)
        I_link = R @ np.diag(link.principal_kg_m2) @ R.T
        np.testing.assert_allclose(I_link, union.moment_inertia, atol=1e-9, rtol=1e-3, err_msg=name)


def test_barrett_kinematics_match_graspit_and_barrett():
    """Link lengths, couplings and ranges against GraspIt!'s Barrett.xml and Barrett's data."""
    hand = load_hand("barrett")
    J = hand.joints
    # GraspIt! Barrett.xml: finger bases 25 mm either side of the palm centre, F3 50 mm out;
    # knuckle link a = 50 mm, proximal link a = 70 mm
    assert abs(J["bh_j11_joint"].xyz[0]) == pytest.approx(0.025)
    assert abs(J["bh_j21_joint"].xyz[0]) == pytest.approx(0.025)
    assert np.linalg.norm(J["bh_j32_joint"].xyz[:2]) == pytest.approx(0.050)
    assert np.linalg.norm(J["bh_j12_joint"].xyz[:2]) == pytest.approx(0.050)
    assert np.linalg.norm(J["bh_j13_joint"].xyz) == pytest.approx(0.070, abs=1e-4)
    # the proximal axes of all three fingers at one height above the palm base
    T = fk_numpy(hand, hand.eigen()[0])
    heights = [T[f"bh_finger_{i}2_link"][2, 3] for i in (1, 2, 3)]
    assert heights == pytest.approx([0.0754] * 3, abs=1e-6)
    # ranges: spread 180 deg, proximal 140 deg, distal 48 deg; distal = 1/3 proximal
    # (gear ratios 125:1 and 93.75:1: 125 / 93.75 - 1)
    for i in (1, 2, 3):
        assert J[f"bh_j{i}2_joint"].upper == pytest.approx(math.radians(140), abs=1e-8)
        assert J[f"bh_j{i}3_joint"].upper == pytest.approx(math.radians(48), abs=1e-8)
        assert J[f"bh_j{i}3_joint"].mimic[1] == pytest.approx(125 / 93.75 - 1)
    assert J["bh_j11_joint"].upper == pytest.approx(math.pi, abs=1e-8)
    # GraspIt!'s eigengrasp origin: spread 1.13 rad, fingers 0.79 rad
    origin = dict(zip(hand.joint_names, hand.eigen()[0], strict=True))
    assert origin["bh_j11_joint"] == pytest.approx(1.13)
    assert [origin[f"bh_j{i}2_joint"] for i in (1, 2, 3)] == pytest.approx([0.79] * 3)


def test_barrett_servo_torque_gives_the_data_sheet_fingertip_force():
    """force_limit / lever(proximal axis -> fingertip at the pre-shape) ~ 2 kg (19.6 N)."""
    import trimesh

    hand = load_hand("barrett")
    tip_mesh = trimesh.load(HANDS_DIR / "barrett/meshes/visual/distal.obj", force="mesh")
    tip_local = tip_mesh.vertices[np.argmax(np.linalg.norm(tip_mesh.vertices, axis=1))]
    T = fk_numpy(hand, hand.eigen()[0])
    for i in (1, 2, 3):
        T_prox, T_dist = T[f"bh_finger_{i}2_link"], T[f"bh_finger_{i}3_link"]
        tip = T_dist[:3, :3] @ tip_local + T_dist[:3, 3]
        axis = T_prox[:3, :3] @ hand.joints[f"bh_j{i}2_joint"].axis
        d = tip - T_prox[:3, 3]
        lever = np.linalg.norm(d - axis * (d @ axis))
        force = hand.desc["actuators"][f"bh_j{i}2_joint"]["force_limit"] / lever
        assert force == pytest.approx(hand.desc["max_force_n"], rel=0.03)
        assert hand.desc["max_force_n"] == pytest.approx(2.0 * 9.81, rel=0.01)


def test_panda_description_agrees_with_panda_spec():
    """The planner's box model of the Franka Hand (panda_spec's measured constants) agrees
    with the description's kinematics."""
    from taskgrasp_core.hands import link_poses
    from taskgrasp_plugins.grippers.panda_spec import (
        FINGER_BASE_Z_M,
        MAX_WIDTH_M,
        TCP_OFFSET_M,
        panda_gripper_spec,
    )

    hand = load_hand("panda")
    spec = panda_gripper_spec()
    assert hand.desc["tcp"]["xyz"] == pytest.approx([0.0, 0.0, TCP_OFFSET_M])
    np.testing.assert_allclose(spec.T_hand_tcp[:3, 3], hand.desc["tcp"]["xyz"])
    assert hand.desc["max_force_n"] == spec.max_force_n
    q_open = spec.posture(spec.open_amplitudes())
    assert q_open.sum() == pytest.approx(MAX_WIDTH_M)  # fully open: 8 cm between the pads
    hi = spec.amplitude_range[spec.close_eigengrasp, 1]
    assert spec.posture([hi]).sum() == pytest.approx(0.0)  # fully closed
    left = link_poses(spec, q_open[None])["panda_leftfinger"][0]
    assert left[:3, 3] == pytest.approx([0.0, MAX_WIDTH_M / 2, FINGER_BASE_Z_M])
    assert hand.desc["mount"]["rpy"][2] == pytest.approx(-math.pi / 4)


def test_barrett_collision_pieces_cover_the_visual_meshes():
    """Every visual vertex lies in (within 1 mm of) one of its link's convex collision pieces,
    so both engines collide where the hand is drawn; and every piece is convex as shipped."""
    import trimesh
    from scipy.spatial import ConvexHull

    hand = load_hand("barrett")
    root = ET.parse(hand.urdf_path).getroot()
    checked = set()
    for link in root.findall("link"):
        visual = link.find("visual/geometry/mesh").get("filename")
        if visual in checked:  # the three fingers share their meshes
            continue
        checked.add(visual)
        V = trimesh.load(hand.urdf_path.parent / visual, force="mesh", process=False).vertices
        outside = np.full(len(V), np.inf)
        for path in hand.links[link.get("name")].collision_meshes:
            piece = trimesh.load(path, force="mesh", process=False)
            hull = ConvexHull(piece.vertices)
            assert len(hull.vertices) <= len(piece.vertices)
            assert piece.volume == pytest.approx(hull.volume, rel=1e-3), path.name
            signed = V @ hull.equations[:, :3].T + hull.equations[:, 3]
            outside = np.minimum(outside, signed.max(axis=1))
        assert outside.max() <= 1e-3, (link.get("name"), outside.max())
