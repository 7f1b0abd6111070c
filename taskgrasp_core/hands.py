"""Hand descriptions: reading ``hand.yaml`` and its URDF into a :class:`GripperSpec`, and the
hand's forward kinematics.

A hand is data, not code: a description file names the URDF, the joints of the hand's joint
vector ``q`` (with mimic couplings and actuator gains), the eigengrasps, the fingers, the TCP
and the mount on the arm's flange (format in docs/hands.md). Planners, filters and both robot
backends read the same :class:`GripperSpec`, so adding a hand takes a description file and a
config file.

Forward kinematics is batched: ``link_poses(spec, q)`` with ``q`` of shape (B, D) returns, for
every link, its (B, 4, 4) pose in the hand (root link) frame.

Example::

    >>> spec = load_hand("plugins/grippers/hands/barrett/hand.yaml")   # doctest: +SKIP
    >>> poses = link_poses(spec, spec.posture(spec.open_amplitudes())[None])  # doctest: +SKIP
    >>> poses["bh_finger_13_link"].shape                                 # doctest: +SKIP
    (1, 4, 4)
"""

from __future__ import annotations

import functools
import math
import xml.etree.ElementTree as ET
from collections.abc import Mapping
from pathlib import Path
from typing import Any

import numpy as np
import yaml
from numpy.typing import NDArray

from taskgrasp_core.errors import InputError
from taskgrasp_core.geometry import make_pose, rotation_about
from taskgrasp_core.types import (
    Finger,
    GripperSpec,
    HandJoint,
    KinematicJoint,
    LinkCollision,
)

Float = NDArray[np.float64]
FORMAT = "taskgrasp-hand"
VERSION = 1


def rpy_matrix(rpy: Any) -> Float:
    """URDF roll-pitch-yaw (fixed axes x, y, z): R = Rz(yaw) Ry(pitch) Rx(roll)."""
    r, p, y = (float(v) for v in rpy)
    return (
        rotation_about((0, 0, 1), y) @ rotation_about((0, 1, 0), p) @ rotation_about((1, 0, 0), r)
    )


def pose_from_xyz_rpy(xyz: Any, rpy: Any) -> Float:
    """4x4 pose from a URDF-style ``xyz`` and ``rpy``."""
    return make_pose(rpy_matrix(rpy), np.asarray(xyz, dtype=np.float64))


def _floats(text: str | None, n: int, default: float, where: str) -> tuple[float, ...]:
    if text is None:
        return (default,) * n
    parts = text.split()
    try:
        values = tuple(float(v) for v in parts)
    except ValueError:
        values = ()
    if len(values) != n or not all(math.isfinite(v) for v in values):
        raise InputError(f"{where}: expected {n} numbers, got {text!r}")
    return values


def _origin(elem: ET.Element | None, where: str) -> Float:
    if elem is None:
        return np.eye(4)
    xyz = _floats(elem.get("xyz"), 3, 0.0, f"{where} origin xyz")
    rpy = _floats(elem.get("rpy"), 3, 0.0, f"{where} origin rpy")
    return pose_from_xyz_rpy(xyz, rpy)


def resolve_mesh(filename: str, urdf_path: Path) -> str:
    """Absolute path of a URDF mesh reference, relative to the URDF's folder.

    ``package://a/b.obj`` is read as PyBullet reads it (``a/b.obj`` beside the URDF), and
    failing that the ROS way (``b.obj`` inside the package ``a``, taken to be the URDF's
    folder).
    """
    name = filename
    for prefix in ("package://", "file://"):
        if name.startswith(prefix):
            name = name[len(prefix) :]
    path = Path(name)
    if path.is_absolute():
        return str(path)
    direct = urdf_path.parent / path
    if direct.exists() or not filename.startswith("package://") or len(path.parts) < 2:
        return str(direct)
    return str(urdf_path.parent / Path(*path.parts[1:]))


def read_urdf(
    urdf_path: Path,
) -> tuple[dict[str, KinematicJoint], dict[str, tuple[float, float]], list[LinkCollision]]:
    """Joints (by name), their URDF limits, and every link's collision shapes of a URDF."""
    try:
        root = ET.parse(urdf_path).getroot()
    except (OSError, ET.ParseError) as exc:
        raise InputError(f"{urdf_path}: cannot read the URDF ({exc})") from exc
    if root.tag != "robot":
        raise InputError(f"{urdf_path}: no <robot> element; is this a URDF?")
    joints: dict[str, KinematicJoint] = {}
    limits: dict[str, tuple[float, float]] = {}
    for j in root.findall("joint"):
        name = j.get("name", "")
        where = f"{urdf_path}: joint {name!r}"
        parent, child = j.find("parent"), j.find("child")
        if parent is None or child is None:
            raise InputError(f"{where}: needs <parent> and <child>")
        axis = np.asarray(_floats(_get(j, "axis", "xyz"), 3, 0.0, f"{where} axis"))
        if j.find("axis") is None:
            axis = np.array([1.0, 0.0, 0.0])
        norm = float(np.linalg.norm(axis))
        kind = j.get("type", "")
        if kind != "fixed" and norm < 1e-9:
            raise InputError(f"{where}: axis is zero")
        joints[name] = KinematicJoint(
            name=name,
            parent=parent.get("link", ""),
            child=child.get("link", ""),
            kind=kind,
            T_parent_joint=_origin(j.find("origin"), where),
            axis=axis / norm if norm > 0 else np.array([1.0, 0.0, 0.0]),
        )
        lim = j.find("limit")
        if lim is not None and kind in ("revolute", "prismatic"):
            limits[name] = (float(lim.get("lower", "0")), float(lim.get("upper", "0")))
    shapes: list[LinkCollision] = []
    for link in root.findall("link"):
        lname = link.get("name", "")
        for col in link.findall("collision"):
            where = f"{urdf_path}: link {lname!r} collision"
            T = _origin(col.find("origin"), where)
            geom = col.find("geometry")
            if geom is None or len(geom) == 0:
                raise InputError(f"{where}: needs a <geometry>")
            g = geom[0]
            if g.tag == "mesh":
                sx, sy, sz = _floats(g.get("scale"), 3, 1.0, f"{where} scale")
                scale = (sx, sy, sz)
                shapes.append(
                    LinkCollision(
                        lname, T, mesh=resolve_mesh(g.get("filename", ""), urdf_path), scale=scale
                    )
                )
            elif g.tag == "box":
                bx, by, bz = _floats(g.get("size"), 3, 0.0, f"{where} box size")
                shapes.append(LinkCollision(lname, T, half_extents=(bx / 2, by / 2, bz / 2)))
            else:  # cylinders and spheres: their bounding box is close enough for planning
                r = float(g.get("radius", "0"))
                length = float(g.get("length", str(2 * r)))
                shapes.append(LinkCollision(lname, T, half_extents=(r, r, 0.5 * length)))
    return joints, limits, shapes


def _get(elem: ET.Element, child: str, attr: str) -> str | None:
    c = elem.find(child)
    return None if c is None else c.get(attr)


def tree_order(joints: Mapping[str, KinematicJoint], root_link: str) -> tuple[KinematicJoint, ...]:
    """The joints below ``root_link``, parents before children (breadth first)."""
    by_parent: dict[str, list[KinematicJoint]] = {}
    for j in joints.values():
        by_parent.setdefault(j.parent, []).append(j)
    out: list[KinematicJoint] = []
    frontier = [root_link]
    while frontier:
        link = frontier.pop(0)
        for j in sorted(by_parent.get(link, []), key=lambda j: j.name):
            out.append(j)
            frontier.append(j.child)
    return tuple(out)


def link_poses(spec: GripperSpec, q: Any) -> dict[str, Float]:
    """Pose of every link of the hand in its root frame for joint vectors ``q`` (B, D).

    Returns ``{link: (B, 4, 4)}``; the root link is the identity. A URDF joint that is not in
    ``spec.joints`` stays at zero.
    """
    q = np.asarray(q, dtype=np.float64)
    if q.ndim != 2 or q.shape[1] != len(spec.joints):
        raise InputError(
            f"link_poses({spec.name}): q must be (B, {len(spec.joints)}), got {q.shape}"
        )
    b = q.shape[0]
    index = {n: i for i, n in enumerate(spec.joint_names)}
    poses: dict[str, Float] = {spec.root_link: np.broadcast_to(np.eye(4), (b, 4, 4)).copy()}
    for j in spec.kinematic_joints:
        T = poses[j.parent] @ j.T_parent_joint
        if j.kind != "fixed" and j.name in index:
            value = q[:, index[j.name]]
            # T @ [[R, v], [0, 1]] without the 4 x 4 product: the zero and unit entries add
            # nothing, so this is the same to the last bit, and twice as fast.
            if j.kind == "prismatic":
                T[:, :3, 3] += T[:, :3, :3] @ j.axis * value[:, None]
            else:
                T[:, :3, :3] = T[:, :3, :3] @ _axis_angle(j.axis, value)
        poses[j.child] = T
    return poses


def _axis_angle(axis: Float, angles: Float) -> Float:
    """(B, 3, 3) rotations about a unit ``axis`` by ``angles`` (B,) (Rodrigues)."""
    K, K2 = _cross_matrices(tuple(float(v) for v in axis))
    s = np.sin(angles)[:, None, None]
    c = np.cos(angles)[:, None, None]
    return _EYE3 + s * K + (1.0 - c) * K2


_EYE3 = np.eye(3)
_EYE3.setflags(write=False)


@functools.lru_cache(maxsize=256)
def _cross_matrices(axis: tuple[float, float, float]) -> tuple[Float, Float]:
    """The cross-product matrix K of ``axis`` and K @ K (read-only): a hand's joints have a
    few axes, and forward kinematics builds rotations about them thousands of times."""
    x, y, z = axis
    K = np.array([[0.0, -z, y], [z, 0.0, -x], [-y, x, 0.0]])
    K2 = K @ K
    K.setflags(write=False)
    K2.setflags(write=False)
    return K, K2


def _pose_key(data: Mapping[str, Any], key: str, where: str) -> Float:
    value = data.get(key)
    if not isinstance(value, Mapping):
        raise InputError(f"{where}: {key!r} must be a mapping with xyz and rpy")
    return pose_from_xyz_rpy(
        _vector(value.get("xyz", [0, 0, 0]), 3, f"{where}: {key}.xyz"),
        _vector(value.get("rpy", [0, 0, 0]), 3, f"{where}: {key}.rpy"),
    )


def _vector(value: Any, n: int, where: str) -> Float:
    try:
        arr = np.asarray(value, dtype=np.float64)
    except (TypeError, ValueError) as exc:
        raise InputError(f"{where}: expected {n} numbers, got {value!r}") from exc
    if arr.shape != (n,) or not np.all(np.isfinite(arr)):
        raise InputError(f"{where}: expected {n} finite numbers, got {value!r}")
    return arr


def _require(data: Mapping[str, Any], key: str, where: str) -> Any:
    if key not in data:
        raise InputError(f"{where}: missing key {key!r}")
    return data[key]


def load_hand(path: str | Path) -> GripperSpec:
    """Read a hand description (``hand.yaml``) and its URDF into a :class:`GripperSpec`.

    Every error names the file and the key: a missing URDF, a joint or link the URDF does not
    have, a basis of the wrong shape, an origin outside the joint limits.
    """
    path = Path(path)
    where = str(path)
    try:
        data = yaml.safe_load(path.read_text())
    except (OSError, yaml.YAMLError) as exc:
        raise InputError(f"{where}: cannot read the hand description ({exc})") from exc
    if not isinstance(data, Mapping):
        raise InputError(f"{where}: expected a mapping at the top level")
    return spec_from_description(data, path)


def spec_from_description(data: Mapping[str, Any], path: Path) -> GripperSpec:
    """The :class:`GripperSpec` of a parsed description; ``path`` is where it was read from
    (relative file names resolve against its folder, and errors name it)."""
    where = str(path)
    if data.get("format") != FORMAT or data.get("version") != VERSION:
        raise InputError(
            f"{where}: expected format {FORMAT!r} version {VERSION}, got "
            f"{data.get('format')!r} version {data.get('version')!r}"
        )
    name = str(_require(data, "name", where))
    urdf = urdf_location(data, path)
    kin, urdf_limits, shapes = read_urdf(urdf)
    root_link = str(_require(data, "root_link", where))
    ordered = tree_order(kin, root_link)
    links = {root_link} | {j.child for j in ordered}
    if not ordered:
        raise InputError(f"{where}: root_link {root_link!r} has no child joints in {urdf}")

    joints = []
    actuators = data.get("actuators") or {}
    for k, entry in enumerate(_require(data, "joints", where)):
        jw = f"{where}: joints[{k}]"
        jname = str(_require(entry, "name", jw))
        if jname not in kin or kin[jname].kind == "fixed":
            raise InputError(f"{jw}: {jname!r} is not a movable joint of {urdf}")
        lo, hi = urdf_limits.get(jname, (-math.pi, math.pi))
        mimic = entry.get("mimic")
        act = actuators.get(jname, {}) if entry.get("actuated", True) else {}
        joints.append(
            HandJoint(
                name=jname,
                lower=float(lo),
                upper=float(hi),
                actuated=bool(entry.get("actuated", True)),
                mimic=None if mimic is None else str(_require(mimic, "joint", jw)),
                multiplier=1.0 if mimic is None else float(mimic.get("multiplier", 1.0)),
                offset=0.0 if mimic is None else float(mimic.get("offset", 0.0)),
                kp=float(act.get("kp", 0.0)),
                kv=float(act.get("kv", 0.0)),
                force_limit=float(act.get("force_limit", 0.0)),
            )
        )
    d = len(joints)
    for j in joints:
        if j.actuated and (j.kp <= 0 or j.force_limit <= 0):
            raise InputError(
                f"{where}: actuators.{j.name} needs kp > 0 and force_limit > 0 (got kp "
                f"{j.kp}, force_limit {j.force_limit})"
            )
    eg = _require(data, "eigengrasps", where)
    names = tuple(str(n) for n in _require(eg, "names", f"{where}: eigengrasps"))
    e = len(names)
    origin = _vector(
        _require(eg, "origin", f"{where}: eigengrasps"), d, f"{where}: eigengrasps.origin"
    )
    basis = np.asarray(_require(eg, "basis", f"{where}: eigengrasps"), dtype=np.float64)
    if basis.shape != (e, d):
        raise InputError(
            f"{where}: eigengrasps.basis must be {e} x {d} (eigengrasps x joints), got "
            f"{basis.shape}"
        )
    amp = np.asarray(_require(eg, "amplitude_range", f"{where}: eigengrasps"), dtype=np.float64)
    if amp.shape != (e, 2):
        raise InputError(f"{where}: eigengrasps.amplitude_range must be {e} x 2, got {amp.shape}")
    close_name = str(eg.get("close", "close"))
    if close_name not in names:
        raise InputError(f"{where}: eigengrasps.close {close_name!r} is not one of {names}")
    fingers = []
    for k, entry in enumerate(_require(data, "fingers", where)):
        fw = f"{where}: fingers[{k}]"
        f = Finger(
            name=str(_require(entry, "name", fw)),
            joints=tuple(str(n) for n in _require(entry, "joints", fw)),
            links=tuple(str(n) for n in _require(entry, "links", fw)),
            contact_links=tuple(str(n) for n in _require(entry, "contact_links", fw)),
        )
        for lname in (*f.links, *f.contact_links):
            if lname not in links:
                raise InputError(f"{fw}: link {lname!r} is not below {root_link!r} in {urdf}")
        fingers.append(f)
    palm = tuple(str(n) for n in data.get("palm_links", [root_link]))
    spec = GripperSpec(
        name=name,
        T_hand_tcp=_pose_key(data, "tcp", where),
        T_flange_hand=_pose_key(data, "mount", where),
        joints=tuple(joints),
        fingers=tuple(fingers),
        eigengrasp_names=names,
        eigengrasp_origin=origin,
        eigengrasps=basis,
        amplitude_range=amp,
        close_eigengrasp=names.index(close_name),
        max_force_n=float(_require(data, "max_force_n", where)),
        root_link=root_link,
        palm_links=palm,
        kinematic_joints=ordered,
        link_collisions=tuple(s for s in shapes if s.link in links),
        urdf_path=str(urdf),
    )
    lim = spec.limits
    tol = 1e-9
    if np.any(origin < lim[:, 0] - tol) or np.any(origin > lim[:, 1] + tol):
        raise InputError(
            f"{where}: eigengrasps.origin {origin.tolist()} is outside the joint limits"
        )
    return spec


def urdf_location(data: Mapping[str, Any], path: Path) -> Path:
    """The URDF a description names: ``urdf`` relative to the description, or inside an
    installed package's data folder (``urdf_package: pybullet_data``)."""
    rel = str(_require(data, "urdf", str(path)))
    package = data.get("urdf_package")
    if package == "pybullet_data":
        import pybullet_data  # the one package data source we accept: it ships with pybullet

        base = Path(pybullet_data.getDataPath())
    elif package is None:
        base = path.parent
    else:
        raise InputError(f"{path}: urdf_package {package!r} is not supported (pybullet_data)")
    urdf = base / rel
    if not urdf.is_file():
        raise InputError(f"{path}: urdf {str(urdf)!r} does not exist")
    return urdf


# --------------------------------------------------------------------------------------------
# Collision geometry for planning: surface points and convex pieces per link
# --------------------------------------------------------------------------------------------


def _shape_pieces(shape: LinkCollision) -> list[Float]:
    """Vertices (V, 3) of each convex piece of a collision shape, in the link frame.

    A mesh file holding several bodies (a V-HACD decomposition) gives one piece per body; each
    piece is treated as its convex hull, as both engines do with URDF collision meshes.
    """
    if shape.half_extents is not None and not shape.mesh:
        h = np.asarray(shape.half_extents)
        signs = np.array([[sx, sy, sz] for sx in (-1, 1) for sy in (-1, 1) for sz in (-1, 1)])
        corners = signs * h
        return [corners @ shape.T_link_shape[:3, :3].T + shape.T_link_shape[:3, 3]]
    import trimesh

    try:
        loaded = trimesh.load(shape.mesh, force=None, process=False)
    except Exception as exc:  # trimesh raises many types for a bad file
        raise InputError(
            f"{shape.mesh}: cannot read the collision mesh of {shape.link} ({exc})"
        ) from exc
    if isinstance(loaded, trimesh.Scene):
        meshes: list[Any] = [g for g in loaded.dump() if isinstance(g, trimesh.Trimesh)]
    else:
        meshes = [loaded]
    pieces = []
    for m in meshes:
        v = np.asarray(m.vertices, dtype=np.float64) * np.asarray(shape.scale)
        if len(v) >= 4:
            pieces.append(v @ shape.T_link_shape[:3, :3].T + shape.T_link_shape[:3, 3])
    if not pieces:
        raise InputError(f"{shape.mesh}: collision mesh of {shape.link} has no vertices")
    return pieces


class LinkGeometry:
    """A link's collision geometry for planning: surface points and convex hull half-spaces,
    in the link frame.

    Attributes:
        points: (M, 3) points on the hulls' surfaces, about ``spacing_m`` apart.
        dense_points: every hull vertex and surface sample, before thinning.
        hull_vertices: the vertices of the pieces' convex hulls (where a link's lowest point,
            or its extreme in any direction, lies).
        halfspaces: list of (F, 4) arrays ``[n | d]`` with ``n . p + d <= 0`` inside a piece.
    """

    def __init__(self, pieces: list[Float], spacing_m: float) -> None:
        from scipy.spatial import ConvexHull, QhullError

        pts: list[Float] = []
        self.halfspaces: list[Float] = []
        self.boxes: list[tuple[Float, Float]] = []
        corners: list[Float] = []
        for v in pieces:
            try:
                hull = ConvexHull(v)
            except QhullError:  # a flat piece: keep its points, it bounds no volume
                pts.append(v)
                continue
            self.halfspaces.append(np.asarray(hull.equations, dtype=np.float64))
            self.boxes.append((v.min(axis=0), v.max(axis=0)))
            corners.append(v[hull.vertices])
            pts.append(_sample_hull(v[hull.vertices], hull, spacing_m))
        points = np.concatenate(pts) if pts else np.zeros((0, 3))
        self.dense_points = points  # every sample and hull vertex, before thinning
        # The extreme point of a convex piece in any direction is one of its hull vertices.
        self.hull_vertices = np.concatenate(corners) if corners else points
        # Pieces of a decomposition overlap: a point deep inside another piece can never be
        # the first to touch anything. One point per voxel of the spacing is enough.
        if len(self.halfspaces) > 1:
            points = points[~self.inside(points, -0.5 * spacing_m)]
        if len(points):
            keys = np.floor(points / spacing_m).astype(np.int64)
            _, first = np.unique(keys, axis=0, return_index=True)
            points = points[np.sort(first)]
        self.points = points
        all_v = np.concatenate(pieces) if pieces else np.zeros((1, 3))
        self.center = 0.5 * (all_v.min(axis=0) + all_v.max(axis=0))
        self.radius = float(np.linalg.norm(all_v - self.center, axis=1).max())

    def inside(self, points: Float, margin_m: float = 0.0) -> NDArray[np.bool_]:
        """Mask of ``points`` (N, 3, link frame) inside any piece grown by ``margin_m``.

        Only points in a piece's bounding box (grown by the margin) meet its half-spaces,
        so a link far from most of the cloud costs little.
        """
        out = np.zeros(len(points), dtype=bool)
        grow = max(margin_m, 0.0)
        for eq, (lo, hi) in zip(self.halfspaces, self.boxes, strict=True):
            cand = np.flatnonzero(np.all((points >= lo - grow) & (points <= hi + grow), axis=1))
            if len(cand):
                p = points[cand]
                out[cand[np.all(p @ eq[:, :3].T + eq[:, 3] <= margin_m, axis=1)]] = True
        return out


def _sample_hull(vertices: Float, hull: Any, spacing_m: float) -> Float:
    """Points on a convex hull's triangles at about ``spacing_m`` (deterministic)."""
    tris = hull.points[hull.simplices]
    a, b, c = tris[:, 0], tris[:, 1], tris[:, 2]
    area = 0.5 * np.linalg.norm(np.cross(b - a, c - a), axis=1)
    out = [vertices]
    rng = np.random.default_rng(0)
    n_tri = np.maximum(0, np.round(area / spacing_m**2)).astype(int)
    for i in np.flatnonzero(n_tri):
        r = rng.random((n_tri[i], 2))
        flip = r.sum(axis=1) > 1
        r[flip] = 1 - r[flip]
        out.append(a[i] + r[:, :1] * (b[i] - a[i]) + r[:, 1:] * (c[i] - a[i]))
    return np.concatenate(out)


_GEOMETRY_CACHE: dict[tuple[str, str, float], dict[str, LinkGeometry]] = {}


def link_geometry(spec: GripperSpec, spacing_m: float = 0.003) -> dict[str, LinkGeometry]:
    """Planning geometry of every link that has collision shapes (cached per URDF)."""
    key = (spec.name, spec.urdf_path, spacing_m)
    if key not in _GEOMETRY_CACHE:
        by_link: dict[str, list[Float]] = {}
        for shape in spec.link_collisions:
            by_link.setdefault(shape.link, []).extend(_shape_pieces(shape))
        _GEOMETRY_CACHE[key] = {
            link: LinkGeometry(pieces, spacing_m) for link, pieces in by_link.items()
        }
    return _GEOMETRY_CACHE[key]


_HULL_CACHE: dict[tuple[str, str], dict[str, Float]] = {}


def link_hull_vertices(spec: GripperSpec) -> dict[str, Float]:
    """The convex hull vertices of every link's collision pieces, link frame (cached per
    URDF): :attr:`LinkGeometry.hull_vertices` without sampling the surfaces, for filters
    that need only a link's extremes (the lowest point over the table)."""
    from scipy.spatial import ConvexHull, QhullError

    key = (spec.name, spec.urdf_path)
    built = [g for (name, urdf, _), g in _GEOMETRY_CACHE.items() if (name, urdf) == key]
    if key not in _HULL_CACHE and built:  # the planner's geometry has them: no second read
        _HULL_CACHE[key] = {link: geom.hull_vertices for link, geom in built[0].items()}
    if key not in _HULL_CACHE:
        by_link: dict[str, list[Float]] = {}
        for shape in spec.link_collisions:
            by_link.setdefault(shape.link, []).extend(_shape_pieces(shape))
        out = {}
        for link, pieces in by_link.items():
            corners, flat = [], []
            for v in pieces:
                try:
                    corners.append(v[ConvexHull(v).vertices])
                except QhullError:  # a flat piece: as LinkGeometry, used only if all are
                    flat.append(v)
            out[link] = np.concatenate(corners if corners else flat)
        _HULL_CACHE[key] = out
    return _HULL_CACHE[key]


def hand_points_world(
    spec: GripperSpec, q: Any, T_world_gripper: Any, spacing_m: float = 0.003
) -> Float:
    """Every collision surface point of the hand at posture ``q`` (D,) for the TCP at
    ``T_world_gripper``, in the world frame (M, 3)."""
    return _posed(spec, q, T_world_gripper, spacing_m, "points")


def _posed(spec: GripperSpec, q: Any, T_world_gripper: Any, spacing_m: float, which: str) -> Float:
    """One kind of per-link point set (``points`` of :class:`LinkGeometry`) of the hand at
    posture ``q``, in the world frame."""
    T_world_hand = np.asarray(T_world_gripper, dtype=np.float64) @ np.linalg.inv(spec.T_hand_tcp)
    poses = link_poses(spec, np.asarray(q, dtype=np.float64)[None])
    out = []
    for link, geom in link_geometry(spec, spacing_m).items():
        T = T_world_hand @ poses[link][0]
        out.append(getattr(geom, which) @ T[:3, :3].T + T[:3, 3])
    return np.concatenate(out) if out else np.zeros((0, 3))


def hand_hull_vertices_world(spec: GripperSpec, q: Any, T_world_gripper: Any) -> Float:
    """The convex hull vertices of every collision piece of the hand at posture ``q`` (D,)
    for the TCP at ``T_world_gripper``, world frame (M, 3): enough for any extreme (such as
    the hand's lowest point), and far fewer than :func:`hand_points_world`."""
    T_world_hand = np.asarray(T_world_gripper, dtype=np.float64) @ np.linalg.inv(spec.T_hand_tcp)
    poses = link_poses(spec, np.asarray(q, dtype=np.float64)[None])
    out = []
    for link, hv in link_hull_vertices(spec).items():
        T = T_world_hand @ poses[link][0]
        out.append(hv @ T[:3, :3].T + T[:3, 3])
    return np.concatenate(out) if out else np.zeros((0, 3))
