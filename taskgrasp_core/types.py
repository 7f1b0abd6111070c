"""Typed payloads that cross hook boundaries.

Every payload is a frozen dataclass. Arrays are documented with shape, dtype, unit and frame,
and are validated in ``__post_init__`` (a wrong shape raises :class:`InputError` naming the
field and what arrived). Arrays are converted to float64 where the docs say float64, so no
silent float32 arithmetic happens downstream.

Frames: ``world`` is the simulator world (z up, table top at ``SceneLayout.table_top_z_m``);
``obj`` is an object's own mesh frame; ``cam`` is an OpenCV camera; ``gripper`` is the tool
centre point (TCP) frame of a gripper (see :class:`GripperSpec`).
"""

from __future__ import annotations

import math
from collections.abc import Mapping, Sequence
from dataclasses import dataclass, field
from typing import Annotated, Any

import numpy as np
from numpy.typing import NDArray

from taskgrasp_core.errors import InputError
from taskgrasp_core.geometry import as_pose
from taskgrasp_core.validation import Range, check_fields, check_order

Float = NDArray[np.float64]
Int = NDArray[np.int64]
Bool = NDArray[np.bool_]


def _array(
    owner: object, name: str, dtype: Any, shape: tuple[int | None, ...], value: Any
) -> np.ndarray:
    """Convert ``value`` to ``dtype`` and check it against ``shape`` (None = any length)."""
    arr = np.asarray(value, dtype=dtype)
    ok = arr.ndim == len(shape)
    if ok:
        for s, a in zip(shape, arr.shape, strict=False):
            if s is not None and s != a:
                ok = False
    if not ok:
        want = "(" + ", ".join("N" if s is None else str(s) for s in shape) + ")"
        raise InputError(
            f"{type(owner).__name__}.{name}: expected shape {want}, got {tuple(arr.shape)}"
        )
    if arr.dtype.kind == "f" and not np.isfinite(arr).all():
        raise InputError(f"{type(owner).__name__}.{name}: contains non-finite values")
    arr.setflags(write=False)
    object.__setattr__(owner, name, arr)
    return arr


def _pose(owner: object, name: str, value: Any) -> None:
    T = as_pose(value, f"{type(owner).__name__}.{name}").copy()
    T.setflags(write=False)
    object.__setattr__(owner, name, T)


# --------------------------------------------------------------------------------------------
# Cameras and images
# --------------------------------------------------------------------------------------------


@dataclass(frozen=True)
class CameraIntrinsics:
    """Pinhole intrinsics of an undistorted image, in pixels."""

    width_px: int
    height_px: int
    fx_px: float
    fy_px: float
    cx_px: float
    cy_px: float

    def __post_init__(self) -> None:
        if self.width_px <= 0 or self.height_px <= 0:
            raise InputError(
                f"CameraIntrinsics: image size must be positive, got "
                f"{self.width_px}x{self.height_px}"
            )
        if self.fx_px <= 0 or self.fy_px <= 0:
            raise InputError(
                f"CameraIntrinsics: focal lengths must be positive, got {self.fx_px}, {self.fy_px}"
            )

    @classmethod
    def from_hfov(cls, width_px: int, height_px: int, hfov_rad: float) -> CameraIntrinsics:
        """Square pixels, principal point at the image centre, focal length of eq. 8.

        ``f = 0.5 * X_res / tan(HFOV / 2)`` (eq. 8).
        """
        f = 0.5 * width_px / math.tan(hfov_rad / 2.0)  # eq. 8
        return cls(width_px, height_px, f, f, (width_px - 1) / 2.0, (height_px - 1) / 2.0)

    @property
    def K(self) -> Float:
        """3x3 camera matrix."""
        return np.array(
            [[self.fx_px, 0.0, self.cx_px], [0.0, self.fy_px, self.cy_px], [0.0, 0.0, 1.0]]
        )

    @property
    def vfov_rad(self) -> float:
        """Vertical field of view."""
        return 2.0 * math.atan(0.5 * self.height_px / self.fy_px)


@dataclass(frozen=True)
class CameraSpec:
    """A named camera: intrinsics and pose ``T_world_cam`` (OpenCV axes, 4x4 float64)."""

    name: str
    intrinsics: CameraIntrinsics
    T_world_cam: Float

    def __post_init__(self) -> None:
        _pose(self, "T_world_cam", self.T_world_cam)


@dataclass(frozen=True)
class RGBDView:
    """One rendered (or recorded) RGB-D view of the scene.

    Attributes:
        camera: the camera that took the view.
        rgb: (H, W, 3) uint8 colour image.
        depth_m: (H, W) float64 depth along the optical axis, metres; 0 where there is no
            return (background beyond the far plane, or a pixel the noise model dropped).
        mask: (H, W) bool, True on pixels of the target object.
        depth_var_m2: (H, W) float64 per-pixel depth variance, m^2, from the sensor model
            (:mod:`taskgrasp_core.sensor`); 0 where ``depth_m`` is 0.
    """

    camera: CameraSpec
    rgb: NDArray[np.uint8]
    depth_m: Float
    mask: Bool
    depth_var_m2: Float

    def __post_init__(self) -> None:
        h, w = self.camera.intrinsics.height_px, self.camera.intrinsics.width_px
        _array(self, "rgb", np.uint8, (h, w, 3), self.rgb)
        _array(self, "depth_m", np.float64, (h, w), self.depth_m)
        _array(self, "mask", np.bool_, (h, w), self.mask)
        _array(self, "depth_var_m2", np.float64, (h, w), self.depth_var_m2)


# --------------------------------------------------------------------------------------------
# Perception results
# --------------------------------------------------------------------------------------------


@dataclass(frozen=True)
class SurfaceCloud:
    """The object's fused surface as a point cloud, in the world frame.

    Attributes:
        points_world: (N, 3) float64, metres.
        normals_world: (N, 3) float64 unit normals pointing out of the object.
        uncertainty: (N,) float64 ``c`` of eq. 4: the fused depth variance at the point, m^2;
            0 when the fusion method models no uncertainty.
        surface_variation: (N,) float64 ``u`` of eq. 4 (Pauly 2002): lambda_min / sum(lambda)
            of the local covariance, in [0, 1/3].
    """

    points_world: Float
    normals_world: Float
    uncertainty: Float
    surface_variation: Float

    def __post_init__(self) -> None:
        p = _array(self, "points_world", np.float64, (None, 3), self.points_world)
        n = len(p)
        _array(self, "normals_world", np.float64, (n, 3), self.normals_world)
        _array(self, "uncertainty", np.float64, (n,), self.uncertainty)
        _array(self, "surface_variation", np.float64, (n,), self.surface_variation)

    def __len__(self) -> int:
        return len(self.points_world)


@dataclass(frozen=True)
class KeypointSchema:
    """The keypoint skeleton an object class defines: what a detector has to find.

    This is all a keypoint detector learns about the object besides the views (never its mesh
    or the ground truth).

    Attributes:
        class_name: object class, e.g. ``"screwdriver"``.
        names: keypoint names in the class's fixed order.
        links: skeleton links as index pairs into ``names``.
    """

    class_name: str
    names: tuple[str, ...]
    links: tuple[tuple[int, int], ...]

    def __post_init__(self) -> None:
        object.__setattr__(self, "names", tuple(str(n) for n in self.names))
        object.__setattr__(self, "links", tuple((int(a), int(b)) for a, b in self.links))
        if len(set(self.names)) != len(self.names):
            raise InputError(f"KeypointSchema {self.class_name}: repeated names {self.names}")
        k = len(self.names)
        for a, b in self.links:
            if not (0 <= a < k and 0 <= b < k) or a == b:
                raise InputError(
                    f"KeypointSchema {self.class_name}: bad link ({a}, {b}) for {k} keypoints"
                )

    @property
    def link_names(self) -> tuple[tuple[str, str], ...]:
        """The links as pairs of keypoint names."""
        return tuple((self.names[a], self.names[b]) for a, b in self.links)


@dataclass(frozen=True)
class Keypoints3D:
    """A semantic keypoint skeleton in the world frame.

    A detector reports only the keypoints it found; each keypoint of the class schema that it
    could not find is listed in ``missing`` with the reason (e.g. seen in fewer than two views).

    Attributes:
        names: keypoint names, in the order of the rows of ``positions_world``.
        positions_world: (K, 3) float64, metres.
        links: pairs of indices into ``names`` joined by a skeleton link.
        confidence: (K,) float64 in [0, 1]; 1 for ground truth.
        missing: keypoint name -> why it was not found (empty when all were).
    """

    names: tuple[str, ...]
    positions_world: Float
    links: tuple[tuple[int, int], ...]
    confidence: Float
    missing: Mapping[str, str] = field(default_factory=dict)

    def __post_init__(self) -> None:
        k = len(self.names)
        _array(self, "positions_world", np.float64, (k, 3), self.positions_world)
        _array(self, "confidence", np.float64, (k,), self.confidence)
        for a, b in self.links:
            if not (0 <= a < k and 0 <= b < k) or a == b:
                raise InputError(f"Keypoints3D.links: bad link ({a}, {b}) for {k} keypoints")
        clash = set(self.missing) & set(self.names)
        if clash:
            raise InputError(f"Keypoints3D.missing: {sorted(clash)} are also present")

    @classmethod
    def from_schema(
        cls,
        schema: KeypointSchema,
        positions_world: Mapping[str, Any],
        confidence: Mapping[str, float] | None = None,
        missing: Mapping[str, str] | None = None,
    ) -> Keypoints3D:
        """A skeleton of the keypoints of ``schema`` found in ``positions_world`` (name ->
        (3,) position), in schema order, with the schema links between found keypoints; every
        schema keypoint not found is listed in ``missing`` (with the reason given there, or
        "not detected")."""
        names = tuple(n for n in schema.names if n in positions_world)
        idx = {n: i for i, n in enumerate(names)}
        links = tuple((idx[a], idx[b]) for a, b in schema.link_names if a in idx and b in idx)
        conf = confidence or {}
        why = dict(missing or {})
        gone = {n: why.get(n, "not detected") for n in schema.names if n not in idx}
        pos = np.array([positions_world[n] for n in names], dtype=np.float64).reshape(-1, 3)
        return cls(names, pos, links, np.array([conf.get(n, 1.0) for n in names]), gone)

    def position(self, name: str) -> Float:
        """Position of the keypoint called ``name``."""
        try:
            return np.asarray(self.positions_world[self.names.index(name)])
        except ValueError:
            raise InputError(f"no keypoint {name!r}; have {list(self.names)}") from None


# --------------------------------------------------------------------------------------------
# Objects and scenes
# --------------------------------------------------------------------------------------------


@dataclass(frozen=True)
class ObjectModel:
    """A graspable object: render mesh with part labels, keypoints, collision and mass model.

    Everything is in the object's own frame ``obj`` (metres), whose origin and axes are the
    generator's choice; simulators place it with ``T_world_obj``.

    Attributes:
        class_name: object class, e.g. ``"screwdriver"``.
        instance: instance name, e.g. ``"canonical_0"`` or ``"random_7"``.
        vertices_obj: (V, 3) float64 vertices of the watertight render/perception mesh.
        faces: (F, 3) int64 triangle vertex indices, counter-clockwise seen from outside.
        part_names: names of the labelled parts, e.g. ``("handle", "shaft", "tip")``.
        face_parts: (F,) int64 index into ``part_names`` for every triangle.
        keypoint_names: semantic keypoint names of the class, in a fixed class order.
        keypoints_obj: (K, 3) float64 keypoint positions.
        keypoint_links: skeleton links as index pairs into ``keypoint_names``.
        collision_hulls: convex pieces (each (n_i, 3) float64 vertices) whose union is the
            collision model; concavities that matter (a cup's cavity, a handle loop) are kept
            by using several pieces.
        hull_friction: (H,) float64 sliding friction coefficient per collision hull.
        mass_kg: total mass.
        com_obj: (3,) float64 centre of mass.
        inertia_obj: (3, 3) float64 inertia tensor about the centre of mass, axes of ``obj``,
            kg m^2.
        part_rgba: (P, 4) float64 display colour per part, in [0, 1].
    """

    class_name: str
    instance: str
    vertices_obj: Float
    faces: Int
    part_names: tuple[str, ...]
    face_parts: Int
    keypoint_names: tuple[str, ...]
    keypoints_obj: Float
    keypoint_links: tuple[tuple[int, int], ...]
    collision_hulls: tuple[Float, ...]
    hull_friction: Float
    mass_kg: float
    com_obj: Float
    inertia_obj: Float
    part_rgba: Float

    def __post_init__(self) -> None:
        v = _array(self, "vertices_obj", np.float64, (None, 3), self.vertices_obj)
        f = _array(self, "faces", np.int64, (None, 3), self.faces)
        if len(f) and (f.min() < 0 or f.max() >= len(v)):
            raise InputError("ObjectModel.faces: index out of range of vertices_obj")
        fp = _array(self, "face_parts", np.int64, (len(f),), self.face_parts)
        if len(fp) and (fp.min() < 0 or fp.max() >= len(self.part_names)):
            raise InputError("ObjectModel.face_parts: index out of range of part_names")
        k = len(self.keypoint_names)
        _array(self, "keypoints_obj", np.float64, (k, 3), self.keypoints_obj)
        hulls = tuple(np.asarray(h, dtype=np.float64) for h in self.collision_hulls)
        for i, h in enumerate(hulls):
            if h.ndim != 2 or h.shape[1] != 3 or len(h) < 4:
                raise InputError(
                    f"ObjectModel.collision_hulls[{i}]: expected (n>=4, 3), got {h.shape}"
                )
            h.setflags(write=False)
        object.__setattr__(self, "collision_hulls", hulls)
        _array(self, "hull_friction", np.float64, (len(hulls),), self.hull_friction)
        if not self.mass_kg > 0:
            raise InputError(f"ObjectModel.mass_kg: must be positive, got {self.mass_kg}")
        _array(self, "com_obj", np.float64, (3,), self.com_obj)
        _array(self, "inertia_obj", np.float64, (3, 3), self.inertia_obj)
        _array(self, "part_rgba", np.float64, (len(self.part_names), 4), self.part_rgba)

    @property
    def keypoint_schema(self) -> KeypointSchema:
        """The class's keypoint names and links (what a detector is told)."""
        return KeypointSchema(self.class_name, self.keypoint_names, self.keypoint_links)

    def keypoint(self, name: str) -> Float:
        """Keypoint ``name`` in the object frame."""
        try:
            return np.asarray(self.keypoints_obj[self.keypoint_names.index(name)])
        except ValueError:
            raise InputError(
                f"{self.class_name} has no keypoint {name!r}; have {list(self.keypoint_names)}"
            ) from None


@dataclass(frozen=True)
class SceneLayout:
    """Where the robot, table and tray stand (world frame, metres).

    The Panda's base (``panda_link0``) is at the world origin on the table top. The tray is a
    shallow grey box centred at ``tray_center_xy_m`` whose floor top lies at
    ``table_top_z_m + tray_floor_height_m``.
    """

    # Ranges: within the Panda's reach (0.85 m) and a few metres of the base; checked by
    # __post_init__ and by the config (layout.*).
    table_top_z_m: Annotated[float, Range(-1.0, 1.0)] = 0.0
    table_size_m: Annotated[tuple[float, float], Range(0.1, 5.0)] = (1.6, 1.2)
    table_center_xy_m: Annotated[tuple[float, float], Range(-3.0, 3.0)] = (0.45, 0.0)
    tray_center_xy_m: Annotated[tuple[float, float], Range(-3.0, 3.0)] = (0.5, 0.0)
    tray_size_m: Annotated[tuple[float, float], Range(0.05, 2.0)] = (0.50, 0.40)
    tray_floor_height_m: Annotated[float, Range(0.0, 0.2)] = 0.01
    tray_wall_height_m: Annotated[float, Range(0.0, 0.3)] = 0.03
    tray_wall_thickness_m: Annotated[float, Range(0.0, 0.1, low_open=True)] = 0.01

    def __post_init__(self) -> None:
        check_fields(self, "layout")

    @property
    def support_z_m(self) -> float:
        """Height of the surface objects rest on (the tray floor's top)."""
        return self.table_top_z_m + self.tray_floor_height_m


@dataclass(frozen=True)
class SceneSpec:
    """What a simulator builds for one trial: the layout, one object at an initial pose, and
    the hand mounted on the arm (None: the backend's own Franka Hand)."""

    layout: SceneLayout
    object: ObjectModel
    T_world_obj: Float
    hand: GripperSpec | None = None

    def __post_init__(self) -> None:
        _pose(self, "T_world_obj", self.T_world_obj)


@dataclass(frozen=True)
class SceneState:
    """The scene after it settled: the object's resting pose and the support plane height."""

    T_world_obj: Float
    support_z_m: float

    def __post_init__(self) -> None:
        _pose(self, "T_world_obj", self.T_world_obj)


@dataclass(frozen=True)
class Observation:
    """What the planner sees of one scene; everything it plans from.

    A simulator or a recorded capture is the source. Ground truth is set only where the source
    has one (a simulator) and is read only by explicitly named consumers (the oracle keypoint
    source, the judge, result.json's ``keypoints_truth``); detectors and task models never get it.

    Attributes:
        views: the masked RGB-D views.
        schema: the object's class and its keypoint skeleton.
        support_z_m: height of the plane the object rests on (world z, metres).
        keypoints_truth: ground-truth skeleton, or None when the source has none.
        T_world_base: 4x4 pose of the robot base, when the source knows it.
        source: name of the observation source (``"sim:mujoco"``, ``"capture:<folder>"``).
        masks_from: where the masks came from: ``"simulator"``, ``"capture"`` or
            ``"segmentation"`` (taskgrasp_core.segmentation).
        depth_faults: frame name -> count of raw depth values that were NaN, inf, negative or
            zero (no return), all ignored by fusion (empty when the source reports none).
        mask_iou: frame name -> intersection over union of the segmented mask with the
            simulator's (ground truth, for result.json only); empty unless a simulated scene
            was segmented.
    """

    views: tuple[RGBDView, ...]
    schema: KeypointSchema
    support_z_m: float
    keypoints_truth: Keypoints3D | None = None
    T_world_base: Float | None = None
    source: str = ""
    masks_from: str = ""
    depth_faults: Mapping[str, Mapping[str, int]] = field(default_factory=dict)
    mask_iou: Mapping[str, float] = field(default_factory=dict)

    def __post_init__(self) -> None:
        object.__setattr__(self, "views", tuple(self.views))
        if not math.isfinite(self.support_z_m):
            raise InputError(f"Observation.support_z_m: must be finite, got {self.support_z_m}")
        if self.T_world_base is not None:
            _pose(self, "T_world_base", self.T_world_base)


@dataclass(frozen=True)
class Suitability:
    """A judge's verdict on one executed grasp for one task (``taskgrasp_judge_suitability``).

    Attributes:
        suitable: the grasp suits the task.
        reason: why, in words.
        contact_parts: the part under each finger contact, in the contacts' order.
    """

    suitable: bool
    reason: str
    contact_parts: tuple[str, ...]


NO_CONTACT_AT_THE_END = (
    "no contact at the end: the engine reported no finger touching the object once closed"
)


@dataclass(frozen=True)
class TaskScores:
    """Per-point task scores T_i of a task model (Section III-C) and how they were obtained.

    Attributes:
        values: (N,) float64 in [0, 1], one per cloud point: the likelihood that the point is a
            fingertip location of a grasp fit for the task (the seed weights, and P3's input).
        model: the model that scored, e.g. ``"screwdriver/tool_use"``.
        frames: how each keypoint frame was built, ``"<link>:<keypoint>" -> "keypoints"`` (from
            a third keypoint) or ``"cloud_eigenvectors"`` (the paper's fallback).
        notes: fallbacks and skipped links, in words (recorded in result.json).
        exemplar: where the model's exemplar came from (``object``, ``instance``, ``seed``
            of a simulated exemplar; empty when unknown), so a report can tell the trials on
            the exemplar's own object from those on objects the model never saw.
    """

    values: Float
    model: str
    frames: Mapping[str, str] = field(default_factory=dict)
    notes: tuple[str, ...] = ()
    exemplar: Mapping[str, Any] = field(default_factory=dict)

    def __post_init__(self) -> None:
        v = _array(self, "values", np.float64, (None,), self.values)
        if len(v) and (v.min() < 0.0 or v.max() > 1.0):
            raise InputError(
                f"TaskScores.values: must lie in [0, 1], got [{v.min():.3g}, {v.max():.3g}]"
            )
        object.__setattr__(self, "notes", tuple(self.notes))


# --------------------------------------------------------------------------------------------
# Grippers and grasps
# --------------------------------------------------------------------------------------------


@dataclass(frozen=True)
class Box:
    """An axis-aligned box in some frame: centre (3,) and half extents (3,), metres."""

    center: tuple[float, float, float]
    half_extents: tuple[float, float, float]


@dataclass(frozen=True)
class HandJoint:
    """One degree of freedom of a hand, in the order of the hand's joint vector ``q``.

    Attributes:
        name: the URDF joint's name.
        lower, upper: joint limits (rad for revolute, m for prismatic).
        actuated: True if a position actuator drives it; False if it follows ``mimic``.
        mimic: name of the joint it follows (``q = multiplier * q_mimic + offset``), or None.
        multiplier, offset: the mimic coupling.
        kp: position gain of its actuator (N/m or N m/rad), 0 for a follower.
        kv: velocity gain of its actuator (N s/m or N m s/rad).
        force_limit: the most force (N) or torque (N m) its actuator applies.
    """

    name: str
    lower: float
    upper: float
    actuated: bool = True
    mimic: str | None = None
    multiplier: float = 1.0
    offset: float = 0.0
    kp: float = 0.0
    kv: float = 0.0
    force_limit: float = 0.0

    def __post_init__(self) -> None:
        if not (math.isfinite(self.lower) and math.isfinite(self.upper)) or self.lower > self.upper:
            raise InputError(
                f"HandJoint {self.name}: need finite lower <= upper, got {self.lower}, {self.upper}"
            )


@dataclass(frozen=True)
class Finger:
    """A finger: the joints that move it, its links from base to tip, and the links that may
    touch the object (a contact on any other link of the finger is not a grasp contact)."""

    name: str
    joints: tuple[str, ...]
    links: tuple[str, ...]
    contact_links: tuple[str, ...]


@dataclass(frozen=True)
class KinematicJoint:
    """A joint of the hand's kinematic tree (from its URDF).

    Attributes:
        name, parent, child: URDF joint and its parent and child links.
        kind: ``revolute``, ``continuous``, ``prismatic`` or ``fixed``.
        T_parent_joint: 4x4 pose of the joint frame in the parent link frame (URDF origin).
        axis: (3,) unit axis in the joint frame.
    """

    name: str
    parent: str
    child: str
    kind: str
    T_parent_joint: Float
    axis: Float

    def __post_init__(self) -> None:
        _pose(self, "T_parent_joint", self.T_parent_joint)
        _array(self, "axis", np.float64, (3,), self.axis)
        if self.kind not in ("revolute", "continuous", "prismatic", "fixed"):
            raise InputError(
                f"KinematicJoint {self.name}: type {self.kind!r} is not one of revolute, "
                "continuous, prismatic, fixed"
            )


@dataclass(frozen=True)
class LinkCollision:
    """One collision shape of a link: a mesh file (any format trimesh reads) scaled and placed
    in the link frame, or a box (``half_extents``) when ``mesh`` is empty."""

    link: str
    T_link_shape: Float
    mesh: str = ""
    scale: tuple[float, float, float] = (1.0, 1.0, 1.0)
    half_extents: tuple[float, float, float] | None = None

    def __post_init__(self) -> None:
        _pose(self, "T_link_shape", self.T_link_shape)
        if not self.mesh and self.half_extents is None:
            raise InputError(f"LinkCollision of {self.link}: needs a mesh or half_extents")


@dataclass(frozen=True)
class GripperSpec:
    """A hand as planners, filters and robot backends all see it: its kinematic tree,
    eigengrasps (Ciocarlie 2007), TCP and mount, read from a description file
    (``plugins/grippers/hands/<name>/hand.yaml``; see docs/hands.md).

    Frames: ``hand`` is the root link (bolted to the arm's flange at ``T_flange_hand``); the
    ``gripper`` (TCP) frame lies ``T_hand_tcp`` in it with z along the approach (palm toward
    the fingertips) and y along the closing motion of the first finger, x = y cross z.

    Postures: the joint vector ``q`` (D,) follows ``joints``. Eigengrasp amplitudes ``a`` (E,)
    give ``q = eigengrasp_origin + eigengrasps.T @ a``, then every follower joint is set from
    its ``mimic`` and all are clipped to their limits (:meth:`posture`). A parallel jaw has one
    eigengrasp (close); the BarrettHand two (spread, close).

    Attributes:
        name: registered hand name (``"panda"``, ``"barrett"``).
        T_hand_tcp: 4x4 TCP pose in the root link frame.
        T_flange_hand: 4x4 root link pose in the arm's flange frame.
        joints: the D joints of ``q``.
        fingers: the k fingers.
        eigengrasp_names: E names; ``close_eigengrasp`` indexes the closing one.
        eigengrasp_origin: (D,) the posture at zero amplitude.
        eigengrasps: (E, D) float64 basis.
        amplitude_range: (E, 2) [lo, hi] amplitude limits; the closing eigengrasp opens at lo
            and closes toward hi.
        close_eigengrasp: index of the closing eigengrasp.
        max_force_n: the force each finger presses with when closed (backends apply it).
        root_link: the URDF link the hand is mounted by.
        palm_links: links that are not part of any finger.
        kinematic_joints: the URDF joints of the hand's tree, parents before children.
        link_collisions: the collision shapes of every link.
        urdf_path: the URDF the engines load ("" for a hand built in code).
    """

    name: str
    T_hand_tcp: Float
    T_flange_hand: Float
    joints: tuple[HandJoint, ...]
    fingers: tuple[Finger, ...]
    eigengrasp_names: tuple[str, ...]
    eigengrasp_origin: Float
    eigengrasps: Float
    amplitude_range: Float
    close_eigengrasp: int
    max_force_n: float
    root_link: str
    palm_links: tuple[str, ...] = ()
    kinematic_joints: tuple[KinematicJoint, ...] = ()
    link_collisions: tuple[LinkCollision, ...] = ()
    urdf_path: str = ""

    def __post_init__(self) -> None:
        _pose(self, "T_hand_tcp", self.T_hand_tcp)
        _pose(self, "T_flange_hand", self.T_flange_hand)
        d = len(self.joints)
        e = len(self.eigengrasp_names)
        if d == 0 or e == 0:
            raise InputError(f"GripperSpec {self.name}: needs joints and eigengrasps")
        _array(self, "eigengrasp_origin", np.float64, (d,), self.eigengrasp_origin)
        _array(self, "eigengrasps", np.float64, (e, d), self.eigengrasps)
        rng = _array(self, "amplitude_range", np.float64, (e, 2), self.amplitude_range)
        if np.any(rng[:, 0] > rng[:, 1]):
            raise InputError(f"GripperSpec {self.name}: amplitude_range needs lo <= hi")
        if not 0 <= self.close_eigengrasp < e:
            raise InputError(
                f"GripperSpec {self.name}: close_eigengrasp {self.close_eigengrasp} not in [0, {e})"
            )
        names = [j.name for j in self.joints]
        for j in self.joints:
            if j.mimic is not None and j.mimic not in names:
                raise InputError(
                    f"GripperSpec {self.name}: joint {j.name} mimics {j.mimic!r}, which is not "
                    f"one of the hand's joints {names}"
                )
        for f in self.fingers:
            unknown = [n for n in f.joints if n not in names]
            if unknown:
                raise InputError(
                    f"GripperSpec {self.name}: finger {f.name} names unknown joints {unknown}"
                )
        if not self.max_force_n > 0:
            raise InputError(f"GripperSpec {self.name}: max_force_n must be > 0")

    @property
    def joint_names(self) -> tuple[str, ...]:
        """Names of the joints of ``q``, in order."""
        return tuple(j.name for j in self.joints)

    @property
    def limits(self) -> Float:
        """(D, 2) joint limits."""
        return np.array([[j.lower, j.upper] for j in self.joints], dtype=np.float64)

    def posture(self, amplitudes: Any) -> Float:
        """Joint vector(s) of eigengrasp amplitudes: (E,) -> (D,), or (B, E) -> (B, D)."""
        a = np.asarray(amplitudes, dtype=np.float64)
        if a.shape[-1:] != (len(self.eigengrasp_names),):
            raise InputError(
                f"GripperSpec {self.name}: amplitudes need a last axis of "
                f"{len(self.eigengrasp_names)}, got shape {a.shape}"
            )
        q = self.eigengrasp_origin + a @ self.eigengrasps
        return self.follow_mimics(q)

    def follow_mimics(self, q: Any) -> Float:
        """``q`` with every follower joint set from its leader, clipped to the limits."""
        q = np.array(q, dtype=np.float64)
        index = {n: i for i, n in enumerate(self.joint_names)}
        for i, j in enumerate(self.joints):
            if j.mimic is not None:
                q[..., i] = j.multiplier * q[..., index[j.mimic]] + j.offset
        lim = self.limits
        return np.clip(q, lim[:, 0], lim[:, 1])

    def open_amplitudes(self) -> Float:
        """The pre-shape: every eigengrasp at zero, the closing one at its open end."""
        a = np.zeros(len(self.eigengrasp_names))
        a[self.close_eigengrasp] = self.amplitude_range[self.close_eigengrasp, 0]
        return np.clip(a, self.amplitude_range[:, 0], self.amplitude_range[:, 1])


@dataclass(frozen=True)
class Grasp:
    """A closed grasp in the world frame: the hand's pose and posture, one contact per
    touching finger.

    Attributes:
        T_world_gripper: 4x4 TCP pose (see :class:`GripperSpec` for the axes).
        amplitudes: (E,) eigengrasp amplitudes at which the hand closed.
        joint_positions: (D,) the joint vector at the contacts (fingers that stop early keep
            the posture where they touched, so this need not equal ``posture(amplitudes)``).
        contacts_world: (k, 3) float64 finger contact points on the object surface.
        contact_normals_world: (k, 3) float64 outward surface normals at the contacts.
        finger_directions_world: (k, 3) float64 unit direction in which each finger presses.
        contact_links: k names of the links that touch.
        contact_fingers: k names of the fingers that touch.
        seed_index: index of the seed point in the cloud, -1 if not from a seed.
        pregrasp_amplitudes: (E,) the pre-shape the hand approaches in; None is
            :meth:`GripperSpec.open_amplitudes`.
        pregrasp_joint_positions: (D,) the joint vector of the pre-shape; None is the fully
            open hand. Backends open to this before the approach.
    """

    T_world_gripper: Float
    amplitudes: Float
    joint_positions: Float
    contacts_world: Float
    contact_normals_world: Float
    finger_directions_world: Float
    contact_links: tuple[str, ...] = ()
    contact_fingers: tuple[str, ...] = ()
    seed_index: int = -1
    pregrasp_amplitudes: Float | None = None
    pregrasp_joint_positions: Float | None = None

    def __post_init__(self) -> None:
        _pose(self, "T_world_gripper", self.T_world_gripper)
        a = _array(self, "amplitudes", np.float64, (None,), self.amplitudes)
        q = _array(self, "joint_positions", np.float64, (None,), self.joint_positions)
        if self.pregrasp_amplitudes is not None:
            _array(self, "pregrasp_amplitudes", np.float64, (len(a),), self.pregrasp_amplitudes)
        if self.pregrasp_joint_positions is not None:
            _array(
                self,
                "pregrasp_joint_positions",
                np.float64,
                (len(q),),
                self.pregrasp_joint_positions,
            )
        c = _array(self, "contacts_world", np.float64, (None, 3), self.contacts_world)
        _array(self, "contact_normals_world", np.float64, (len(c), 3), self.contact_normals_world)
        _array(
            self, "finger_directions_world", np.float64, (len(c), 3), self.finger_directions_world
        )
        for name in ("contact_links", "contact_fingers"):
            value = getattr(self, name)
            if value and len(value) != len(c):
                raise InputError(
                    f"Grasp.{name}: expected {len(c)} names (one per contact), got {len(value)}"
                )


@dataclass(frozen=True)
class ScoredGrasp:
    """A grasp with its criterion values P_i (None where a criterion is inactive) and total."""

    grasp: Grasp
    terms: Mapping[str, float | None]
    total: float


@dataclass(frozen=True)
class Generation:
    """What a sampler produced: every scored candidate and the refined best (None if none).

    Attributes:
        candidates: every candidate that closed and passed the filters, scored.
        best: the refined best, or None.
        n_seeds: seeds drawn.
        n_closed: candidates that closed with contacts.
        rejected: candidates that did not close, by the hand's reason (``"no contact"``,
            ``"collision"``, ``"support"``, ...).
        n_refined: poses tried by the local refinement.
    """

    candidates: tuple[ScoredGrasp, ...]
    best: ScoredGrasp | None
    n_seeds: int
    n_closed: int
    rejected: Mapping[str, int] = field(default_factory=dict)
    n_refined: int = 0


@dataclass(frozen=True)
class ExecutionProtocol:
    """How a backend executes a grasp (paper: lift 10 cm, hold 10 s)."""

    pregrasp_offset_m: Annotated[float, Range(0.0, 0.5, low_open=True)] = 0.10
    approach_speed_m_s: Annotated[float, Range(0.0, 2.0, low_open=True)] = 0.10
    close_time_s: Annotated[float, Range(0.0, 30.0, low_open=True)] = 1.0
    lift_height_m: Annotated[float, Range(0.0, 0.5, low_open=True)] = 0.10
    lift_speed_m_s: Annotated[float, Range(0.0, 2.0, low_open=True)] = 0.10
    # A hold of 0 s would call any grasp that survives the lift stable (the paper holds 10 s).
    hold_time_s: Annotated[float, Range(0.0, 600.0, low_open=True)] = 10.0
    success_min_raise_m: Annotated[float, Range(0.0, 0.5, low_open=True)] = 0.08

    def __post_init__(self) -> None:
        check_fields(self, "execution")
        # A raise above the lift itself could never count as stable.
        check_order(
            "execution.success_min_raise_m",
            self.success_min_raise_m,
            "execution.lift_height_m",
            self.lift_height_m,
        )


@dataclass(frozen=True)
class ExecutionResult:
    """Outcome of executing one grasp.

    Attributes:
        stable: object still between the fingers and raised at least
            ``ExecutionProtocol.success_min_raise_m`` at the end of the hold.
        final_height_m: rise of the object's centre of mass above its resting height at the end.
        failed: the trial ended abnormally (unreachable pose, divergence) rather than by a
            dropped object; ``reason`` says why.
        reason: short human-readable outcome.
        finger_contacts_obj: (k, 3) float64 finger-object contact points in the object frame,
            read from the engine once the gripper has closed (before the lift); empty (0, 3)
            if the fingers touched nothing. Task suitability is judged from these.
        phase_times_s: simulated seconds spent in each phase.
    """

    stable: bool
    final_height_m: float
    failed: bool = False
    reason: str = ""
    finger_contacts_obj: Float = field(default_factory=lambda: np.zeros((0, 3)))
    phase_times_s: Mapping[str, float] = field(default_factory=dict)

    def __post_init__(self) -> None:
        _array(self, "finger_contacts_obj", np.float64, (None, 3), self.finger_contacts_obj)


def as_points(value: Any, name: str) -> Float:
    """Validate an (N, 3) float array of points."""
    arr = np.asarray(value, dtype=np.float64)
    if arr.ndim != 2 or arr.shape[1] != 3:
        raise InputError(f"{name}: expected shape (N, 3), got {arr.shape}")
    return arr


__all__: Sequence[str] = (
    "Box",
    "CameraIntrinsics",
    "CameraSpec",
    "ExecutionProtocol",
    "ExecutionResult",
    "Generation",
    "Grasp",
    "GripperSpec",
    "KeypointSchema",
    "Keypoints3D",
    "ObjectModel",
    "Observation",
    "TaskScores",
    "RGBDView",
    "SceneLayout",
    "SceneSpec",
    "SceneState",
    "ScoredGrasp",
    "SurfaceCloud",
    "as_points",
)
