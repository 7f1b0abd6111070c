"""Fused clouds of simulated scenes, as a trial sees them, for exemplars and benchmarks.

A task model should be fitted on the same kind of cloud it scores at run time: a cloud fused
from the four views of an object lying on the tray (its underside unseen), not a sample of the
whole mesh. :func:`simulated_cloud` runs a trial's object, scene, render and fusion stages
(through the registry, as the pipeline does) and returns the cloud with the object, its rest
pose and the ground-truth skeleton.
"""

from __future__ import annotations

from collections.abc import Sequence
from dataclasses import dataclass

import numpy as np
from numpy.typing import NDArray

from taskgrasp_core.config import TrialSettings, register_schemas, unpack, with_default_selection
from taskgrasp_core.plugins import Registry, build_registry, discover
from taskgrasp_core.types import Keypoints3D, ObjectModel, SurfaceCloud


@dataclass(frozen=True)
class SimulatedCloud:
    """One observed and fused scene."""

    object: ObjectModel
    T_world_obj: NDArray[np.float64]
    cloud: SurfaceCloud
    keypoints_truth: Keypoints3D
    settings: TrialSettings
    masks_from: str


def compose_settings(overrides: Sequence[str]) -> TrialSettings:
    """Trial settings composed from Hydra overrides, as the console script composes them."""
    from hydra import compose, initialize_config_module

    register_schemas()
    with initialize_config_module(config_module="taskgrasp_conf", version_base="1.3"):
        cfg = compose(config_name="config", overrides=with_default_selection(list(overrides)))
    return unpack(cfg)


class Observer:
    """Observes many scenes with one registry and one simulator (opened once)."""

    def __init__(self, sim: str = "mujoco", fusion: str | None = None) -> None:
        pm, infos = discover()
        self.registry: Registry = build_registry(pm, infos)
        self.sim_name = sim
        self.fusion_name = fusion
        self._sim = None

    def observe(self, overrides: Sequence[str]) -> SimulatedCloud:
        """Object, rest pose, fused cloud and truth of the trial the overrides describe."""
        from taskgrasp_core.pipeline import observe_in_simulation
        from taskgrasp_core.records import TrialRecord

        extra = [f"+sim={self.sim_name}"]
        if self.fusion_name is not None:
            extra.append(f"fusion={self.fusion_name}")
        settings = compose_settings([*overrides, *extra])
        if self._sim is None:
            self._sim = self.registry.create(
                "simulators", settings.sim.name, settings.sim.settings, "sim"
            )
        fusion = self.registry.create(
            "fusion", settings.fusion.name, settings.fusion.settings, "fusion"
        )
        record = TrialRecord(settings)
        rng = np.random.default_rng(settings.seed)
        observation = observe_in_simulation(record, settings, self.registry, self._sim, rng)
        cloud = fusion.fuse(observation.views)
        assert record.object is not None and record.scene is not None
        assert observation.keypoints_truth is not None
        return SimulatedCloud(
            record.object,
            record.scene.T_world_obj,
            cloud,
            observation.keypoints_truth,
            settings,
            observation.masks_from,
        )

    def close(self) -> None:
        """Close the simulator."""
        if self._sim is not None:
            self._sim.close()
            self._sim = None
