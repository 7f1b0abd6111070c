"""Resting check: drop an object on a plane in a minimal MuJoCo scene and see it settle.

The object is a free body made of its convex collision hulls, with the model's mass, COM and
inertia, released 5 mm above a plane in its identity orientation. After ``duration_s`` it
must be still (speed ~0), not sunk into the plane, and its lowest point near the plane.
"""

from __future__ import annotations

import os
from dataclasses import dataclass

import numpy as np

from taskgrasp_core.types import ObjectModel


@dataclass(frozen=True)
class RestResult:
    """Outcome of :func:`drop_test` (metres, m/s, radians)."""

    at_rest: bool
    linear_speed_m_s: float
    angular_speed_rad_s: float
    lowest_z_m: float
    penetration_m: float
    tilt_rad: float  # rotation from the identity orientation at the end


def drop_test(
    obj: ObjectModel, duration_s: float = 2.0, drop_height_m: float = 0.005
) -> RestResult:
    """Simulate the drop (2 ms steps) and report whether the object came to rest."""
    os.environ.setdefault("MUJOCO_GL", "egl")
    import mujoco

    spec = mujoco.MjSpec()
    spec.option.timestep = 0.002
    plane = spec.worldbody.add_geom()
    plane.type = mujoco.mjtGeom.mjGEOM_PLANE
    plane.size = [1, 1, 0.01]
    plane.friction = [0.8, 0.005, 0.0001]
    body = spec.worldbody.add_body()
    body.name = "object"
    body.pos = [0, 0, drop_height_m]
    body.add_freejoint()
    body.mass = obj.mass_kg
    body.ipos = obj.com_obj.tolist()
    evals, evecs = np.linalg.eigh(obj.inertia_obj)
    if np.linalg.det(evecs) < 0:
        evecs[:, 0] *= -1
    q = np.zeros(4)
    mujoco.mju_mat2Quat(q, evecs.reshape(-1))
    body.iquat = q.tolist()
    body.inertia = np.maximum(evals, 1e-9).tolist()
    body.explicitinertial = True
    for i, h in enumerate(obj.collision_hulls):
        mesh = spec.add_mesh()
        mesh.name = f"hull_{i}"
        mesh.uservert = h.reshape(-1).tolist()
        g = body.add_geom()
        g.type = mujoco.mjtGeom.mjGEOM_MESH
        g.meshname = mesh.name
        g.friction = [float(obj.hull_friction[i]), 0.005, 0.0001]
        g.density = 0.0
    model = spec.compile()
    data = mujoco.MjData(model)
    mujoco.mj_step(model, data, nstep=int(round(duration_s / model.opt.timestep)))
    mujoco.mj_forward(model, data)
    R = data.xmat[1].reshape(3, 3)
    lowest = float(((obj.vertices_obj @ R.T) + data.xpos[1])[:, 2].min())
    pen = float(max(0.0, -min(data.contact.dist.min(initial=0.0), 0.0)))
    tilt = float(np.arccos(np.clip((np.trace(R) - 1) / 2, -1, 1)))
    v = data.qvel
    lin, ang = float(np.linalg.norm(v[:3])), float(np.linalg.norm(v[3:6]))
    return RestResult(
        at_rest=lin < 1e-3 and ang < 1e-2 and pen < 2e-3 and abs(lowest) < 3e-3,
        linear_speed_m_s=lin,
        angular_speed_rad_s=ang,
        lowest_z_m=lowest,
        penetration_m=pen,
        tilt_rad=tilt,
    )
