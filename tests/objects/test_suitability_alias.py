"""A cup's tool use is pouring (Table I's tool-use column holds the cup's pour model)."""

from __future__ import annotations

import numpy as np

from taskgrasp_plugins.objects.library import make_cup, taskgrasp_judge_suitability
from taskgrasp_plugins.objects.suitability import judge_suitability, part_of_points


def test_tool_use_on_a_cup_is_judged_as_pour():
    cup = make_cup()
    handle = cup.vertices_obj[cup.faces[cup.face_parts == cup.part_names.index("cup_handle")][:, 0]]
    contacts = handle[:2]
    assert part_of_points(cup, contacts) == ("cup_handle", "cup_handle")
    as_tool = taskgrasp_judge_suitability(obj=cup, task="tool_use", contacts_obj=contacts)
    as_pour = judge_suitability(cup, "pour", contacts)
    assert as_tool is not None and as_tool.suitable == as_pour.suitable is True
    assert taskgrasp_judge_suitability(obj=cup, task="cut", contacts_obj=np.zeros((1, 3))) is None
