"""Load time of a 16k-face scan from its spec, uncached against cached, in the same process.

Run: ``.venv/bin/python benchmarks/bench_mesh_load.py [repeats]`` (default 5). The scan is
the canonical brush split twice into four (15,712 triangles), in millimetres, turned 30
degrees and written as a binary STL, with slab parts, per-part densities and a V-HACD
collision model. Three timings, each a full ``mesh_spec.load`` of the spec:

* ``cold``: empty cache folder: read, repair, V-HACD, per-part moments (what every new
  process paid before the cache, V-HACD included);
* ``uncached read``: the cache off and ``collision: hull``, so only reading, repairing and
  labelling (the per-trial cost the cache removes when V-HACD is not used);
* ``cached``: the cache filled, median of ``repeats`` loads (nothing held in memory between
  loads; every array comes from the cache folder).

Target: cached <= 0.1 s. The ratios are against the cached median of the same run.
"""

from __future__ import annotations

import math
import os
import statistics
import sys
import tempfile
import time
from pathlib import Path

import numpy as np


def write_scan(folder: Path) -> tuple[Path, Path, int]:
    """The scan (STL) and two specs: decomposed + per-part density, and a hull-only one."""
    import trimesh

    from taskgrasp_plugins.objects import library

    b = library.make_brush(instance="canonical_0")
    V, F = b.vertices_obj, b.faces
    for _ in range(2):
        V, F = trimesh.remesh.subdivide(V, F)
    yaw = math.radians(30.0)
    R = np.array([[math.cos(yaw), -math.sin(yaw), 0], [math.sin(yaw), math.cos(yaw), 0],
                  [0, 0, 1]])  # fmt: skip
    rng = np.random.default_rng(0)
    V = (V @ R.T) * 1000.0 + rng.normal(0.0, 0.05, V.shape)  # mm, 0.05 mm scanner noise
    V[:, 2] -= V[:, 2].min()
    trimesh.Trimesh(V, F, process=False).export(folder / "scan.stl")
    axis = [math.cos(yaw), math.sin(yaw), 0.0]
    butt = (b.keypoint("handle_start") @ R.T * 1000).tolist()
    common = f"""\
class: brush
mesh: scan.stl
units: mm
keypoints:
  handle_start: {butt}
  handle_end: {(b.keypoint("handle_end") @ R.T * 1000).tolist()}
parts:
  default: handle
  regions:
    - {{part: block, slab: {{origin: {butt}, direction: {axis}, intervals: [[138, 300]]}}}}
"""
    (folder / "scan.yaml").write_text(
        common + "part_density_kg_m3: {handle: 700, block: 700, bristles: 450}\n"
        "collision: decompose\nvhacd: {resolution: 100000, timeout_s: 120}\n"
    )
    (folder / "scan_hull.yaml").write_text(common + "mass_kg: 0.18\ncollision: hull\n")
    return folder / "scan.yaml", folder / "scan_hull.yaml", len(F)


def main(argv: list[str]) -> int:
    repeats = int(argv[0]) if argv else 5
    os.environ.setdefault("MUJOCO_GL", "egl")
    from taskgrasp_plugins.objects.mesh_spec import load

    with tempfile.TemporaryDirectory() as tmp:
        spec, hull_spec, n_faces = write_scan(Path(tmp))
        os.environ["TASKGRASP_CACHE_DIR"] = str(Path(tmp) / "cache")
        load(hull_spec)  # imports (trimesh, Open3D, scipy) out of the timings
        for p in (Path(tmp) / "cache").rglob("*.npz"):
            p.unlink()
        t = time.perf_counter()
        model = load(spec).model
        cold = time.perf_counter() - t
        os.environ["TASKGRASP_CACHE_DIR"] = "off"
        uncached = []
        for _ in range(max(1, repeats // 2)):
            t = time.perf_counter()
            load(hull_spec)
            uncached.append(time.perf_counter() - t)
        os.environ["TASKGRASP_CACHE_DIR"] = str(Path(tmp) / "cache")
        cached = []
        for _ in range(repeats):
            t = time.perf_counter()
            load(spec)
            cached.append(time.perf_counter() - t)
    warm = statistics.median(cached)
    unc = statistics.median(uncached)
    print(f"scan: {n_faces} triangles, {len(model.collision_hulls)} V-HACD pieces")
    print(f"{'load':<16}{'seconds':>10}{'x cached':>10}")
    print(f"{'cold':<16}{cold:>10.3f}{cold / warm:>10.1f}")
    print(f"{'uncached read':<16}{unc:>10.3f}{unc / warm:>10.1f}")
    print(f"{'cached':<16}{warm:>10.3f}{1.0:>10.1f}")
    verdict = "meets" if warm <= 0.1 else "MISSES"
    print(f"cached median of {repeats}: {warm:.3f} s, {verdict} the 0.1 s target")
    return 0


if __name__ == "__main__":
    sys.exit(main(sys.argv[1:]))
