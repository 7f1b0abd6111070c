"""Stability and task suitability against each realism knob's level (taskgrasp_core.realism).

Run: ``.venv/bin/python benchmarks/bench_realism.py [trials] [out.json] [task]`` (default 5
trials per level, seeds 0..trials-1, task tool_use). Every trial is the default one
(screwdriver canonical_0, pSDF, oracle keypoints, the task model, MuJoCo) for the given task,
one knob at one level and the others off; level 0 is the shared baseline. Tool use by default:
it holds 5 of 5 at level 0, so there is something to lose, while the default handover is the
known hard case (docs/results.md: 33 % stable; 0 of 5 held on these seeds with the TSDF, and the
pSDF found no grasp for 4 of 5, docs/fusion.md). The same seeds at every level, and the knobs draw
from their own generator, so a level changes only what the knob changes. Prints one Markdown
row per knob and level: stable (of trials), task-suitable for handover (of the stable ones),
no grasp and errors. About 10 minutes on a 2-core machine.
"""

from __future__ import annotations

import json
import sys
import tempfile
import time
from pathlib import Path
from typing import Any

LEVELS: dict[str, tuple[float, ...]] = {
    "extrinsic_translation_mm": (2.0, 5.0, 10.0),
    "extrinsic_rotation_deg": (0.5, 1.0, 2.0),
    "mask_erosion_px": (1, 2, 4),
    "mask_dilation_px": (2, 4, 8),
    "spurious_blobs": (2, 5, 10),
    "depth_hole_fraction": (0.05, 0.15, 0.3),
    "flying_pixel_fraction": (0.1, 0.3, 0.6),
}


def settings_for(overrides: list[str]) -> Any:
    from hydra import compose, initialize_config_module

    from taskgrasp_core.config import register_schemas, unpack, with_default_selection

    register_schemas()
    with initialize_config_module(config_module="taskgrasp_conf", version_base="1.3"):
        cfg = compose(config_name="config", overrides=with_default_selection(overrides))
    return unpack(cfg)


def main(argv: list[str]) -> int:
    from taskgrasp_core.pipeline import run_trial
    from taskgrasp_core.plugins import build_registry, discover

    trials = int(argv[0]) if argv else 5
    out_path = Path(argv[1]) if len(argv) > 1 else None
    task = argv[2] if len(argv) > 2 else "tool_use"
    pm, infos = discover()
    registry = build_registry(pm, infos)
    cells: list[tuple[str, float]] = [("baseline", 0.0)]
    cells += [(k, lvl) for k, levels in LEVELS.items() for lvl in levels]
    rows = []
    t0 = time.perf_counter()
    with tempfile.TemporaryDirectory() as tmp:
        for knob, level in cells:
            counts = {"stable": 0, "suitable": 0, "no_grasp": 0, "error": 0, "errors": []}
            for seed in range(trials):
                overrides = [
                    f"seed={seed}",
                    f"task={task}",
                    "keypoints=oracle",  # as its figures were measured (docs/benchmarks.md)
                    "output.scene_png=false",
                    "output.cloud_ply=false",
                    "output.plan=false",
                ]
                if knob != "baseline":
                    overrides.append(f"realism.{knob}={level}")
                s = settings_for(overrides)
                rec = run_trial(s, registry, pm, Path(tmp) / f"{knob}_{level}_{seed}")
                if rec.status == "error":
                    counts["error"] += 1
                    counts["errors"].append(f"{rec.error_stage}: {rec.error}"[:120])
                elif rec.status == "no_grasp":
                    counts["no_grasp"] += 1
                elif rec.execution is not None and rec.execution.stable:
                    counts["stable"] += 1
                    if rec.suitability is not None and rec.suitability.suitable:
                        counts["suitable"] += 1
            rows.append({"knob": knob, "level": level, "trials": trials, **counts})
            print(json.dumps(rows[-1]), flush=True)
    wall = time.perf_counter() - t0
    print(f"\n{len(cells) * trials} trials in {wall / 60:.1f} min\n")
    print(f"task {task}")
    print("| knob | level | stable | task-suitable (of stable) | no grasp | error |")
    print("|---|---|---|---|---|---|")
    for r in rows:
        print(
            f"| {r['knob']} | {r['level']:g} | {r['stable']}/{r['trials']} | "
            f"{r['suitable']}/{r['stable']} | {r['no_grasp']} | {r['error']} |"
        )
    if out_path is not None:
        out_path.write_text(json.dumps({"rows": rows, "wall_s": wall}, indent=1))
    return 0


if __name__ == "__main__":
    sys.exit(main(sys.argv[1:]))
