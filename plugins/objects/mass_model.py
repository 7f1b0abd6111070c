"""Mass distribution of an external mesh: per-part density or mass, an explicit centre of mass.

A point inside the solid belongs to the part of its nearest surface triangle (the same rule
the judge uses for contacts). :func:`part_moments` integrates each part's volume, first and
second moments on a grid of cells inside the solid (Open3D ray casting: occupancy and the
nearest triangle), in the mesh's principal frame so a diagonal tool does not waste cells.
:func:`mass_properties` then forms mass, COM and inertia from per-part densities as

    M = rho_ref * M_exact + sum_p (rho_p - rho_ref) * M_grid,p

for every moment M, with ``M_exact`` the exact moments of the closed mesh and ``rho_ref`` the
density of the largest part: uniform density is exact, and the grid's error enters only
through the density differences.
"""

from __future__ import annotations

from collections.abc import Mapping
from dataclasses import dataclass

import numpy as np
from numpy.typing import NDArray

from taskgrasp_plugins.objects import meshing as mg

Float = NDArray[np.float64]
Int = NDArray[np.int64]
GRID_CELLS = 60000  # cells inside the solid, about


@dataclass(frozen=True)
class PartMoments:
    """Per-part moments in the mesh frame (P parts).

    Attributes:
        volume: (P,) float64, units^3.
        first: (P, 3) float64, integral of x dV.
        second: (P, 3, 3) float64, integral of x x^T dV.
    """

    volume: Float
    first: Float
    second: Float


def part_moments(
    V: Float,
    F: Int,
    face_parts: Int,
    n_parts: int,
    cells: int = GRID_CELLS,
    surface: tuple[Float, Int] | None = None,
) -> PartMoments:
    """Grid integration of each part's moments over the closed mesh (V, F) (module doc).

    ``face_parts`` labels the triangles of ``F``, or of ``surface`` when given: the labelled
    surface (V_s, F_s) whose nearest triangle gives a cell its part, for a mesh that cannot
    be closed and whose solid (V, F) is a stand-in (its convex hull or pieces)."""
    import open3d as o3d

    V = np.asarray(V, dtype=np.float64)
    c0 = V.mean(0)
    _, _, Wt = np.linalg.svd(V - c0, full_matrices=False)
    R = Wt.T  # columns: principal axes; local = (x - c0) @ R
    local = (V - c0) @ R
    lo, hi = local.min(0), local.max(0)
    vol, _, _ = mg.mesh_moments(V, F)
    h = (abs(vol) / cells) ** (1 / 3)
    axes = [np.arange(a + 0.5 * h, b, h) for a, b in zip(lo, hi, strict=True)]
    if any(len(a) == 0 for a in axes):
        axes = [np.array([(a + b) / 2]) for a, b in zip(lo, hi, strict=True)]
    grid = np.stack(np.meshgrid(*axes, indexing="ij"), -1).reshape(-1, 3)
    pts = grid @ R.T + c0
    scene = o3d.t.geometry.RaycastingScene()
    scene.add_triangles(o3d.core.Tensor(V.astype(np.float32)), o3d.core.Tensor(F.astype(np.uint32)))
    q = o3d.core.Tensor(pts.astype(np.float32))
    inside = scene.compute_occupancy(q, nsamples=3).numpy() > 0.5
    pts = pts[inside]
    out_v = np.zeros(n_parts)
    out_f = np.zeros((n_parts, 3))
    out_s = np.zeros((n_parts, 3, 3))
    if len(pts):
        if surface is not None:
            scene = o3d.t.geometry.RaycastingScene()
            scene.add_triangles(
                o3d.core.Tensor(np.asarray(surface[0], np.float32)),
                o3d.core.Tensor(np.asarray(surface[1], np.uint32)),
            )
        prim = scene.compute_closest_points(o3d.core.Tensor(pts.astype(np.float32)))
        part = face_parts[prim["primitive_ids"].numpy().astype(np.int64)]
        dv = h**3
        for p in range(n_parts):
            x = pts[part == p]
            out_v[p] = len(x) * dv
            out_f[p] = x.sum(0) * dv
            # a cube's own second moment (h^2/12 per axis) keeps small parts honest
            out_s[p] = (x.T @ x + len(x) * h * h / 12.0 * np.eye(3)) * dv
    return PartMoments(out_v, out_f, out_s)


@dataclass(frozen=True)
class MassResult:
    """Mass properties in the mesh frame: kg, mesh units (the caller converts)."""

    mass_kg: float
    com: Float
    inertia: Float  # about the COM
    part_mass_kg: Mapping[str, float]


def mass_properties(
    V: Float,
    F: Int,
    moments: PartMoments | None,
    part_names: tuple[str, ...],
    density: Float,
    com: Float | None = None,
    exact: tuple[float, Float, Float] | None = None,
) -> MassResult:
    """Mass, COM and inertia from per-part densities ``density`` (P,) (module doc).

    ``moments`` should sum to the mesh's exact volume (scale them so), so that the part
    masses ``density * moments.volume`` add up to the total.

    ``moments`` may be None when every density is equal (then the exact moments serve). An
    explicit ``com`` moves the centre of mass; the inertia is then the distribution's inertia
    about that point (parallel-axis theorem), which is the larger, safe side. ``exact``: the
    mesh's own ``meshing.mesh_moments``, when the caller has them.
    """
    vol, first, second = mg.mesh_moments(V, F) if exact is None else exact
    density = np.asarray(density, dtype=np.float64)
    if moments is None or np.allclose(density, density[0]):
        ref = float(density[0])
        mass, f1, s2 = ref * vol, ref * first, ref * second
        part_vol = None if moments is None else moments.volume
    else:
        ref = float(density[int(np.argmax(moments.volume))])
        d = density - ref
        mass = ref * vol + float(d @ moments.volume)
        f1 = ref * first + d @ moments.first
        s2 = ref * second + np.einsum("p,pij->ij", d, moments.second)
        part_vol = moments.volume
    c = f1 / mass
    central = s2 - mass * np.outer(c, c)
    inertia = np.trace(central) * np.eye(3) - central
    if com is not None:
        dc = np.asarray(com, dtype=np.float64) - c
        inertia = inertia + mass * (float(dc @ dc) * np.eye(3) - np.outer(dc, dc))
        c = np.asarray(com, dtype=np.float64)
    part_mass = {}
    if part_vol is not None:
        part_mass = {n: float(density[i] * part_vol[i]) for i, n in enumerate(part_names)}
    return MassResult(float(mass), c, 0.5 * (inertia + inertia.T), part_mass)
