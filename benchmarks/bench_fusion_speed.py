"""pSDF against Open3D's TSDF: 4 views at the D415's 1280 x 720 to a cloud, in one run.

Run: ``.venv/bin/python benchmarks/bench_fusion_speed.py [repeats]`` (default 7). MuJoCo renders
the default scene (screwdriver canonical_0, seed 0, sensor noise on) at 1280 x 720 from the
4-view rig; the views are written as a capture and loaded back, so every method fuses the same
frames. Each repeat times, interleaved so machine load hits all alike:

* ``open3d_tsdf``: Open3D's tensor VoxelBlockGrid alone (allocation, ``integrate`` of the masked
  depth and colour of 4 views, ``extract_point_cloud``): integration + extraction, no variance;
* ``tsdf``: the TSDF plugin's ``fuse`` (the above, plus orientation, resampling, PCA normals);
* ``psdf``: the pSDF plugin's ``fuse`` (the same tail, carrying the fused variance c).

All at voxel 2 mm, truncation 6 voxels, depth_max 2 m, the same masks and the same initial
block count. The ratio printed is the median of pSDF over the median of each peer (the target:
psdf / open3d_tsdf <= 1.0). Memory is measured in a fresh subprocess per method: after the
imports and the loading, the kernel's peak-RSS counter is reset (``/proc/self/clear_refs``),
and the table gives the process's peak during one fusion (VmHWM) and its rise over the RSS
before it.
"""

from __future__ import annotations

import json
import os
import statistics
import subprocess
import sys
import tempfile
import time
from pathlib import Path
from typing import Any

import numpy as np

VOXEL_M = 0.002
TRUNC = 6.0
DEPTH_MAX_M = 2.0
BLOCKS = 1000


def render_capture(folder: Path) -> None:
    """Render the default scene at 1280 x 720 in MuJoCo and write it as a capture."""
    from hydra import compose, initialize_config_module

    from taskgrasp_core.capture import write_capture
    from taskgrasp_core.config import register_schemas, unpack, with_default_selection
    from taskgrasp_core.pipeline import observe_in_simulation
    from taskgrasp_core.plugins import load_registry
    from taskgrasp_core.records import TrialRecord

    register_schemas()
    overrides = ["cameras.width_px=1280", "cameras.height_px=720"]
    with initialize_config_module(config_module="taskgrasp_conf", version_base="1.3"):
        cfg = compose(config_name="config", overrides=with_default_selection(overrides))
    settings = unpack(cfg)
    registry, _ = load_registry()
    sim = registry.create("simulators", settings.sim.name, settings.sim.settings, "sim")
    try:
        obs = observe_in_simulation(
            TrialRecord(settings), settings, registry, sim, np.random.default_rng(settings.seed)
        )
    finally:
        sim.close()
    write_capture(folder, obs.views, obs.schema.class_name, obs.support_z_m)


def open3d_tsdf(views: Any) -> int:
    """Open3D's own TSDF: allocate, integrate 4 views, extract; returns the point count."""
    import open3d as o3d
    import open3d.core as o3c

    from taskgrasp_core.geometry import invert
    from taskgrasp_plugins.fusion.cloud_ops import voxel_block_grid

    vbg = voxel_block_grid(VOXEL_M, BLOCKS)
    for v in views:
        depth = o3d.t.geometry.Image(
            o3c.Tensor(np.where(v.mask, v.depth_m, 0.0).astype(np.float32))
        )
        color = o3d.t.geometry.Image(o3c.Tensor(v.rgb.astype(np.float32) / 255.0))
        K = o3c.Tensor(v.camera.intrinsics.K, o3c.float64)
        T = o3c.Tensor(invert(v.camera.T_world_cam), o3c.float64)
        blocks = vbg.compute_unique_block_coordinates(depth, K, T, 1.0, DEPTH_MAX_M, TRUNC)
        vbg.integrate(blocks, depth, color, K, K, T, 1.0, DEPTH_MAX_M, TRUNC)
    pcd = vbg.extract_point_cloud(1.0)
    return len(pcd.point.positions)


def methods() -> dict[str, Any]:
    from taskgrasp_plugins.fusion.psdf import PsdfFusion
    from taskgrasp_plugins.fusion.tsdf import TsdfFusion

    common = {
        "voxel_size_m": VOXEL_M,
        "trunc_voxel_multiplier": TRUNC,
        "depth_max_m": DEPTH_MAX_M,
        "block_count": BLOCKS,
    }
    tsdf, psdf = TsdfFusion(**common), PsdfFusion(**common)
    return {
        "open3d_tsdf": open3d_tsdf,
        "tsdf": lambda views: len(tsdf.fuse(views)),
        "psdf": lambda views: len(psdf.fuse(views)),
    }


def status_mb(key: str) -> float:
    """A memory figure of this process from /proc/self/status (VmRSS, VmHWM), MB (Linux)."""
    with open("/proc/self/status") as f:
        for line in f:
            if line.startswith(key + ":"):
                return int(line.split()[1]) / 1024
    raise RuntimeError(f"no {key} in /proc/self/status")


def memory_child(folder: str, name: str) -> None:
    """Subprocess body: load, warm the imports, then fuse once; print the memory figures."""
    from taskgrasp_core.capture import load_capture

    views = load_capture(folder).views
    import open3d  # noqa: F401
    import torch  # noqa: F401

    fn = methods()[name]
    # Reset the peak (VmHWM) to the current RSS, so the peak is the fusion's own.
    with open("/proc/self/clear_refs", "w") as f:
        f.write("5")
    before = status_mb("VmRSS")
    fn(views)
    print(json.dumps({"before_mb": before, "peak_mb": status_mb("VmHWM")}))


def main(argv: list[str]) -> int:
    if argv[:1] == ["--memory-child"]:
        memory_child(argv[1], argv[2])
        return 0
    repeats = int(argv[0]) if argv else 7
    from taskgrasp_core.capture import load_capture

    with tempfile.TemporaryDirectory() as tmp:
        folder = Path(tmp) / "capture"
        render_capture(folder)
        views = load_capture(folder).views
        w, h = views[0].camera.intrinsics.width_px, views[0].camera.intrinsics.height_px
        fns = methods()
        points = {name: fn(views) for name, fn in fns.items()}  # warm-up: imports, first calls
        times: dict[str, list[float]] = {name: [] for name in fns}
        for _ in range(repeats):
            for name, fn in fns.items():
                t = time.perf_counter()
                fn(views)
                times[name].append(time.perf_counter() - t)
        memory = {}
        for name in fns:
            out = subprocess.run(
                [sys.executable, __file__, "--memory-child", str(folder), name],
                capture_output=True,
                text=True,
                check=True,
            )
            memory[name] = json.loads(out.stdout.strip().splitlines()[-1])
    import torch

    print(
        f"{len(views)} views at {w}x{h}, voxel {VOXEL_M * 1000:.0f} mm, {repeats} repeats "
        f"(median; min), torch threads {torch.get_num_threads()}, "
        f"OMP_NUM_THREADS={os.environ.get('OMP_NUM_THREADS', 'unset')}"
    )
    print("| method | s (median) | s (min) | points | process peak MB | rise MB |")
    print("|---|---|---|---|---|---|")
    med = {k: statistics.median(v) for k, v in times.items()}
    for name in fns:
        m = memory[name]
        print(
            f"| {name} | {med[name]:.3f} | {min(times[name]):.3f} | {points[name]} | "
            f"{m['peak_mb']:.0f} | {m['peak_mb'] - m['before_mb']:.0f} |"
        )
    print(f"ratio psdf / open3d_tsdf: {med['psdf'] / med['open3d_tsdf']:.2f} (target <= 1.0)")
    print(f"ratio psdf / tsdf plugin: {med['psdf'] / med['tsdf']:.2f}")
    return 0


if __name__ == "__main__":
    sys.exit(main(sys.argv[1:]))
