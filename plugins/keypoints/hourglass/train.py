"""Train the hourglass detector on crops written by :mod:`.datagen`.

``python -m taskgrasp_plugins.keypoints.hourglass.train --data DIR --run RUN_DIR`` (or the
console script ``taskgrasp-train-keypoints``). It

- splits the data by object instance: seeds whose CRC-32 (of the decimal string) is a
  multiple of ``val_every`` are the fixed validation split (every view of an instance falls
  on one side; about one instance in ``val_every`` of every class),
- augments each batch: random rotation, scale and shift of the crop (keypoints moved with it),
  brightness, contrast and per-channel colour gain (standing in for lighting randomisation),
  pixel noise,
- supervises every stack (intermediate supervision) with an MSE between its heatmaps and
  Gaussians of peak 1 (visible keypoint), ``occluded_amplitude`` (self-occluded) or an empty
  map (outside the crop), on the channels of the sample's class only; each pixel's squared
  error is weighted by ``1 + fg_weight * target`` so the few pixels near a keypoint are not
  outvoted by the empty rest of the map (``fg_weight`` 0: the plain MSE),
- can start from a model file (``--init``: fine-tuning; its network and classes must match)
  and leave out rows of chosen classes of a data directory (``--drop DIR=CLASS[,CLASS]``: crops
  made before that class's generator changed),
- checkpoints to ``RUN_DIR/checkpoint.pt`` every ``checkpoint_every`` iterations and resumes
  from it when started again with the same run directory (with the checkpoint's settings,
  except ``--iterations`` when given: that extends or shortens the cosine schedule),
- validates every ``val_every_iters`` iterations: PCK@0.05 (a keypoint counts when its peak is
  within 0.05 x the crop side of the truth) per class, appended to ``RUN_DIR/metrics.jsonl``,
- writes the final model file (:mod:`.weights`) to ``RUN_DIR/hourglass.pt``.

Uses CUDA when present; results have the same format either way.
"""

from __future__ import annotations

import argparse
import json
import math
import sys
import time
import zlib
from pathlib import Path
from typing import Any

import numpy as np
import torch
from torch.nn import functional as nnf

from taskgrasp_core.errors import InputError
from taskgrasp_plugins.keypoints.hourglass import weights as wfile
from taskgrasp_plugins.keypoints.hourglass.crop import DEPTH_SCALE_M
from taskgrasp_plugins.keypoints.hourglass.network import (
    StackedHourglass,
    gaussian_heatmaps,
    soft_argmax_peaks,
)

DEFAULTS: dict[str, Any] = dict(
    n_stacks=2,
    n_features=48,
    input_px=128,
    heatmap_px=32,
    depth=3,
    sigma_px=1.0,
    occluded_amplitude=0.5,
    fg_weight=0.0,
    batch_size=16,
    iterations=3000,
    lr=1e-3,
    warmup=100,
    weight_decay=0.0,
    val_every=10,
    val_every_iters=250,
    checkpoint_every=100,
    seed=0,
)


ARRAYS = ("rgb", "mask", "depth_m", "class_index", "seed", "keypoints_px", "visibility")


def parse_drop(specs: list[str] | None, data_dirs: list[Path]) -> dict[Path, set[str]]:
    """``DIR=CLASS[,CLASS]`` strings -> {data dir: classes to leave out}.

    Raises :class:`InputError` naming the string when it is malformed or names a directory
    that is not among ``data_dirs``.
    """
    out: dict[Path, set[str]] = {}
    known = {d.resolve(): d for d in data_dirs}
    for spec in specs or []:
        d, sep, cls = spec.partition("=")
        if not sep or not cls:
            raise InputError(f"--drop {spec!r}: expected DIR=CLASS[,CLASS]")
        key = known.get(Path(d).resolve())
        if key is None:
            raise InputError(f"--drop {spec!r}: {d} is not one of the --data directories")
        out.setdefault(key, set()).update(c for c in cls.split(",") if c)
    return out


def load_data(
    data_dirs: list[Path], drop: dict[Path, set[str]] | None = None
) -> tuple[dict[str, Any], dict[str, np.ndarray]]:
    """The manifests and the concatenated shards of one or more datagen directories (which
    must agree on classes, keypoints and crop size), without the rows of the classes ``drop``
    names for a directory."""
    drop = drop or {}
    manifests = [json.loads((d / "manifest.json").read_text()) for d in data_dirs]
    first = manifests[0]
    for d, m in zip(data_dirs, manifests, strict=True):
        same = (m["classes"], m["keypoints"], m["settings"]["crop_px"])
        if same != (first["classes"], first["keypoints"], first["settings"]["crop_px"]):
            raise InputError(
                f"training data {d}: classes, keypoints or crop size differ from {data_dirs[0]}"
            )
    parts: dict[str, list[np.ndarray]] = {}
    rows_kept: dict[Path, int] = {}
    for d, m in zip(data_dirs, manifests, strict=True):
        unknown = drop.get(d, set()) - set(m["classes"])
        if unknown:
            raise InputError(f"--drop {d}: no class {sorted(unknown)} in {m['classes']}")
        dropped = [m["classes"].index(c) for c in drop.get(d, set())]
        rows_kept[d] = 0
        for s in m["shards"]:
            with np.load(d / s["file"]) as z:
                keep = ~np.isin(z["class_index"], dropped)
                rows_kept[d] += int(keep.sum())
                for k in ARRAYS:
                    parts.setdefault(k, []).append(z[k][keep])
    summary = {
        "classes": first["classes"],
        "keypoints": first["keypoints"],
        "pad_frac": first["settings"]["pad_frac"],
        "sources": [
            {
                # Names only: a model file travels, the machine's paths do not.
                "dir": Path(d).name,
                "seed0": m["settings"]["seed0"],
                "scenes": sum(s["scenes"] for s in m["shards"]),
                "rows": sum(s["rows"] for s in m["shards"]),
                "rows_used": rows_kept[d],
                "dropped_classes": sorted(drop.get(d, set())),
                "render_px": m["settings"].get("render_px"),
                "seconds": m.get("seconds"),
            }
            for d, m in zip(data_dirs, manifests, strict=True)
        ],
    }
    return summary, {k: np.concatenate(v) for k, v in parts.items()}


def batch_inputs(data: dict[str, np.ndarray], idx: np.ndarray) -> torch.Tensor:
    """(B, 5, S, S) network inputs of rows ``idx`` (the :func:`.crop.network_input` recipe)."""
    rgb = torch.from_numpy(data["rgb"][idx]).float().permute(0, 3, 1, 2) / 255.0
    mask = torch.from_numpy(data["mask"][idx]).float()[:, None]
    d = torch.from_numpy(data["depth_m"][idx].astype(np.float32))[:, None]
    ok = (mask > 0) & (d > 0)
    ref = torch.stack(
        [d[i][ok[i]].median() if ok[i].any() else torch.tensor(0.0) for i in range(len(idx))]
    ).reshape(-1, 1, 1, 1)
    rel = torch.where(d > 0, ((d - ref) / DEPTH_SCALE_M).clamp(-1, 1), torch.zeros_like(d))
    return torch.cat([rgb, mask, rel], dim=1)


def augment(
    x: torch.Tensor, kp: torch.Tensor, gen: torch.Generator
) -> tuple[torch.Tensor, torch.Tensor]:
    """Random similarity transform (+-30 deg, x0.8-1.2, +-10 % shift) and photometric jitter.

    ``kp`` (B, K, 2) crop pixels are moved with the image; returns the new input and keypoints.
    """
    b, _, s, _ = x.shape
    u = lambda lo, hi, *shape: lo + (hi - lo) * torch.rand(*shape, generator=gen)  # noqa: E731
    ang = u(-math.pi / 6, math.pi / 6, b)
    scale = u(0.8, 1.2, b)
    shift = u(-0.1, 0.1, b, 2)
    cos, sin = torch.cos(ang), torch.sin(ang)
    # theta maps output normalised coords to input normalised coords (align_corners=False).
    A = (
        torch.stack([torch.stack([cos, -sin], -1), torch.stack([sin, cos], -1)], dim=1)
        / scale[:, None, None]
    )
    theta = torch.cat([A, shift[:, :, None]], dim=2)
    grid = nnf.affine_grid(theta, list(x.shape), align_corners=False)
    img = nnf.grid_sample(x[:, :3], grid, mode="bilinear", align_corners=False)
    rest = nnf.grid_sample(x[:, 3:], grid, mode="nearest", align_corners=False)
    # Keypoints: input normalised n_in = A n_out + shift  =>  n_out = A^-1 (n_in - shift).
    n_in = (kp + 0.5) * (2.0 / s) - 1.0
    n_out = torch.linalg.solve(A[:, None], (n_in - shift[:, None])[..., None])[..., 0]
    kp_out = (n_out + 1.0) * (s / 2.0) - 0.5
    gain = u(0.6, 1.4, b, 1, 1, 1) * u(0.8, 1.2, b, 3, 1, 1)
    mean = img.mean(dim=(1, 2, 3), keepdim=True)
    contrast = u(0.7, 1.3, b, 1, 1, 1)
    img = ((img - mean) * contrast + mean) * gain
    img = img + 0.02 * torch.randn(img.shape, generator=gen)
    return torch.cat([img.clamp(0, 1), rest], dim=1), kp_out


def targets(
    kp_px: torch.Tensor,
    vis: torch.Tensor,
    cls: torch.Tensor,
    layout: list[slice],
    n_channels: int,
    input_px: int,
    heatmap_px: int,
    sigma_px: float,
    occluded_amplitude: float,
) -> tuple[torch.Tensor, torch.Tensor]:
    """Heatmap targets (B, C, R, R) and channel weights (B, C): 1 on the class's channels."""
    b, k_max, _ = kp_px.shape
    r = input_px / heatmap_px
    xy_hm = (kp_px + 0.5) / r - 0.5
    inside = ((kp_px >= -0.5) & (kp_px <= input_px - 0.5)).all(-1)
    amp = torch.where(vis == 2, 1.0, torch.where(vis == 1, occluded_amplitude, 0.0)) * inside
    small = gaussian_heatmaps(xy_hm, amp.float(), heatmap_px, sigma_px)  # (B, K_max, R, R)
    tgt = torch.zeros(b, n_channels, heatmap_px, heatmap_px)
    wgt = torch.zeros(b, n_channels)
    for i in range(b):
        sl = layout[int(cls[i])]
        k = sl.stop - sl.start
        tgt[i, sl] = small[i, :k]
        wgt[i, sl] = 1.0
    return tgt, wgt


def evaluate(
    net: StackedHourglass,
    data: dict[str, np.ndarray],
    idx: np.ndarray,
    classes: list[str],
    layout: list[slice],
    cfg: dict[str, Any],
    device: torch.device,
) -> dict[str, Any]:
    """PCK@0.05 of the crop side per class (keypoints inside the crop, visible or not) and the
    mean pixel error, on rows ``idx``."""
    net.eval()
    hits = {c: [0, 0] for c in classes}
    err_px: dict[str, list[float]] = {c: [] for c in classes}
    with torch.no_grad():
        for s in range(0, len(idx), 64):
            rows = idx[s : s + 64]
            x = batch_inputs(data, rows).to(device)
            hm = net(x)[-1].cpu()
            xy, _ = soft_argmax_peaks(hm)
            r = cfg["input_px"] / cfg["heatmap_px"]
            uv = (xy + 0.5) * r - 0.5
            for j, row in enumerate(rows):
                c = int(data["class_index"][row])
                sl = layout[c]
                k = sl.stop - sl.start
                pred = uv[j, sl].numpy()
                true = data["keypoints_px"][row, :k]
                vis = data["visibility"][row, :k]
                for kk in range(k):
                    if vis[kk] == 0:
                        continue
                    e = float(np.linalg.norm(pred[kk] - true[kk]))
                    hits[classes[c]][0] += e < 0.05 * cfg["input_px"]
                    hits[classes[c]][1] += 1
                    err_px[classes[c]].append(e)
    net.train()
    pck = {c: (h / n if n else float("nan")) for c, (h, n) in hits.items()}
    all_h = sum(h for h, _ in hits.values())
    all_n = sum(n for _, n in hits.values())
    return {
        "pck@0.05": pck,
        "pck@0.05_all": all_h / max(all_n, 1),
        "median_err_crop_px": {
            c: float(np.median(v)) if v else float("nan") for c, v in err_px.items()
        },
    }


def _progress(it: int, total: int, t0: float, it0: int, loss: float) -> None:
    done = it - it0
    rate = (time.time() - t0) / max(done, 1)
    eta = rate * (total - it)
    bar = "#" * int(30 * it / total)
    sys.stdout.write(
        f"\r[{bar:<30}] {it}/{total} loss {loss:.5f} {rate:.2f} s/it ETA {eta / 60:.1f} min"
    )
    sys.stdout.flush()


def heatmap_loss(
    outs: list[torch.Tensor], tgt: torch.Tensor, wgt: torch.Tensor, fg_weight: float
) -> torch.Tensor:
    """Intermediate supervision: the weighted MSE of every stack's heatmaps, summed.

    Each pixel's squared error counts ``1 + fg_weight * target``; each channel's mean is
    weighted by ``wgt`` (1 on the sample's class channels, 0 elsewhere).
    """
    pix = 1.0 + fg_weight * tgt
    per = [(((o - tgt) ** 2) * pix).mean(dim=(2, 3)) for o in outs]
    return torch.stack([(p * wgt).sum() / wgt.sum() for p in per]).sum()


def _plain(value: Any) -> Any:
    """``value`` as JSON's plain types (numpy scalars and paths become numbers and strings),
    which ``torch.load(weights_only=True)`` reads back."""
    return json.loads(
        json.dumps(value, default=lambda v: v.item() if hasattr(v, "item") else str(v))
    )


def load_checkpoint(path: Path, device: Any = "cpu") -> dict[str, Any]:
    """A training checkpoint, read with ``weights_only=True``: tensors and plain data only, so
    loading it cannot run code. A file holding any other object (a pickled class, a
    checkpoint written before plain-data checkpoints) is refused with :class:`InputError`
    naming it."""
    try:
        state = torch.load(path, map_location=device, weights_only=True)
    except Exception as err:
        raise InputError(
            f"checkpoint {path}: not a checkpoint of tensors and plain data, refused (loading "
            f"other objects could run code from the file; delete it to train afresh): {err}"
        ) from err
    missing = {"model", "optimizer", "torch_rng", "numpy_rng", "iteration", "config"} - set(
        state if isinstance(state, dict) else ()
    )
    if missing:
        raise InputError(f"checkpoint {path}: not a training checkpoint (lacks {sorted(missing)})")
    return dict(state)


def train(
    data_dirs: list[Path],
    run_dir: Path,
    max_minutes: float | None = None,
    init: Path | None = None,
    drop: list[str] | None = None,
    **overrides: Any,
) -> dict[str, Any]:
    """Train (or resume) into ``run_dir``; returns the last validation metrics.

    ``init``: a model file to start from (ignored when resuming a checkpoint); ``drop``:
    ``DIR=CLASS[,CLASS]`` rows to leave out (:func:`parse_drop`).
    """
    cfg = {**DEFAULTS, **{k: v for k, v in overrides.items() if v is not None}}
    run_dir.mkdir(parents=True, exist_ok=True)
    device = torch.device("cuda" if torch.cuda.is_available() else "cpu")
    manifest, data = load_data(list(data_dirs), parse_drop(drop, list(data_dirs)))
    classes = list(manifest["classes"])
    keypoints = manifest["keypoints"]
    layout, start = [], 0
    for c in classes:
        layout.append(slice(start, start + len(keypoints[c])))
        start += len(keypoints[c])
    n_channels = start
    # A hash of the seed, not the seed itself: datagen draws classes in turn, so a residue of
    # the seed would pick the same few classes.
    val_mask = np.array(
        [zlib.crc32(str(int(s)).encode()) % cfg["val_every"] == 0 for s in data["seed"]]
    )
    val_idx, train_idx = np.flatnonzero(val_mask), np.flatnonzero(~val_mask)
    if len(train_idx) < cfg["batch_size"]:
        raise InputError(
            f"training data {[str(d) for d in data_dirs]}: {len(train_idx)} training crops "
            f"after the validation split; a batch needs {cfg['batch_size']}"
        )
    net_kw = dict(
        n_channels=n_channels,
        n_stacks=cfg["n_stacks"],
        n_features=cfg["n_features"],
        input_px=cfg["input_px"],
        heatmap_px=cfg["heatmap_px"],
        depth=cfg["depth"],
        in_channels=5,
    )
    torch.manual_seed(cfg["seed"])
    net = StackedHourglass(**net_kw).to(device)
    init_info = None
    if init is not None and not (run_dir / "checkpoint.pt").exists():
        start_from = wfile.load(init)
        if start_from.network != net_kw or list(start_from.classes) != classes:
            raise InputError(
                f"--init {init}: network {start_from.network} / classes "
                f"{list(start_from.classes)} differ from this run's {net_kw} / {classes}"
            )
        net.load_state_dict(start_from.state_dict)
        init_info = {
            "file": Path(init).name,
            "metrics": start_from.training.get("metrics"),
            "train_seconds": (start_from.training.get("metrics") or {}).get("train_seconds"),
        }
    opt = torch.optim.Adam(net.parameters(), lr=cfg["lr"], weight_decay=cfg["weight_decay"])
    gen = torch.Generator().manual_seed(cfg["seed"])
    rng = np.random.default_rng(cfg["seed"])
    it, seconds, metrics = 0, 0.0, {}
    ckpt = run_dir / "checkpoint.pt"
    if ckpt.exists():
        state = load_checkpoint(ckpt, device)
        net.load_state_dict(state["model"])
        opt.load_state_dict(state["optimizer"])
        gen.set_state(state["torch_rng"])
        rng.bit_generator.state = state["numpy_rng"]
        it, seconds, metrics = state["iteration"], state["seconds"], state.get("metrics", {})
        cfg = state["config"]
        if overrides.get("iterations") is not None:  # a longer (or shorter) schedule
            cfg["iterations"] = int(overrides["iterations"])
        init_info = state.get("init")
        print(f"resumed at iteration {it} ({seconds / 60:.1f} min trained)")
    total = cfg["iterations"]
    print(
        f"{len(train_idx)} training crops, {len(val_idx)} validation crops, device {device}, "
        f"{sum(p.numel() for p in net.parameters())} parameters"
    )

    def save_checkpoint() -> None:
        tmp = ckpt.with_suffix(".tmp")
        torch.save(
            dict(
                model=net.state_dict(),
                optimizer=opt.state_dict(),
                torch_rng=gen.get_state(),
                # Plain data only (JSON's types): the checkpoint loads with weights_only=True.
                numpy_rng=_plain(rng.bit_generator.state),
                iteration=int(it),
                seconds=float(seconds),
                metrics=_plain(metrics),
                config=_plain(cfg),
                init=_plain(init_info),
            ),
            tmp,
        )
        tmp.replace(ckpt)

    t0, it0, t_last = time.time(), it, time.time()
    net.train()
    while it < total:
        if max_minutes is not None and time.time() - t0 > 60 * max_minutes:
            print(f"\nstopping at the time budget ({max_minutes} min)")
            break
        warm = min(1.0, (it + 1) / cfg["warmup"])
        lr = cfg["lr"] * warm * 0.5 * (1 + math.cos(math.pi * it / total))
        for g in opt.param_groups:
            g["lr"] = lr
        rows = rng.choice(train_idx, cfg["batch_size"], replace=False)
        x = batch_inputs(data, rows)
        kp = torch.from_numpy(data["keypoints_px"][rows]).float()
        x, kp = augment(x, kp, gen)
        vis = torch.from_numpy(data["visibility"][rows])
        cls = torch.from_numpy(data["class_index"][rows].astype(np.int64))
        tgt, wgt = targets(
            kp,
            vis,
            cls,
            layout,
            n_channels,
            cfg["input_px"],
            cfg["heatmap_px"],
            cfg["sigma_px"],
            cfg["occluded_amplitude"],
        )
        x, tgt, wgt = x.to(device), tgt.to(device), wgt.to(device)
        outs = net(x)
        loss = heatmap_loss(outs, tgt, wgt, cfg["fg_weight"])
        opt.zero_grad()
        loss.backward()
        opt.step()
        it += 1
        now = time.time()
        seconds += now - t_last
        t_last = now
        if it % 10 == 0:
            _progress(it, total, t0, it0, loss.item())
        if it % cfg["val_every_iters"] == 0 or it == total:
            metrics = evaluate(net, data, val_idx, classes, layout, cfg, device)
            metrics.update(iteration=it, train_seconds=seconds, loss=loss.item())
            with open(run_dir / "metrics.jsonl", "a") as f:
                f.write(json.dumps(metrics) + "\n")
            print(f"\nvalidation at {it}: PCK@0.05 {metrics['pck@0.05']}")
        if it % cfg["checkpoint_every"] == 0:
            save_checkpoint()
    save_checkpoint()
    if it >= total or max_minutes is not None:
        if not metrics or metrics.get("iteration") != it:
            metrics = evaluate(net, data, val_idx, classes, layout, cfg, device)
            metrics.update(iteration=it, train_seconds=seconds)
        wfile.save(
            run_dir / "hourglass.pt",
            state_dict=net.state_dict(),
            classes=classes,
            keypoints=keypoints,
            network=net_kw,
            crop={"pad_frac": manifest["pad_frac"]},
            training=dict(
                config=cfg,
                data=manifest["sources"],
                crops=int(len(data["seed"])),
                validation_crops=int(len(val_idx)),
                device=str(device),
                init=init_info,
                metrics=metrics,
            ),
        )
    return metrics


def main(argv: list[str] | None = None) -> None:
    """Command line (``taskgrasp-train-keypoints``)."""
    p = argparse.ArgumentParser(description="Train the hourglass keypoint detector.")
    p.add_argument("--data", type=Path, nargs="+", required=True, help="datagen directories")
    p.add_argument("--run", type=Path, required=True, help="run directory (resumed if present)")
    p.add_argument("--max-minutes", type=float, default=None)
    p.add_argument("--threads", type=int, default=1, help="torch CPU threads")
    p.add_argument("--init", type=Path, default=None, help="model file to start from")
    p.add_argument(
        "--drop", nargs="*", default=None, help="DIR=CLASS[,CLASS]: rows left out of a data dir"
    )
    for k, v in DEFAULTS.items():
        p.add_argument(f"--{k.replace('_', '-')}", type=type(v), default=None)
    a = vars(p.parse_args(argv))
    torch.set_num_threads(a.pop("threads"))
    data, run, mm = a.pop("data"), a.pop("run"), a.pop("max_minutes")
    init, drop = a.pop("init"), a.pop("drop")
    try:
        train(data, run, mm, init=init, drop=drop, **a)
    except InputError as err:
        sys.exit(f"taskgrasp-train-keypoints: {err}")


if __name__ == "__main__":
    main()
