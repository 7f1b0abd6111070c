"""External meshes as objects: a small YAML spec -> :class:`ObjectModel`.

Spec keys (paths are relative to the spec file; ``pybullet_data://`` resolves to
``pybullet_data.getDataPath()``; the full reference with examples is docs/objects.md)::

    class: hammer                   # one of the generated classes (keypoints/parts/tasks)
    name: my_hammer                 # instance name (default: the spec file's stem)
    mesh: hammer.stl                # STL (binary/ASCII), PLY, OBJ, GLB, GLTF (mesh_io)
    units: mm                       # m | cm | mm | in (default m)
    up_axis: z                      # the file's up axis: x | y | z | -x | -y | -z (default z)
    scale: 1.0                      # extra factor on top of units
    pose_offset: {xyz: [0, 0, 0], rpy: [0, 0, 0]}  # T_obj_mesh after units/up/scale, or auto
    keypoints: {handle_start: [x, y, z], ...}       # mesh frame, mesh units
    off_surface_keypoints: []       # keypoints meant to lie off the material (not warned)
    parts: {default: handle, groups: ..., labels: ..., regions: [...]}  # see regions.py
    mass_kg: 0.665                  # total mass; or density_kg_m3; parts as below
    part_density_kg_m3: {handle: 700}   # per-part densities ...
    part_mass_kg: {head: 0.45}          # ... or masses; the rest shares the remainder
    com: [x, y, z]                  # explicit centre of mass (mesh frame, mesh units)
    friction: 0.5
    collision: decompose            # decompose (V-HACD) | hull | pieces (one hull per group)
                                    # | slices (cut along the principal axis; slices.py)
    slices: 10                      # pieces along the axis for collision: slices
    collision_mesh: mesh.obj        # optional; default: the render mesh
    vhacd: {resolution: 200000, concavity: 0.0001, depth: 20, max_vertices_per_hull: 32,
            min_volume_per_hull: 0.00001, timeout_s: 120}
    cache_dir: ~/.cache/taskgrasp   # or off; default $TASKGRASP_CACHE_DIR, XDG cache

The mesh is read and repaired into a closed solid (``mesh_io.repair_mesh``); a mesh that
cannot be closed loads with the union of its convex collision pieces standing in for its
mass, centre of mass and inertia, and a warning naming the file and the defect. The repaired
mesh, the V-HACD pieces and the per-part volume moments are cached on disk (``mesh_cache``).
The object is shifted so its lowest point is at z = 0.
"""

from __future__ import annotations

import importlib
import logging
import os
from collections.abc import Callable
from dataclasses import dataclass, field
from pathlib import Path
from typing import Any

import numpy as np
import yaml
from numpy.typing import NDArray
from scipy.spatial import ConvexHull

from taskgrasp_core.errors import ConfigError
from taskgrasp_core.types import ObjectModel
from taskgrasp_plugins.objects import mass_model, mesh_cache, mesh_io, regions
from taskgrasp_plugins.objects import meshing as mg

log = logging.getLogger(__name__)
Float = NDArray[np.float64]
Int = NDArray[np.int64]
CLASS_MODULES = {
    c: f"taskgrasp_plugins.objects.{c}"
    for c in ("screwdriver", "cup", "hammer", "brush", "dustpan", "spoon")
}
REQUIRED = ("class", "mesh", "keypoints", "parts")
OPTIONAL = (
    "name", "units", "up_axis", "scale", "pose_offset", "off_surface_keypoints", "mass_kg",
    "density_kg_m3", "part_density_kg_m3", "part_mass_kg", "com", "friction", "collision",
    "collision_mesh", "vhacd", "slices", "cache_dir",
)  # fmt: skip
COLLISION_MODES = ("decompose", "hull", "pieces", "slices")
UNITS_M = {"m": 1.0, "cm": 0.01, "mm": 0.001, "in": 0.0254}
UP_AXES = ("x", "y", "z", "-x", "-y", "-z")
# Keypoints that a class documents as lying off the material (docs/objects.md, "Keypoints").
OFF_SURFACE_KEYPOINTS = {"cup": ("top",)}
KEYPOINT_OFF_SURFACE_WARN_M = 0.005
SUPPORT_BAND_M = 0.001  # vertices this close to the lowest point form the support
# Largest dimension of an external object, metres: from a 5 mm part to what the tray
# (0.50 x 0.40 m) and the Panda's reach can take, with room for long handles.
MIN_SIZE_M, MAX_SIZE_M = 0.005, 1.0
MIN_VOLUME_FRACTION = 1e-5  # enclosed volume / (bounding-box diagonal)^3: a 2 mm dustpan is 2e-3
_YAML_LOADER = getattr(yaml, "CSafeLoader", yaml.SafeLoader)  # libyaml: 10x faster


def _err_for(spec: Path) -> Callable[[str], ConfigError]:
    def err(msg: str) -> ConfigError:
        return ConfigError(f"object spec {spec}: {msg}")

    return err


def _resolve(err: Any, spec: Path, value: Any, key: str) -> Path:
    if not isinstance(value, str) or not value:
        raise err(f"{key}: expected a path string, got {value!r}")
    if value.startswith("pybullet_data://"):
        import pybullet_data

        path = Path(pybullet_data.getDataPath()) / value[len("pybullet_data://") :]
    else:
        path = Path(value).expanduser()
        path = path if path.is_absolute() else spec.parent / path
    try:
        mesh_io.mesh_format(path)
    except ConfigError as exc:
        raise err(f"{key}: {exc}") from None
    if not path.is_file():
        raise err(f"{key}: file not found: {path}")
    return path


def up_rotation(axis: str) -> Float:
    """R taking the file's ``axis`` to +z (a proper rotation; x stays for ``y`` up)."""
    R = {
        "z": np.eye(3),
        "-z": np.diag([1.0, -1.0, -1.0]),
        "y": np.array([[1.0, 0, 0], [0, 0, -1], [0, 1, 0]]),  # y -> z, z -> -y
        "-y": np.array([[1.0, 0, 0], [0, 0, 1], [0, -1, 0]]),
        "x": np.array([[0.0, 0, -1], [0, 1, 0], [1, 0, 0]]),  # x -> z, z -> -x
        "-x": np.array([[0.0, 0, 1], [0, 1, 0], [-1, 0, 0]]),
    }
    return R[axis]


@dataclass(frozen=True)
class MeshSpec:
    """The checked contents of a spec file (paths resolved, numbers typed)."""

    spec: Path
    class_name: str
    module: Any
    name: str
    mesh: Path
    collision_mesh: Path
    collision: str
    units_m: float
    up_axis: str
    scale: float
    pose_auto: bool
    xyz: Float
    rpy: Float
    keypoints: dict[str, Float]
    off_surface: tuple[str, ...]
    parts: regions.PartsSpec
    mass_kg: float | None
    density_kg_m3: float | None
    part_density: dict[str, float]
    part_mass: dict[str, float]
    com: Float | None
    friction: float
    vhacd: mesh_cache.VhacdParams
    slices: int
    cache_dir: str | None


def load_spec(path: str | os.PathLike[str]) -> MeshSpec:
    """Read and validate a spec file (module doc); ConfigError naming the file and the key."""
    spec = Path(path)
    if not spec.is_file():
        raise ConfigError(f"object spec: file not found: {spec}")
    err = _err_for(spec)
    try:
        raw = yaml.load(spec.read_text(), Loader=_YAML_LOADER)
    except (yaml.YAMLError, UnicodeDecodeError) as exc:
        raise err(f"not valid YAML: {exc}") from None
    if not isinstance(raw, dict):
        raise err(f"expected a mapping at the top level, got {type(raw).__name__}")
    missing = [k for k in REQUIRED if k not in raw]
    if missing:
        raise err(f"missing required key(s) {missing}; required: {list(REQUIRED)}")
    unknown = sorted(set(raw) - set(REQUIRED) - set(OPTIONAL))
    if unknown:
        raise err(f"unknown key(s) {unknown}; valid: {[*REQUIRED, *OPTIONAL]}")
    cls_name = raw["class"]
    if cls_name not in CLASS_MODULES:
        raise err(f"class: unknown class {cls_name!r}; valid: {sorted(CLASS_MODULES)}")
    mod = importlib.import_module(CLASS_MODULES[cls_name])
    mesh = _resolve(err, spec, raw["mesh"], "mesh")
    coll = raw.get("collision_mesh")
    collision_mesh = _resolve(err, spec, coll, "collision_mesh") if coll is not None else mesh
    mode = raw.get("collision", "decompose")
    if mode not in COLLISION_MODES:
        raise err(f"collision: expected one of {COLLISION_MODES}, got {mode!r}")
    units = raw.get("units", "m")
    if units not in UNITS_M:
        raise err(f"units: expected one of {list(UNITS_M)}, got {units!r}")
    up = str(raw.get("up_axis", "z"))
    if up not in UP_AXES:
        raise err(f"up_axis: expected one of {list(UP_AXES)}, got {raw.get('up_axis')!r}")
    pose = raw.get("pose_offset", {}) or {}
    pose_auto = pose == "auto"
    if pose_auto:
        pose = {}
    pose = regions.mapping(err, pose, "pose_offset (or 'auto')", ("xyz", "rpy"))
    kps = raw["keypoints"]
    want = tuple(mod.KEYPOINT_NAMES)
    if not isinstance(kps, dict) or set(kps) != set(want):
        got = sorted(kps) if isinstance(kps, dict) else kps
        raise err(f"keypoints: class {cls_name} needs exactly {list(want)}, got {got}")
    off = raw.get("off_surface_keypoints") or []
    if not isinstance(off, list) or any(k not in want for k in off):
        raise err(f"off_surface_keypoints: expected a list of {list(want)}, got {off!r}")
    valid_parts = tuple(mod.PART_NAMES)
    parts = regions.parse_parts(err, spec.parent, raw["parts"], valid_parts, cls_name)
    part_density = _part_numbers(
        err, raw.get("part_density_kg_m3"), "part_density_kg_m3", valid_parts
    )
    part_mass = _part_numbers(err, raw.get("part_mass_kg"), "part_mass_kg", valid_parts)
    both = sorted(set(part_density) & set(part_mass))
    if both:
        raise err(f"part_density_kg_m3 and part_mass_kg both set part(s) {both}; give one")
    mass_kg = None if raw.get("mass_kg") is None else regions.number(err, raw["mass_kg"], "mass_kg")
    density = raw.get("density_kg_m3")
    density = None if density is None else regions.number(err, density, "density_kg_m3")
    if mass_kg is not None and density is not None:
        raise err("mass_kg and density_kg_m3: give one (the other follows from the volume)")
    if mass_kg is None and density is None and not (part_density or part_mass):
        raise err("no mass given: set mass_kg, density_kg_m3, or part_density_kg_m3 / "
                  "part_mass_kg")  # fmt: skip
    vh = raw.get("vhacd") or {}
    fields = tuple(mesh_cache.VhacdParams.__dataclass_fields__)
    vh = regions.mapping(err, vh, "vhacd", fields)
    try:
        vparams = mesh_cache.VhacdParams(**vh)
    except ConfigError as exc:
        raise err(str(exc)) from None
    n_slices = raw.get("slices", 10)
    if isinstance(n_slices, bool) or not isinstance(n_slices, int) or not 1 <= n_slices <= 200:
        raise err(f"slices: expected an integer in [1, 200], got {n_slices!r}")
    cache_dir = raw.get("cache_dir")
    if cache_dir is not None and (not isinstance(cache_dir, str) or not cache_dir):
        raise err(f"cache_dir: expected a folder path or 'off', got {cache_dir!r}")
    if cache_dir is not None and cache_dir != "off":
        cache_dir = str(Path(cache_dir).expanduser() if Path(cache_dir).expanduser().is_absolute()
                        else spec.parent / cache_dir)  # fmt: skip
    name = raw.get("name", spec.stem)
    if not isinstance(name, str) or not name:
        raise err(f"name: expected a non-empty string, got {name!r}")
    com = raw.get("com")
    return MeshSpec(
        spec=spec,
        class_name=cls_name,
        module=mod,
        name=name,
        mesh=mesh,
        collision_mesh=collision_mesh,
        collision=mode,
        units_m=UNITS_M[units],
        up_axis=up,
        scale=regions.number(err, raw.get("scale", 1.0), "scale"),
        pose_auto=pose_auto,
        xyz=regions.vec(err, pose.get("xyz", [0, 0, 0]), "pose_offset.xyz"),
        rpy=regions.vec(err, pose.get("rpy", [0, 0, 0]), "pose_offset.rpy"),
        keypoints={k: regions.vec(err, kps[k], f"keypoints.{k}") for k in want},
        off_surface=tuple(off),
        parts=parts,
        mass_kg=mass_kg,
        density_kg_m3=density,
        part_density=part_density,
        part_mass=part_mass,
        com=None if com is None else regions.vec(err, com, "com"),
        friction=regions.number(err, raw.get("friction", 0.5), "friction"),
        vhacd=vparams,
        slices=n_slices,
        cache_dir=cache_dir,
    )


def _part_numbers(err: Any, value: Any, key: str, valid: tuple[str, ...]) -> dict[str, float]:
    if value is None:
        return {}
    if not isinstance(value, dict):
        raise err(f"{key}: expected a mapping of part to number, got {value!r}")
    out = {}
    for part, v in value.items():
        if part not in valid:
            raise err(f"{key}.{part}: not a part of this class; valid: {list(valid)}")
        out[str(part)] = regions.number(err, v, f"{key}.{part}")
    return out


# --------------------------------------------------------------------------------------------
# Geometry (cached)
# --------------------------------------------------------------------------------------------


class _Files:
    """The cached arrays of the mesh files of one load; each file is hashed once."""

    def __init__(self, folder: Path | None) -> None:
        self.folder = folder
        self._digests: dict[Path, str] = {}

    def digest(self, path: Path) -> str:
        if path not in self._digests:
            self._digests[path] = mesh_io.file_digest(path)
        return self._digests[path]

    def raw(self, path: Path) -> mesh_io.RawMesh:
        """The file's triangles and groups as read."""

        def compute() -> dict[str, NDArray[Any]]:
            raw = mesh_io.read_mesh(path)
            return {
                "vertices": raw.vertices,
                "faces": raw.faces,
                "group_names": np.asarray(repr([list(g.names) for g in raw.groups])),
                "group_sizes": np.asarray([len(g.faces) for g in raw.groups], dtype=np.int64),
            }

        a = mesh_cache.cached(self.folder, mesh_cache.cache_key("raw", self.digest(path)), compute)
        return mesh_io.RawMesh(path, a["vertices"], a["faces"], _groups(a))

    def repaired(self, path: Path) -> dict[str, NDArray[Any]]:
        """The repaired mesh (``vertices``, ``faces``, ``face_source``, ``note``; ``closed``
        and ``defects``: whether it could be closed, what is left when not, and then
        ``hull_vertices``/``hull_faces``, its convex hull), the file's groups
        (``group_names``, ``group_sizes``) and its triangle count ``n_raw_faces``."""

        def compute() -> dict[str, NDArray[Any]]:
            raw = self.raw(path)
            rep = mesh_io.repair_mesh(raw.vertices, raw.faces, path)
            hull: dict[str, NDArray[Any]] = {}
            if not rep.closed:
                Vh, Fh = mesh_io.convex_solid(rep.vertices, path, rep.defects)
                hull = {"hull_vertices": Vh, "hull_faces": Fh}
            return {
                **hull,
                "vertices": rep.vertices,
                "faces": rep.faces,
                "face_source": rep.face_source,
                "note": np.asarray(rep.note),
                "closed": np.asarray(rep.closed),
                "defects": np.asarray(rep.defects),
                "group_names": np.asarray(repr([list(g.names) for g in raw.groups])),
                "group_sizes": np.asarray([len(g.faces) for g in raw.groups], dtype=np.int64),
                "n_raw_faces": np.asarray(len(raw.faces)),
            }

        key = mesh_cache.cache_key("mesh", self.digest(path), mesh_io.MERGE_TOL)
        return mesh_cache.cached(self.folder, key, compute)

    def hulls(self, cfg: MeshSpec) -> list[Float]:
        """Convex collision pieces in the mesh frame (the spec's ``collision`` mode)."""
        path = cfg.collision_mesh
        what = f"object spec {cfg.spec}: collision_mesh {path}"
        if cfg.collision == "decompose":

            def compute() -> dict[str, NDArray[Any]]:
                a = self.repaired(path)
                hulls = mesh_cache.vhacd_hulls(a["vertices"], a["faces"], cfg.vhacd, what)
                sizes = np.asarray([len(h) for h in hulls])
                return {"points": np.concatenate(hulls), "sizes": sizes}

            key = mesh_cache.cache_key("vhacd", self.digest(path), cfg.vhacd.key())
            h = mesh_cache.cached(self.folder, key, compute)
            return np.split(h["points"], np.cumsum(h["sizes"])[:-1])
        if cfg.collision == "slices":

            def compute_slices() -> dict[str, NDArray[Any]]:
                from taskgrasp_plugins.objects.slices import slice_hulls

                a = self.repaired(path)
                if not bool(a["closed"]):  # cuts need a closed solid: the hull instead
                    hull = a["hull_vertices"]
                    return {"points": hull, "sizes": np.asarray([len(hull)])}
                hulls = slice_hulls(a["vertices"], a["faces"], cfg.slices, what)
                sizes = np.asarray([len(h) for h in hulls])
                return {"points": np.concatenate(hulls), "sizes": sizes}

            key = mesh_cache.cache_key("slices", self.digest(path), cfg.slices)
            h = mesh_cache.cached(self.folder, key, compute_slices)
            return np.split(h["points"], np.cumsum(h["sizes"])[:-1])
        raw = self.raw(path)
        if cfg.collision == "hull":
            return [raw.vertices]
        return [raw.vertices[np.unique(raw.faces[g.faces])] for g in raw.groups]


def _groups(a: dict[str, NDArray[Any]]) -> tuple[mesh_io.MeshGroup, ...]:
    import ast

    names = ast.literal_eval(str(a["group_names"]))
    ends = np.cumsum(a["group_sizes"])
    return tuple(
        mesh_io.MeshGroup(tuple(n), np.arange(e - s, e))
        for n, s, e in zip(names, a["group_sizes"], ends, strict=True)
    )


def _full_rank(points: Float) -> bool:
    try:
        ConvexHull(points)
    except Exception:
        return False
    return True


# --------------------------------------------------------------------------------------------
# Assembly
# --------------------------------------------------------------------------------------------


@dataclass(frozen=True)
class LoadedMesh:
    """An external object with what loading it found.

    Attributes:
        model: the object.
        spec: the checked spec.
        warnings: problems worth a look (empty regions, keypoints off the surface, repairs,
            the centre of mass outside the support); ``taskgrasp-object check`` prints them.
        repair_note: what the mesh repair did (``""``: the file was watertight).
        part_mass_kg: mass per part (empty for uniform density).
        T_obj_mesh: (4, 4) float64 similarity taking mesh-frame points (file units and
            axes) to ``obj``: ``p_obj = T_obj_mesh @ p_mesh`` (its rotation part is scaled).
    """

    model: ObjectModel
    spec: MeshSpec
    warnings: tuple[str, ...]
    repair_note: str
    part_mass_kg: dict[str, float] = field(default_factory=dict)
    T_obj_mesh: Float = field(default_factory=lambda: np.eye(4))


def _densities(cfg: MeshSpec, part_vol_m3: Float | None, vol_m3: float) -> Float:
    """(P,) density per part from the spec's mass keys (module doc)."""
    names = tuple(cfg.module.PART_NAMES)
    rho = np.full(len(names), np.nan)
    if not (cfg.part_density or cfg.part_mass):
        uniform = cfg.density_kg_m3 if cfg.density_kg_m3 is not None else cfg.mass_kg / vol_m3
        return np.full(len(names), uniform)
    assert part_vol_m3 is not None  # invariant: per-part keys imply part volumes
    err = _err_for(cfg.spec)
    for p, d in cfg.part_density.items():
        rho[names.index(p)] = d
    for p, m in cfg.part_mass.items():
        v = part_vol_m3[names.index(p)]
        if v <= 0:
            raise err(f"part_mass_kg.{p}: the part has no volume (no triangle labelled {p!r})")
        rho[names.index(p)] = m / v
    rest = np.isnan(rho)
    rest_vol = float(part_vol_m3[rest].sum())
    if cfg.density_kg_m3 is not None:
        rho[rest] = cfg.density_kg_m3
    elif cfg.mass_kg is not None:
        fixed = float((rho[~rest] * part_vol_m3[~rest]).sum())
        left = cfg.mass_kg - fixed
        if rest_vol <= 1e-15:
            if abs(left) > 1e-3 * cfg.mass_kg:
                raise err(f"mass_kg: {cfg.mass_kg} kg, but the parts' densities and masses give "
                          f"{fixed:.4f} kg; drop mass_kg or make them agree")  # fmt: skip
        elif left <= 0:
            raise err(f"mass_kg: {cfg.mass_kg} kg is less than the {fixed:.4f} kg that "
                      "part_density_kg_m3 / part_mass_kg already give")  # fmt: skip
        else:
            rho[rest] = left / rest_vol
    elif rest_vol > 1e-15:
        missing = [names[i] for i in np.flatnonzero(rest) if part_vol_m3[i] > 0]
        raise err(f"part(s) {missing} have no density or mass: add them to part_density_kg_m3 "
                  "or part_mass_kg, or set mass_kg / density_kg_m3 for the rest")  # fmt: skip
    return np.where(np.isnan(rho), 0.0, rho)


def _transform_moments(
    m: mass_model.PartMoments, s: float, R: Float, t: Float
) -> mass_model.PartMoments:
    """Moments of the image under x' = s R x + t."""
    s3 = s**3
    f = m.first @ R.T * s  # (P, 3): s R f
    vol = s3 * m.volume
    first = s3 * (f + np.outer(m.volume, t))
    second = s3 * (
        s * s * np.einsum("ij,pjk,lk->pil", R, m.second, R)
        + np.einsum("pi,j->pij", f, t)
        + np.einsum("i,pj->pij", t, f)
        + m.volume[:, None, None] * np.outer(t, t)
    )
    return mass_model.PartMoments(vol, first, second)


def _point_triangle_distance(P: Float, tri: Float) -> Float:
    """(N,) distance of each point in P (N, 3) to the nearest of the triangles (T, 3, 3).

    Only triangles whose centroid lies within (nearest centroid + largest centroid-to-corner
    radius) can be nearest, so a KD-tree of centroids picks the few to test exactly.
    """
    from scipy.spatial import cKDTree

    cent = tri.mean(1)
    reach = float(np.linalg.norm(tri - cent[:, None, :], axis=2).max())
    tree = cKDTree(cent)
    d0, _ = tree.query(P)
    out = np.empty(len(P))
    for i, p in enumerate(P):
        t = tri[tree.query_ball_point(p, d0[i] + reach)]
        a, b, c = t[:, 0], t[:, 1], t[:, 2]
        ab, ac, ap = b - a, c - a, p - a
        n = np.cross(ab, ac)
        nn = np.maximum(np.einsum("ij,ij->i", n, n), 1e-300)
        # inside the triangle's prism: the plane distance; else the nearest of its edges
        w_c = np.einsum("ij,ij->i", np.cross(ab, ap), n) / nn
        w_b = np.einsum("ij,ij->i", np.cross(ap, ac), n) / nn
        inside = (w_b >= 0) & (w_c >= 0) & (w_b + w_c <= 1)
        best = np.full(len(t), np.inf)
        best[inside] = (np.abs(np.einsum("ij,ij->i", ap, n)) / np.sqrt(nn))[inside]
        for u, v in ((a, b), (b, c), (c, a)):
            e = v - u
            ee = np.maximum(np.einsum("ij,ij->i", e, e), 1e-300)
            tt = np.clip(np.einsum("ij,ij->i", p - u, e) / ee, 0, 1)
            best = np.minimum(best, np.linalg.norm(p - (u + tt[:, None] * e), axis=1))
        out[i] = best.min()
    return out


def _inside(P: Float, V: Float, F: Int) -> NDArray[np.bool_]:
    """(N,) whether each point lies inside the closed mesh (V, F): Open3D's occupancy, the
    majority of three ray parities. One ray straight up once counted a keypoint on a
    mesh's symmetry plane (a jug's handle, y = 0) as outside: its ray ran along the edges
    there, and crossing two triangles at their shared edge counts twice."""
    import open3d as o3d

    scene = o3d.t.geometry.RaycastingScene()
    scene.add_triangles(
        o3d.core.Tensor(np.asarray(V, np.float32)), o3d.core.Tensor(np.asarray(F, np.uint32))
    )
    occ = scene.compute_occupancy(o3d.core.Tensor(np.asarray(P, np.float32)), nsamples=3)
    return occ.numpy() > 0.5


def _warnings(
    cfg: MeshSpec, model: ObjectModel, caught: dict[str, int], note: str, kp_off: Float
) -> list[str]:
    """The warnings of a load; ``kp_off`` (K,): each keypoint's distance outside the surface
    in metres (0 inside)."""
    out = []
    for key, n in caught.items():
        if n == 0:
            out.append(
                f"{key}: catches no triangle (check its coordinates: mesh frame, mesh units)"
            )
    if note:
        out.append(f"mesh {cfg.mesh.name}: not watertight, repaired: {note}")
    documented = set(OFF_SURFACE_KEYPOINTS.get(cfg.class_name, ())) | set(cfg.off_surface)
    for name, d in zip(model.keypoint_names, kp_off, strict=True):
        if d > KEYPOINT_OFF_SURFACE_WARN_M and name not in documented:
            out.append(f"keypoints.{name}: {1000 * d:.1f} mm outside the surface (more than "
                       f"{1000 * KEYPOINT_OFF_SURFACE_WARN_M:.0f} mm; list it in "
                       "off_surface_keypoints if meant)")  # fmt: skip
    V = model.vertices_obj
    support = V[V[:, 2] < V[:, 2].min() + SUPPORT_BAND_M][:, :2]
    com2 = model.com_obj[:2]
    inside = False
    if len(support) >= 3:
        try:
            h = ConvexHull(support)
            inside = bool(np.all(h.equations[:, :2] @ com2 + h.equations[:, 2] <= 1e-9))
        except Exception:
            inside = False
    if not inside:
        out.append(f"centre of mass {np.round(1000 * model.com_obj, 1).tolist()} mm lies outside "
                   "the support (the vertices within 1 mm of the lowest point): the object "
                   "tips over from its resting pose; see pose_offset: auto")  # fmt: skip
    return out


def check_geometry(cfg: MeshSpec, V0: Float, F0: Int) -> None:
    """Refuse a repaired mesh whose size (after ``units`` and ``scale``) no tray and hand can
    take, or that encloses almost no volume (a flat sheet), naming the file and the numbers."""
    s0 = cfg.units_m * cfg.scale
    extent_m = np.ptp(V0, axis=0) * s0
    size_m = float(extent_m.max())
    where = f"mesh {cfg.mesh}"
    if not MIN_SIZE_M <= size_m <= MAX_SIZE_M:
        raise _err_for(cfg.spec)(
            f"{where}: {size_m:g} m across (extent {np.round(extent_m, 6).tolist()} m with "
            f"units: {cfg.units_m:g} m per unit and scale {cfg.scale:g}); expected "
            f"{MIN_SIZE_M:g} to {MAX_SIZE_M:g} m: check units (m, cm, mm, in) and scale"
        )
    volume_m3 = abs(float(mg.signed_volume(V0, F0))) * s0**3
    diag_m = float(np.linalg.norm(extent_m))
    if volume_m3 < MIN_VOLUME_FRACTION * diag_m**3:
        raise _err_for(cfg.spec)(
            f"{where}: encloses {volume_m3:.3g} m^3, less than {MIN_VOLUME_FRACTION:g} of its "
            f"size cubed ({diag_m:.3g} m): a flat or zero-thickness sheet has no mass or "
            "collision volume; give the part a thickness"
        )


def check_keypoints_near(cfg: MeshSpec, V0: Float, off_mesh: Float, names: tuple[str, ...]) -> None:
    """Refuse a keypoint farther outside the surface than the object is large (1000 m away
    once loaded with a warning); nearer ones outside 5 mm stay warnings (:func:`_warnings`)."""
    diag = float(np.linalg.norm(np.ptp(V0, axis=0)))
    s0 = cfg.units_m * cfg.scale
    for name, d in zip(names, off_mesh, strict=True):
        if not d <= diag:  # NaN fails too
            raise _err_for(cfg.spec)(
                f"keypoints.{name}: {d * s0:.4g} m outside the surface of mesh {cfg.mesh.name}, "
                f"more than the object's size ({diag * s0:.3g} m across); expected a point on "
                "or near the mesh, in the mesh frame and mesh units"
            )


def auto_pose(cfg: MeshSpec, V0: Float, F0: Int, com_in: Float | None = None) -> Float:
    """``T_obj_in`` (4, 4) that ``pose_offset: auto`` applies after units, up axis and scale
    (:func:`frames.class_frame` on the repaired mesh ``V0, F0`` in file units; ``com_in`` is
    the centre of mass after units, up axis and scale, default: uniform density)."""
    from taskgrasp_plugins.objects.frames import class_frame

    s0 = cfg.units_m * cfg.scale
    R_up = up_rotation(cfg.up_axis)
    kin = {k: (v * s0) @ R_up.T for k, v in cfg.keypoints.items()}
    try:
        return class_frame((V0 * s0) @ R_up.T, F0, cfg.class_name, kin, com_in)
    except Exception as exc:
        raise _err_for(cfg.spec)(f"pose_offset: auto: {exc}") from None


def repaired_mesh(cfg: MeshSpec) -> tuple[Float, Int]:
    """The repaired render mesh of a spec (file units and axes), through the cache."""
    a = _Files(mesh_cache.cache_dir(cfg.cache_dir)).repaired(cfg.mesh)
    return a["vertices"], a["faces"]


def load(spec: str | os.PathLike[str], scale: float = 1.0, instance: str = "") -> LoadedMesh:
    """Load a spec into a :class:`LoadedMesh` (the model and its warnings)."""
    from taskgrasp_plugins.objects.params import check_scale

    s_user = check_scale(scale, "mesh")
    cfg = load_spec(spec)
    err = _err_for(cfg.spec)
    folder = mesh_cache.cache_dir(cfg.cache_dir)
    mod = cfg.module
    names = tuple(mod.PART_NAMES)
    files = _Files(folder)
    try:
        a = files.repaired(cfg.mesh)
    except ConfigError as exc:
        raise err(f"mesh: {exc}") from None
    V0, F0, src = a["vertices"], a["faces"], a["face_source"]
    note = str(a["note"])
    closed = bool(a["closed"])
    # The solid that carries mass and decides inside/outside: the repaired mesh, or for a
    # mesh that cannot be closed its convex hull (then, below, the union of its collision
    # pieces); V0, F0 stay the surface that is rendered, labelled and touched.
    Vs, Fs = (V0, F0) if closed else (a["hull_vertices"], a["hull_faces"])
    # Size, volume and keypoints are checked here, before the collision step: V-HACD on a
    # mesh in the wrong units or a flat sheet is what runs for minutes.
    check_geometry(cfg, Vs, Fs)
    kp_mesh = np.array([cfg.keypoints[k] for k in mod.KEYPOINT_NAMES])

    def off_surface() -> dict[str, NDArray[Any]]:
        d = _point_triangle_distance(kp_mesh, V0[F0])
        return {"outside": np.where(_inside(kp_mesh, Vs, Fs), 0.0, d)}

    key = mesh_cache.cache_key("keypoints", files.digest(cfg.mesh), mesh_io.MERGE_TOL, kp_mesh)
    kp_off_mesh = mesh_cache.cached(folder, key, off_surface)["outside"]
    check_keypoints_near(cfg, V0, kp_off_mesh, tuple(mod.KEYPOINT_NAMES))
    per_vertex = cfg.parts.labels_file is not None and cfg.parts.labels_per == "vertex"
    lab = regions.label_faces(
        err, int(a["n_raw_faces"]), _groups(a), cfg.parts, names, V0[F0].mean(1), src,
        files.raw(cfg.mesh) if per_vertex else None,
    )  # fmt: skip
    labels = lab.face_parts
    try:
        hulls = [h for h in files.hulls(cfg) if len(h) >= 4 and _full_rank(h)]
    except ConfigError as exc:
        if str(exc).startswith("object spec"):
            raise
        raise err(f"collision_mesh: {exc}") from None
    if not hulls:
        raise err(f"collision ({cfg.collision}): no convex piece with volume")
    fallback = ""
    if not closed:
        try:
            Vs, Fs = mesh_io.convex_union(hulls, cfg.mesh, str(a["defects"]))
        except ConfigError as exc:
            raise err(f"mesh: {exc}") from None
        how = "one convex hull" if cfg.collision == "slices" else f"collision: {cfg.collision}"
        fallback = (
            f"mesh {cfg.mesh}: {a['defects']}; its mass, centre of mass "
            f"and inertia come from the union of its {len(hulls)} convex collision piece(s) "
            f"({how}), {abs(mg.signed_volume(Vs, Fs)) * (cfg.units_m * cfg.scale) ** 3:.4g} m^3"
        )

    # Mass first, in the "in" frame (file points x metres-per-unit, up axis turned to z; no
    # pose, no user scale): densities are the object's own, and pose_offset: auto needs the COM.
    s0 = cfg.units_m * cfg.scale
    R_up = up_rotation(cfg.up_axis)
    V_in = (Vs * s0) @ R_up.T
    exact_in = mg.mesh_moments(V_in, Fs)
    vol_in = exact_in[0]
    moments = None
    if cfg.part_density or cfg.part_mass:

        def compute() -> dict[str, NDArray[Any]]:
            surface = None if closed else (V0, F0)
            m = mass_model.part_moments(Vs, Fs, labels, len(names), surface=surface)
            return {"volume": m.volume, "first": m.first, "second": m.second}

        key = mesh_cache.cache_key(
            "moments", files.digest(cfg.mesh), mesh_io.MERGE_TOL, labels, mass_model.GRID_CELLS,
            Vs,
        )  # fmt: skip
        mm = mesh_cache.cached(folder, key, compute)
        m = _transform_moments(
            mass_model.PartMoments(mm["volume"], mm["first"], mm["second"]), s0, R_up, np.zeros(3)
        )
        k = vol_in / max(float(m.volume.sum()), 1e-300)  # the grid's volume -> the exact one
        moments = mass_model.PartMoments(k * m.volume, k * m.first, k * m.second)
    rho = _densities(cfg, None if moments is None else moments.volume, vol_in)
    com_in = None if cfg.com is None else (cfg.com * s0) @ R_up.T
    mp = mass_model.mass_properties(V_in, Fs, moments, names, rho, com_in, exact_in)

    # T_obj_mesh = lift o user scale o pose o up axis o units
    if cfg.pose_auto:
        T_pose = auto_pose(cfg, Vs, Fs, mp.com)
    else:
        T_pose = np.eye(4)
        T_pose[:3, :3] = regions.rpy_matrix(cfg.rpy)
        T_pose[:3, 3] = cfg.xyz
    Rp = T_pose[:3, :3]
    R = Rp @ R_up
    s = s0 * s_user
    t = T_pose[:3, 3] * s_user
    t = t + np.array([0.0, 0.0, -float(((V0 * s) @ R.T + t)[:, 2].min())])

    def tf(x: Any) -> Float:
        return (np.asarray(x, dtype=np.float64) * s) @ R.T + t

    V = tf(V0)
    mass_kg = mp.mass_kg * s_user**3
    com = (mp.com * s_user) @ Rp.T + t
    inertia = s_user**5 * (Rp @ mp.inertia @ Rp.T)
    part_mass = {k: v * s_user**3 for k, v in mp.part_mass_kg.items()}
    rgba = getattr(mod, "PART_RGBA", {})
    model = ObjectModel(
        class_name=cfg.class_name,
        instance=instance or cfg.name,
        vertices_obj=V,
        faces=F0,
        part_names=names,
        face_parts=labels,
        keypoint_names=tuple(mod.KEYPOINT_NAMES),
        keypoints_obj=np.array([tf(cfg.keypoints[k]) for k in mod.KEYPOINT_NAMES]),
        keypoint_links=tuple(mod.KEYPOINT_LINKS),
        collision_hulls=tuple(tf(h) for h in hulls),
        hull_friction=np.full(len(hulls), cfg.friction),
        mass_kg=mass_kg,
        com_obj=com,
        inertia_obj=inertia,
        part_rgba=np.array([rgba.get(n, (0.6, 0.6, 0.6, 1.0)) for n in names]),
    )
    kp_off = kp_off_mesh * s  # keypoints off the surface, metres
    warnings = _warnings(cfg, model, dict(lab.caught), note, kp_off)
    if fallback:
        warnings.insert(0, fallback)
    T = np.eye(4)
    T[:3, :3] = s * R
    T[:3, 3] = t
    return LoadedMesh(model, cfg, tuple(warnings), note, part_mass, T)


def load_mesh_object(
    *, spec: str, scale: float = 1.0, instance: str = "", seed: int = 0
) -> ObjectModel:
    """Object from a spec file (module doc). ``scale`` multiplies the spec's own scale.

    ``instance`` renames the instance (default: the spec's ``name``, else the file's stem);
    ``seed`` is accepted for a uniform factory signature and ignored (an external mesh has
    one instance). Warnings (``LoadedMesh.warnings``) are logged.
    """
    loaded = load(spec, scale=scale, instance=instance)
    for w in loaded.warnings:
        log.warning("object spec %s: %s", loaded.spec.spec, w)
    return loaded.model
