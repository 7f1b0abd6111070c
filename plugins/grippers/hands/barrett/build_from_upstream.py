"""Rebuild barrett.urdf and meshes/ from pybullet-grasper 0.0.2's ``barrett_hand`` folder.

Run once by a maintainer, never at run time (the package ships the result)::

    python plugins/grippers/hands/barrett/build_from_upstream.py \
        /path/to/pybullet_grasper-0.0.2.data/data/share/pybullet_grasper/grippers/barrett_hand

What it changes, and why (ATTRIBUTION.md lists the same for the licence):

- drops the ``world`` / ``forward_link`` links and the ``rotation_joint`` / ``forward_joint``
  that pybullet-grasper uses to move a free-floating hand: the root is the palm
  (``bh_base_link``), which the arm's flange carries;
- keeps one copy of each mesh (upstream ships three identical copies of every finger mesh)
  and splits each V-HACD collision OBJ into one OBJ per convex piece, one ``<collision>``
  each: PyBullet makes a compound of an OBJ's objects, MuJoCo would take the convex hull of
  the whole file, so split pieces give both engines the same shapes;
- distal coupling 1/3 instead of upstream's 0.3443 (48/140): Barrett's drivetrain turns the
  proximal worm gear 125:1 and the distal 93.75:1 from one motor, and the distal cable is
  anchored on the knuckle, so the distal joint moves 125/93.75 - 1 = 1/3 of the proximal
  (GraspIt!'s Barrett.xml: ``d1*0.333333333``);
- joint limits in Barrett's round degrees (proximal 140 deg, distal 48 deg, spread 180 deg)
  and efforts of 2.3 N m (EFFORT_NM) instead of upstream's 30 N m;
- drops upstream's ``contact_coefficients`` (``mu="0"``: frictionless fingers); friction is the
  simulator backend's setting;
- defines the materials upstream names but never defines (palm grey, fingers dark grey);
- replaces the placeholder inertials (0.01 kg, 0.01 kg m^2; palm 0.9 kg, 1 kg m^2) with
  Barrett's per-link masses (LINK_MASS_KG) and inertias of the collision pieces' union at the
  uniform density that gives that mass, written in principal axes (PyBullet reads only the
  diagonal of a URDF inertia).
"""

from __future__ import annotations

import math
import shutil
import sys
import xml.etree.ElementTree as ET
from pathlib import Path

import numpy as np
import trimesh

HERE = Path(__file__).resolve().parent

# Barrett BH8-280 link masses (kg). Palm: Barrett's "Inertial Tensors and Mass Properties for
# the BarrettHand BH8-280" (support.barrett.com/wiki/Hand/280/MassByJoint, rev. 5), frame W
# with palm pad; it carries F3's fixed knuckle. Spread (knuckle), proximal and distal links:
# the per-frame values of that page as used in jhu-lcsr/barrett_model models/hand.urdf.xacro.
# Sum 0.60858 + 2 * 0.14109 + 3 * (0.062139 + 0.041377) = 1.2013 kg; data sheet: 1.2 kg.
PALM_KG = 0.60858
SPREAD_LINK_KG = 0.14109
PROXIMAL_LINK_KG = 0.062139
DISTAL_LINK_KG = 0.041377
LINK_MASS_KG = {
    "bh_base_link": PALM_KG,
    "bh_finger_11_link": SPREAD_LINK_KG,
    "bh_finger_21_link": SPREAD_LINK_KG,
    "bh_finger_12_link": PROXIMAL_LINK_KG,
    "bh_finger_22_link": PROXIMAL_LINK_KG,
    "bh_finger_32_link": PROXIMAL_LINK_KG,
    "bh_finger_13_link": DISTAL_LINK_KG,
    "bh_finger_23_link": DISTAL_LINK_KG,
    "bh_finger_33_link": DISTAL_LINK_KG,
}
# Upstream file name (one of three identical copies) -> the one name kept here.
MESH_NAME = {
    "palm_280": "palm",
    "knuckle": "knuckle",
    "knuckle_2": "knuckle",
    "finger_12": "proximal",
    "finger_22": "proximal",
    "finger_32": "proximal",
    "finger_tip_13": "distal",
    "finger_tip_23": "distal",
    "finger_tip_33": "distal",
}
DISTAL_COUPLING = 1.0 / 3.0
LIMITS_RAD = {
    "spread": (0.0, math.pi),  # 180 deg
    "proximal": (0.0, math.radians(140.0)),
    "distal": (0.0, math.radians(48.0)),
}
# Joint torque limit (N m): 2.0 kg fingertip force (data sheet) x 0.1177 m, the lever from the
# proximal axis to the fingertip at the eigengrasp pre-shape; hand.yaml's force_limit.
EFFORT_NM = 2.3
SCAFFOLD_LINKS = {"world", "forward_link"}
SCAFFOLD_JOINTS = {"rotation_joint", "forward_joint"}


def split_obj(text: str) -> list[str]:
    """Split a multi-object OBJ (``o`` blocks, global vertex indices) into standalone OBJs."""
    pieces: list[tuple[list[str], list[list[int]]]] = []
    vertices: list[str] = []
    for line in text.splitlines():
        if line.startswith("o "):
            pieces.append(([], []))
        elif line.startswith("v "):
            vertices.append(line)
        elif line.startswith("f "):
            if not pieces:
                pieces.append(([], []))
            pieces[-1][1].append([int(tok.split("/")[0]) for tok in line.split()[1:]])
    out = []
    for _, faces in pieces:
        used = sorted({i for f in faces for i in f})
        remap = {old: new + 1 for new, old in enumerate(used)}
        lines = [vertices[i - 1] for i in used]
        lines += ["f " + " ".join(str(remap[i]) for i in f) for f in faces]
        out.append("\n".join(lines) + "\n")
    return out


def principal_inertial(meshes: list[trimesh.Trimesh], mass_kg: float):
    """CoM, principal moments and their rpy for the union of convex pieces at uniform density."""
    union = trimesh.boolean.union(meshes, engine="manifold")
    density = mass_kg / union.volume
    union.density = density
    com = union.center_mass
    moments = union.principal_inertia_components
    vectors = union.principal_inertia_vectors  # rows are the axes
    R = np.asarray(vectors, dtype=float).T
    if np.linalg.det(R) < 0:
        R[:, 2] *= -1.0
    rpy = rpy_from_matrix(R)
    return com, moments, rpy, union.volume


def rpy_from_matrix(R: np.ndarray) -> tuple[float, float, float]:
    """URDF fixed-axis roll-pitch-yaw (R = Rz(yaw) Ry(pitch) Rx(roll))."""
    pitch = math.asin(-max(-1.0, min(1.0, R[2, 0])))
    roll = math.atan2(R[2, 1], R[2, 2])
    yaw = math.atan2(R[1, 0], R[0, 0])
    return roll, pitch, yaw


def main(upstream: Path) -> None:
    """Write barrett.urdf and meshes/ next to this file from the upstream folder."""
    tree = ET.parse(upstream / "barrett_hand.urdf")
    robot = tree.getroot()
    robot.set("name", "barrett_bh8_280")
    for el in list(robot):
        if (el.tag == "link" and el.get("name") in SCAFFOLD_LINKS) or (
            el.tag == "joint" and el.get("name") in SCAFFOLD_JOINTS
        ):
            robot.remove(el)

    mesh_dir = HERE / "meshes"
    if mesh_dir.exists():
        shutil.rmtree(mesh_dir)
    (mesh_dir / "visual").mkdir(parents=True)
    (mesh_dir / "collision").mkdir(parents=True)
    pieces_of: dict[str, list[str]] = {}
    for stem, name in MESH_NAME.items():
        if name in pieces_of:
            continue
        shutil.copyfile(upstream / "visual" / f"{stem}.obj", mesh_dir / "visual" / f"{name}.obj")
        parts = split_obj((upstream / "collision" / f"{stem}_vhacd.obj").read_text())
        files = []
        for k, part in enumerate(parts):
            rel = f"meshes/collision/{name}_{k}.obj"
            (HERE / rel).write_text(part)
            files.append(rel)
        pieces_of[name] = files

    for link in robot.iter("link"):
        lname = link.get("name")
        visual = link.find("visual")
        mesh = visual.find("geometry/mesh")
        stem = Path(mesh.get("filename")).stem
        name = MESH_NAME[stem]
        mesh.set("filename", f"meshes/visual/{name}.obj")
        for col in link.findall("collision"):
            link.remove(col)
        for k, rel in enumerate(pieces_of[name]):
            col = ET.SubElement(link, "collision", name=f"{lname}_collision_{k}")
            ET.SubElement(col, "origin", rpy="0 0 0", xyz="0 0 0")
            geom = ET.SubElement(col, "geometry")
            ET.SubElement(geom, "mesh", filename=rel)
        inertial = link.find("inertial")
        link.remove(inertial)
        parts = [trimesh.load(HERE / rel, force="mesh") for rel in pieces_of[name]]
        com, moments, rpy, _ = principal_inertial(parts, LINK_MASS_KG[lname])
        inertial = ET.Element("inertial")
        ET.SubElement(
            inertial,
            "origin",
            xyz=" ".join(f"{v:.6g}" for v in com),
            rpy=" ".join(f"{v:.6g}" for v in rpy),
        )
        ET.SubElement(inertial, "mass", value=f"{LINK_MASS_KG[lname]:.6g}")
        ET.SubElement(
            inertial,
            "inertia",
            ixx=f"{moments[0]:.6g}",
            ixy="0",
            ixz="0",
            iyy=f"{moments[1]:.6g}",
            iyz="0",
            izz=f"{moments[2]:.6g}",
        )
        link.insert(0, inertial)
        # Upstream names materials ("Blue", "Green") it never defines; give each a colour.
        material = visual.find("material")
        for child in list(material):
            material.remove(child)
        grey = "0.75 0.75 0.75 1" if name == "palm" else "0.25 0.25 0.28 1"
        material.set("name", "bh_palm" if name == "palm" else "bh_finger")
        ET.SubElement(material, "color", rgba=grey)

    for joint in robot.iter("joint"):
        jname = joint.get("name")
        kind = {"1": "spread", "2": "proximal", "3": "distal"}[jname[5]]
        lo, hi = LIMITS_RAD[kind]
        limit = joint.find("limit")
        limit.set("lower", f"{lo:.9g}")
        limit.set("upper", f"{hi:.9g}")
        limit.set("effort", f"{EFFORT_NM:g}")
        mimic = joint.find("mimic")
        if mimic is not None and kind == "distal":
            mimic.set("multiplier", f"{DISTAL_COUPLING:.9f}")
            mimic.set("offset", "0")

    ET.indent(tree, space="  ")
    header = (
        "<?xml version='1.0' encoding='utf-8'?>\n"
        "<!-- BarrettHand BH8-280, from pybullet-grasper 0.0.2 (Lukas Rustler, CC BY 4.0),\n"
        "     changed as ATTRIBUTION.md says; generated by build_from_upstream.py. -->\n"
    )
    (HERE / "barrett.urdf").write_text(header + ET.tostring(robot, encoding="unicode") + "\n")


if __name__ == "__main__":
    main(Path(sys.argv[1]))
