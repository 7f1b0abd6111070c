"""Contact sheet of keypoint training scenes with random part textures and lights.

Writes docs/figures/keypoints_textures.png (docs/keypoints.md, "Training data"): twelve
scenes drawn as ``datagen`` draws them (seeds 200000-200011, the classes in the library's
order, a random instance, scale, part colours, pose on the tray, lights and textures, each
from the same streams as ``datagen.generate``), with 90 % of the parts textured instead of
datagen's 60 % so the picture shows the patterns. Each tile is the first jittered rig view,
rendered as a 320 x 320 window at the rig's focal length (``--render-px 320``) and shrunk to
240 x 240 (the whole window, so the large dustpans keep their walls in the picture). Run
from the repository root::

    MUJOCO_GL=egl .venv/bin/python tools/keypoints_textures_figure.py [OUT.png]

The figure first shipped in commit 12ff6ba was made by a script that was not committed; this
one follows that commit's description of it (the same seeds, share of textured parts and
draws), not its code: it shows the same objects, colours and patterns, seen from the first
rig view, where the old picture's views differ for some scenes.
"""

from __future__ import annotations

import dataclasses
import os
import sys
from pathlib import Path

import cv2
import numpy as np

SEED0 = 200_000
SCENES = 12
COLUMNS = 4
TEXTURED_SHARE = 0.9
RENDER_PX = 320
TILE_PX = 240
OUT = Path("docs/figures/keypoints_textures.png")


def scene_tiles() -> list[np.ndarray]:
    """The twelve tiles, RGB uint8 (TILE_PX, TILE_PX, 3)."""
    os.environ.setdefault("MUJOCO_GL", "egl")
    from taskgrasp_core.cameras import CameraRig
    from taskgrasp_core.geometry import transform_points
    from taskgrasp_core.types import SceneLayout, SceneSpec
    from taskgrasp_plugins.keypoints.hourglass import datagen
    from taskgrasp_plugins.objects import library
    from taskgrasp_plugins.simulators.mujoco_panda import MujocoPandaBackend
    from taskgrasp_plugins.simulators.mujoco_scene import PART_TEXTURE_PX

    classes = list(datagen.class_keypoints())
    layout = SceneLayout()
    rig = CameraRig()
    sim = MujocoPandaBackend(settle_time_s=0.5, part_textures=True)
    tiles = []
    try:
        for i in range(SCENES):
            # The draws of datagen.generate for scene i, in its order.
            seed = SEED0 + i
            rng = np.random.default_rng(seed)
            cls = classes[i % len(classes)]
            scale = float(rng.uniform(0.85, 1.15))
            obj = getattr(library, f"make_{cls}")(instance="random", seed=seed, scale=scale)
            obj = dataclasses.replace(
                obj, part_rgba=datagen.random_colours(len(obj.part_names), rng)
            )
            T = datagen.pose_on_tray(obj, layout, rng, 0.08)
            state = sim.reset(SceneSpec(layout, obj, T), seed)
            lights = datagen.random_lighting(sim.light_count(), np.random.default_rng((seed, 1)))
            sim.set_lighting(**lights)
            textures = datagen.random_textures(
                len(obj.part_names),
                np.random.default_rng((seed, 2)),
                TEXTURED_SHARE,
                PART_TEXTURE_PX,
            )
            sim.set_part_textures(textures)
            V = transform_points(state.T_world_obj, obj.vertices_obj)
            aim = 0.5 * (V.min(axis=0) + V.max(axis=0))
            cams = datagen.jittered_cameras(layout, rig, 1, rng, aim, RENDER_PX)
            (view,) = sim.render(cams)
            tiles.append(cv2.resize(view.rgb, (TILE_PX, TILE_PX), interpolation=cv2.INTER_AREA))
            print(f"scene {i}: {cls}, seed {seed}", flush=True)
    finally:
        sim.close()
    return tiles


def main(argv: list[str] | None = None) -> None:
    """Render the tiles and write the sheet (to ``argv[0]``, default docs/figures/...)."""
    args = sys.argv[1:] if argv is None else argv
    out = Path(args[0]) if args else OUT
    tiles = scene_tiles()
    rows = [np.hstack(tiles[r : r + COLUMNS]) for r in range(0, len(tiles), COLUMNS)]
    sheet = np.vstack(rows)
    out.parent.mkdir(parents=True, exist_ok=True)
    cv2.imwrite(str(out), np.ascontiguousarray(sheet[:, :, ::-1]))
    print(f"wrote {out} ({sheet.shape[1]}x{sheet.shape[0]})")


if __name__ == "__main__":
    main()
