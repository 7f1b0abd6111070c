"""Render a hand description at its pre-shape and closed postures (MuJoCo, offscreen).

    MUJOCO_GL=egl python -m taskgrasp_plugins.grippers.hands.render barrett \
        docs/figures/hand_barrett.png

Reads ``<name>/hand.yaml`` and its URDF directly (the hand alone, palm at the origin), draws
the TCP frame (x red, y green, z blue = approach) and writes one PNG with three views: the
pre-shape (eigengrasp origin), the closing eigengrasp at ``close_fraction`` of its range from
the side, and the same from the front along the approach axis.
"""

from __future__ import annotations

import argparse
import importlib
import xml.etree.ElementTree as ET
from pathlib import Path

import numpy as np
import yaml

HANDS_DIR = Path(__file__).resolve().parent


def _hand_urdf_text(desc: dict, yaml_path: Path) -> str:
    """The hand's URDF with absolute mesh paths and a MuJoCo compiler block."""
    if "urdf_package" in desc:
        base = Path(importlib.import_module(desc["urdf_package"]).__file__).resolve().parent
    else:
        base = yaml_path.parent
    urdf = (base / desc["urdf"]).resolve()
    root = ET.parse(urdf).getroot()
    keep, frontier = {desc["root_link"]}, [desc["root_link"]]
    joints = root.findall("joint")
    while frontier:
        parent = frontier.pop()
        for j in joints:
            if j.find("parent").get("link") == parent:
                keep.add(j.find("child").get("link"))
                frontier.append(j.find("child").get("link"))
    for el in list(root):
        outside = el.get("name") if el.tag == "link" else None
        if el.tag == "joint":
            outside = el.find("parent").get("link")
        if (outside is not None and outside not in keep) or el.tag == "transmission":
            root.remove(el)
    for mesh in root.iter("mesh"):
        name = mesh.get("filename").removeprefix("package://")
        mesh.set("filename", str((urdf.parent / name).resolve()))
    root.insert(
        0,
        ET.fromstring(
            '<mujoco><compiler strippath="false" discardvisual="false" fusestatic="false"/>'
            "</mujoco>"
        ),
    )
    return ET.tostring(root, encoding="unicode")


def render(name: str, out: Path, close_fraction: float = 0.42, size: int = 480) -> None:
    """Write ``out`` (PNG): the hand ``name`` open, closed (side) and closed (front)."""
    import matplotlib

    matplotlib.use("Agg")
    import matplotlib.pyplot as plt
    import mujoco

    yaml_path = HANDS_DIR / name / "hand.yaml"
    desc = yaml.safe_load(yaml_path.read_text())
    spec = mujoco.MjSpec.from_string(_hand_urdf_text(desc, yaml_path))
    spec.visual.headlight.ambient = [0.45, 0.45, 0.45]
    spec.visual.headlight.diffuse = [0.6, 0.6, 0.6]
    tcp = np.asarray(desc["tcp"]["xyz"], dtype=float)
    for axis, rgba in enumerate(([1, 0, 0, 1], [0, 0.7, 0, 1], [0, 0, 1, 1])):
        tip = tcp.copy()
        tip[axis] += 0.04
        g = spec.worldbody.add_geom()
        g.type = mujoco.mjtGeom.mjGEOM_CAPSULE
        g.fromto = [*tcp, *tip]
        g.size = [0.0015, 0, 0]
        g.rgba = rgba
        g.contype = g.conaffinity = 0
    model = spec.compile()
    data = mujoco.MjData(model)
    e = desc["eigengrasps"]
    origin, basis = np.asarray(e["origin"]), np.asarray(e["basis"])
    amp = np.asarray(e["amplitude_range"])
    a_closed = np.zeros(len(e["names"]))
    k = e["names"].index(e["close"])
    a_closed[k] = close_fraction * amp[k, 1]
    names = [j["name"] for j in desc["joints"]]
    adr = [model.jnt_qposadr[model.joint(n).id] for n in names]
    closed = origin + basis.T @ a_closed
    renderer = mujoco.Renderer(model, size, size)
    panels = []
    views = (
        ("pre-shape (eigengrasp origin)", origin, 150.0, -12.0),
        (f"closed ({e['close']} = {a_closed[k]:.2f}), side", closed, 150.0, -12.0),
        (
            f"closed ({e['close']} = {a_closed[k]:.2f}), from the front (looking along -z)",
            closed,
            150.0,
            -89.0,
        ),
    )
    for title, q, azimuth, elevation in views:
        data.qpos[adr] = q
        mujoco.mj_kinematics(model, data)
        camera = mujoco.MjvCamera()
        camera.lookat[:] = [0.0, 0.0, 0.09]
        camera.distance = 0.42
        camera.azimuth, camera.elevation = azimuth, elevation
        renderer.update_scene(data, camera)
        panels.append((title, renderer.render()))
    renderer.close()
    fig, axes = plt.subplots(1, len(panels), figsize=(4.0 * len(panels), 4.3))
    for ax, (title, image) in zip(axes, panels, strict=True):
        ax.imshow(image)
        ax.set_title(title, fontsize=10)
        ax.axis("off")
    fig.suptitle(f"{desc['name']}: TCP frame x red, y green, z blue (approach)", fontsize=11)
    fig.tight_layout()
    out.parent.mkdir(parents=True, exist_ok=True)
    fig.savefig(out, dpi=100)
    plt.close(fig)


def main() -> None:
    """Command line: ``render <hand> <out.png> [--close-fraction F]``."""
    parser = argparse.ArgumentParser(description=__doc__.splitlines()[0])
    parser.add_argument("hand", help="a folder of plugins/grippers/hands with a hand.yaml")
    parser.add_argument("out", type=Path)
    parser.add_argument("--close-fraction", type=float, default=0.42)
    args = parser.parse_args()
    render(args.hand, args.out, args.close_fraction)


if __name__ == "__main__":
    main()
