"""Grasp-quality criteria of the paper (eqs. 3 and 4) and the table-collision filter."""

from __future__ import annotations

import math
from typing import Annotated, Any

import numpy as np

from taskgrasp_core.hands import link_hull_vertices, link_poses
from taskgrasp_core.hookspecs import hookimpl
from taskgrasp_core.scoring import ScoringContext
from taskgrasp_core.types import Grasp, GripperSpec
from taskgrasp_core.validation import Range, checked


def contact_angle_probability(alphas_rad: np.ndarray, cone_angle_rad: float) -> float:
    """eq. 3: P1 = sum_i (1 - (2/theta)|pi - alpha_i|) / k if every |pi - alpha_i| < theta/2.

    ``alphas_rad`` are the angles between each finger's contact (pressing) vector and the
    outward surface normal; pi means the finger presses straight into the surface.
    """
    dev = np.abs(np.pi - np.asarray(alphas_rad, dtype=np.float64))
    if len(dev) == 0 or np.any(dev >= cone_angle_rad / 2.0):  # z_i = 0 for some contact
        return 0.0
    return float(np.sum(1.0 - (2.0 / cone_angle_rad) * dev) / len(dev))  # eq. 3


def surface_probability(c: np.ndarray, u: np.ndarray, c_max: float) -> float:
    """eq. 4: P2 = prod_i (1 - c_i/c_max)(1 - 3 u_i) if every c_i < c_max, else 0."""
    c = np.asarray(c, dtype=np.float64)
    u = np.asarray(u, dtype=np.float64)
    if len(c) == 0 or np.any(c >= c_max):
        return 0.0
    return float(np.prod((1.0 - c / c_max) * np.clip(1.0 - 3.0 * u, 0.0, 1.0)))  # eq. 4


class ContactAngle:
    """P1 (eq. 3) from the finger directions and the cloud normals at the contacts.

    Args:
        cone_angle_deg: theta, the friction cone's full apex angle: contacts whose normal
            deviates from the pressing direction by theta/2 or more score 0. The default,
            2 atan(0.7) = 70 degrees, is a friction coefficient of 0.7 (the Panda's rubber
            pads on wood or plastic; the paper gives no value).
    """

    paper_symbol = "P1"

    @checked("constraints.criteria.contact_angle")
    def __init__(
        self,
        *,
        cone_angle_deg: Annotated[float, Range(0.0, 180.0, low_open=True, high_open=True)] = 70.0,
    ) -> None:
        self.cone_angle_rad = math.radians(cone_angle_deg)

    def __call__(self, grasp: Grasp, context: ScoringContext) -> float:
        cos = np.einsum("ij,ij->i", grasp.finger_directions_world, grasp.contact_normals_world)
        alphas = np.arccos(np.clip(cos, -1.0, 1.0))
        return contact_angle_probability(alphas, self.cone_angle_rad)


class SurfaceQuality:
    """P2 (eq. 4) from the fused uncertainty c and surface variation u at the contacts.

    Args:
        c_max_m2: c_max of eq. 4. None (default) reads the paper's "c_max as the maximum
            value" as the largest c in the trial's cloud, so c/c_max ranks contacts by how well
            their surface was recovered; a number is a fixed variance limit (m^2), and
            contacts at or above it score 0. A cloud without uncertainty (TSDF, c = 0) gives
            the factor 1 either way.
    """

    paper_symbol = "P2"

    @checked("constraints.criteria.surface_quality")
    def __init__(
        self, *, c_max_m2: Annotated[float, Range(0.0, 1.0, low_open=True)] | None = None
    ) -> None:
        self.c_max_m2 = c_max_m2

    def __call__(self, grasp: Grasp, context: ScoringContext) -> float:
        idx = context.nearest(grasp.contacts_world)
        cloud = context.cloud
        c = cloud.uncertainty[idx]
        c_max = self.c_max_m2 if self.c_max_m2 is not None else context.max_uncertainty
        if c_max <= 0:  # no uncertainty modelled: only the surface variation counts
            c, c_max = np.zeros_like(c), 1.0
        return surface_probability(c, cloud.surface_variation[idx], c_max)


class CentreOfMass:
    """Ours, not the paper's: how close the grasp lies to the object's centre of mass, seen
    from above.

    ``P = max(0, 1 - d / (reach * L))``, with ``d`` the horizontal distance from the midpoint
    of the contacts to the cloud's centroid (the estimate of the centre of mass a robot has)
    and ``L`` the cloud's horizontal length along its principal axis, so the score does not
    depend on the object's size. A grasp far out along a handle or a shaft turns under the
    object's weight about the jaws' axis and drops (docs/results.md, Table I on unseen
    objects); P1 and P2 do not see that lever arm. Off unless weighted
    (``+constraints.weights.centre_of_mass=W``).

    Args:
        reach: the share of the length at which the score reaches 0.
    """

    paper_symbol = "Pcom"

    @checked("constraints.criteria.centre_of_mass")
    def __init__(self, *, reach: Annotated[float, Range(0.0, 2.0, low_open=True)] = 0.5) -> None:
        self.reach = reach
        self._cloud: tuple[int, np.ndarray, float] | None = None

    def _centre_and_length(self, context: ScoringContext) -> tuple[np.ndarray, float]:
        """The cloud's horizontal centroid and principal length, once per cloud."""
        key = id(context.cloud)
        if self._cloud is None or self._cloud[0] != key:
            xy = context.cloud.points_world[:, :2]
            centre = xy.mean(axis=0) if len(xy) else np.zeros(2)
            length = 0.0
            if len(xy) > 1:
                _, _, vt = np.linalg.svd(xy - centre, full_matrices=False)
                along = (xy - centre) @ vt[0]
                length = float(along.max() - along.min())
            self._cloud = (key, centre, length)
        return self._cloud[1], self._cloud[2]

    def __call__(self, grasp: Grasp, context: ScoringContext) -> float:
        centre, length = self._centre_and_length(context)
        if length <= 0 or len(grasp.contacts_world) == 0:
            return 0.0
        d = float(np.linalg.norm(grasp.contacts_world[:, :2].mean(axis=0) - centre))
        return max(0.0, 1.0 - d / (self.reach * length))


class FrictionCone:
    """Ours, not the paper's: rejects a grasp one of whose contacts lies outside the friction
    cone (eq. 3's z_i = 0, so P1 = 0).

    The paper's weighted sum (eq. 2) still ranks such a grasp when P2 and P3 are high; in the
    Table I trials on unseen objects a third of the chosen grasps had P1 = 0 and held 65 % of
    the time, against 88 % for the others (MuJoCo, docs/results.md). Off unless listed in
    ``sampling.filters`` (``+sampling.filters.friction_cone={}``).

    Args:
        cone_angle_deg: theta of eq. 3 (as ``constraints.criteria.contact_angle``).
    """

    @checked("sampling.filters.friction_cone")
    def __init__(
        self,
        *,
        cone_angle_deg: Annotated[float, Range(0.0, 180.0, low_open=True, high_open=True)] = 70.0,
    ) -> None:
        self._p1 = ContactAngle(cone_angle_deg=cone_angle_deg)

    def __call__(self, grasp: Grasp, context: ScoringContext) -> bool:
        return self._p1(grasp, context) > 0.0


class TableClearance:
    """Rejects grasps whose hand would reach below the support plane plus a clearance, in
    the pre-shape it approaches in or in the posture it closes to.

    The hand's geometry comes from its own description (:class:`GripperSpec`: the collision
    meshes of every link, posed by its forward kinematics), so the filter works for every hand.

    Args:
        clearance_m: how far above the support plane every collision surface point of the
            hand must stay.
        fingertip_clearance_m: the same for the links of the fingers (``GripperSpec.fingers``)
            alone; None: ``clearance_m``. A negative value lets the fingertips touch the
            support (within that tolerance), as a robot pinching a flat object does under
            force control: the backends' descent stops when the fingertips meet the support,
            the palm keeps ``clearance_m``.
    """

    @checked("sampling.filters.table_clearance")
    def __init__(
        self,
        *,
        clearance_m: Annotated[float, Range(-0.01, 0.1)] = 0.003,
        fingertip_clearance_m: Annotated[float, Range(-0.01, 0.1)] | None = None,
    ) -> None:
        self.clearance_m = clearance_m
        self.fingertip_clearance_m = (
            clearance_m if fingertip_clearance_m is None else fingertip_clearance_m
        )
        self._cache: dict[int, tuple[GripperSpec, set[str], dict[str, np.ndarray], Any]] = {}

    def __call__(self, grasp: Grasp, context: ScoringContext) -> bool:
        spec = context.gripper
        q_pre = grasp.pregrasp_joint_positions
        if q_pre is None:
            q_pre = spec.posture(spec.open_amplitudes())
        finger_links, geometry, T_tcp_hand = self._hand(spec)
        T_world_hand = grasp.T_world_gripper @ T_tcp_hand
        # Both postures in one forward kinematics call.
        q = np.stack([np.asarray(q_pre, dtype=np.float64), grasp.joint_positions])
        poses = link_poses(spec, q)
        for link, hull_vertices in geometry.items():
            T = T_world_hand @ poses[link]  # (2, 4, 4)
            clearance = self.fingertip_clearance_m if link in finger_links else self.clearance_m
            for row in T:
                z_min = float((hull_vertices @ row[2, :3]).min() + row[2, 3])
                if z_min < context.support_z_m + clearance:
                    return False
        return True

    def _hand(self, spec: GripperSpec) -> tuple[set[str], dict[str, np.ndarray], np.ndarray]:
        """What the filter reads from a hand, worked out once per hand (every candidate of a
        trial asks for the same)."""
        cached = self._cache.get(id(spec))
        if cached is None or cached[0] is not spec:
            finger_links = {link for f in spec.fingers for link in f.links}
            cached = (spec, finger_links, link_hull_vertices(spec), np.linalg.inv(spec.T_hand_tcp))
            self._cache = {id(spec): cached}
        return cached[1], cached[2], cached[3]


@hookimpl
def taskgrasp_register_criteria() -> dict[str, type]:
    """P1 and P2 of the paper, and ours: the grasp's distance to the centre of mass."""
    return {
        "contact_angle": ContactAngle,
        "surface_quality": SurfaceQuality,
        "centre_of_mass": CentreOfMass,
    }


@hookimpl
def taskgrasp_register_grasp_filters() -> dict[str, type]:
    """The paper's table-collision rejection, and ours: contacts outside the friction cone."""
    return {"table_clearance": TableClearance, "friction_cone": FrictionCone}
