"""Suitability decisions for hand-made contact sets."""

from __future__ import annotations

import numpy as np
import pytest

from taskgrasp_core.errors import InputError
from taskgrasp_plugins.objects import library
from taskgrasp_plugins.objects.suitability import judge_suitability, part_of_points


def _surface_point(obj, near):
    """The mesh vertex nearest to ``near`` (a point on the surface)."""
    return obj.vertices_obj[np.argmin(np.linalg.norm(obj.vertices_obj - near, axis=1))]


@pytest.fixture(scope="module")
def driver():
    return library.make_screwdriver()


def test_screwdriver_handover(driver):
    mid_shaft = 0.5 * (driver.keypoint("handle_end") + driver.keypoint("tip"))
    mid_handle = 0.5 * (driver.keypoint("handle_start") + driver.keypoint("handle_end"))
    on_shaft = [_surface_point(driver, mid_shaft + [0, s * 0.01, 0]) for s in (-1, 1)]
    v = judge_suitability(driver, "handover", on_shaft)
    assert v.suitable and v.contact_parts == ("shaft", "shaft")
    on_handle = [_surface_point(driver, mid_handle + [0, s * 0.02, 0]) for s in (-1, 1)]
    v = judge_suitability(driver, "handover", on_handle)
    assert not v.suitable and "handle" in v.reason
    assert judge_suitability(driver, "tool_use", on_handle).suitable
    assert not judge_suitability(driver, "tool_use", on_shaft).suitable


def test_far_contact_and_empty(driver):
    v = judge_suitability(driver, "handover", [[0.0, 0.0, 0.5]])
    assert not v.suitable and "from the surface" in v.reason
    assert not judge_suitability(driver, "handover", np.zeros((0, 3))).suitable


def test_unknown_task_lists_valid(driver):
    with pytest.raises(InputError, match="handover"):
        judge_suitability(driver, "pour", [[0, 0, 0]])
    cup = library.make_cup()
    with pytest.raises(InputError, match="pour"):
        judge_suitability(cup, "tool_use", [[0, 0, 0]])


def test_cup_pour_and_handover():
    cup = library.make_cup()
    h = cup.keypoint("handle")
    on_handle = [_surface_point(cup, h + [0, s * 0.01, 0]) for s in (-1, 1)]
    assert part_of_points(cup, on_handle) == ("cup_handle", "cup_handle")
    assert judge_suitability(cup, "pour", on_handle).suitable
    assert not judge_suitability(cup, "handover", on_handle).suitable
    r = 0.041
    side = [_surface_point(cup, [0, s * r, 0.04]) for s in (-1, 1)]
    assert judge_suitability(cup, "handover", side).suitable
    assert not judge_suitability(cup, "pour", side).suitable  # no contact on the handle
    top = cup.keypoint("top")
    rim = [_surface_point(cup, top + [0, r, 0]), on_handle[0]]
    v = judge_suitability(cup, "pour", rim)
    assert not v.suitable and "rim" in v.reason


@pytest.mark.parametrize("cls_name", ["hammer", "brush", "dustpan", "spoon"])
def test_handle_grasps_are_tool_use(cls_name):
    obj = library.generated_classes()[cls_name]()
    mid = 0.5 * (obj.keypoint("handle_start") + obj.keypoint("handle_end"))
    p = _surface_point(obj, mid)
    assert part_of_points(obj, [p]) == ("handle",)
    assert judge_suitability(obj, "tool_use", [p]).suitable
    assert not judge_suitability(obj, "handover", [p]).suitable
