"""Task suitability of a grasp, judged from the parts its finger contacts touch.

Each contact point is mapped to the part of the nearest surface triangle (a KD-tree over
surface samples proposes candidate triangles; exact point-triangle distances decide). The
rules of :data:`SUITABILITY` then apply:

* **handover** leaves the handle free for the receiver: every contact must be off the handle;
* **tool_use** grasps the handle and leaves the working end free: every contact on the handle;
* **pour** (the cup's tool use) leaves the outlet free: at least one contact on the cup's
  handle, none on the rim.
"""

from __future__ import annotations

import weakref
from dataclasses import dataclass

import numpy as np
from numpy.typing import ArrayLike, NDArray
from scipy.spatial import cKDTree

from taskgrasp_core.errors import InputError
from taskgrasp_core.types import ObjectModel, Suitability, as_points

Float = NDArray[np.float64]
MAX_CONTACT_DISTANCE_M = 0.01
TASKS = ("handover", "tool_use", "pour")


@dataclass(frozen=True)
class Rule:
    """Every contact must lie on ``allowed``; at least one on ``required`` (if not empty)."""

    allowed: frozenset[str]
    required: frozenset[str] = frozenset()
    why: str = ""


def _r(allowed: set[str], required: set[str] | None = None, why: str = "") -> Rule:
    return Rule(frozenset(allowed), frozenset(required or ()), why)


SUITABILITY: dict[str, dict[str, Rule]] = {
    "screwdriver": {
        "handover": _r({"shaft", "tip"}, why="hold the blade, leave the handle free"),
        "tool_use": _r({"handle"}, {"handle"}, "hold the handle, leave shaft and tip free"),
    },
    "hammer": {
        "handover": _r({"head", "face", "claw", "peen"}, why="hold the head, leave the handle"),
        "tool_use": _r({"handle"}, {"handle"}, "hold the handle, leave the head free"),
    },
    "brush": {
        "handover": _r({"block", "bristles"}, why="hold the head, leave the handle free"),
        "tool_use": _r({"handle"}, {"handle"}, "hold the handle, leave block and bristles"),
    },
    "dustpan": {
        "handover": _r({"pan", "lip"}, why="hold the pan, leave the handle free"),
        "tool_use": _r({"handle"}, {"handle"}, "hold the handle, leave pan and lip free"),
    },
    "spoon": {
        "handover": _r({"bowl"}, why="hold the bowl, leave the handle free"),
        "tool_use": _r({"handle"}, {"handle"}, "hold the handle, leave the bowl free"),
    },
    "cup": {
        "handover": _r({"body", "rim"}, why="hold the body, leave the handle free"),
        "pour": _r({"cup_handle", "body"}, {"cup_handle"}, "hold the handle, leave the rim free"),
    },
}


# --------------------------------------------------------------------------------------------
# Closest-point queries
# --------------------------------------------------------------------------------------------


def closest_point_on_triangles(p: Float, a: Float, b: Float, c: Float) -> Float:
    """Closest points on triangles (a, b, c) to points ``p`` (all (N, 3)); Ericson 5.1.5."""
    ab, ac, ap = b - a, c - a, p - a
    d1, d2 = np.einsum("ij,ij->i", ab, ap), np.einsum("ij,ij->i", ac, ap)
    bp = p - b
    d3, d4 = np.einsum("ij,ij->i", ab, bp), np.einsum("ij,ij->i", ac, bp)
    cp = p - c
    d5, d6 = np.einsum("ij,ij->i", ab, cp), np.einsum("ij,ij->i", ac, cp)
    va = d3 * d6 - d5 * d4
    vb = d5 * d2 - d1 * d6
    vc = d1 * d4 - d3 * d2
    with np.errstate(divide="ignore", invalid="ignore"):
        denom = va + vb + vc
        v = np.where(denom != 0, vb / denom, 0.0)
        w = np.where(denom != 0, vc / denom, 0.0)
        out = a + v[:, None] * ab + w[:, None] * ac  # interior
        # edges
        vab = np.where((d1 - d3) != 0, d1 / (d1 - d3), 0.0)
        m = (vc <= 0) & (d1 >= 0) & (d3 <= 0)
        out[m] = (a + vab[:, None] * ab)[m]
        wac = np.where((d2 - d6) != 0, d2 / (d2 - d6), 0.0)
        m = (vb <= 0) & (d2 >= 0) & (d6 <= 0)
        out[m] = (a + wac[:, None] * ac)[m]
        wbc_den = (d4 - d3) + (d5 - d6)
        wbc = np.where(wbc_den != 0, (d4 - d3) / wbc_den, 0.0)
        m = (va <= 0) & ((d4 - d3) >= 0) & ((d5 - d6) >= 0)
        out[m] = (b + wbc[:, None] * (c - b))[m]
    # vertices
    m = (d1 <= 0) & (d2 <= 0)
    out[m] = a[m]
    m = (d3 >= 0) & (d4 <= d3)
    out[m] = b[m]
    m = (d6 >= 0) & (d5 <= d6)
    out[m] = c[m]
    return out


class SurfaceIndex:
    """Nearest-triangle queries on one mesh: KD-tree of surface samples + exact distances."""

    def __init__(self, vertices: Float, faces: NDArray[np.int64], spacing_m: float = 0.0015):
        self.V, self.F = vertices, faces
        tri = vertices[faces]
        area = 0.5 * np.linalg.norm(np.cross(tri[:, 1] - tri[:, 0], tri[:, 2] - tri[:, 0]), axis=1)
        n = np.clip(np.ceil(area / spacing_m**2), 1, 400).astype(int)
        fid = np.repeat(np.arange(len(faces)), n)
        rng = np.random.default_rng(0)
        r1, r2 = rng.random(len(fid)), rng.random(len(fid))
        s = np.sqrt(r1)
        t = tri[fid]
        pts = (1 - s)[:, None] * t[:, 0] + (s * (1 - r2))[:, None] * t[:, 1]
        pts += (s * r2)[:, None] * t[:, 2]
        # always include the centroids and vertices (exact for small meshes)
        pts = np.concatenate([pts, tri.mean(1), tri.reshape(-1, 3)])
        fid = np.concatenate([fid, np.arange(len(faces)), np.repeat(np.arange(len(faces)), 3)])
        self.fid = fid
        self.tree = cKDTree(pts)

    def nearest(self, points: Float, k: int = 16) -> tuple[NDArray[np.int64], Float]:
        """Index of the nearest triangle and the distance to it, per point."""
        k = min(k, len(self.fid))
        _, idx = self.tree.query(points, k=k)
        idx = np.asarray(idx).reshape(len(points), k)
        cand = self.fid[idx]  # (N, k)
        P = np.repeat(points, k, axis=0)
        tri = self.V[self.F[cand.reshape(-1)]]
        q = closest_point_on_triangles(P, tri[:, 0], tri[:, 1], tri[:, 2])
        d = np.linalg.norm(q - P, axis=1).reshape(len(points), k)
        best = d.argmin(1)
        rows = np.arange(len(points))
        return cand[rows, best], d[rows, best]


_INDEX: dict[int, tuple[weakref.ref, SurfaceIndex]] = {}


def surface_index(obj: ObjectModel) -> SurfaceIndex:
    """Cached :class:`SurfaceIndex` of an object's render mesh."""
    key = id(obj)
    hit = _INDEX.get(key)
    if hit is not None and hit[0]() is obj:
        return hit[1]
    idx = SurfaceIndex(obj.vertices_obj, obj.faces)
    _INDEX[key] = (weakref.ref(obj, lambda _r, k=key: _INDEX.pop(k, None)), idx)
    return idx


def part_of_points(obj: ObjectModel, points_obj: ArrayLike) -> tuple[str, ...]:
    """Part name of the triangle nearest to each point (object frame, (N, 3))."""
    P = as_points(points_obj, "points_obj")
    if len(P) == 0:
        return ()
    faces, _ = surface_index(obj).nearest(P)
    return tuple(obj.part_names[i] for i in obj.face_parts[faces])


def valid_tasks(class_name: str) -> tuple[str, ...]:
    """Tasks defined for ``class_name``."""
    return tuple(SUITABILITY.get(class_name, {}))


def judge_suitability(obj: ObjectModel, task: str, contacts_obj: ArrayLike) -> Suitability:
    """Is a grasp with finger contacts ``contacts_obj`` ((k, 3), object frame) fit for ``task``?

    Raises :class:`InputError` for a task unknown or not defined for the object's class, or
    a class with no suitability table.
    """
    if obj.class_name not in SUITABILITY:
        raise InputError(
            f"judge_suitability: no suitability table for class {obj.class_name!r}; "
            f"classes: {sorted(SUITABILITY)}"
        )
    rules = SUITABILITY[obj.class_name]
    if task not in rules:
        raise InputError(
            f"judge_suitability: task {task!r} is not defined for {obj.class_name}; valid: "
            f"{list(rules)}"
        )
    rule = rules[task]
    P = as_points(contacts_obj, "contacts_obj")
    if len(P) == 0:
        return Suitability(False, "no finger contacts: the fingers touched nothing", ())
    faces, dist = surface_index(obj).nearest(P)
    parts = tuple(obj.part_names[i] for i in obj.face_parts[faces])
    far = np.flatnonzero(dist > MAX_CONTACT_DISTANCE_M)
    if len(far):
        i = int(far[0])
        return Suitability(
            False,
            f"contact {i} is {1000 * dist[i]:.1f} mm from the surface (more than "
            f"{1000 * MAX_CONTACT_DISTANCE_M:.0f} mm): not a contact on this object",
            parts,
        )
    bad = [(i, p) for i, p in enumerate(parts) if p not in rule.allowed]
    if bad:
        desc = ", ".join(f"contact {i} on {p}" for i, p in bad)
        return Suitability(
            False, f"{task}: {desc}; allowed parts: {sorted(rule.allowed)} ({rule.why})", parts
        )
    if rule.required and not any(p in rule.required for p in parts):
        return Suitability(
            False, f"{task}: no contact on {sorted(rule.required)} ({rule.why})", parts
        )
    return Suitability(True, f"{task}: contacts on {sorted(set(parts))} ({rule.why})", parts)
