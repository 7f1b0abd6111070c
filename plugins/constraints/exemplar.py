"""Exemplars: the one example a task model is learned from (the domain expert's input).

An exemplar is an object cloud, its keypoint skeleton, and which of its points are good grasp
points for a task (the blue points of the paper's Figs. 3-4). On disk it is two readable files:

* ``<name>.yaml``: ``format: taskgrasp-exemplar``, ``version``, ``class``, ``task``, ``keypoints``
  (name -> [x, y, z] in metres, in the cloud's frame), ``links`` (pairs of names), ``parts`` (the
  parts the good points were taken from, for the record), ``source`` (free-form provenance) and
  ``cloud`` (the NPZ file name, relative to the YAML);
* ``<name>.npz``: ``points`` (N, 3) float64 metres and ``good`` (N,) bool.

Exemplars come from an object of the library or a mesh spec (good points labelled by the part of
the nearest triangle, the cloud either sampled on the mesh or fused from simulated views, as at
run time), or from a recorded cloud plus a list of good point indices
(:func:`exemplar_from_cloud`).
"""

from __future__ import annotations

import hashlib
from collections.abc import Mapping, Sequence
from dataclasses import dataclass, field
from pathlib import Path
from typing import Any

import numpy as np
import yaml
from numpy.typing import NDArray
from scipy.spatial import cKDTree

from taskgrasp_core.errors import ConfigError, InputError
from taskgrasp_core.geometry import transform_points
from taskgrasp_core.types import ObjectModel

Float = NDArray[np.float64]
EXEMPLAR_FORMAT = "taskgrasp-exemplar"
EXEMPLAR_VERSION = 1
EXEMPLARS_DIR = Path(__file__).with_name("exemplars")

# The parts an expert marks as good grasp points, per class and task: the handle for tool use;
# the part a giver holds (leaving the handle to the receiver) for handover; a cup's handle for
# pouring (leaving the rim free).
EXEMPLAR_PARTS: Mapping[str, Mapping[str, tuple[str, ...]]] = {
    "screwdriver": {"handover": ("shaft",), "tool_use": ("handle",)},
    "hammer": {"handover": ("head",), "tool_use": ("handle",)},
    "brush": {"handover": ("block",), "tool_use": ("handle",)},
    "dustpan": {"handover": ("pan",), "tool_use": ("handle",)},
    "spoon": {"handover": ("bowl",), "tool_use": ("handle",)},
    "cup": {"handover": ("body",), "pour": ("cup_handle",)},
}


@dataclass(frozen=True)
class Exemplar:
    """One exemplar (see the module docs for the file format).

    Attributes:
        name: file stem, e.g. ``screwdriver__handover``.
        class_name: the object class.
        task: the task the good points are for.
        points: (N, 3) float64 cloud, metres.
        good: (N,) bool, True on good grasp points.
        keypoint_names: the skeleton's keypoint names.
        keypoints: (K, 3) float64 keypoint positions in the cloud's frame.
        links: skeleton links as index pairs into ``keypoint_names``.
        parts: the parts the good points were taken from (provenance only).
        source: free-form provenance (generator, instance, seed, how the cloud was made).
    """

    name: str
    class_name: str
    task: str
    points: Float
    good: NDArray[np.bool_]
    keypoint_names: tuple[str, ...]
    keypoints: Float
    links: tuple[tuple[int, int], ...]
    parts: tuple[str, ...] = ()
    source: Mapping[str, Any] = field(default_factory=dict)

    def __post_init__(self) -> None:
        P = np.asarray(self.points, dtype=np.float64)
        if P.ndim != 2 or P.shape[1] != 3 or not np.all(np.isfinite(P)):
            raise InputError(f"exemplar {self.name}: points must be finite (N, 3), got {P.shape}")
        g = np.asarray(self.good, dtype=bool)
        if g.shape != (len(P),):
            raise InputError(f"exemplar {self.name}: good must be ({len(P)},), got {g.shape}")
        K = np.asarray(self.keypoints, dtype=np.float64)
        if K.shape != (len(self.keypoint_names), 3) or not np.all(np.isfinite(K)):
            raise InputError(
                f"exemplar {self.name}: keypoints must be finite ({len(self.keypoint_names)}, 3), "
                f"got {K.shape}"
            )
        for a, b in self.links:
            if not (0 <= a < len(K) and 0 <= b < len(K)) or a == b:
                raise InputError(f"exemplar {self.name}: bad link ({a}, {b})")
        object.__setattr__(self, "points", P)
        object.__setattr__(self, "good", g)
        object.__setattr__(self, "keypoints", K)

    def sha256(self) -> str:
        """Hash of everything the fit reads (class, task, keypoints, links, points, labels)."""
        h = hashlib.sha256()
        h.update(f"{self.class_name}/{self.task}/{self.keypoint_names}/{self.links}".encode())
        h.update(np.ascontiguousarray(self.keypoints).tobytes())
        h.update(np.ascontiguousarray(self.points).tobytes())
        h.update(np.ascontiguousarray(self.good).tobytes())
        return h.hexdigest()


def save_exemplar(ex: Exemplar, yaml_path: str | Path) -> Path:
    """Write ``<stem>.yaml`` and ``<stem>.npz`` side by side."""
    yaml_path = Path(yaml_path)
    yaml_path.parent.mkdir(parents=True, exist_ok=True)
    npz = yaml_path.with_suffix(".npz")
    np.savez_compressed(npz, points=ex.points.astype(np.float64), good=ex.good)
    doc = {
        "format": EXEMPLAR_FORMAT,
        "version": EXEMPLAR_VERSION,
        "class": ex.class_name,
        "task": ex.task,
        "keypoints": {
            n: [float(v) for v in p]  # full precision: the hash must survive a round trip
            for n, p in zip(ex.keypoint_names, ex.keypoints, strict=True)
        },
        "links": [[ex.keypoint_names[a], ex.keypoint_names[b]] for a, b in ex.links],
        "parts": list(ex.parts),
        "source": dict(ex.source),
        "cloud": npz.name,
    }
    yaml_path.write_text(yaml.safe_dump(doc, sort_keys=False))
    return yaml_path


def load_exemplar(yaml_path: str | Path) -> Exemplar:
    """Read an exemplar; a missing or malformed file raises :class:`ConfigError` naming the
    file and the field."""
    path = Path(yaml_path)
    where = f"exemplar {path}"
    if not path.is_file():
        raise ConfigError(f"{where}: does not exist")
    try:
        doc = yaml.safe_load(path.read_text())
    except (yaml.YAMLError, UnicodeDecodeError) as exc:
        raise ConfigError(f"{where}: not valid YAML: {exc}") from exc
    if not isinstance(doc, dict) or doc.get("format") != EXEMPLAR_FORMAT:
        raise ConfigError(f"{where}: not an exemplar file (format must be {EXEMPLAR_FORMAT!r})")
    if doc.get("version") != EXEMPLAR_VERSION:
        raise ConfigError(f"{where}: version {doc.get('version')!r}, expected {EXEMPLAR_VERSION}")
    for key in ("class", "task", "keypoints", "links", "cloud"):
        if key not in doc:
            raise ConfigError(f"{where}: missing field {key!r}")
    kp = doc["keypoints"]
    if not isinstance(kp, dict) or not kp:
        raise ConfigError(f"{where}: keypoints must map names to [x, y, z]")
    names = tuple(str(n) for n in kp)
    try:
        K = np.array([[float(v) for v in kp[n]] for n in names])
    except (TypeError, ValueError) as exc:
        raise ConfigError(f"{where}: keypoints: {exc}") from exc
    links = []
    for i, link in enumerate(doc["links"] or []):
        if not (isinstance(link, list) and len(link) == 2 and all(n in names for n in link)):
            raise ConfigError(f"{where}: links[{i}] must be two of {list(names)}, got {link!r}")
        links.append((names.index(link[0]), names.index(link[1])))
    npz = path.parent / str(doc["cloud"])
    try:
        with np.load(npz, allow_pickle=False) as data:
            points, good = np.asarray(data["points"]), np.asarray(data["good"])
    except (OSError, KeyError, ValueError) as exc:
        raise ConfigError(f"{where}: cloud file {npz}: {exc}") from exc
    try:
        return Exemplar(
            name=path.stem,
            class_name=str(doc["class"]),
            task=str(doc["task"]),
            points=points,
            good=good,
            keypoint_names=names,
            keypoints=K,
            links=tuple(links),
            parts=tuple(str(p) for p in doc.get("parts") or ()),
            source=dict(doc.get("source") or {}),
        )
    except InputError as exc:
        raise ConfigError(f"{where}: {exc}") from exc


def sample_surface(
    obj: ObjectModel, spacing_m: float, rng: np.random.Generator
) -> tuple[Float, NDArray[np.int64]]:
    """Points uniformly on the mesh (about one per ``spacing_m``^2) and their triangles."""
    tri = obj.vertices_obj[obj.faces]
    area = 0.5 * np.linalg.norm(np.cross(tri[:, 1] - tri[:, 0], tri[:, 2] - tri[:, 0]), axis=1)
    n = max(100, int(area.sum() / spacing_m**2))
    fid = rng.choice(len(tri), size=n, p=area / area.sum())
    r1, r2 = rng.random(n), rng.random(n)
    s = np.sqrt(r1)
    t = tri[fid]
    pts = (
        (1 - s)[:, None] * t[:, 0] + (s * (1 - r2))[:, None] * t[:, 1] + (s * r2)[:, None] * t[:, 2]
    )
    return pts, fid.astype(np.int64)


def part_labels(obj: ObjectModel, points_obj: Float, spacing_m: float = 0.001) -> tuple[str, ...]:
    """Part of the surface nearest to each point (object frame), from a dense surface sample."""
    samples, fid = sample_surface(obj, spacing_m, np.random.default_rng(0))
    _, j = cKDTree(samples).query(np.asarray(points_obj, dtype=np.float64))
    return tuple(obj.part_names[i] for i in obj.face_parts[fid[j]])


def exemplar_from_object(
    obj: ObjectModel,
    task: str,
    parts: Sequence[str] | None = None,
    *,
    points_world: Float | None = None,
    T_world_obj: Float | None = None,
    spacing_m: float = 0.002,
    seed: int = 0,
    source: Mapping[str, Any] | None = None,
) -> Exemplar:
    """An exemplar of ``obj`` for ``task`` whose good points lie on ``parts``.

    The cloud is ``points_world`` (e.g. fused from simulated views of the object posed at
    ``T_world_obj``) or, when None, a uniform sample of the mesh in the object frame. ``parts``
    defaults to :data:`EXEMPLAR_PARTS`.
    """
    if parts is None:
        try:
            parts = EXEMPLAR_PARTS[obj.class_name][task]
        except KeyError:
            raise InputError(
                f"exemplar: no default good parts for {obj.class_name}/{task}; pass parts "
                f"(the class has {list(obj.part_names)})"
            ) from None
    unknown = [p for p in parts if p not in obj.part_names]
    if unknown:
        raise InputError(
            f"exemplar: {obj.class_name} has no part {unknown}; parts: {list(obj.part_names)}"
        )
    T = np.eye(4) if T_world_obj is None else np.asarray(T_world_obj, dtype=np.float64)
    if points_world is None:
        pts_obj, _ = sample_surface(obj, spacing_m, np.random.default_rng(seed))
        points_world = transform_points(T, pts_obj)
    points_world = np.asarray(points_world, dtype=np.float64)
    labels = part_labels(obj, transform_points(np.linalg.inv(T), points_world))
    good = np.array([lab in parts for lab in labels])
    return Exemplar(
        name=f"{obj.class_name}__{task}",
        class_name=obj.class_name,
        task=task,
        points=points_world,
        good=good,
        keypoint_names=tuple(obj.keypoint_names),
        keypoints=transform_points(T, obj.keypoints_obj),
        links=tuple(obj.keypoint_links),
        parts=tuple(parts),
        source={"instance": obj.instance, **dict(source or {})},
    )


def exemplar_from_cloud(
    points: Float,
    good_indices: Sequence[int],
    keypoints: Mapping[str, Sequence[float]],
    links: Sequence[tuple[str, str]],
    class_name: str,
    task: str,
    source: Mapping[str, Any] | None = None,
) -> Exemplar:
    """An exemplar from a recorded cloud, the indices of its good points and a skeleton."""
    P = np.asarray(points, dtype=np.float64)
    good = np.zeros(len(P), dtype=bool)
    idx = np.asarray(list(good_indices), dtype=np.int64)
    if len(idx) and (idx.min() < 0 or idx.max() >= len(P)):
        raise InputError(f"exemplar: good point indices must lie in [0, {len(P)}), got {idx.max()}")
    good[idx] = True
    names = tuple(keypoints)
    for a, b in links:
        if a not in names or b not in names:
            raise InputError(f"exemplar: link ({a}, {b}) names a keypoint not in {list(names)}")
    return Exemplar(
        name=f"{class_name}__{task}",
        class_name=class_name,
        task=task,
        points=P,
        good=good,
        keypoint_names=names,
        keypoints=np.array([keypoints[n] for n in names], dtype=np.float64),
        links=tuple((names.index(a), names.index(b)) for a, b in links),
        source=dict(source or {}),
    )
