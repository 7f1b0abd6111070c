"""``collision: slices``: convex pieces cut along the object's principal axis.

V-HACD (pybullet's V-HACD 2) often cuts a long tool into very few pieces: the shipped hammer
scan gets 4 hulls whose volume exceeds the solid's by 31 % (the hull of a curved handle fills
its hollow side), against 7.5 % for the generator's hand-made pieces. For tools the natural
decomposition is the generator's: slabs across the principal axis, each slab split into its
connected pieces (a claw's two prongs stay apart) and each piece replaced by its convex hull.
The cuts are exact (manifold3d booleans on the closed, repaired mesh).
"""

from __future__ import annotations

import manifold3d as m3d
import numpy as np
from numpy.typing import NDArray

from taskgrasp_core.errors import ConfigError

Float = NDArray[np.float64]


def slice_hulls(V: Float, F: NDArray[np.int64], count: int, what: str) -> list[Float]:
    """Vertex arrays of the convex pieces: ``count`` equal slabs along the principal axis of
    the closed mesh (V, F), each split into connected components (module doc)."""
    V = np.asarray(V, dtype=np.float64)
    man = m3d.Manifold(
        m3d.Mesh64(
            vert_properties=np.ascontiguousarray(V),
            tri_verts=np.ascontiguousarray(F, dtype=np.uint32),
        )
    )
    if man.status() != m3d.Error.NoError or man.is_empty():
        raise ConfigError(f"{what}: collision: slices needs a closed 2-manifold mesh; "
                          f"manifold3d says {man.status()}; use decompose or hull")  # fmt: skip
    c = V.mean(0)
    _, _, Wt = np.linalg.svd(V - c, full_matrices=False)
    axis = Wt[0]
    s = (V - c) @ axis
    edges = np.linspace(s.min(), s.max(), count + 1)
    out: list[Float] = []
    for lo, hi in zip(edges[:-1], edges[1:], strict=True):
        # trim_by_plane keeps the side the normal points to: offset along the normal
        slab = man.trim_by_plane(axis.tolist(), float(lo + c @ axis))
        slab = slab.trim_by_plane((-axis).tolist(), float(-(hi + c @ axis)))
        for piece in slab.decompose():
            pts = np.asarray(piece.to_mesh64().vert_properties, dtype=np.float64)[:, :3]
            if len(pts) >= 4:
                out.append(pts)
    return out
