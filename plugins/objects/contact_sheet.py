"""Contact sheet of objects: part colours, keypoints, labels.

``python -m taskgrasp_plugins.objects.contact_sheet OUT.png [--spec SPEC.yaml ...]`` renders
every canonical object and the mug, or the objects of the given external-mesh specs (the same
as ``taskgrasp-object check SPEC... --out OUT.png`` draws), each in its own
small MuJoCo scene (visual-only geoms, one per part, coloured by ``part_rgba``; keypoints as
small spheres; skeleton links as capsules) from an oblique camera, then tiles the views with
OpenCV and writes the labels. Rendering is offscreen (EGL by default).
"""

from __future__ import annotations

import argparse
import os
import sys
from collections.abc import Sequence
from pathlib import Path

import numpy as np

from taskgrasp_core.types import ObjectModel

TILE_PX = 360
KEYPOINT_RGBA = (0.1, 0.85, 0.2, 1.0)


def canonical_objects() -> list[ObjectModel]:
    """All canonical instances of all generated classes, then the pybullet mug."""
    from taskgrasp_plugins.objects import library

    out: list[ObjectModel] = []
    for cls_name, factory in library.generated_classes().items():
        for inst in library.canonical_instances(cls_name):
            out.append(factory(instance=inst))
    out.append(library.make_cup(instance="pybullet_mug"))
    return out


def render_object(
    obj: ObjectModel, size_px: int = TILE_PX, azimuth_deg: float = 35.0, elevation_deg: float = 40.0
) -> np.ndarray:
    """(size, size, 3) uint8 RGB view of ``obj`` resting on a pale floor."""
    os.environ.setdefault("MUJOCO_GL", "egl")
    import mujoco

    spec = mujoco.MjSpec()
    spec.visual.global_.offwidth = size_px
    spec.visual.global_.offheight = size_px
    spec.visual.headlight.ambient = [0.35, 0.35, 0.35]
    spec.visual.headlight.diffuse = [0.5, 0.5, 0.5]
    wb = spec.worldbody
    lo, hi = obj.vertices_obj.min(0), obj.vertices_obj.max(0)
    centre = 0.5 * (lo + hi)
    extent = float(np.linalg.norm(hi - lo))
    floor = wb.add_geom()
    floor.type = mujoco.mjtGeom.mjGEOM_PLANE
    floor.size = [extent * 3, extent * 3, 0.01]
    floor.rgba = [0.93, 0.93, 0.95, 1]
    floor.contype = floor.conaffinity = 0
    light = wb.add_light()
    light.pos = [centre[0], centre[1] - extent, centre[2] + 2 * extent]
    light.dir = [0, 0.4, -1]
    light.diffuse = [0.5, 0.5, 0.5]
    for pi, name in enumerate(obj.part_names):
        sel = obj.faces[obj.face_parts == pi]
        if len(sel) == 0:
            continue
        used, inv = np.unique(sel.reshape(-1), return_inverse=True)
        mesh = spec.add_mesh()
        mesh.name = f"part_{name}"
        mesh.uservert = obj.vertices_obj[used].reshape(-1).tolist()
        mesh.userface = inv.reshape(-1).tolist()
        mesh.inertia = mujoco.mjtMeshInertia.mjMESH_INERTIA_SHELL
        g = wb.add_geom()
        g.type = mujoco.mjtGeom.mjGEOM_MESH
        g.meshname = mesh.name
        g.rgba = obj.part_rgba[pi].tolist()
        g.contype = g.conaffinity = 0
    r = 0.025 * extent
    for k in obj.keypoints_obj:
        g = wb.add_geom()
        g.type = mujoco.mjtGeom.mjGEOM_SPHERE
        g.size = [r, 0, 0]
        g.pos = k.tolist()
        g.rgba = list(KEYPOINT_RGBA)
        g.contype = g.conaffinity = 0
    for a, b in obj.keypoint_links:
        g = wb.add_geom()
        g.type = mujoco.mjtGeom.mjGEOM_CAPSULE
        g.fromto = [*obj.keypoints_obj[a].tolist(), *obj.keypoints_obj[b].tolist()]
        g.size = [0.3 * r, 0, 0]
        g.rgba = [0.1, 0.6, 0.2, 0.8]
        g.contype = g.conaffinity = 0
    model = spec.compile()
    data = mujoco.MjData(model)
    mujoco.mj_forward(model, data)
    cam = mujoco.MjvCamera()
    cam.lookat[:] = centre
    cam.distance = 1.35 * extent / (2 * np.tan(np.radians(model.vis.global_.fovy) / 2))
    cam.azimuth = azimuth_deg - 90.0
    if obj.class_name == "cup":  # show the handle from the side, whichever way it points
        hx, hy = obj.keypoint("handle")[:2] - obj.keypoint("bottom")[:2]
        cam.azimuth = float(np.degrees(np.arctan2(hy, hx))) - 145.0
    cam.elevation = -elevation_deg
    with mujoco.Renderer(model, size_px, size_px) as renderer:
        renderer.update_scene(data, camera=cam)
        return renderer.render().copy()


def _label(obj: ObjectModel) -> list[str]:
    lo, hi = obj.vertices_obj.min(0), obj.vertices_obj.max(0)
    dims = "x".join(f"{1000 * d:.0f}" for d in hi - lo)
    return [f"{obj.class_name} / {obj.instance}", f"{dims} mm  {1000 * obj.mass_kg:.0f} g"]


def spec_objects(specs: Sequence[str | Path]) -> list[ObjectModel]:
    """The objects of external-mesh spec files, in order."""
    from taskgrasp_plugins.objects.mesh_spec import load_mesh_object

    return [load_mesh_object(spec=str(p)) for p in specs]


def contact_sheet(
    objects: Sequence[ObjectModel],
    columns: int = 4,
    captions: Sequence[Sequence[str]] | None = None,
) -> np.ndarray:
    """Tile the renders of ``objects`` (BGR uint8, for cv2.imwrite).

    Each tile is labelled with the class, instance, size and mass, then the lines of its
    ``captions`` entry (for example the spec file and its warnings), then the part colours.
    """
    import cv2

    tiles = []
    for k, obj in enumerate(objects):
        img = cv2.cvtColor(render_object(obj), cv2.COLOR_RGB2BGR)
        lines = _label(obj) + list(captions[k] if captions is not None else [])
        for i, line in enumerate(lines):
            cv2.putText(img, line, (8, 22 + 20 * i), cv2.FONT_HERSHEY_SIMPLEX, 0.5,
                        (20, 20, 20), 1, cv2.LINE_AA)  # fmt: skip
        y = TILE_PX - 10
        for pi, name in reversed(list(enumerate(obj.part_names))):
            bgr = tuple(int(255 * c) for c in obj.part_rgba[pi][2::-1])
            cv2.rectangle(img, (8, y - 11), (20, y + 1), bgr, -1)
            cv2.putText(img, name, (26, y), cv2.FONT_HERSHEY_SIMPLEX, 0.45, (20, 20, 20), 1,
                        cv2.LINE_AA)  # fmt: skip
            y -= 18
        cv2.rectangle(img, (0, 0), (TILE_PX - 1, TILE_PX - 1), (180, 180, 180), 1)
        tiles.append(img)
    while len(tiles) % columns:
        tiles.append(np.full_like(tiles[0], 255))
    rows = [np.concatenate(tiles[i : i + columns], 1) for i in range(0, len(tiles), columns)]
    return np.concatenate(rows, 0)


def main(argv: Sequence[str] | None = None) -> int:
    """Command-line entry: write the contact sheet PNG."""
    import cv2

    ap = argparse.ArgumentParser(description=__doc__.splitlines()[0])
    ap.add_argument("out", type=Path, help="output PNG path")
    ap.add_argument("--columns", type=int, default=4)
    ap.add_argument("--spec", action="append", default=[], help="external-mesh spec (repeat)")
    args = ap.parse_args(argv)
    objects = spec_objects(args.spec) if args.spec else canonical_objects()
    captions = [[Path(p).name] for p in args.spec] if args.spec else None
    sheet = contact_sheet(objects, args.columns, captions)
    args.out.parent.mkdir(parents=True, exist_ok=True)
    cv2.imwrite(str(args.out), sheet)
    print(f"wrote {args.out} ({sheet.shape[1]}x{sheet.shape[0]})")
    return 0


if __name__ == "__main__":
    sys.exit(main())
