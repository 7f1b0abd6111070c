"""The capture format: the shipped example loads, written views round-trip, and every missing
or malformed file or field fails with a CaptureError naming the file and the field."""

from __future__ import annotations

import json
import shutil
from importlib import resources
from pathlib import Path

import cv2
import numpy as np
import pytest
from synthetic import sphere_views

from taskgrasp_core.capture import (
    CAPTURE_FILE,
    clean_depth,
    load_capture,
    write_capture,
)
from taskgrasp_core.errors import CaptureError, InputError
from taskgrasp_core.types import RGBDView

SHIPPED = Path(str(resources.files("taskgrasp_core") / "data" / "capture_screwdriver"))


@pytest.fixture
def capture_copy(tmp_path) -> Path:
    """A writable copy of the shipped capture."""
    dst = tmp_path / "capture"
    shutil.copytree(SHIPPED, dst)
    return dst


def _edit(folder: Path, change) -> None:
    data = json.loads((folder / CAPTURE_FILE).read_text())
    change(data)
    (folder / CAPTURE_FILE).write_text(json.dumps(data))


def test_shipped_capture_loads_with_its_documented_content():
    cap = load_capture(SHIPPED)
    assert cap.object_class == "screwdriver"
    assert len(cap.views) == 4 and all(cap.has_masks)
    assert cap.support_z_m == pytest.approx(0.01)
    assert cap.T_world_base is not None and np.allclose(cap.T_world_base, np.eye(4))
    assert cap.keypoints_truth is not None and "tip" in cap.keypoints_truth.names
    for v in cap.views:
        assert v.depth_m.shape == (360, 640) and v.rgb.dtype == np.uint8
        assert v.mask.sum() > 500
        # Depth of the tray at the rig's ~0.5-0.8 m, variance from the sensor model (eqs. 7-9).
        d = v.depth_m[v.mask]
        assert 0.3 < np.median(d) < 0.9
        assert np.all(v.depth_var_m2[v.depth_m > 0] > 0)
        assert np.all(v.depth_var_m2[v.depth_m == 0] == 0)
    assert not any(cap.depth_std_given)
    # Every zero-depth pixel is counted (none of the other faults can be in a 16-bit PNG).
    for v in cap.views:
        f = cap.depth_faults[v.camera.name]
        assert f.zero == int((v.depth_m == 0).sum()) and f.nan == f.inf == f.negative == 0
    size = sum(p.stat().st_size for p in SHIPPED.iterdir())
    assert size < 3 * 2**20  # "a few MB at most"


def test_written_views_load_back_the_same_up_to_the_depth_rounding(tmp_path):
    views, _ = sphere_views()
    write_capture(tmp_path / "c", views, "screwdriver", 0.01, T_world_base=np.eye(4))
    cap = load_capture(tmp_path / "c")
    for a, b in zip(views, cap.views, strict=True):
        assert a.camera.name == b.camera.name
        assert np.allclose(a.camera.T_world_cam, b.camera.T_world_cam, atol=1e-12)
        assert a.camera.intrinsics == b.camera.intrinsics
        assert np.array_equal(a.mask, b.mask) and np.array_equal(a.rgb, b.rgb)
        assert np.max(np.abs(a.depth_m - b.depth_m)) <= 0.5e-4 + 1e-12  # 0.1 mm units
        # The std PNG carries the variance to 1 um of std.
        sa, sb = np.sqrt(a.depth_var_m2), np.sqrt(b.depth_var_m2)
        assert np.max(np.abs(sa - sb)) <= 0.5e-6 + 1e-12
    assert all(cap.depth_std_given)


def test_clean_depth_zeroes_and_counts_every_fault():
    raw = np.array([[0.5, np.nan, np.inf], [-0.2, 0.0, -np.inf]])
    depth, faults = clean_depth(raw)
    assert depth.tolist() == [[0.5, 0.0, 0.0], [0.0, 0.0, 0.0]]
    assert faults.as_dict() == {"nan": 1, "inf": 2, "negative": 1, "zero": 1}


@pytest.mark.parametrize(
    ("change", "field"),
    [
        (lambda d: d.pop("object_class"), "field object_class: missing"),
        (lambda d: d.update(format="other"), "field format"),
        (lambda d: d.update(version=7), "field version"),
        (lambda d: d["support_plane"].pop("z_m"), "field support_plane.z_m: missing"),
        (lambda d: d.update(depth_scale_m=-1), "field depth_scale_m"),
        (lambda d: d["frames"][1].pop("T_world_cam"), r"field frames\[1\].T_world_cam: missing"),
        (
            lambda d: d["frames"][2].update(T_world_cam=[[1, 0, 0], [0, 1, 0]]),
            r"field frames\[2\].T_world_cam",
        ),
        (
            lambda d: d["frames"][0]["T_world_cam"][0].__setitem__(0, 2.0),
            r"field frames\[0\].T_world_cam: expected a rigid transform",
        ),
        (
            lambda d: d["frames"][0]["intrinsics"].update(fx_px="wide"),
            r"field frames\[0\].intrinsics.fx_px",
        ),
        (lambda d: d["frames"][3].pop("depth"), r"field frames\[3\].depth: missing"),
        (lambda d: d.update(frames=[]), "field frames"),
        (lambda d: d["frames"][1].update(name="view0"), r"frames\[1\].name: frame name"),
        (lambda d: d.update(sensor={"baseline": 5}), "field sensor.baseline: unknown key"),
        (lambda d: d["keypoints_truth"].update(links=[[0, 99]]), "field keypoints_truth"),
    ],
)
def test_malformed_json_fields_are_named(capture_copy, change, field):
    _edit(capture_copy, change)
    with pytest.raises(CaptureError, match=field) as info:
        load_capture(capture_copy)
    assert "capture.json" in str(info.value)


def test_missing_and_unreadable_files_are_named(capture_copy, tmp_path):
    with pytest.raises(CaptureError, match="capture folder not found"):
        load_capture(tmp_path / "nowhere")
    (capture_copy / "view2_depth.png").unlink()
    with pytest.raises(CaptureError, match=r"view2_depth.png: missing .*frames\[2\].depth"):
        load_capture(capture_copy)
    (capture_copy / "view2_depth.png").write_bytes(b"not a png")
    with pytest.raises(CaptureError, match="view2_depth.png: not a readable PNG"):
        load_capture(capture_copy)
    (capture_copy / CAPTURE_FILE).write_text("{not json")
    with pytest.raises(CaptureError, match="capture.json: not valid JSON"):
        load_capture(capture_copy)
    (capture_copy / CAPTURE_FILE).unlink()
    with pytest.raises(CaptureError, match="capture.json: missing"):
        load_capture(capture_copy)


def test_image_sizes_and_types_that_disagree_name_the_frame_and_file(capture_copy):
    depth = cv2.imread(str(capture_copy / "view1_depth.png"), cv2.IMREAD_UNCHANGED)
    cv2.imwrite(str(capture_copy / "view1_depth.png"), depth[:, :320])
    with pytest.raises(CaptureError, match=r"view1_depth.png: depth of frame 'view1' is 320x360"):
        load_capture(capture_copy)
    cv2.imwrite(str(capture_copy / "view1_depth.png"), (depth // 256).astype(np.uint8))
    with pytest.raises(CaptureError, match="must be a 16-bit single-channel PNG"):
        load_capture(capture_copy)
    cv2.imwrite(str(capture_copy / "view1_depth.png"), depth)
    mask = cv2.imread(str(capture_copy / "view3_mask.png"), cv2.IMREAD_UNCHANGED)
    cv2.imwrite(str(capture_copy / "view3_mask.png"), cv2.resize(mask, (320, 180)))
    with pytest.raises(CaptureError, match=r"mask of frame 'view3' is 320x180 px.*640x360"):
        load_capture(capture_copy)


def test_writing_depth_beyond_16_bits_is_refused(tmp_path):
    views, _ = sphere_views()
    v = views[0]
    far = RGBDView(v.camera, v.rgb, np.where(v.mask, 7.0, 0.0), v.mask, v.depth_var_m2)
    with pytest.raises(InputError, match="does not fit 16 bits"):
        write_capture(tmp_path / "c", [far], "screwdriver", 0.01)
