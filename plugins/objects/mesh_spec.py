"""External meshes as objects: a small YAML spec -> :class:`ObjectModel`.

Spec keys (paths are relative to the spec file; ``pybullet_data://`` resolves to
``pybullet_data.getDataPath()``)::

    class: cup                      # one of the generated classes (keypoints/parts/tasks)
    mesh: pybullet_data://objects/mug.obj
    collision_mesh: mesh.obj        # optional; default: the render mesh
    collision: decompose            # decompose (V-HACD) | hull | pieces (one hull per body)
    scale: 1.0                      # mesh units -> metres
    pose_offset: {xyz: [0, 0, 0], rpy: [0, 0, 0]}   # T_obj_mesh (after scaling), radians
    keypoints: {top: [x, y, z], ...}                 # mesh frame, mesh units
    parts:
      default: body
      regions:                      # later regions win
        - {part: rim, box: {min: [x, y, z], max: [x, y, z]}}
        - {part: cup_handle, sphere: {center: [x, y, z], radius: r}}
    mass_kg: 0.3
    friction: 0.5

The object is shifted so its lowest point is at z = 0. A render mesh that is not watertight
is repaired (vertices merged, boundary loops closed by fans); if that fails, loading fails.
"""

from __future__ import annotations

import functools
import importlib
import math
import os
import subprocess
import sys
import tempfile
from pathlib import Path
from typing import Any

import numpy as np
import yaml
from numpy.typing import NDArray
from scipy.spatial import ConvexHull

from taskgrasp_core.errors import ConfigError, InputError
from taskgrasp_core.types import ObjectModel
from taskgrasp_plugins.objects import meshing as mg

Float = NDArray[np.float64]
CLASS_MODULES = {
    c: f"taskgrasp_plugins.objects.{c}"
    for c in ("screwdriver", "cup", "hammer", "brush", "dustpan", "spoon")
}
REQUIRED = ("class", "mesh", "keypoints", "parts", "mass_kg")
OPTIONAL = ("collision_mesh", "collision", "scale", "pose_offset", "friction", "name")
COLLISION_MODES = ("decompose", "hull", "pieces")


def _err(spec: Path, msg: str) -> ConfigError:
    return ConfigError(f"object spec {spec}: {msg}")


def _resolve(spec: Path, value: Any, key: str) -> Path:
    if not isinstance(value, str) or not value:
        raise _err(spec, f"{key}: expected a path string, got {value!r}")
    if value.startswith("pybullet_data://"):
        import pybullet_data

        path = Path(pybullet_data.getDataPath()) / value[len("pybullet_data://") :]
    else:
        path = Path(value) if os.path.isabs(value) else spec.parent / value
    if not path.is_file():
        raise _err(spec, f"{key}: file not found: {path}")
    return path


def _vec(spec: Path, value: Any, key: str, n: int = 3) -> Float:
    ok = isinstance(value, list | tuple) and len(value) == n
    ok = ok and all(isinstance(v, int | float) and not isinstance(v, bool) for v in value)
    if not ok or not all(math.isfinite(float(v)) for v in value):
        raise _err(spec, f"{key}: expected a list of {n} numbers, got {value!r}")
    return np.asarray(value, dtype=np.float64)


def _number(spec: Path, value: Any, key: str, positive: bool = True) -> float:
    if isinstance(value, bool) or not isinstance(value, int | float) or not math.isfinite(value):
        raise _err(spec, f"{key}: expected a number, got {value!r}")
    if positive and value <= 0:
        raise _err(spec, f"{key}: expected a positive number, got {value!r}")
    return float(value)


def read_obj(path: Path) -> tuple[Float, NDArray[np.int64], list[NDArray[np.int64]]]:
    """Vertices, triangles and the triangle indices of each ``o``/``g`` group of an OBJ."""
    verts: list[list[float]] = []
    faces: list[list[int]] = []
    groups: list[list[int]] = [[]]
    for line in path.read_text().splitlines():
        tok = line.split()
        if not tok:
            continue
        if tok[0] == "v":
            verts.append([float(t) for t in tok[1:4]])
        elif tok[0] == "f":
            idx = [int(t.split("/")[0]) for t in tok[1:]]
            idx = [i - 1 if i > 0 else len(verts) + i for i in idx]
            for k in range(1, len(idx) - 1):
                groups[-1].append(len(faces))
                faces.append([idx[0], idx[k], idx[k + 1]])
        elif tok[0] in ("o", "g") and groups[-1]:
            groups.append([])
    if not verts or not faces:
        raise InputError(f"{path}: no vertices or faces in the OBJ file")
    return (
        np.asarray(verts, dtype=np.float64),
        np.asarray(faces, dtype=np.int64),
        [np.asarray(g, dtype=np.int64) for g in groups if g],
    )


def repair_watertight(V: Float, F: NDArray[np.int64]) -> tuple[Float, NDArray[np.int64], str]:
    """Merge duplicate vertices, drop degenerate faces, close boundary loops with fans.

    Returns the mesh and a note saying what was done ("" if it was already watertight).
    """
    key = np.round(V / 1e-7).astype(np.int64)
    _, first, inv = np.unique(key, axis=0, return_index=True, return_inverse=True)
    V = V[first]
    F = inv.ravel()[F]
    F = F[(F[:, 0] != F[:, 1]) & (F[:, 1] != F[:, 2]) & (F[:, 0] != F[:, 2])]
    F = np.unique(F, axis=0)
    notes = []
    half = {(int(a), int(b)) for a, b in F[:, [0, 1, 1, 2, 2, 0]].reshape(-1, 2)}
    boundary = [(a, b) for a, b in half if (b, a) not in half]
    if boundary:
        nxt = dict(boundary)
        new_faces, new_verts = [], []
        while nxt:
            start, cur = next(iter(nxt.items()))
            loop = [start]
            del nxt[start]
            while cur != start and cur in nxt:
                loop.append(cur)
                cur = nxt.pop(cur)
            c = len(V) + len(new_verts)
            new_verts.append(V[loop].mean(0))
            for i in range(len(loop)):
                a, b = loop[i], loop[(i + 1) % len(loop)]
                new_faces.append((b, a, c))  # opposite to the boundary half-edge
        V = np.concatenate([V, np.asarray(new_verts)])
        F = np.concatenate([F, np.asarray(new_faces, dtype=np.int64)])
        notes.append(f"closed {len(new_verts)} boundary loop(s) ({len(boundary)} open edges)")
    if mg.signed_volume(V, F) < 0:
        F = F[:, ::-1]
        notes.append("flipped faces to point outward")
    return V, F, "; ".join(notes)


def vhacd_hulls(V: Float, F: NDArray[np.int64]) -> list[Float]:
    """Convex decomposition with V-HACD (shipped with pybullet), run in a subprocess.

    A subprocess keeps V-HACD's console output out of ours; files live in a temp dir.
    """
    with tempfile.TemporaryDirectory() as tmp:
        src, dst, log = (os.path.join(tmp, n) for n in ("in.obj", "out.obj", "log.txt"))
        with open(src, "w") as fh:
            fh.writelines(f"v {x:.9g} {y:.9g} {z:.9g}\n" for x, y, z in V)
            fh.writelines(f"f {a + 1} {b + 1} {c + 1}\n" for a, b, c in F)
        code = (
            "import pybullet as p, sys; p.vhacd(sys.argv[1], sys.argv[2], sys.argv[3], "
            "resolution=200000, concavity=0.0001, maxNumVerticesPerCH=32, "
            "minVolumePerCH=0.00001)"
        )
        subprocess.run([sys.executable, "-c", code, src, dst, log], check=True, capture_output=True)
        Vh, Fh, groups = read_obj(Path(dst))
    return [Vh[np.unique(Fh[g])] for g in groups]


@functools.lru_cache(maxsize=16)
def _cached_vhacd(path: str, mtime_ns: int) -> tuple[Float, ...]:
    """V-HACD is slow (seconds): decompose each collision file once per process."""
    Vc, Fc, _ = read_obj(Path(path))
    Vc, Fc, _ = repair_watertight(Vc, Fc)  # V-HACD voxelises closed surfaces best
    return tuple(vhacd_hulls(Vc, Fc))


def _rpy_matrix(rpy: Float) -> Float:
    r, p, y = rpy
    Rx = np.array([[1, 0, 0], [0, math.cos(r), -math.sin(r)], [0, math.sin(r), math.cos(r)]])
    Ry = np.array([[math.cos(p), 0, math.sin(p)], [0, 1, 0], [-math.sin(p), 0, math.cos(p)]])
    Rz = np.array([[math.cos(y), -math.sin(y), 0], [math.sin(y), math.cos(y), 0], [0, 0, 1]])
    return Rz @ Ry @ Rx


def load_spec(path: str | os.PathLike[str]) -> dict[str, Any]:
    """Read and validate a spec file; returns the checked mapping (paths resolved)."""
    spec = Path(path)
    if not spec.is_file():
        raise ConfigError(f"object spec: file not found: {spec}")
    try:
        raw = yaml.safe_load(spec.read_text())
    except yaml.YAMLError as exc:
        raise _err(spec, f"not valid YAML: {exc}") from None
    if not isinstance(raw, dict):
        raise _err(spec, f"expected a mapping at the top level, got {type(raw).__name__}")
    missing = [k for k in REQUIRED if k not in raw]
    if missing:
        raise _err(spec, f"missing required key(s) {missing}; required: {list(REQUIRED)}")
    unknown = sorted(set(raw) - set(REQUIRED) - set(OPTIONAL))
    if unknown:
        raise _err(spec, f"unknown key(s) {unknown}; valid: {[*REQUIRED, *OPTIONAL]}")
    cls_name = raw["class"]
    if cls_name not in CLASS_MODULES:
        raise _err(spec, f"class: unknown class {cls_name!r}; valid: {sorted(CLASS_MODULES)}")
    mod = importlib.import_module(CLASS_MODULES[cls_name])
    out: dict[str, Any] = {"spec": spec, "class": cls_name, "module": mod}
    out["mesh"] = _resolve(spec, raw["mesh"], "mesh")
    out["collision_mesh"] = (
        _resolve(spec, raw["collision_mesh"], "collision_mesh")
        if raw.get("collision_mesh") is not None
        else out["mesh"]
    )
    mode = raw.get("collision", "decompose")
    if mode not in COLLISION_MODES:
        raise _err(spec, f"collision: expected one of {COLLISION_MODES}, got {mode!r}")
    out["collision"] = mode
    out["scale"] = _number(spec, raw.get("scale", 1.0), "scale")
    pose = raw.get("pose_offset", {}) or {}
    if not isinstance(pose, dict) or set(pose) - {"xyz", "rpy"}:
        raise _err(spec, f"pose_offset: expected a mapping with keys xyz, rpy; got {pose!r}")
    out["xyz"] = _vec(spec, pose.get("xyz", [0, 0, 0]), "pose_offset.xyz")
    out["rpy"] = _vec(spec, pose.get("rpy", [0, 0, 0]), "pose_offset.rpy")
    kps = raw["keypoints"]
    want = tuple(mod.KEYPOINT_NAMES)
    if not isinstance(kps, dict) or set(kps) != set(want):
        got = sorted(kps) if isinstance(kps, dict) else kps
        raise _err(spec, f"keypoints: class {cls_name} needs exactly {list(want)}, got {got}")
    out["keypoints"] = {k: _vec(spec, kps[k], f"keypoints.{k}") for k in want}
    parts = raw["parts"]
    if not isinstance(parts, dict) or "default" not in parts:
        raise _err(spec, "parts: expected a mapping with 'default' and optional 'regions'")
    valid_parts = tuple(mod.PART_NAMES)
    if parts["default"] not in valid_parts:
        raise _err(spec, f"parts.default: {parts['default']!r} is not a {cls_name} part; "
                   f"valid: {list(valid_parts)}")  # fmt: skip
    regions = []
    for i, reg in enumerate(parts.get("regions", []) or []):
        key = f"parts.regions[{i}]"
        if not isinstance(reg, dict) or "part" not in reg:
            raise _err(spec, f"{key}: expected a mapping with 'part' and 'box' or 'sphere'")
        if reg["part"] not in valid_parts:
            raise _err(spec, f"{key}.part: {reg['part']!r} is not a {cls_name} part; valid: "
                       f"{list(valid_parts)}")  # fmt: skip
        if "box" in reg:
            b = reg["box"]
            if not isinstance(b, dict):
                raise _err(spec, f"{key}.box: expected a mapping with min, max")
            regions.append((reg["part"], "box", _vec(spec, b.get("min"), f"{key}.box.min"),
                            _vec(spec, b.get("max"), f"{key}.box.max")))  # fmt: skip
        elif "sphere" in reg:
            s = reg["sphere"]
            if not isinstance(s, dict):
                raise _err(spec, f"{key}.sphere: expected a mapping with center, radius")
            centre = _vec(spec, s.get("center"), f"{key}.sphere.center")
            radius = _number(spec, s.get("radius"), f"{key}.sphere.radius")
            regions.append((reg["part"], "sphere", centre, radius))
        else:
            raise _err(spec, f"{key}: expected 'box' or 'sphere'")
    out["default_part"] = parts["default"]
    out["regions"] = regions
    out["mass_kg"] = _number(spec, raw["mass_kg"], "mass_kg")
    out["friction"] = _number(spec, raw.get("friction", 0.5), "friction")
    name = raw.get("name", spec.stem)
    if not isinstance(name, str):
        raise _err(spec, f"name: expected a string, got {name!r}")
    out["name"] = name
    return out


def load_mesh_object(
    *, spec: str, scale: float = 1.0, instance: str = "", seed: int = 0
) -> ObjectModel:
    """Object from a spec file (module doc). ``scale`` multiplies the spec's own scale.

    ``instance`` (optional) renames the instance; ``seed`` is accepted for a uniform factory
    signature and ignored (an external mesh has one instance).
    """
    from taskgrasp_plugins.objects.params import check_scale

    s_user = check_scale(scale, "mesh")
    cfg = load_spec(spec)
    mod = cfg["module"]
    V0, F0, _ = read_obj(cfg["mesh"])
    V0, F0, note = repair_watertight(V0, F0)
    # labels by region, in the mesh frame
    names = tuple(mod.PART_NAMES)
    cent = V0[F0].mean(1)
    labels = np.full(len(F0), names.index(cfg["default_part"]), dtype=np.int64)
    for part, kind, a, b in cfg["regions"]:
        if kind == "box":
            m = np.all((cent >= a) & (cent <= b), axis=1)
        else:
            m = np.linalg.norm(cent - a, axis=1) <= b
        labels[m] = names.index(part)
    if cfg["collision"] == "hull":
        Vc, _, _ = read_obj(cfg["collision_mesh"])
        hulls = [Vc]
    elif cfg["collision"] == "pieces":
        Vc, Fc, groups = read_obj(cfg["collision_mesh"])
        hulls = [Vc[np.unique(Fc[g])] for g in groups]
    else:
        cm = cfg["collision_mesh"]
        hulls = list(_cached_vhacd(str(cm), cm.stat().st_mtime_ns))
    hulls = [h for h in hulls if len(h) >= 4 and _full_rank(h)]

    sc = cfg["scale"] * s_user
    R = _rpy_matrix(cfg["rpy"])

    def tf(x: Any) -> Float:
        return (np.asarray(x, dtype=np.float64) * sc) @ R.T + cfg["xyz"] * s_user

    V = tf(V0)
    dz = np.array([0.0, 0.0, -V[:, 2].min()])
    vol, first, second = mg.mesh_moments(V, F0)
    rho = cfg["mass_kg"] * s_user**3 / vol
    mass, com, inertia = mg.mass_properties([(V, F0, rho)])
    rgba = getattr(mod, "PART_RGBA", {})
    model = ObjectModel(
        class_name=cfg["class"],
        instance=instance or cfg["name"],
        vertices_obj=V + dz,
        faces=F0,
        part_names=names,
        face_parts=labels,
        keypoint_names=tuple(mod.KEYPOINT_NAMES),
        keypoints_obj=np.array([tf(cfg["keypoints"][k]) + dz for k in mod.KEYPOINT_NAMES]),
        keypoint_links=tuple(mod.KEYPOINT_LINKS),
        collision_hulls=tuple(tf(h) + dz for h in hulls),
        hull_friction=np.full(len(hulls), cfg["friction"]),
        mass_kg=mass,
        com_obj=com + dz,
        inertia_obj=inertia,
        part_rgba=np.array([rgba.get(n, (0.6, 0.6, 0.6, 1.0)) for n in names]),
    )
    object.__setattr__(model, "_repair_note", note)  # for reports; not part of the contract
    return model


def _full_rank(points: Float) -> bool:
    try:
        ConvexHull(points)
    except Exception:
        return False
    return True
