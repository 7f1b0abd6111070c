"""The shipped exemplars are what ``taskgrasp-exemplar`` makes today.

Each shipped exemplar records what its cloud was made with (``source.made_with``: the
object's mesh, the masks, the depth noise and the fusion of a bare trial). When a generator,
a default of the observation or the fusion changes, the recorded recipe no longer matches
today's and the first test fails: rebuild them with ``taskgrasp-fit --shipped`` (it refits the
models too) in the same commit. The rebuild itself is checked on one exemplar in the default
suite and on all of them in the slow one: same point count within 2 %, the clouds within
1 mm of each other, the same share of good points within 2 points.
"""

from __future__ import annotations

import numpy as np
import pytest
from scipy.spatial import cKDTree

from taskgrasp_plugins.constraints.exemplar import EXEMPLAR_PARTS, EXEMPLARS_DIR, load_exemplar
from taskgrasp_plugins.constraints.fit_cli import (
    exemplar_object,
    exemplar_recipe,
    make_object_exemplar,
)

PAIRS = [(cls, task) for cls, tasks in EXEMPLAR_PARTS.items() for task in tasks]


def _shipped(cls: str, task: str):
    return load_exemplar(EXEMPLARS_DIR / f"{cls}__{task}.yaml")


@pytest.mark.parametrize("cls,task", PAIRS, ids=[f"{c}-{t}" for c, t in PAIRS])
def test_a_shipped_exemplar_was_made_with_todays_object_masks_noise_and_fusion(cls, task):
    ex = _shipped(cls, task)
    src = ex.source
    assert src.get("cloud") == "sim", "shipped exemplars are fused from simulated views"
    made_with = src.get("made_with")
    assert made_with is not None, f"{cls}__{task}: no source.made_with; rebuild it"
    obj, settings = exemplar_object(
        src["object"], instance=src["instance"], sim=src["sim"], seed=src["seed"]
    )
    today = exemplar_recipe(obj, settings)
    stale = sorted(k for k in today if today[k] != made_with.get(k))
    assert not stale, (
        f"{cls}__{task} was made with other {stale} than today's: rebuild the shipped "
        "exemplars and models with `taskgrasp-fit --shipped`"
    )


def _same_cloud(cls: str, task: str) -> None:
    shipped = _shipped(cls, task)
    src = shipped.source
    new = make_object_exemplar(
        cls, task, instance=src["instance"], sim=src["sim"], seed=src["seed"]
    )
    assert new.source["made_with"] == src["made_with"]
    n_old, n_new = len(shipped.points), len(new.points)
    assert abs(n_new - n_old) <= 0.02 * n_old, (n_old, n_new)
    d_new, _ = cKDTree(shipped.points).query(new.points)
    d_old, _ = cKDTree(new.points).query(shipped.points)
    assert max(np.median(d_new), np.median(d_old)) < 1e-3
    assert abs(new.good.mean() - shipped.good.mean()) < 0.02
    assert np.allclose(new.keypoints, shipped.keypoints, atol=1e-6)


def test_taskgrasp_exemplar_remakes_a_shipped_exemplar():
    _same_cloud("screwdriver", "handover")


@pytest.mark.slow
@pytest.mark.parametrize("cls,task", PAIRS, ids=[f"{c}-{t}" for c, t in PAIRS])
def test_taskgrasp_exemplar_remakes_every_shipped_exemplar(cls, task):
    _same_cloud(cls, task)
