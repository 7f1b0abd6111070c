"""PyBullet scene building: the client, the table and tray, and the object as a multibody.

The environment's boxes and colours come from :func:`~taskgrasp_plugins.simulators.scene.
environment_boxes`, the same as MuJoCo's. PyBullet conventions handled here: quaternions are
``(x, y, z, w)``; a multibody's base is placed by its *inertial* frame, which
:class:`ObjectBody` keeps so the backend can report the mesh frame.

Importing this module does not import pybullet; :class:`PybulletClient` connects.
"""

from __future__ import annotations

import contextlib
import tempfile
from dataclasses import dataclass
from pathlib import Path
from types import ModuleType
from typing import Any

import numpy as np
from numpy.typing import NDArray

from taskgrasp_core.errors import SimulationError
from taskgrasp_core.geometry import make_pose, quat_xyzw_from_matrix
from taskgrasp_core.types import ObjectModel, SceneLayout
from taskgrasp_plugins.simulators.scene import environment_boxes

Float = NDArray[np.float64]


class PybulletClient:
    """One DIRECT (headless) PyBullet client; :meth:`call` runs a pybullet function on it."""

    def __init__(self) -> None:
        import pybullet

        self.p: ModuleType = pybullet
        self.cid = pybullet.connect(pybullet.DIRECT)
        if self.cid < 0:
            raise SimulationError("pybullet: could not connect a DIRECT client")

    @property
    def error(self) -> type[Exception]:
        """pybullet's own exception type."""
        return self.p.error

    def call(self, fn: str, *args: Any, **kwargs: Any) -> Any:
        """Call a pybullet function on this client."""
        if self.cid < 0:
            raise SimulationError("pybullet backend: call reset(scene, seed) first")
        return getattr(self.p, fn)(*args, physicsClientId=self.cid, **kwargs)

    def close(self) -> None:
        """Disconnect; safe to call twice."""
        if self.cid >= 0:
            with contextlib.suppress(self.p.error):
                self.p.disconnect(physicsClientId=self.cid)
        self.cid = -1


def build_environment(client: PybulletClient, layout: SceneLayout, friction: float) -> int:
    """Table and tray as one static multibody of boxes; returns its body id."""
    p = client.p
    boxes = environment_boxes(layout)
    n = len(boxes)
    col = client.call(
        "createCollisionShapeArray",
        shapeTypes=[p.GEOM_BOX] * n,
        halfExtents=[list(b.half_extents_m) for b in boxes],
        collisionFramePositions=[list(b.center_world_m) for b in boxes],
    )
    vis = client.call(
        "createVisualShapeArray",
        shapeTypes=[p.GEOM_BOX] * n,
        halfExtents=[list(b.half_extents_m) for b in boxes],
        visualFramePositions=[list(b.center_world_m) for b in boxes],
        rgbaColors=[list(b.rgba) for b in boxes],
    )
    body = int(client.call("createMultiBody", 0.0, col, vis, (0.0, 0.0, 0.0)))
    client.call("changeDynamics", body, -1, lateralFriction=friction)
    return body


@dataclass(frozen=True)
class ObjectBody:
    """The object's multibody id and ``T_obj_inertial`` (PyBullet reports the inertial frame)."""

    body: int
    T_obj_inertial: Float


def _write_obj(path: Path, vertices: Float, faces: NDArray[np.int64]) -> None:
    """Write a triangle mesh as Wavefront OBJ (1-based indices)."""
    lines = [f"v {x:.9g} {y:.9g} {z:.9g}" for x, y, z in vertices]
    lines += [f"f {a + 1} {b + 1} {c + 1}" for a, b, c in faces]
    path.write_text("\n".join(lines) + "\n")


def build_object(client: PybulletClient, model: ObjectModel, T_world_obj: Float) -> ObjectBody:
    """The object as a multibody: one link per collision hull, visuals per part.

    PyBullet sets friction per link, so hull ``i > 0`` becomes a massless-ish link fixed to
    the base (hull 0); the base carries the model's full mass and inertia. The render mesh
    is split by part into OBJ files so each part gets its ``part_rgba``.
    """
    p = client.p
    evals, evecs = np.linalg.eigh(model.inertia_obj)
    if np.linalg.det(evecs) < 0:
        evecs[:, 2] *= -1.0
    T_obj_inertial = make_pose(evecs, model.com_obj)
    hulls = [
        client.call("createCollisionShape", p.GEOM_MESH, vertices=h.tolist())
        for h in model.collision_hulls
    ]
    with tempfile.TemporaryDirectory(prefix="taskgrasp_pb_") as tmp:
        files, colours = [], []
        for i, rgba in enumerate(model.part_rgba):
            faces = model.faces[model.face_parts == i]
            if len(faces) == 0:
                continue
            path = Path(tmp) / f"part{i}.obj"
            _write_obj(path, model.vertices_obj, faces)
            files.append(str(path))
            colours.append([float(c) for c in rgba])
        vis = (
            client.call(
                "createVisualShapeArray",
                shapeTypes=[p.GEOM_MESH] * len(files),
                fileNames=files,
                rgbaColors=colours,
            )
            if files
            else -1
        )
    n_links = len(hulls) - 1
    link_mass_kg = 1e-6
    body = client.call(
        "createMultiBody",
        baseMass=model.mass_kg - n_links * link_mass_kg,
        baseCollisionShapeIndex=hulls[0],
        baseVisualShapeIndex=vis,
        basePosition=T_world_obj[:3, 3].tolist(),
        baseOrientation=quat_xyzw_from_matrix(T_world_obj[:3, :3]).tolist(),
        baseInertialFramePosition=model.com_obj.tolist(),
        baseInertialFrameOrientation=quat_xyzw_from_matrix(evecs).tolist(),
        linkMasses=[link_mass_kg] * n_links,
        linkCollisionShapeIndices=hulls[1:],
        linkVisualShapeIndices=[-1] * n_links,
        linkPositions=[[0.0, 0.0, 0.0]] * n_links,
        linkOrientations=[[0.0, 0.0, 0.0, 1.0]] * n_links,
        linkInertialFramePositions=[model.com_obj.tolist()] * n_links,
        linkInertialFrameOrientations=[[0.0, 0.0, 0.0, 1.0]] * n_links,
        linkParentIndices=[0] * n_links,
        linkJointTypes=[p.JOINT_FIXED] * n_links,
        linkJointAxis=[[0.0, 0.0, 1.0]] * n_links,
    )
    client.call(
        "changeDynamics",
        body,
        -1,
        localInertiaDiagonal=np.maximum(evals, 1e-12).tolist(),
        lateralFriction=float(model.hull_friction[0]),
    )
    for i in range(n_links):
        client.call("changeDynamics", body, i, lateralFriction=float(model.hull_friction[i + 1]))
    return ObjectBody(int(body), T_obj_inertial)
