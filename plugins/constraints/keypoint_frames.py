"""Keypoint frames and the spherical coordinates of the task models (Section III-C, eq. 6).

A frame sits at one end (the *reference*) of a skeleton link of length S:

* origin at the reference keypoint, x along the link toward the other keypoint;
* ``keypoints`` frames: y and z from the plane through the link and a third keypoint (the first
  keypoint of the class's order, off both ends, whose direction from the reference makes an
  angle of at least ``MIN_PLANE_SIN`` with the link): z is the plane's normal
  ``x × (third − reference)``, y = z × x, so the third keypoint lies at y > 0;
* ``cloud_eigenvectors`` frames, the paper's fallback when there is no usable third keypoint
  (fewer than three keypoints, or collinear ones such as a screwdriver's): y is the principal
  eigenvector of the object cloud's covariance *across* the link (the cloud projected onto the
  plane normal to x), z = x × y. Its sign is fixed by the rule: the cloud's third central moment
  along y is non-negative (the longer tail of the cross-section lies at +y). Both signs are
  arbitrary for a mirror-symmetric object, so models fitted in such frames are made symmetric
  under y → −y and z → −z (see :mod:`taskgrasp_plugins.constraints.task_model`).

Directions from the reference to surface points are unit vectors scaled onto the sphere of
radius S (eq. 6): ``S² = x² + y² + z²``, ``θ = atan2(y, x)``, ``φ = arccos(z / S)``. Every
point then has radius S, so a model of the directions lives on (θ, φ) alone, which is what makes
it invariant to the scale of the instance.
"""

from __future__ import annotations

from collections.abc import Sequence
from dataclasses import dataclass

import numpy as np
from numpy.typing import NDArray

from taskgrasp_core.errors import InputError

Float = NDArray[np.float64]

FRAME_KEYPOINTS = "keypoints"
FRAME_EIGEN = "cloud_eigenvectors"
FRAME_KINDS = (FRAME_KEYPOINTS, FRAME_EIGEN)
# sin of the smallest angle between the link and the direction to a third keypoint that still
# defines a plane (5.7 degrees); the hammer's face is at 0.15-0.22, a spoon's tip below 0.06.
MIN_PLANE_SIN = 0.1
# Links shorter than this are coincident keypoints: no x axis.
MIN_LINK_M = 0.005


@dataclass(frozen=True)
class KeypointFrame:
    """A frame at a link's reference keypoint.

    Attributes:
        origin: (3,) reference keypoint position.
        R: (3, 3) rotation whose columns are the x, y, z axes in the cloud's frame.
        S_m: link length.
        kind: ``keypoints`` or ``cloud_eigenvectors``.
        third: the keypoint that fixed the plane (None for eigenvector frames).
    """

    origin: Float
    R: Float
    S_m: float
    kind: str
    third: str | None = None

    def spherical(self, points: Float) -> tuple[Float, Float]:
        """(θ, φ) of the directions from the origin to ``points`` (N, 3), eq. 6.

        θ = atan2(y, x) in (−π, π], φ = arccos(z / S) in [0, π] after scaling each unit
        direction to radius S. A point at the origin gets θ = 0, φ = π/2.
        """
        local = (np.asarray(points, dtype=np.float64) - self.origin) @ self.R
        r = np.linalg.norm(local, axis=1)
        safe = np.where(r > 1e-12, r, 1.0)
        scaled = self.S_m * local / safe[:, None]  # onto the sphere of radius S (eq. 6)
        scaled[r <= 1e-12] = (self.S_m, 0.0, 0.0)
        theta = np.arctan2(scaled[:, 1], scaled[:, 0])  # eq. 6
        phi = np.arccos(np.clip(scaled[:, 2] / self.S_m, -1.0, 1.0))  # eq. 6
        return theta, phi


def third_keypoint(names: Sequence[str], positions: Float, ref: int, other: int) -> int | None:
    """Index of the first keypoint off the link (ref, other) that spans a plane with it."""
    x = positions[other] - positions[ref]
    x = x / np.linalg.norm(x)
    for i in range(len(names)):
        if i in (ref, other):
            continue
        v = positions[i] - positions[ref]
        n = np.linalg.norm(v)
        if n < MIN_LINK_M:
            continue
        if np.linalg.norm(np.cross(v / n, x)) >= MIN_PLANE_SIN:
            return i
    return None


def eigen_axes(x: Float, cloud_points: Float) -> tuple[Float, Float]:
    """y and z across the link axis ``x`` from the cloud's cross-section covariance.

    The sign rule: the third central moment of the cloud along y is >= 0.
    """
    P = np.asarray(cloud_points, dtype=np.float64)
    if len(P) < 3:
        raise InputError(
            f"keypoint frame: the eigenvector fallback needs a cloud of at least 3 points, "
            f"got {len(P)}"
        )
    Q = P - P.mean(axis=0)
    Q = Q - np.outer(Q @ x, x)  # the cross-section: components normal to the link
    w, V = np.linalg.eigh(Q.T @ Q / len(Q))
    # The eigenvalue along x is ~0; of the other two, the largest gives y.
    order = np.argsort(w)[::-1]
    y = next(V[:, i] for i in order if abs(float(V[:, i] @ x)) < 0.9)
    y = y - (y @ x) * x
    y = y / np.linalg.norm(y)
    if float(np.mean((Q @ y) ** 3)) < 0.0:
        y = -y
    return y, np.cross(x, y)


def link_frame(
    names: Sequence[str],
    positions: Float,
    ref: int,
    other: int,
    kind: str,
    cloud_points: Float,
) -> tuple[KeypointFrame, str | None]:
    """The frame at keypoint ``ref`` of link (ref, other), of ``kind`` where possible.

    A ``keypoints`` frame whose third keypoint is missing or collinear falls back to the cloud's
    eigenvectors; the second value then says why (None when no fallback happened). Raises
    :class:`InputError` for coincident link keypoints.
    """
    if kind not in FRAME_KINDS:
        raise InputError(f"keypoint frame: kind must be one of {FRAME_KINDS}, got {kind!r}")
    positions = np.asarray(positions, dtype=np.float64)
    x = positions[other] - positions[ref]
    S = float(np.linalg.norm(x))
    if S < MIN_LINK_M:
        raise InputError(
            f"keypoint frame: {names[ref]} and {names[other]} are {1000 * S:.1f} mm apart "
            f"(coincident; need at least {1000 * MIN_LINK_M:.0f} mm)"
        )
    x = x / S
    note = None
    if kind == FRAME_KEYPOINTS:
        third = third_keypoint(names, positions, ref, other)
        if third is not None:
            z = np.cross(x, positions[third] - positions[ref])
            z = z / np.linalg.norm(z)
            y = np.cross(z, x)
            R = np.column_stack([x, y, z])
            return KeypointFrame(positions[ref].copy(), R, S, FRAME_KEYPOINTS, names[third]), None
        note = (
            f"link {names[ref]}-{names[other]}: no third keypoint off the link; frame at "
            f"{names[ref]} from the cloud's eigenvectors"
        )
    y, z = eigen_axes(x, cloud_points)
    R = np.column_stack([x, y, z])
    return KeypointFrame(positions[ref].copy(), R, S, FRAME_EIGEN, None), note


def frame_kind_for(names: Sequence[str], positions: Float, ref: int, other: int) -> str:
    """The kind of frame an exemplar's skeleton supports at (ref, other)."""
    third = third_keypoint(names, np.asarray(positions, dtype=np.float64), ref, other)
    return FRAME_EIGEN if third is None else FRAME_KEYPOINTS


def segment_distances(points: Float, a: Float, b: Float) -> Float:
    """Distance of each of ``points`` (N, 3) to the segment from ``a`` to ``b``."""
    ab = b - a
    t = np.clip(((points - a) @ ab) / max(float(ab @ ab), 1e-18), 0.0, 1.0)
    return np.linalg.norm(points - (a + t[:, None] * ab), axis=1)


def nearest_link(points: Float, positions: Float, links: Sequence[tuple[int, int]]) -> np.ndarray:
    """Index into ``links`` of the link nearest to each point (Euclidean distance to the
    segment; the paper's "relevant keypoints")."""
    P = np.asarray(points, dtype=np.float64)
    if not links:
        raise InputError("nearest_link: the skeleton has no links")
    D = np.stack([segment_distances(P, positions[a], positions[b]) for a, b in links], axis=1)
    return np.argmin(D, axis=1)
