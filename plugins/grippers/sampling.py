"""Sampling-based grasp generation (paper, Section III-D).

45 seeds drawn on the cloud with probability T_i (uniform for the baseline), a finger placed
against each seed opposing its normal, the gripper body above the object at 0 and +-20 degrees
from the plane of the seed normal and world up (135 candidates), closed along the eigengrasp,
filtered, scored; the best is refined locally in 3 iterations with offsets of 15 degrees and
5 mm, halved each iteration.
"""

from __future__ import annotations

import inspect
import math
from collections.abc import Callable, Sequence
from dataclasses import replace
from typing import Annotated

import numpy as np
from numpy.typing import NDArray

from taskgrasp_core.errors import ConfigError, InputError
from taskgrasp_core.geometry import cross3, make_pose, rotation_about
from taskgrasp_core.hookspecs import hookimpl
from taskgrasp_core.protocols import GripperModel
from taskgrasp_core.types import Generation, Grasp, ScoredGrasp, SurfaceCloud
from taskgrasp_core.validation import Range, checked

Float = NDArray[np.float64]
WORLD_UP = np.array([0.0, 0.0, 1.0])
# Seed weights below this fraction of the largest are zero (underflowed task scores).
NEGLIGIBLE = 1e-6


def seed_frame(point: Float, normal: Float, tilt_rad: float, up: Float = WORLD_UP) -> Float:
    """TCP axes at ``point`` for a finger against it and the gripper body above the object.

    y (closing axis of the +y finger) = the outward normal, so the finger presses against the
    surface; z (approach) is the downward direction projected into the plane normal to y, then
    tilted by ``tilt_rad`` about y. A near-vertical normal has no such projection; the approach
    then comes horizontally from the robot side (toward +x).
    """
    y = normal / np.linalg.norm(normal)
    down = -up - np.dot(-up, y) * y
    if np.linalg.norm(down) < 0.2:
        down = np.array([1.0, 0.0, 0.0]) - np.dot((1.0, 0.0, 0.0), y) * y
    z = down / np.linalg.norm(down)
    z = rotation_about(y, tilt_rad) @ z
    x = cross3(y, z)
    return make_pose(np.column_stack([x, y, z]), point)


def palm_frame(point: Float, normal: Float, angle_rad: float, up: Float = WORLD_UP) -> Float:
    """TCP axes at ``point`` for a palm approaching against the seed normal.

    z (approach) = -normal; y is the world's up direction projected normal to z (for a seed
    facing up, the robot's forward axis x), rotated by ``angle_rad`` about z; x = y cross z.
    The multi-finger hands' counterpart of :func:`seed_frame`: their fingers curl around what
    lies in front of the palm.
    """
    z = -normal / np.linalg.norm(normal)
    ref = up - np.dot(up, z) * z
    if np.linalg.norm(ref) < 0.2:
        ref = np.array([1.0, 0.0, 0.0]) - np.dot((1.0, 0.0, 0.0), z) * z
    y = rotation_about(z, angle_rad) @ (ref / np.linalg.norm(ref))
    x = cross3(y, z)
    return make_pose(np.column_stack([x, y, z]), point)


class SeedSampler:
    """The paper's sampler: seeds on the cloud x rotations, closing, filtering, refinement.

    Args:
        n_seeds: seeds drawn on the cloud (45).
        rotations_deg: tilts of the approach about the closing axis ([0, 20, -20]).
        refine_iterations: local refinement iterations of the best candidate (3).
        refine_angle_deg: initial rotation offset of the refinement (15).
        refine_offset_m: initial translation offset of the refinement (0.005).
        seed_with_replacement: draw seeds with replacement (False: 45 distinct points).
        finger_clearance_m: gap between the open finger and its seed before closing; must
            exceed the gripper's collision margin.
        min_accepted: ours, not the paper's: when fewer candidates than this pass the filters,
            draw another ``n_seeds`` seeds (points not drawn before, with the same weights),
            up to ``max_rounds`` rounds in all. Task models concentrate the seeds on one part;
            where most of that part is out of the hand's reach (a screwdriver's shaft lying
            a few millimetres above the tray) one round leaves one or two candidates. 0 keeps
            the paper's single round.
        max_rounds: the most rounds of seeds (>= 1).
    """

    @checked("sampling")
    def __init__(
        self,
        *,
        # Candidates per round are n_seeds x rotations, each closed and scored: bounded so a
        # typo cannot hold a worker for hours.
        n_seeds: Annotated[int, Range(1, 5000)] = 45,
        rotations_deg: Annotated[Sequence[float], Range(-180.0, 180.0)] = (0.0, 20.0, -20.0),
        refine_iterations: Annotated[int, Range(0, 20)] = 3,
        refine_angle_deg: Annotated[float, Range(0.0, 90.0)] = 15.0,
        refine_offset_m: Annotated[float, Range(0.0, 0.05)] = 0.005,
        seed_with_replacement: bool = False,
        finger_clearance_m: Annotated[float, Range(0.0, 0.05)] = 0.004,
        min_accepted: Annotated[int, Range(0, 5000)] = 5,
        max_rounds: Annotated[int, Range(1, 20)] = 3,
    ) -> None:
        if len(rotations_deg) == 0:
            raise ConfigError("sampling.rotations_deg: expected at least one angle, got []")
        self.min_accepted = min_accepted
        self.max_rounds = max_rounds
        self.n_seeds = n_seeds
        self.rotations_rad = tuple(math.radians(a) for a in rotations_deg)
        self.refine_iterations = refine_iterations
        self.refine_angle_rad = math.radians(refine_angle_deg)
        self.refine_offset_m = refine_offset_m
        self.seed_with_replacement = seed_with_replacement
        self.finger_clearance_m = finger_clearance_m

    def draw_seeds(
        self,
        cloud: SurfaceCloud,
        seed_weights: Float | None,
        rng: np.random.Generator,
        exclude: NDArray[np.int64] | None = None,
    ) -> NDArray[np.int64]:
        """Indices of seed points drawn with probability proportional to ``seed_weights``
        (T_i); uniform when None or all zero.

        A point whose weight is below ``NEGLIGIBLE`` of the largest is never a seed (a T_i of
        1e-40 on a forbidden part is a zero that underflowed, not a chance). The first round
        (``exclude`` empty) draws ``n_seeds`` points, with replacement when fewer points have
        weight; a later round draws, without replacement, only points not in ``exclude``, so
        it may return fewer seeds, or none when every eligible point was drawn before.
        """
        n = len(cloud)
        if n == 0:
            raise InputError("sampling: the cloud is empty")
        p = np.full(n, 1.0 / n)
        if seed_weights is not None:
            w = np.asarray(seed_weights, dtype=np.float64)
            if w.shape != (n,) or np.any(w < 0) or not np.all(np.isfinite(w)):
                raise InputError(
                    f"sampling: seed weights must be ({n},) finite and >= 0, got {w.shape}"
                )
            if w.max(initial=0.0) > 0:
                w = np.where(w >= NEGLIGIBLE * w.max(), w, 0.0)
                p = w / w.sum()
        if exclude is not None and len(exclude):
            q = p.copy()
            q[exclude] = 0.0
            left = int(np.count_nonzero(q))
            if left == 0:
                return np.zeros(0, dtype=np.int64)
            size = min(self.n_seeds, left)
            return rng.choice(n, size=size, replace=False, p=q / q.sum()).astype(np.int64)
        replace = self.seed_with_replacement or np.count_nonzero(p) < self.n_seeds
        return rng.choice(n, size=self.n_seeds, replace=replace, p=p).astype(np.int64)

    def generate(
        self,
        cloud: SurfaceCloud,
        gripper: GripperModel,
        support_z_m: float,
        seed_weights: Float | None,
        score: Callable[[Grasp], ScoredGrasp],
        accept: Callable[[Grasp], bool],
        rng: np.random.Generator,
    ) -> Generation:
        """Sample, close, filter and score candidates; refine the best."""
        scored: list[ScoredGrasp] = []
        closed = 0
        drawn = np.zeros(0, dtype=np.int64)
        self._rejected: dict[str, int] = {}
        self._refined = 0
        for _ in range(self.max_rounds):
            seeds = self.draw_seeds(cloud, seed_weights, rng, exclude=drawn)
            if len(seeds) == 0:  # every point with weight was tried
                break
            drawn = np.concatenate([drawn, seeds])
            closed += self._candidates(seeds, cloud, gripper, support_z_m, score, accept, scored)
            if len(scored) >= self.min_accepted:
                break
        scored.sort(key=lambda c: c.total, reverse=True)
        best = (
            self.refine(scored[0], cloud, gripper, support_z_m, score, accept) if scored else None
        )
        return Generation(
            tuple(scored), best, len(drawn), closed, dict(self._rejected), self._refined
        )

    def _candidates(
        self,
        seeds: NDArray[np.int64],
        cloud: SurfaceCloud,
        gripper: GripperModel,
        support_z_m: float,
        score: Callable[[Grasp], ScoredGrasp],
        accept: Callable[[Grasp], bool],
        scored: list[ScoredGrasp],
    ) -> int:
        """Close, filter and score the candidates of ``seeds`` into ``scored``; returns how
        many closed."""
        palm = getattr(gripper, "seed_approach", "finger") == "palm"
        angles = (
            tuple(math.radians(a) for a in gripper.palm_rotations_deg)
            if palm
            else self.rotations_rad
        )
        poses, seed_of = [], []
        for s in seeds:
            for angle in angles:
                p, n = cloud.points_world[s], cloud.normals_world[s]
                if palm:
                    # The TCP at the seed, backed off by the clearance along the normal.
                    T = palm_frame(p, n, angle) @ make_pose(t=(0.0, 0.0, -self.finger_clearance_m))
                else:
                    # The hand's seed point (its first finger's inner face when open) just
                    # outside the seed, pressing along -normal.
                    offset = np.asarray(gripper.seed_point_tcp, dtype=np.float64)
                    T = seed_frame(p, n, angle) @ make_pose(
                        t=-offset + (0.0, self.finger_clearance_m, 0.0)
                    )
                poses.append(T)
                seed_of.append(int(s))
        closed = 0
        for s, g, reason in zip(
            seed_of, *close_all(gripper, cloud, poses, support_z_m), strict=True
        ):
            if g is None:
                self._rejected[reason] = self._rejected.get(reason, 0) + 1
                continue
            closed += 1
            g = replace(g, seed_index=s)
            if accept(g):
                scored.append(score(g))
        return closed

    def refine(
        self,
        start: ScoredGrasp,
        cloud: SurfaceCloud,
        gripper: GripperModel,
        support_z_m: float,
        score: Callable[[Grasp], ScoredGrasp],
        accept: Callable[[Grasp], bool],
    ) -> ScoredGrasp:
        """Local search around ``start``: rotations about the TCP axes and translations along
        x and z by the current offsets; keep the best; halve the offsets each iteration."""
        best = start
        angle, offset = self.refine_angle_rad, self.refine_offset_m
        for _ in range(self.refine_iterations):
            T0 = best.grasp.T_world_gripper
            # Re-open around each perturbed pose and close again (all of them at once: the
            # comparisons below run in the same order as one by one). The search is local in
            # the pose: a hand that can keeps the best grasp's spread (``like``).
            poses = [T0 @ delta for delta in _perturbations(angle, offset)]
            self._refined += len(poses)
            closed = close_all(gripper, cloud, poses, support_z_m, like=best.grasp)
            for g, _ in zip(*closed, strict=True):
                if g is None or not accept(g):
                    continue
                g = replace(g, seed_index=best.grasp.seed_index)
                cand = score(g)
                if cand.total > best.total:
                    best = cand
            angle, offset = angle / 2.0, offset / 2.0
        return best


def close_all(
    gripper: GripperModel,
    cloud: SurfaceCloud,
    poses: Sequence[Float],
    support_z_m: float,
    like: Grasp | None = None,
) -> tuple[list[Grasp | None], list[str]]:
    """Close ``gripper`` from each of ``poses``: the grasps (None where rejected) and the
    reasons. A hand with ``close_many`` (the eigengrasp hands) closes them all in one batch;
    any other is closed one pose at a time with ``close_on``. ``like`` goes to a hand whose
    closing takes it (the posture to keep, ``GripperModel``); the others close as always."""
    many = getattr(gripper, "close_many", None)
    close = many if many is not None else gripper.close_on
    kwargs = {"like": like} if like is not None and _takes_like(close) else {}
    if many is not None:
        if not poses:
            return [], []
        return many(cloud, np.stack(poses), support_z_m, **kwargs)
    grasps: list[Grasp | None] = []
    reasons: list[str] = []
    for T in poses:
        g = gripper.close_on(cloud, T, support_z_m, **kwargs)
        grasps.append(g)
        reasons.append(
            "" if g is not None else str(getattr(gripper, "last_rejection", "") or "no grasp")
        )
    return grasps, reasons


def _takes_like(close: Callable[..., object]) -> bool:
    """Whether a hand's closing method has a ``like`` parameter."""
    try:
        return "like" in inspect.signature(close).parameters
    except (TypeError, ValueError):  # a builtin or C callable without a signature
        return False


def _perturbations(angle_rad: float, offset_m: float) -> list[Float]:
    out = []
    for axis in ((1.0, 0.0, 0.0), (0.0, 1.0, 0.0), (0.0, 0.0, 1.0)):
        for sign in (1.0, -1.0):
            out.append(make_pose(rotation_about(axis, sign * angle_rad)))
    for axis in ((1.0, 0.0, 0.0), (0.0, 0.0, 1.0)):
        for sign in (1.0, -1.0):
            out.append(make_pose(t=sign * offset_m * np.asarray(axis)))
    return out


@hookimpl
def taskgrasp_register_samplers() -> dict[str, type]:
    """The paper's seed sampler, as ``sampling: {name: seeds}``."""
    return {"seeds": SeedSampler}
