"""Builds the MuJoCo model of one trial: Panda from pybullet_data's URDF, table, tray, object.

Kept apart from the backend so the model can be read (and tested) as one function of the
scene and the settings. ``mujoco`` is imported lazily by the caller's module
(:mod:`taskgrasp_plugins.simulators.mujoco_panda` calls ``headless_gl()`` first).

Collision filtering (contype / conaffinity bits), written down once:

* bit 1 ``ENV``: table, tray, object - everything collides with the environment.
* bit 2 ``ARM``: arm links and the hand body. They do not collide with each other (the URDF's
  convex link meshes overlap at the joints, and the paper's robot has no self-collision
  problem at these poses), but they do collide with the table, tray and object.
* bit 4 ``FINGER``: the finger geoms collide with the table and tray through the bits, and
  with the object only through explicit contact pairs, whose friction is the product
  ``finger_friction * hull_friction[i]``. MuJoCo combines geom frictions by max, which would
  hide the object's per-hull friction behind the finger's; the product is what Bullet uses,
  so both backends see the same coefficient.
"""

from __future__ import annotations

import re
import warnings
from collections.abc import Sequence
from dataclasses import dataclass
from typing import Any

import numpy as np

from taskgrasp_core.errors import SimulationError
from taskgrasp_core.geometry import quat_wxyz_from_matrix
from taskgrasp_core.types import GripperSpec, ObjectModel, SceneLayout
from taskgrasp_plugins.simulators.common import (
    ARM_JOINTS,
    panda_urdf_path,
)
from taskgrasp_plugins.simulators.hand_mount import mounted_urdf
from taskgrasp_plugins.simulators.mujoco_hand import (
    add_hand_servos,
    add_panda_fingers,
    finger_bodies,
    hand_bodies,
    is_parallel_jaw,
)
from taskgrasp_plugins.simulators.scene import environment_boxes

ENV_BIT = 1
ARM_BIT = 2
FINGER_BIT = 4

# Geom groups: robot and object collision geoms are hidden (group 3) in renders; robot
# visual meshes are group 1, object visual parts group 2, table and tray group 0.
GROUP_ENV = 0
GROUP_ROBOT_VISUAL = 1
GROUP_OBJECT_VISUAL = 2
GROUP_COLLISION = 3

RENDER_CAMERA = "render_cam"
# Side of the square texture every object part carries (white unless training-data
# generation writes a pattern into it, MujocoPandaBackend.set_part_textures).
PART_TEXTURE_PX = 64
OBJECT_BODY = "object"
# Efforts (N m) of panda.urdf's arm joints, used as actuator force ranges.
ARM_EFFORT_NM: tuple[float, ...] = (87.0, 87.0, 87.0, 87.0, 12.0, 12.0, 12.0)

INTEGRATORS = {
    "euler": lambda mj: mj.mjtIntegrator.mjINT_EULER,
    "implicitfast": lambda mj: mj.mjtIntegrator.mjINT_IMPLICITFAST,
    "implicit": lambda mj: mj.mjtIntegrator.mjINT_IMPLICIT,
    "rk4": lambda mj: mj.mjtIntegrator.mjINT_RK4,
}


@dataclass(frozen=True)
class PhysicsSettings:
    """Engine settings the model is compiled with (all from the backend's constructor)."""

    timestep_s: float
    integrator: str
    solver_iterations: int
    ls_iterations: int
    cone: str
    impratio: float
    noslip_iterations: int
    finger_friction: float
    torsional_friction_m: float
    rolling_friction_m: float
    finger_condim: int
    object_condim: int
    table_friction: float
    arm_kp: tuple[float, ...]
    arm_kv: tuple[float, ...]
    finger_kp_n_m: float
    finger_kv_n_s_m: float
    default_grip_force_n: float
    pad_timeconst_s: float
    pad_solimp: tuple[float, float, float]
    render_max_width_px: int
    render_max_height_px: int
    znear_m: float
    zfar_m: float
    part_textures: bool = False


def _robot_urdf_xml(hand: GripperSpec | None = None) -> str:
    """panda.urdf with absolute mesh paths and a MuJoCo compiler block.

    ``fusestatic=false`` keeps ``panda_hand`` as its own body (it hangs off link8 by fixed
    joints, and kinematics are asked for that frame); ``discardvisual=false`` keeps the visual
    meshes for rendering; ``strippath=false`` keeps the visual/ and collision/ directories
    apart (both hold a ``link1.obj``).
    """
    path = panda_urdf_path()
    text = path.read_text() if hand is None else mounted_urdf(path, hand)
    # MuJoCo 4 loads several of the visual OBJ files (link4, link6, parts of the hand) but
    # draws them invisible, so pictures showed a hand floating away from the arm. The collision
    # meshes render correctly and are close to the visual shapes: show those.
    text = text.replace("package://meshes/visual/", "package://meshes/collision/")
    text = text.replace("package://", str(path.parent) + "/")
    block = (
        '<mujoco><compiler discardvisual="false" fusestatic="false" strippath="false"/></mujoco>'
    )
    text, n = re.subn(r"(<robot[^>]*>)", r"\1" + block, text, count=1)
    if n != 1:
        raise SimulationError(f"{path}: no <robot> element found; is this a URDF?")
    return text


def _add_robot(
    spec: Any,
    mujoco: Any,
    settings: PhysicsSettings,
    base_z_m: float,
    hand: GripperSpec | None = None,
) -> None:
    """Actuators, finger coupling, gravity compensation and contact bits for the Panda and
    its hand (the Franka Hand when ``hand`` is None)."""
    arm_bodies = [f"panda_link{i}" for i in range(9)]
    fingers = finger_bodies(hand)
    for name in arm_bodies + list(hand_bodies(hand)):
        spec.body(name).gravcomp = 1.0
    spec.body("panda_link0").pos = [0.0, 0.0, base_z_m]

    for k, geom in enumerate(spec.geoms):
        body = geom.parent.name
        if geom.contype == 0 and geom.conaffinity == 0:
            geom.group = GROUP_ROBOT_VISUAL
            continue
        geom.name = geom.name or f"{body}_collision_{k}"
        geom.group = GROUP_COLLISION
        if body in fingers:
            geom.contype, geom.conaffinity = FINGER_BIT, 0
            geom.condim = settings.finger_condim
            geom.friction = [
                settings.finger_friction,
                settings.torsional_friction_m,
                settings.rolling_friction_m,
            ]
        else:
            geom.contype, geom.conaffinity = ARM_BIT, 0

    # The URDF gives every link a 0.1 kg m^2 placeholder inertia; armature on the arm keeps
    # the small distal links well conditioned at 2 ms steps.
    for i, name in enumerate(ARM_JOINTS):
        joint = spec.joint(name)
        joint.armature = 0.1
        joint.damping = [1.0, 0.0, 0.0]
        act = spec.add_actuator(name=f"act_{name}", target=name)
        act.trntype = mujoco.mjtTrn.mjTRN_JOINT
        act.set_to_position(kp=settings.arm_kp[i], kv=settings.arm_kv[i])
        act.ctrlrange = list(joint.range)
        act.ctrllimited = mujoco.mjtLimited.mjLIMITED_TRUE
        act.forcerange = [-ARM_EFFORT_NM[i], ARM_EFFORT_NM[i]]
        act.forcelimited = mujoco.mjtLimited.mjLIMITED_TRUE

    if not is_parallel_jaw(hand):
        assert hand is not None
        add_hand_servos(spec, mujoco, hand)
        return
    add_panda_fingers(
        spec,
        mujoco,
        kp_n_m=settings.finger_kp_n_m,
        kv_n_s_m=settings.finger_kv_n_s_m,
        grip_force_n=settings.default_grip_force_n,
    )


def _box(
    body: Any,
    mujoco: Any,
    name: str,
    center: Sequence[float],
    half: Sequence[float],
    rgba: Sequence[float],
    friction: float,
) -> None:
    geom = body.add_geom(name=name)
    geom.type = mujoco.mjtGeom.mjGEOM_BOX
    geom.pos = list(center)
    geom.size = list(half)
    geom.rgba = list(rgba)
    geom.friction = [friction, 0.005, 0.0001]
    geom.contype = ENV_BIT
    geom.conaffinity = ENV_BIT | ARM_BIT | FINGER_BIT
    geom.group = GROUP_ENV


def _add_environment(spec: Any, mujoco: Any, layout: SceneLayout, friction: float) -> None:
    """Table and tray (:func:`~taskgrasp_plugins.simulators.scene.environment_boxes`, the same
    boxes and colours as in PyBullet), the lights and the render camera."""
    wb = spec.worldbody
    for box in environment_boxes(layout):
        _box(wb, mujoco, box.name, box.center_world_m, box.half_extents_m, box.rgba, friction)

    for pos, direction, diffuse in (
        ((0.5, 0.0, 2.0), (0.0, 0.0, -1.0), 0.6),
        ((1.5, -1.0, 1.5), (-0.6, 0.6, -0.5), 0.3),
        ((-0.5, 1.0, 1.5), (0.6, -0.6, -0.5), 0.2),
    ):
        light = wb.add_light()
        light.type = mujoco.mjtLightType.mjLIGHT_DIRECTIONAL
        light.pos = list(pos)
        light.dir = list(direction)
        light.diffuse = [diffuse] * 3
        light.specular = [0.1] * 3
        light.castshadow = False
    cam = wb.add_camera(name=RENDER_CAMERA)
    cam.pos = [1.0, 0.0, 1.0]


def part_geom_name(part: str) -> str:
    """Name of the visual geom of the object's part ``part``."""
    return f"object_visual_{part}"


def part_texture_name(index: int) -> str:
    """Name of the texture of the object's part number ``index``."""
    return f"object_part_{index}"


def part_texcoords(vertices: np.ndarray) -> np.ndarray:
    """(V, 2) texture coordinates of a part: its vertices projected on the part's two main
    axes (PCA), divided by its longest extent, so a texture keeps square texels and covers
    the part once along its length."""
    centred = vertices - vertices.mean(axis=0)
    if len(vertices) < 3:
        return np.zeros((len(vertices), 2))
    _, _, axes = np.linalg.svd(centred, full_matrices=False)
    uv = centred @ axes[:2].T
    uv -= uv.min(axis=0)
    extent = float(uv.max()) if uv.size else 0.0
    return uv / extent if extent > 0 else uv


def _add_part_texture(spec: Any, mujoco: Any, mesh: Any, vertices: np.ndarray, index: int) -> str:
    """Give a part's visual mesh texture coordinates and a white texture (the part colour
    times one) that :meth:`MujocoPandaBackend.set_part_textures` overwrites; returns the
    material's name. Only with ``part_textures``: MuJoCo shades a mesh with texture
    coordinates slightly differently at sharp edges, and trials keep the plain look."""
    mesh.usertexcoord = part_texcoords(vertices).reshape(-1).tolist()
    tex = spec.add_texture(
        name=part_texture_name(index),
        type=mujoco.mjtTexture.mjTEXTURE_2D,
        width=PART_TEXTURE_PX,
        height=PART_TEXTURE_PX,
        nchannel=3,
    )
    tex.data = bytes([255]) * (PART_TEXTURE_PX * PART_TEXTURE_PX * 3)
    material = spec.add_material(name=f"object_part_{index}")
    textures = list(material.textures)
    textures[int(mujoco.mjtTextureRole.mjTEXROLE_RGB)] = tex.name
    material.textures = textures
    return str(material.name)


def _add_object(
    spec: Any,
    mujoco: Any,
    obj: ObjectModel,
    T_world_obj: np.ndarray,
    settings: PhysicsSettings,
    fingers: tuple[str, ...],
) -> None:
    """Free body with the model's mass properties, convex hulls and part-coloured visuals;
    contact pairs between its hulls and the ``fingers`` bodies' geoms."""
    body = spec.worldbody.add_body(name=OBJECT_BODY)
    body.pos = list(T_world_obj[:3, 3])
    body.quat = list(quat_wxyz_from_matrix(T_world_obj[:3, :3]))
    body.add_freejoint(name="object_free")
    body.explicitinertial = True
    body.mass = float(obj.mass_kg)
    body.ipos = list(obj.com_obj)
    inertia = obj.inertia_obj
    body.fullinertia = [
        inertia[0, 0],
        inertia[1, 1],
        inertia[2, 2],
        inertia[0, 1],
        inertia[0, 2],
        inertia[1, 2],
    ]

    for i, hull in enumerate(obj.collision_hulls):
        mesh = spec.add_mesh(name=f"object_hull_{i}")
        mesh.uservert = np.asarray(hull, dtype=np.float64).reshape(-1).tolist()
        mesh.inertia = mujoco.mjtMeshInertia.mjMESH_INERTIA_CONVEX
        geom = body.add_geom(name=f"object_hull_{i}")
        geom.type = mujoco.mjtGeom.mjGEOM_MESH
        geom.meshname = mesh.name
        geom.friction = [
            float(obj.hull_friction[i]),
            settings.torsional_friction_m,
            settings.rolling_friction_m,
        ]
        geom.condim = settings.object_condim
        geom.contype = ENV_BIT
        geom.conaffinity = ENV_BIT | ARM_BIT
        geom.group = GROUP_COLLISION
        geom.rgba = [0.0, 0.0, 0.0, 0.0]

    for p, part in enumerate(obj.part_names):
        faces = obj.faces[obj.face_parts == p]
        if len(faces) == 0:
            continue
        used, inverse = np.unique(faces.reshape(-1), return_inverse=True)
        mesh = spec.add_mesh(name=f"object_visual_{p}")
        mesh.uservert = obj.vertices_obj[used].reshape(-1).tolist()
        mesh.userface = inverse.astype(np.int64).reshape(-1).tolist()
        # A part is an open surface; shell inertia is defined for it (it is not used: the
        # body's inertia is explicit).
        mesh.inertia = mujoco.mjtMeshInertia.mjMESH_INERTIA_SHELL
        material = None
        if settings.part_textures:
            material = _add_part_texture(spec, mujoco, mesh, obj.vertices_obj[used], p)
        geom = body.add_geom(name=part_geom_name(part))
        geom.type = mujoco.mjtGeom.mjGEOM_MESH
        geom.meshname = mesh.name
        if material is not None:
            geom.material = material
        geom.contype = geom.conaffinity = 0
        geom.group = GROUP_OBJECT_VISUAL
        geom.rgba = [float(c) for c in obj.part_rgba[p]]

    for finger in fingers:
        for fg in spec.body(finger).geoms:
            if fg.group != GROUP_COLLISION:
                continue
            for i, hull_friction in enumerate(obj.hull_friction):
                mu = settings.finger_friction * float(hull_friction)
                pair = spec.add_pair(name=f"pair_{fg.name}_{i}")
                pair.geomname1 = fg.name
                pair.geomname2 = f"object_hull_{i}"
                pair.condim = settings.finger_condim
                # Stiff pad contact: with MuJoCo's default 20 ms time constant a 70 N grip
                # sinks the pads ~5 mm into the object and squeezes it out of the grasp.
                # The time constant is at least 2 dt (the stability floor MuJoCo's refsafe
                # would clamp to anyway), so a coarse timestep cannot make the pads explode.
                tc = max(settings.pad_timeconst_s, 2.0 * settings.timestep_s)
                pair.solref = [tc, 1.0]
                pair.solimp = [*settings.pad_solimp, 0.5, 2.0]
                pair.friction = [
                    mu,
                    mu,
                    settings.torsional_friction_m,
                    settings.rolling_friction_m,
                    settings.rolling_friction_m,
                ]


def _apply_options(spec: Any, mujoco: Any, settings: PhysicsSettings) -> None:
    opt = spec.option
    opt.timestep = settings.timestep_s
    # Position actuators' kv is a velocity-dependent force; Euler integrates it explicitly,
    # which oscillates for the light fingers at 2 ms (kv dt / m > 2). implicitfast does not.
    opt.integrator = INTEGRATORS[settings.integrator](mujoco)
    opt.iterations = settings.solver_iterations
    opt.ls_iterations = settings.ls_iterations
    opt.cone = (
        mujoco.mjtCone.mjCONE_ELLIPTIC
        if settings.cone == "elliptic"
        else mujoco.mjtCone.mjCONE_PYRAMIDAL
    )
    opt.impratio = settings.impratio
    opt.noslip_iterations = settings.noslip_iterations
    vis = spec.visual
    vis.global_.offwidth = settings.render_max_width_px
    vis.global_.offheight = settings.render_max_height_px
    vis.quality.shadowsize = 0
    vis.headlight.ambient = [0.35, 0.35, 0.35]
    vis.headlight.diffuse = [0.3, 0.3, 0.3]
    vis.headlight.specular = [0.0, 0.0, 0.0]
    # znear/zfar are fractions of the model extent; pin the extent so they are metres.
    spec.stat.extent = 1.0
    vis.map.znear = settings.znear_m
    vis.map.zfar = settings.zfar_m


def build_spec(
    mujoco: Any,
    settings: PhysicsSettings,
    layout: SceneLayout,
    obj: ObjectModel | None,
    T_world_obj: np.ndarray | None,
    hand: GripperSpec | None = None,
) -> Any:
    """The full MjSpec of a trial (robot only when ``obj`` is None, for kinematics), with
    ``hand`` mounted on the flange (None: panda.urdf's own Franka Hand)."""
    with warnings.catch_warnings():
        # The visual OBJ files lack some texture coordinates; MuJoCo drops them and warns.
        warnings.simplefilter("ignore", UserWarning)
        spec = mujoco.MjSpec.from_string(_robot_urdf_xml(hand))
    spec.modelname = "taskgrasp_panda"
    # A light gradient sky, so dark robot parts stand out in pictures; depth and masks ignore it.
    spec.add_texture(
        name="sky",
        type=mujoco.mjtTexture.mjTEXTURE_SKYBOX,
        builtin=mujoco.mjtBuiltin.mjBUILTIN_GRADIENT,
        rgb1=[0.92, 0.93, 0.96],
        rgb2=[0.62, 0.67, 0.76],
        width=64,
        height=64,
    )
    _apply_options(spec, mujoco, settings)
    _add_robot(spec, mujoco, settings, layout.table_top_z_m, hand)
    _add_environment(spec, mujoco, layout, settings.table_friction)
    if obj is not None and T_world_obj is not None:
        _add_object(spec, mujoco, obj, T_world_obj, settings, finger_bodies(hand))
    return spec


def compile_spec(spec: Any) -> Any:
    """Compile, turning MuJoCo's compile errors into :class:`SimulationError`."""
    with warnings.catch_warnings():
        warnings.simplefilter("ignore", UserWarning)
        try:
            return spec.compile()
        except ValueError as err:
            raise SimulationError(f"MuJoCo could not compile the scene: {err}") from err
