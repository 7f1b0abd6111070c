"""Console scripts for task models: ``taskgrasp-exemplar`` makes exemplars, ``taskgrasp-fit``
fits models from them.

Examples::

    # an exemplar from a library object, its cloud fused from simulated views (as at run time)
    taskgrasp-exemplar screwdriver handover -o my/screwdriver__handover.yaml
    # ... from a user's mesh spec, good points on its "grip" part
    taskgrasp-exemplar mesh tool_use --spec drill.yaml --parts grip -o drill__tool_use.yaml
    # ... from a recorded cloud, the indices of its good points and a skeleton
    taskgrasp-exemplar --cloud scan.ply --good good.txt --keypoints skeleton.yaml \\
        --class drill --task tool_use -o drill__tool_use.yaml
    # fit (one progress line per keypoint mixture); -o a file or a folder
    taskgrasp-fit drill__tool_use.yaml -o models/
    # regenerate every shipped exemplar and model (needs MuJoCo)
    taskgrasp-fit --shipped

A skeleton file for ``--keypoints`` is YAML: ``keypoints: {name: [x, y, z]}`` and ``links:
[[a, b], ...]`` in the cloud's frame (metres).
"""

from __future__ import annotations

import argparse
import hashlib
import json
import sys
import time
from collections.abc import Sequence
from pathlib import Path
from typing import Any

import numpy as np
import yaml

from taskgrasp_core.config import TrialSettings
from taskgrasp_core.errors import TaskGraspError
from taskgrasp_core.types import ObjectModel
from taskgrasp_plugins.constraints.exemplar import (
    EXEMPLAR_PARTS,
    EXEMPLARS_DIR,
    Exemplar,
    exemplar_from_cloud,
    exemplar_from_object,
    load_exemplar,
    save_exemplar,
)
from taskgrasp_plugins.constraints.task_model import (
    MODELS_DIR,
    fit_task_model,
    model_path,
    save_model,
)

EXIT_ERROR = 2


def _read_ply_points(path: Path) -> np.ndarray:
    import open3d as o3d

    if not path.is_file():
        raise TaskGraspError(f"--cloud {path}: does not exist")
    pcd = o3d.io.read_point_cloud(str(path))
    pts = np.asarray(pcd.points, dtype=np.float64)
    if len(pts) == 0:
        raise TaskGraspError(f"--cloud {path}: no points read (expected a PLY/PCD point cloud)")
    return pts


def _overrides(object_name: str, instance: str, seed: int, spec: str | None) -> list[str]:
    out = [f"object={object_name}", f"object.instance={instance}", f"seed={seed}"]
    if spec is not None:
        out.append(f"object.spec={spec}")
    return [*out, "object.scale_range=[1.0,1.0]"]


def exemplar_object(
    object_name: str,
    *,
    instance: str = "canonical_0",
    spec: str | None = None,
    sim: str = "mujoco",
    seed: int = 0,
) -> tuple[ObjectModel, TrialSettings]:
    """The object an exemplar of these arguments is made of, and the trial settings its scene
    is observed with (a bare trial's defaults), without simulating anything."""
    from taskgrasp_core.pipeline import object_kwargs
    from taskgrasp_core.plugins import build_registry, discover
    from taskgrasp_plugins.constraints.observe import compose_settings

    settings = compose_settings([*_overrides(object_name, instance, seed, spec), f"+sim={sim}"])
    pm, infos = discover()
    factory = build_registry(pm, infos).factory("objects", object_name, "object")
    return factory(**object_kwargs(factory, settings, 1.0)), settings


def mesh_sha256(obj: ObjectModel) -> str:
    """sha256 of an object's mesh as the judge and the exemplar labels see it: vertices,
    triangles, each triangle's part and the part names."""
    h = hashlib.sha256()
    for a in (obj.vertices_obj, obj.faces, obj.face_parts):
        arr = np.ascontiguousarray(a)
        h.update(f"{arr.dtype}{arr.shape}".encode())
        h.update(arr.tobytes())
    h.update(json.dumps(list(obj.part_names)).encode())
    return h.hexdigest()


def exemplar_recipe(obj: ObjectModel, settings: TrialSettings) -> dict[str, Any]:
    """What a simulated exemplar's cloud is made with, besides the code: the object's mesh,
    the masks, the depth noise and the fusion of a bare trial (recorded in the exemplar's
    ``source.made_with``; a shipped exemplar whose recipe differs from today's is stale)."""
    masks = "simulator" if settings.source.masks == "simulator" else "segmentation"
    return _plain_data(
        {
            "mesh_sha256": mesh_sha256(obj),
            "masks_from": masks,
            "segmentation": dict(settings.source.segmentation) if masks == "segmentation" else {},
            "depth_noise": settings.sim.settings.get("depth_noise", {}),
            "fusion": {"name": settings.fusion.name, **dict(settings.fusion.settings)},
        }
    )


def _plain_data(value: Any) -> Any:
    """``value`` as YAML/JSON-plain data (mappings, lists, numbers, strings)."""
    return json.loads(
        json.dumps(value, default=lambda v: v.tolist() if hasattr(v, "tolist") else str(v))
    )


def make_object_exemplar(
    object_name: str,
    task: str,
    *,
    instance: str = "canonical_0",
    spec: str | None = None,
    parts: Sequence[str] | None = None,
    cloud: str = "sim",
    sim: str = "mujoco",
    seed: int = 0,
) -> Exemplar:
    """An exemplar of a library object (or mesh spec), its cloud fused from simulated views
    (``cloud="sim"``, as a bare trial observes the scene) or sampled on the mesh
    (``cloud="mesh"``)."""
    source: dict[str, Any] = {
        "object": object_name,
        "instance": instance,
        "seed": seed,
        "cloud": cloud,
    }
    if cloud == "mesh":
        obj, _ = exemplar_object(object_name, instance=instance, spec=spec, sim=sim, seed=seed)
        return exemplar_from_object(obj, task, parts, seed=seed, source=source)
    if cloud != "sim":
        raise TaskGraspError(f"--cloud-from: expected 'sim' or 'mesh', got {cloud!r}")
    from taskgrasp_plugins.constraints.observe import Observer

    observer = Observer(sim=sim)
    try:
        seen = observer.observe(_overrides(object_name, instance, seed, spec))
    finally:
        observer.close()
    source["sim"] = sim
    source["made_with"] = exemplar_recipe(seen.object, seen.settings)
    assert source["made_with"]["masks_from"] == seen.masks_from
    return exemplar_from_object(
        seen.object,
        task,
        parts,
        points_world=seen.cloud.points_world,
        T_world_obj=seen.T_world_obj,
        source=source,
    )


def exemplar_main(argv: Sequence[str] | None = None) -> int:
    """``taskgrasp-exemplar``: make an exemplar (YAML + NPZ)."""
    ap = argparse.ArgumentParser(prog="taskgrasp-exemplar", description=__doc__.split("\n")[0])
    ap.add_argument("object", nargs="?", help="object class of the library, or 'mesh'")
    ap.add_argument("task", nargs="?", help="task the good points are for")
    ap.add_argument("-o", "--output", required=True, help="exemplar YAML to write")
    ap.add_argument("--instance", default="canonical_0")
    ap.add_argument("--spec", help="mesh spec YAML (with object 'mesh')")
    ap.add_argument("--parts", help="comma-separated good parts (default: the class's table)")
    ap.add_argument("--cloud-from", default="sim", choices=("sim", "mesh"))
    ap.add_argument("--sim", default="mujoco")
    ap.add_argument("--seed", type=int, default=0)
    ap.add_argument("--cloud", help="a recorded cloud (PLY) instead of an object")
    ap.add_argument("--good", help="text file of good point indices into --cloud")
    ap.add_argument("--keypoints", help="YAML skeleton (keypoints: {name: [x,y,z]}, links)")
    ap.add_argument("--class", dest="class_name", help="class of the recorded object")
    ap.add_argument("--task", dest="task_opt", help="task, with --cloud")
    args = ap.parse_args(argv)
    try:
        if args.cloud:
            missing = [
                f"--{n}" for n in ("good", "keypoints", "class", "task") if not _given(args, n)
            ]
            if missing:
                raise TaskGraspError(f"--cloud needs {', '.join(missing)}")
            points = _read_ply_points(Path(args.cloud))
            good = np.loadtxt(args.good, dtype=np.int64, ndmin=1)
            skel = yaml.safe_load(Path(args.keypoints).read_text()) or {}
            if not isinstance(skel.get("keypoints"), dict):
                raise TaskGraspError(f"--keypoints {args.keypoints}: needs keypoints: {{name: p}}")
            ex = exemplar_from_cloud(
                points,
                good.tolist(),
                skel["keypoints"],
                [tuple(link) for link in skel.get("links") or ()],
                args.class_name,
                args.task_opt,
                source={"cloud": str(args.cloud)},
            )
        else:
            if not (args.object and args.task):
                ap.error("give OBJECT TASK, or --cloud with --good, --keypoints, --class, --task")
            parts = args.parts.split(",") if args.parts else None
            ex = make_object_exemplar(
                args.object,
                args.task,
                instance=args.instance,
                spec=args.spec,
                parts=parts,
                cloud=args.cloud_from,
                sim=args.sim,
                seed=args.seed,
            )
        path = save_exemplar(ex, args.output)
    except (TaskGraspError, OSError, ValueError) as exc:
        print(f"taskgrasp-exemplar: error: {exc}", file=sys.stderr)
        return EXIT_ERROR
    print(f"{path}: {len(ex.points)} points, {int(ex.good.sum())} good ({', '.join(ex.parts)})")
    return 0


def _given(args: argparse.Namespace, name: str) -> bool:
    attr = {"class": "class_name", "task": "task_opt"}.get(name, name)
    return bool(getattr(args, attr))


def fit_one(exemplar_path: Path, output: Path, quiet: bool = False) -> Path:
    """Fit the exemplar at ``exemplar_path`` and write the model to ``output`` (file or folder)."""
    ex = load_exemplar(exemplar_path)
    if output.suffix != ".json":
        output = output / f"{ex.class_name}__{ex.task}.json"
    say = (lambda _line: None) if quiet else print
    say(f"{ex.class_name}/{ex.task}: {len(ex.points)} points, {int(ex.good.sum())} good")
    t0 = time.perf_counter()
    model = fit_task_model(ex, progress=say)
    save_model(model, output)
    say(f"  -> {output} ({time.perf_counter() - t0:.1f} s)")
    return output


def shipped() -> None:
    """Regenerate every shipped exemplar (canonical_0, fused from MuJoCo views) and model."""
    for cls, tasks in EXEMPLAR_PARTS.items():
        for task in tasks:
            ex = make_object_exemplar(cls, task)
            path = save_exemplar(ex, EXEMPLARS_DIR / f"{cls}__{task}.yaml")
            fit_one(path, model_path(f"{cls}/{task}", MODELS_DIR))


def fit_main(argv: Sequence[str] | None = None) -> int:
    """``taskgrasp-fit``: fit task models from exemplars."""
    ap = argparse.ArgumentParser(prog="taskgrasp-fit", description="Fit task models.")
    ap.add_argument("exemplars", nargs="*", help="exemplar YAML files")
    ap.add_argument("-o", "--output", default=".", help="model file (.json) or folder")
    ap.add_argument("--shipped", action="store_true", help="regenerate the shipped models")
    args = ap.parse_args(argv)
    try:
        if args.shipped:
            shipped()
            return 0
        if not args.exemplars:
            ap.error("give exemplar files, or --shipped")
        out = Path(args.output)
        if len(args.exemplars) > 1 and out.suffix == ".json":
            ap.error("-o must be a folder when fitting several exemplars")
        for e in args.exemplars:
            fit_one(Path(e), out)
    except (TaskGraspError, OSError) as exc:
        print(f"taskgrasp-fit: error: {exc}", file=sys.stderr)
        return EXIT_ERROR
    return 0


if __name__ == "__main__":  # pragma: no cover
    sys.exit(fit_main())
