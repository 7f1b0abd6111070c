"""Fusion accuracy over the object library: pSDF against the TSDF on the same noisy frames.

Run: ``.venv/bin/python benchmarks/bench_fusion_accuracy.py [seeds] [out.json]`` (default 3
seeds per class). For every generated class (canonical_0) and seed, MuJoCo renders the default
4-view rig at 640 x 360 with the D415 noise model on (eqs. 7-9); both fusions fuse the same
views; every cloud is compared with the object's true mesh at its rest pose:

* accuracy: mean distance from the cloud's points to the true surface, mm;
* completion distance: mean distance from 20 000 points sampled uniformly on the true surface
  to the cloud, mm (the underside the tray hides counts too, for both methods alike);
* Chamfer: the mean of the two, mm;
* completeness: the share of those surface samples within 3 mm of the cloud;
* rho: Spearman's rank correlation, over the pSDF's points, between the uncertainty c and the
  point's distance to the true surface (does c rank the real errors? target > 0.3).

Distances are exact point-to-triangle distances (Open3D's RaycastingScene).
"""

from __future__ import annotations

import json
import statistics
import sys
from pathlib import Path
from typing import Any

import numpy as np

CLASSES = ("screwdriver", "cup", "hammer", "brush", "dustpan", "spoon")
COMPLETE_WITHIN_M = 0.003
SURFACE_SAMPLES = 20000


def observe(class_name: str, seed: int) -> tuple[Any, Any, Any]:
    """Rendered views, the object and its rest pose for one class and seed."""
    from hydra import compose, initialize_config_module

    from taskgrasp_core.config import register_schemas, unpack, with_default_selection
    from taskgrasp_core.pipeline import observe_in_simulation
    from taskgrasp_core.plugins import load_registry
    from taskgrasp_core.records import TrialRecord

    register_schemas()
    overrides = [f"object={class_name}", f"seed={seed}"]
    with initialize_config_module(config_module="taskgrasp_conf", version_base="1.3"):
        cfg = compose(config_name="config", overrides=with_default_selection(overrides))
    s = unpack(cfg)
    registry, _ = load_registry()
    sim = registry.create("simulators", s.sim.name, s.sim.settings, "sim")
    try:
        rec = TrialRecord(s)
        obs = observe_in_simulation(rec, s, registry, sim, np.random.default_rng(s.seed))
    finally:
        sim.close()
    return obs.views, rec.object, rec.scene.T_world_obj


def metrics(cloud: Any, obj: Any, T_world_obj: np.ndarray) -> dict[str, Any]:
    import open3d as o3d
    from scipy.spatial import cKDTree
    from scipy.stats import spearmanr

    from taskgrasp_core.geometry import transform_points

    V = transform_points(T_world_obj, obj.vertices_obj).astype(np.float32)
    mesh = o3d.t.geometry.TriangleMesh()
    mesh.vertex.positions = o3d.core.Tensor(V)
    mesh.triangle.indices = o3d.core.Tensor(obj.faces.astype(np.int32))
    scene = o3d.t.geometry.RaycastingScene()
    scene.add_triangles(mesh)
    pts = cloud.points_world
    d_cloud = scene.compute_distance(o3d.core.Tensor(pts.astype(np.float32))).numpy()
    legacy = mesh.to_legacy()
    o3d.utility.random.seed(0)  # the same surface samples on every run
    samples = np.asarray(legacy.sample_points_uniformly(SURFACE_SAMPLES).points)
    d_surface, _ = cKDTree(pts).query(samples)
    acc, comp = float(d_cloud.mean()), float(d_surface.mean())
    out = {
        "points": len(pts),
        "accuracy_mm": acc * 1000,
        "completion_mm": comp * 1000,
        "chamfer_mm": 0.5 * (acc + comp) * 1000,
        "completeness": float(np.mean(d_surface < COMPLETE_WITHIN_M)),
        "rho": None,
    }
    if np.ptp(cloud.uncertainty) > 0:
        out["rho"] = float(spearmanr(cloud.uncertainty, d_cloud).statistic)
    return out


def main(argv: list[str]) -> int:
    from taskgrasp_plugins.fusion.psdf import PsdfFusion
    from taskgrasp_plugins.fusion.tsdf import TsdfFusion

    seeds = int(argv[0]) if argv else 3
    out_path = Path(argv[1]) if len(argv) > 1 else None
    fusions = {"tsdf": TsdfFusion(), "psdf": PsdfFusion()}
    rows = []
    for class_name in CLASSES:
        for seed in range(seeds):
            views, obj, T = observe(class_name, seed)
            for name, fusion in fusions.items():
                m = metrics(fusion.fuse(views), obj, T)
                rows.append({"class": class_name, "seed": seed, "fusion": name, **m})
                print(json.dumps(rows[-1]), flush=True)
    print(
        f"\n{len(CLASSES)} classes x {seeds} seeds, 4 views 640x360, noise on; medians per class\n"
    )
    print(
        "| class | fusion | points | accuracy mm | completion mm | Chamfer mm | "
        "completeness (3 mm) | rho(c, error) |"
    )
    print("|---|---|---|---|---|---|---|---|")

    def med(rs: list[dict[str, Any]], key: str) -> float:
        return statistics.median(r[key] for r in rs)

    for class_name in (*CLASSES, "all"):
        for name in fusions:
            rs = [r for r in rows if r["fusion"] == name and class_name in (r["class"], "all")]
            rho = [r["rho"] for r in rs if r["rho"] is not None]
            print(
                f"| {class_name} | {name} | {med(rs, 'points'):.0f} | "
                f"{med(rs, 'accuracy_mm'):.2f} | {med(rs, 'completion_mm'):.2f} | "
                f"{med(rs, 'chamfer_mm'):.2f} | {med(rs, 'completeness'):.2f} | "
                f"{statistics.median(rho):.2f} |"
                if rho
                else f"| {class_name} | {name} | {med(rs, 'points'):.0f} | "
                f"{med(rs, 'accuracy_mm'):.2f} | {med(rs, 'completion_mm'):.2f} | "
                f"{med(rs, 'chamfer_mm'):.2f} | {med(rs, 'completeness'):.2f} | - |"
            )
    if out_path is not None:
        out_path.write_text(json.dumps(rows, indent=1))
    return 0


if __name__ == "__main__":
    sys.exit(main(sys.argv[1:]))
