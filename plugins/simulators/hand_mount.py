"""Mounting a described hand on the Panda arm: one URDF for both engines.

The arm is pybullet_data's panda.urdf with everything below its flange (``panda_link8``)
removed; the hand's tree from its description's URDF hangs off the flange by a fixed joint
at ``GripperSpec.T_flange_hand``. Mesh paths become absolute (MuJoCo resolves nothing
relative to a URDF string). MuJoCo and PyBullet load the same text, so the hand is mounted
from its description, not hard-coded per engine; each backend then adds only its engine's
actuators and mimic couplings from :class:`GripperSpec` (``joints``: kp, force limit, mimic).
"""

from __future__ import annotations

import copy
import xml.etree.ElementTree as ET
from pathlib import Path

import numpy as np

from taskgrasp_core.errors import SimulationError
from taskgrasp_core.hands import resolve_mesh
from taskgrasp_core.types import GripperSpec

FLANGE_LINK = "panda_link8"
MOUNT_JOINT = "hand_mount"


def _rpy(R: np.ndarray) -> tuple[float, float, float]:
    """URDF roll-pitch-yaw of a rotation (R = Rz(y) Ry(p) Rx(r))."""
    pitch = float(np.arcsin(np.clip(-R[2, 0], -1.0, 1.0)))
    if abs(np.cos(pitch)) > 1e-9:
        roll = float(np.arctan2(R[2, 1], R[2, 2]))
        yaw = float(np.arctan2(R[1, 0], R[0, 0]))
    else:  # gimbal lock: put everything in yaw
        roll, yaw = 0.0, float(np.arctan2(-R[0, 1], R[1, 1]))
    return roll, pitch, yaw


def _subtree(root: ET.Element, top: str) -> tuple[set[str], set[str]]:
    """Links strictly below ``top`` and the joints that lead to them."""
    children: dict[str, list[tuple[str, str]]] = {}
    for j in root.findall("joint"):
        parent, child = j.find("parent"), j.find("child")
        if parent is not None and child is not None:
            children.setdefault(parent.get("link", ""), []).append(
                (j.get("name", ""), child.get("link", ""))
            )
    links: set[str] = set()
    joints: set[str] = set()
    frontier = [top]
    while frontier:
        for jname, child in children.get(frontier.pop(), []):
            joints.add(jname)
            links.add(child)
            frontier.append(child)
    return links, joints


def _absolute_meshes(elem: ET.Element, urdf_path: Path) -> None:
    for mesh in elem.iter("mesh"):
        name = mesh.get("filename")
        if name:
            mesh.set("filename", resolve_mesh(name, urdf_path))


def mounted_urdf(arm_urdf: Path, spec: GripperSpec, flange_link: str = FLANGE_LINK) -> str:
    """The arm's URDF with the hand of ``spec`` on ``flange_link``, as URDF text.

    Raises:
        SimulationError: the arm has no ``flange_link``, the hand has no URDF, or a link or
            joint name of the hand is already used by the arm.
    """
    try:
        arm = ET.parse(arm_urdf).getroot()
    except (OSError, ET.ParseError) as exc:
        raise SimulationError(f"{arm_urdf}: cannot read the arm URDF ({exc})") from exc
    if not any(link.get("name") == flange_link for link in arm.findall("link")):
        raise SimulationError(f"{arm_urdf}: no link {flange_link!r} to mount the hand on")
    if not spec.urdf_path:
        raise SimulationError(f"hand {spec.name}: its description names no URDF to mount")
    hand_path = Path(spec.urdf_path)
    try:
        hand = ET.parse(hand_path).getroot()
    except (OSError, ET.ParseError) as exc:
        raise SimulationError(f"{hand_path}: cannot read the hand URDF ({exc})") from exc

    drop_links, drop_joints = _subtree(arm, flange_link)
    out = ET.Element("robot", {"name": f"panda_{spec.name}"})
    for elem in arm:
        if elem.tag == "link" and elem.get("name") in drop_links:
            continue
        if elem.tag == "joint" and elem.get("name") in drop_joints:
            continue
        keep = copy.deepcopy(elem)
        _absolute_meshes(keep, arm_urdf)
        out.append(keep)
    used = {e.get("name") for e in out if e.tag in ("link", "joint")}

    hand_links, hand_joints = _subtree(hand, spec.root_link)
    hand_links.add(spec.root_link)
    for elem in hand:
        name = elem.get("name")
        if elem.tag == "link" and name in hand_links or elem.tag == "joint" and name in hand_joints:
            if name in used:
                raise SimulationError(
                    f"{hand_path}: {elem.tag} {name!r} of hand {spec.name} clashes with the arm"
                )
            keep = copy.deepcopy(elem)
            _absolute_meshes(keep, hand_path)
            out.append(keep)
        elif elem.tag == "material":
            out.append(copy.deepcopy(elem))

    T = spec.T_flange_hand
    mount = ET.SubElement(out, "joint", {"name": MOUNT_JOINT, "type": "fixed"})
    ET.SubElement(mount, "parent", {"link": flange_link})
    ET.SubElement(mount, "child", {"link": spec.root_link})
    ET.SubElement(
        mount,
        "origin",
        {
            "xyz": " ".join(f"{v:.9g}" for v in T[:3, 3]),
            "rpy": " ".join(f"{v:.9g}" for v in _rpy(T[:3, :3])),
        },
    )
    return ET.tostring(out, encoding="unicode")
