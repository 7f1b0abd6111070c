"""Every hand, mounted from its description on the Panda arm, has the same forward kinematics
in its model (core numpy FK), in MuJoCo and in PyBullet (issue 10: <= 0.1 mm)."""

from __future__ import annotations

import re
import tempfile
from pathlib import Path

import numpy as np
import pytest

from taskgrasp_core.geometry import invert, make_pose, matrix_from_quat_wxyz, matrix_from_quat_xyzw
from taskgrasp_core.hands import link_poses
from taskgrasp_core.types import GripperSpec
from taskgrasp_plugins.grippers.eigengrasp import HANDS_DIR, EigengraspHand
from taskgrasp_plugins.grippers.panda_spec import panda_gripper_spec
from taskgrasp_plugins.simulators.common import panda_urdf_path
from taskgrasp_plugins.simulators.hand_mount import FLANGE_LINK, mounted_urdf


def hands() -> list[tuple[str, GripperSpec]]:
    out = [("panda", panda_gripper_spec())]
    for path in sorted(HANDS_DIR.glob("*/hand.yaml")):
        if path.parent.name != "panda":
            out.append((path.parent.name, EigengraspHand(description=str(path)).spec))
    return out


HANDS = hands()


def _random_postures(spec: GripperSpec, n: int, seed: int) -> np.ndarray:
    rng = np.random.default_rng(seed)
    lim = spec.limits
    q = rng.uniform(lim[:, 0], lim[:, 1], (n, len(spec.joints)))
    return spec.follow_mimics(q)


def _model_poses(spec: GripperSpec, q: np.ndarray) -> dict[str, np.ndarray]:
    return {k: v[0] for k, v in link_poses(spec, q[None]).items()}


def _links_with_bodies(spec: GripperSpec) -> list[str]:
    return [j.child for j in spec.kinematic_joints if j.kind != "fixed"]


@pytest.mark.parametrize(("name", "spec"), HANDS, ids=[h[0] for h in HANDS])
def test_mounted_hand_fk_agrees_in_mujoco(name: str, spec: GripperSpec):
    mujoco = pytest.importorskip("mujoco")
    text = mounted_urdf(panda_urdf_path(), spec)
    block = '<mujoco><compiler discardvisual="true" fusestatic="false" strippath="false"/></mujoco>'
    text = re.sub(r"(<robot[^>]*>)", r"\1" + block, text, count=1)
    model = mujoco.MjSpec.from_string(text).compile()
    data = mujoco.MjData(model)
    root = model.body(spec.root_link).id
    for q in _random_postures(spec, 5, seed=1):
        for j, value in zip(spec.joints, q, strict=True):
            data.qpos[model.jnt_qposadr[model.joint(j.name).id]] = value
        mujoco.mj_kinematics(model, data)
        T_world_root = make_pose(matrix_from_quat_wxyz(data.xquat[root]), data.xpos[root])
        want = _model_poses(spec, q)
        for link in _links_with_bodies(spec):
            b = model.body(link).id
            T = invert(T_world_root) @ make_pose(matrix_from_quat_wxyz(data.xquat[b]), data.xpos[b])
            assert T[:3, 3] == pytest.approx(want[link][:3, 3], abs=1e-4), link
            assert T[:3, :3] == pytest.approx(want[link][:3, :3], abs=1e-4), link
    # The root hangs off the flange at the description's mount pose.
    fl = model.body(FLANGE_LINK).id
    T_flange = make_pose(matrix_from_quat_wxyz(data.xquat[fl]), data.xpos[fl])
    assert invert(T_flange) @ T_world_root == pytest.approx(spec.T_flange_hand, abs=1e-6)


@pytest.mark.parametrize(("name", "spec"), HANDS, ids=[h[0] for h in HANDS])
def test_mounted_hand_fk_agrees_in_pybullet(name: str, spec: GripperSpec):
    pb = pytest.importorskip("pybullet")
    text = mounted_urdf(panda_urdf_path(), spec)
    with tempfile.TemporaryDirectory() as tmp:
        path = Path(tmp) / "robot.urdf"
        path.write_text(text)
        cid = pb.connect(pb.DIRECT)
        try:
            body = pb.loadURDF(str(path), useFixedBase=True, physicsClientId=cid)
            index = {}
            for i in range(pb.getNumJoints(body, physicsClientId=cid)):
                info = pb.getJointInfo(body, i, physicsClientId=cid)
                index[info[1].decode()] = i  # joint name -> joint (= child link) index
                index["link:" + info[12].decode()] = i
            root = index["link:" + spec.root_link]
            for q in _random_postures(spec, 5, seed=2):
                for j, value in zip(spec.joints, q, strict=True):
                    pb.resetJointState(body, index[j.name], float(value), physicsClientId=cid)
                want = _model_poses(spec, q)

                def pose(i: int) -> np.ndarray:
                    s = pb.getLinkState(body, i, computeForwardKinematics=True, physicsClientId=cid)
                    return make_pose(matrix_from_quat_xyzw(s[5]), s[4])  # link frame

                T_world_root = pose(root)
                for link in _links_with_bodies(spec):
                    T = invert(T_world_root) @ pose(index["link:" + link])
                    assert T[:3, 3] == pytest.approx(want[link][:3, 3], abs=1e-4), link
                    assert T[:3, :3] == pytest.approx(want[link][:3, :3], abs=1e-4), link
        finally:
            pb.disconnect(cid)


def test_mounting_the_panda_hand_reproduces_panda_urdf():
    """The Franka Hand from its description sits where panda.urdf puts it."""
    text = mounted_urdf(panda_urdf_path(), panda_gripper_spec())
    assert text.count('name="panda_hand"') == 1
    assert 'name="hand_mount"' in text and 'name="panda_hand_joint"' not in text
