"""The interfaces of provider plugins.

A provider plugin registers a *factory* under a name (see :mod:`taskgrasp_core.hookspecs`).
The core calls the factory with the typed settings of the matching config group (a plain dict of
the group's keys other than ``name``, already validated by the schema) and uses the returned
object through one of the protocols below. Nothing here names a simulator, network or gripper.
"""

from __future__ import annotations

from collections.abc import Callable, Sequence
from typing import Protocol, runtime_checkable

import numpy as np
from numpy.typing import NDArray

from taskgrasp_core.types import (
    CameraSpec,
    ExecutionProtocol,
    ExecutionResult,
    Generation,
    Grasp,
    GripperSpec,
    Keypoints3D,
    KeypointSchema,
    RGBDView,
    SceneSpec,
    SceneState,
    ScoredGrasp,
    SurfaceCloud,
    TaskScores,
)


@runtime_checkable
class SimulatorBackend(Protocol):
    """A physics engine with a Panda arm, a table, a tray and one object.

    Lifecycle: ``reset`` (build and settle), then ``render`` / ``keypoints_world`` /
    ``execute`` in any order, then ``close``. ``reset`` may be called again for a new trial.
    """

    name: str

    def reset(self, scene: SceneSpec, seed: int) -> SceneState:
        """Build the world for ``scene``, settle the object on the tray, return its rest pose.

        Raises :class:`~taskgrasp_core.errors.UnreachableError` if the object pose is out of the
        arm's reach or inside the table.
        """
        ...

    def render(self, cameras: Sequence[CameraSpec]) -> tuple[RGBDView, ...]:
        """Render one RGB-D view per camera, with the sensor noise model applied."""
        ...

    def keypoints_world(self) -> Keypoints3D:
        """Ground-truth keypoints of the object at its current pose."""
        ...

    def object_pose(self) -> NDArray[np.float64]:
        """Current 4x4 ``T_world_obj``."""
        ...

    def hand_pose(self, joint_positions: Sequence[float]) -> NDArray[np.float64]:
        """Forward kinematics: ``T_world_hand`` (panda_hand frame) for 7 arm joint angles."""
        ...

    def execute(
        self, grasp: Grasp, gripper: GripperSpec, protocol: ExecutionProtocol
    ) -> ExecutionResult:
        """Pre-grasp, approach, close, lift and hold; report whether the grasp held.

        A divergence or unreachable pose returns ``failed=True`` with the reason rather than
        raising, so a sweep goes on.
        """
        ...

    def close(self) -> None:
        """Free the engine's resources."""
        ...


@runtime_checkable
class FusionMethod(Protocol):
    """Fuses masked RGB-D views into a :class:`SurfaceCloud`."""

    def fuse(self, views: Sequence[RGBDView]) -> SurfaceCloud:
        """Fuse ``views`` (all of one object, masks set) into a cloud in the world frame."""
        ...


@runtime_checkable
class KeypointDetector(Protocol):
    """Finds the semantic keypoint skeleton of the object in the views.

    A detector sees the views and the class's keypoint schema only: never the object's mesh,
    never the ground truth. Keypoints it cannot find are left out and listed in
    :attr:`Keypoints3D.missing` with the reason.
    """

    def detect(self, views: Sequence[RGBDView], schema: KeypointSchema) -> Keypoints3D:
        """Return the 3D skeleton (world frame) of the object of class ``schema.class_name``."""
        ...


@runtime_checkable
class GroundTruthKeypoints(Protocol):
    """A keypoint provider that reads the observation's ground truth (the simulator oracle).

    This is the one named route to the truth: the pipeline hands ``truth`` only to providers
    of this kind, records ``keypoints_source: "ground_truth"`` in result.json, and fails the
    trial with an :class:`~taskgrasp_core.errors.InputError` when the source has no truth.
    """

    def from_truth(self, truth: Keypoints3D, schema: KeypointSchema) -> Keypoints3D:
        """Return the skeleton to plan with, derived from the ground truth."""
        ...


@runtime_checkable
class TaskModel(Protocol):
    """Scores cloud points for a task (Section III-C): T_i, the seed weights and P3's input.

    A task model gets the cloud, the detected skeleton, the class and the task: never the part
    labels (those are for fitting and judging only).
    """

    def point_scores(
        self, cloud: SurfaceCloud, keypoints: Keypoints3D, object_class: str, task: str
    ) -> TaskScores:
        """T_i in [0, 1] for every point of ``cloud`` for grasps fit for ``task``.

        Raises :class:`~taskgrasp_core.errors.ConfigError` when the model cannot serve this
        class and task (no model, or its keypoints do not match the skeleton's).
        """
        ...


@runtime_checkable
class GripperModel(Protocol):
    """A hand's description and its closing behaviour against a point cloud.

    Attributes:
        spec: the hand's description (kinematics, eigengrasps, TCP, mount).
        seed_point_tcp: (3,) the point of the open hand (TCP frame) that the sampler puts
            against a seed: the inner face of the first finger, which then presses along -y.

    A hand may also say ``seed_approach = "palm"`` (with ``palm_rotations_deg``): the sampler
    then puts the TCP at the seed, approaching against its normal. A hand may also offer
    ``close_many(cloud, T_world_gripper (C, 4, 4), support_z_m) -> (grasps, reasons)``: the
    same closing as ``close_on`` for C poses at once (a list of C grasps or None, and C
    reasons, "" for a grasp); the sampler then closes a whole round in one call. Either may
    take a keyword ``like`` (a grasp of this hand): close keeping that grasp's amplitudes of
    the eigengrasps other than the closing one (its spread), which the sampler's local
    refinement passes so it searches the pose around the best grasp, not its posture again.
    """

    spec: GripperSpec
    seed_point_tcp: NDArray[np.float64]

    def close_on(
        self, cloud: SurfaceCloud, T_world_gripper: NDArray[np.float64], support_z_m: float
    ) -> Grasp | None:
        """Close along the closing eigengrasp from the pre-shape at ``T_world_gripper``.

        Returns the grasp with one contact per touching finger, or None if fewer than two
        fingers touch, a link collides with the cloud, or any part goes below
        ``support_z_m``. A hand may record why it rejected the last candidate in
        ``last_rejection`` (a short reason such as ``"no contact"`` or ``"collision"``).
        """
        ...


@runtime_checkable
class GraspSampler(Protocol):
    """Generates scored grasp candidates on a cloud and refines the best."""

    def generate(
        self,
        cloud: SurfaceCloud,
        gripper: GripperModel,
        support_z_m: float,
        seed_weights: NDArray[np.float64] | None,
        score: Callable[[Grasp], ScoredGrasp],
        accept: Callable[[Grasp], bool],
        rng: np.random.Generator,
    ) -> Generation:
        """Seeds drawn with ``seed_weights`` (uniform if None), closed with ``gripper``, kept if
        ``accept``, scored with ``score``; ``Generation.best`` is the refined best or None."""
        ...
