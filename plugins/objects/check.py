"""``taskgrasp-object``: check users' object specs, and align a scan to its class's frame.

``taskgrasp-object check SPEC... [--out SHEET.png]`` loads each spec, prints what it found
(parts and their triangles, mass, centre of mass, collision pieces, load time) and every
warning (a region or group that catches no triangle, a keypoint more than 5 mm outside the
surface unless documented as off-surface, a repaired non-watertight mesh, the centre of mass
outside the support), drops each object on a plane (:func:`resting.drop_test`), and renders a
labelled contact sheet of the specs. Exit status: 2 when a spec does not load (a config
error), 1 when an object does not come to rest, else 0; warnings do not change it.

``taskgrasp-object frame SPEC`` prints the ``pose_offset`` that ``pose_offset: auto`` computes
(:func:`frames.class_frame`), to freeze it in the spec.
"""

from __future__ import annotations

import argparse
import os
import sys
import time
from collections.abc import Sequence
from pathlib import Path

import numpy as np

from taskgrasp_core.errors import ConfigError, TaskGraspError

EXIT_CONFIG_ERROR = 2
EXIT_NOT_AT_REST = 1


def check_specs(specs: Sequence[str], out: Path | None, drop: bool = True, columns: int = 3) -> int:
    """Check every spec (module doc), print the report, write the sheet; the exit status."""
    from taskgrasp_plugins.objects.mesh_spec import load

    status = 0
    models, captions = [], []
    for path in specs:
        print(f"{path}:")
        t0 = time.perf_counter()
        try:
            loaded = load(path)
        except TaskGraspError as exc:
            print(f"  error: {exc}")
            status = EXIT_CONFIG_ERROR
            continue
        dt = time.perf_counter() - t0
        m = loaded.model
        parts = ", ".join(
            f"{n} {int((m.face_parts == i).sum())}" for i, n in enumerate(m.part_names)
        )
        print(f"  {m.class_name} / {m.instance}: {len(m.faces)} triangles ({parts}), "
              f"{len(m.collision_hulls)} collision pieces, loaded in {dt:.2f} s")  # fmt: skip
        masses = ", ".join(f"{k} {1000 * v:.0f} g" for k, v in loaded.part_mass_kg.items() if v)
        print(f"  mass {1000 * m.mass_kg:.0f} g{' (' + masses + ')' if masses else ''}, "
              f"centre of mass {np.round(1000 * m.com_obj, 1).tolist()} mm")  # fmt: skip
        for w in loaded.warnings:
            print(f"  warning: {w}")
        caption = [Path(path).name, f"{len(loaded.warnings)} warning(s)"]
        if drop:
            from taskgrasp_plugins.objects.resting import drop_test

            r = drop_test(m)
            verdict = "rests" if r.at_rest else "does NOT rest"
            print(f"  drop test: {verdict} (speed {1000 * r.linear_speed_m_s:.2f} mm/s, "
                  f"{r.angular_speed_rad_s:.3f} rad/s; tilt {r.tilt_rad:.3f} rad; "
                  f"penetration {1000 * r.penetration_m:.2f} mm)")  # fmt: skip
            caption.append(f"drop: {verdict}, tilt {r.tilt_rad:.2f} rad")
            if not r.at_rest and status == 0:
                status = EXIT_NOT_AT_REST
        models.append(m)
        captions.append(caption)
    if out is not None and models:
        import cv2

        from taskgrasp_plugins.objects.contact_sheet import contact_sheet

        sheet = contact_sheet(models, min(columns, len(models)), captions)
        out.parent.mkdir(parents=True, exist_ok=True)
        cv2.imwrite(str(out), sheet)
        print(f"wrote {out} ({sheet.shape[1]}x{sheet.shape[0]})")
    return status


def print_frame(spec: str) -> int:
    """Print the ``pose_offset`` that ``auto`` gives for ``spec``."""
    from taskgrasp_plugins.objects.frames import rpy_of
    from taskgrasp_plugins.objects.mesh_spec import load, up_rotation

    try:
        loaded = load(spec)
    except TaskGraspError as exc:
        print(f"taskgrasp-object: error: {exc}", file=sys.stderr)
        return EXIT_CONFIG_ERROR
    cfg, T = loaded.spec, loaded.T_obj_mesh
    # T_obj_mesh = [s Rp R_up | t]: undo the units and the up axis to get the pose offset
    Rp = T[:3, :3] / (cfg.units_m * cfg.scale) @ up_rotation(cfg.up_axis).T
    T = np.eye(4)
    T[:3, :3] = Rp
    T[:3, 3] = loaded.T_obj_mesh[:3, 3]
    xyz = ", ".join(f"{v:.6f}" for v in T[:3, 3])
    rpy = ", ".join(f"{v:.6f}" for v in rpy_of(T[:3, :3]))
    print(f"pose_offset: {{xyz: [{xyz}], rpy: [{rpy}]}}")
    return 0


def main(argv: Sequence[str] | None = None) -> int:
    """Command-line entry (module doc)."""
    os.environ.setdefault("MUJOCO_GL", "egl")
    ap = argparse.ArgumentParser(prog="taskgrasp-object", description=__doc__.splitlines()[0])
    sub = ap.add_subparsers(dest="command", required=True)
    c = sub.add_parser("check", help="load specs, report warnings, drop test, contact sheet")
    c.add_argument("specs", nargs="+", help="object spec YAML files")
    c.add_argument("--out", type=Path, default=Path("object_check.png"),
                   help="contact sheet PNG (default: object_check.png)")  # fmt: skip
    c.add_argument("--no-sheet", action="store_true", help="do not render the sheet")
    c.add_argument("--no-drop", action="store_true", help="skip the drop test")
    c.add_argument("--columns", type=int, default=3)
    f = sub.add_parser("frame", help="print the pose_offset that 'auto' computes")
    f.add_argument("spec")
    args = ap.parse_args(argv)
    try:
        if args.command == "frame":
            return print_frame(args.spec)
        out = None if args.no_sheet else args.out
        return check_specs(args.specs, out, drop=not args.no_drop, columns=args.columns)
    except ConfigError as exc:  # pragma: no cover - check_specs reports per spec
        print(f"taskgrasp-object: error: {exc}", file=sys.stderr)
        return EXIT_CONFIG_ERROR


def console_main() -> None:
    """``[project.scripts]`` entry: exit with :func:`main`'s status."""
    sys.exit(main())


if __name__ == "__main__":
    console_main()
