"""Part labels of an external mesh: regions that follow the object, label files, groups.

A spec's ``parts`` mapping (coordinates in the mesh frame and units, like the keypoints)::

    parts:
      default: handle                        # every triangle not claimed below
      groups: {head_mat: head, claw: claw}   # OBJ groups/objects/materials, GLB nodes/meshes/
                                             # materials -> part
      labels: {file: labels.txt, per: face}  # one part name per line, per face or per vertex
      regions:                               # tested on triangle centroids; later ones win
        - {part: head, box: {min: [x, y, z], max: [x, y, z]}}                  # axis-aligned
        - {part: head, box: {size: [a, b, c], pose: {xyz: [x, y, z], rpy: [r, p, y]}}}
        - {part: rim, sphere: {center: [x, y, z], radius: r}}
        - {part: head, slab: {origin: [x, y, z], direction: [dx, dy, dz], intervals: [[s0, s1]]}}

Precedence: default, then groups, then the label file, then the regions in order. An oriented
box's ``pose`` is ``T_mesh_box`` (rpy in radians, extrinsic x-y-z, as ``pose_offset``); the box
spans ``±size/2`` about it. A slab keeps the triangles whose centroid ``c`` has
``s0 <= (c - origin) . d <= s1`` for one of its intervals, ``d`` the unit direction: cuts
along a tool's axis, in mesh units from a point such as the butt.
"""

from __future__ import annotations

import math
from collections.abc import Callable, Mapping, Sequence
from dataclasses import dataclass
from pathlib import Path
from typing import Any

import numpy as np
from numpy.typing import NDArray

from taskgrasp_core.errors import ConfigError
from taskgrasp_plugins.objects.mesh_io import MeshGroup, RawMesh

Float = NDArray[np.float64]
Int = NDArray[np.int64]
Err = Callable[[str], ConfigError]


def rpy_matrix(rpy: Sequence[float]) -> Float:
    """R = Rz(yaw) Ry(pitch) Rx(roll) (extrinsic x, then y, then z), radians."""
    r, p, y = (float(v) for v in rpy)
    Rx = np.array([[1, 0, 0], [0, math.cos(r), -math.sin(r)], [0, math.sin(r), math.cos(r)]])
    Ry = np.array([[math.cos(p), 0, math.sin(p)], [0, 1, 0], [-math.sin(p), 0, math.cos(p)]])
    Rz = np.array([[math.cos(y), -math.sin(y), 0], [math.sin(y), math.cos(y), 0], [0, 0, 1]])
    return Rz @ Ry @ Rx


def vec(err: Err, value: Any, key: str, n: int = 3) -> Float:
    """``value`` as n finite numbers, else ConfigError naming ``key``."""
    ok = isinstance(value, list | tuple) and len(value) == n
    ok = ok and all(isinstance(v, int | float) and not isinstance(v, bool) for v in value)
    if not ok or not all(math.isfinite(float(v)) for v in value):
        raise err(f"{key}: expected a list of {n} numbers, got {value!r}")
    return np.asarray(value, dtype=np.float64)


def number(err: Err, value: Any, key: str, positive: bool = True) -> float:
    """``value`` as a finite (positive) number, else ConfigError naming ``key``."""
    if isinstance(value, bool) or not isinstance(value, int | float) or not math.isfinite(value):
        raise err(f"{key}: expected a number, got {value!r}")
    if positive and value <= 0:
        raise err(f"{key}: expected a positive number, got {value!r}")
    return float(value)


def mapping(err: Err, value: Any, key: str, allowed: Sequence[str]) -> Mapping[str, Any]:
    """``value`` as a mapping with keys among ``allowed``, else ConfigError naming ``key``."""
    if not isinstance(value, dict):
        raise err(f"{key}: expected a mapping with keys {list(allowed)}, got {value!r}")
    extra = sorted(set(value) - set(allowed))
    if extra:
        raise err(f"{key}: unknown key(s) {extra}; valid: {list(allowed)}")
    return value


@dataclass(frozen=True)
class Region:
    """One region of ``parts.regions``: a part and a point test in the mesh frame."""

    part: str
    kind: str  # "box", "sphere" or "slab"
    key: str  # its config key, e.g. "parts.regions[2]"
    params: Mapping[str, Any]

    def contains(self, points: Float) -> NDArray[np.bool_]:
        """(N,) mask of the (N, 3) points inside the region."""
        p = self.params
        if self.kind == "box":
            local = (points - p["xyz"]) @ p["R"]  # R^T (x - t), as row vectors
            return np.all(np.abs(local) <= 0.5 * p["size"], axis=1)
        if self.kind == "sphere":
            return np.linalg.norm(points - p["center"], axis=1) <= p["radius"]
        s = (points - p["origin"]) @ p["direction"]
        mask = np.zeros(len(points), dtype=bool)
        for lo, hi in p["intervals"]:
            mask |= (s >= lo) & (s <= hi)
        return mask


def parse_region(
    err: Err, reg: Any, key: str, valid_parts: Sequence[str], cls: str = "this class's"
) -> Region:
    """One entry of ``parts.regions`` (module doc)."""
    kinds = ("box", "sphere", "slab")
    if not isinstance(reg, dict) or "part" not in reg:
        raise err(f"{key}: expected a mapping with 'part' and one of {list(kinds)}")
    if reg["part"] not in valid_parts:
        raise err(f"{key}.part: {reg['part']!r} is not a {cls} part; valid: "
                  f"{list(valid_parts)}")  # fmt: skip
    shape = [k for k in reg if k != "part"]
    if len(shape) != 1 or shape[0] not in kinds:
        raise err(f"{key}: expected exactly one of {list(kinds)} besides 'part', got {shape}")
    kind = shape[0]
    body = reg[kind]
    if kind == "box":
        if isinstance(body, dict) and "min" in body:
            b = mapping(err, body, f"{key}.box", ("min", "max"))
            lo, hi = (
                vec(err, b.get("min"), f"{key}.box.min"),
                vec(err, b.get("max"), f"{key}.box.max"),
            )
            if np.any(hi < lo):
                raise err(f"{key}.box: max {hi.tolist()} is below min {lo.tolist()}")
            params = {"xyz": 0.5 * (lo + hi), "R": np.eye(3), "size": hi - lo}
        else:
            b = mapping(err, body, f"{key}.box", ("size", "pose"))
            size = vec(err, b.get("size"), f"{key}.box.size")
            if np.any(size <= 0):
                raise err(f"{key}.box.size: expected positive sizes, got {size.tolist()}")
            pose = mapping(err, b.get("pose") or {}, f"{key}.box.pose", ("xyz", "rpy"))
            params = {
                "xyz": vec(err, pose.get("xyz", [0, 0, 0]), f"{key}.box.pose.xyz"),
                "R": rpy_matrix(vec(err, pose.get("rpy", [0, 0, 0]), f"{key}.box.pose.rpy")),
                "size": size,
            }
    elif kind == "sphere":
        b = mapping(err, body, f"{key}.sphere", ("center", "radius"))
        params = {
            "center": vec(err, b.get("center"), f"{key}.sphere.center"),
            "radius": number(err, b.get("radius"), f"{key}.sphere.radius"),
        }
    else:
        b = mapping(err, body, f"{key}.slab", ("origin", "direction", "intervals"))
        d = vec(err, b.get("direction"), f"{key}.slab.direction")
        if np.linalg.norm(d) < 1e-12:
            raise err(f"{key}.slab.direction: must not be zero")
        iv = b.get("intervals")
        if not isinstance(iv, list) or not iv:
            raise err(f"{key}.slab.intervals: expected a list of [from, to] pairs, got {iv!r}")
        intervals = []
        for j, pair in enumerate(iv):
            lo, hi = vec(err, pair, f"{key}.slab.intervals[{j}]", n=2)
            if hi < lo:
                raise err(f"{key}.slab.intervals[{j}]: 'to' {hi} is below 'from' {lo}")
            intervals.append((float(lo), float(hi)))
        params = {
            "origin": vec(err, b.get("origin"), f"{key}.slab.origin"),
            "direction": d / np.linalg.norm(d),
            "intervals": tuple(intervals),
        }
    return Region(reg["part"], kind, key, params)


@dataclass(frozen=True)
class PartsSpec:
    """The checked ``parts`` mapping of a spec."""

    default: str
    groups: Mapping[str, str]
    labels_file: Path | None
    labels_per: str
    regions: tuple[Region, ...]


def parse_parts(
    err: Err, spec_dir: Path, parts: Any, valid_parts: Sequence[str], cls: str = "this class's"
) -> PartsSpec:
    """Check a spec's ``parts`` mapping (module doc) against the class's part names (``cls``
    names the class in messages: "'blade' is not a brush part")."""
    if not isinstance(parts, dict) or "default" not in parts:
        raise err("parts: expected a mapping with 'default' and optional 'groups', 'labels', "
                  "'regions'")  # fmt: skip
    mapping(err, parts, "parts", ("default", "groups", "labels", "regions"))
    if parts["default"] not in valid_parts:
        raise err(f"parts.default: {parts['default']!r} is not a {cls} part; "
                  f"valid: {list(valid_parts)}")  # fmt: skip
    groups = parts.get("groups") or {}
    if not isinstance(groups, dict):
        raise err(f"parts.groups: expected a mapping of group name to part, got {groups!r}")
    for g, part in groups.items():
        if part not in valid_parts:
            raise err(f"parts.groups.{g}: {part!r} is not a {cls} part; valid: "
                      f"{list(valid_parts)}")  # fmt: skip
    labels_file, per = None, "face"
    if parts.get("labels") is not None:
        lab = mapping(err, parts["labels"], "parts.labels", ("file", "per"))
        f = lab.get("file")
        if not isinstance(f, str) or not f:
            raise err(f"parts.labels.file: expected a path string, got {f!r}")
        labels_file = Path(f) if Path(f).is_absolute() else spec_dir / f
        if not labels_file.is_file():
            raise err(f"parts.labels.file: file not found: {labels_file}")
        per = lab.get("per", "face")
        if per not in ("face", "vertex"):
            raise err(f"parts.labels.per: expected 'face' or 'vertex', got {per!r}")
    regs = parts.get("regions") or []
    if not isinstance(regs, list):
        raise err(f"parts.regions: expected a list, got {regs!r}")
    regions = tuple(
        parse_region(err, r, f"parts.regions[{i}]", valid_parts, cls) for i, r in enumerate(regs)
    )
    return PartsSpec(str(parts["default"]), dict(groups), labels_file, per, regions)


def read_label_file(err: Err, path: Path, n: int, what: str, valid_parts: Sequence[str]) -> Int:
    """(n,) part indices from a text file: one part name (or index) per line, ``#`` comments."""
    try:
        lines = [ln.split("#", 1)[0].strip() for ln in path.read_text().splitlines()]
    except (OSError, UnicodeDecodeError) as exc:
        raise err(f"parts.labels.file: cannot read {path}: {exc}") from None
    lines = [ln for ln in lines if ln]
    if len(lines) != n:
        raise err(f"parts.labels.file: {path} has {len(lines)} labels, the mesh has {n} {what}")
    out = np.empty(n, dtype=np.int64)
    for i, ln in enumerate(lines):
        if ln in valid_parts:
            out[i] = valid_parts.index(ln)
        elif ln.isdigit() and int(ln) < len(valid_parts):
            out[i] = int(ln)
        else:
            raise err(f"parts.labels.file: {path} line {i + 1}: {ln!r} is not a part; valid: "
                      f"{list(valid_parts)} or their indices")  # fmt: skip
    return out


@dataclass(frozen=True)
class Labelling:
    """Part labels of the input triangles and what each labelling rule caught.

    Attributes:
        face_parts: (F,) int64 part index per triangle.
        caught: ``{rule key: number of triangles it matched}`` for every group and region.
    """

    face_parts: Int
    caught: Mapping[str, int]


def label_faces(
    err: Err,
    n_faces: int,
    groups: Sequence[MeshGroup],
    parts: PartsSpec,
    valid_parts: Sequence[str],
    centroids: Float,
    face_source: Int | None = None,
    raw: RawMesh | None = None,
) -> Labelling:
    """Label triangles by the rules of ``parts`` (module doc).

    Groups and label files refer to the ``n_faces`` triangles of the file (file order);
    regions test the ``centroids`` of the output triangles. ``face_source`` maps output
    triangles to file triangles (a repaired mesh: a triangle that closes a hole is placed by
    regions where it lies); ``raw``, the file's triangles, is needed for per-vertex labels.
    """
    names = list(valid_parts)
    labels = np.full(n_faces, names.index(parts.default), dtype=np.int64)
    caught: dict[str, int] = {}
    known = sorted({n for g in groups for n in g.names})
    for gname, part in parts.groups.items():
        hit = [g for g in groups if gname in g.names]
        if not hit:
            raise err(f"parts.groups.{gname}: the mesh has no group, node or material of that "
                      f"name; it has {known}")  # fmt: skip
        idx = np.concatenate([g.faces for g in hit])
        labels[idx] = names.index(part)
        caught[f"parts.groups.{gname}"] = len(idx)
    if parts.labels_file is not None:
        if parts.labels_per == "face":
            labels = read_label_file(err, parts.labels_file, n_faces, "faces", names)
        else:
            assert raw is not None  # invariant: the caller loads the file for vertex labels
            vl = read_label_file(err, parts.labels_file, len(raw.vertices), "vertices", names)
            fl = vl[raw.faces]
            # majority of the three corners; three different labels: the first corner's
            labels = np.where(fl[:, 1] == fl[:, 2], fl[:, 1], fl[:, 0])
    if face_source is not None:
        labels = labels[face_source]
    for reg in parts.regions:
        m = reg.contains(centroids)
        labels[m] = names.index(reg.part)
        caught[reg.key] = int(m.sum())
    return Labelling(labels, caught)
