"""The k-finger hand contract: descriptions, forward kinematics, eigengrasp closing, eq. 3 for
k = 2 and k = 3, the table filter for every hand, determinism and refinement."""

from __future__ import annotations

import math
from pathlib import Path

import numpy as np
import pytest
import yaml

from taskgrasp_core.errors import ConfigError, InputError
from taskgrasp_core.geometry import make_pose, rotation_about
from taskgrasp_core.hands import hand_points_world, link_poses, load_hand
from taskgrasp_core.scoring import ScoringContext
from taskgrasp_core.types import Grasp, ScoredGrasp, SurfaceCloud
from taskgrasp_plugins.constraints.criteria import ContactAngle, TableClearance
from taskgrasp_plugins.grippers.eigengrasp import BandGrid, EigengraspHand
from taskgrasp_plugins.grippers.panda_spec import panda_gripper_spec
from taskgrasp_plugins.grippers.sampling import SeedSampler

# A small three-finger hand made of boxes (exact geometry, no meshes).
# Palm: a 10 x 10 x 2 cm box below the hand origin. Three fingers of two 1 x 1 x 5 cm links,
# at 120-degree spacing on a 4 cm circle, each bending inward about its own tangent axis.
URDF = """<robot name="tri">
  <link name="palm"><collision><origin xyz="0 0 -0.01"/>
    <geometry><box size="0.1 0.1 0.02"/></geometry></collision></link>
{fingers}
</robot>"""

FINGER = """  <link name="f{i}_base"/>
  <joint name="f{i}_mount" type="fixed"><parent link="palm"/><child link="f{i}_base"/>
    <origin xyz="{x} {y} 0" rpy="0 0 {yaw}"/></joint>
  <link name="f{i}_prox"><collision><origin xyz="0 0 0.025"/>
    <geometry><box size="0.01 0.01 0.05"/></geometry></collision></link>
  <joint name="f{i}_j1" type="revolute"><parent link="f{i}_base"/><child link="f{i}_prox"/>
    <axis xyz="1 0 0"/><limit lower="0" upper="1.5" effort="5" velocity="1"/></joint>
  <link name="f{i}_dist"><collision><origin xyz="0 0 0.025"/>
    <geometry><box size="0.01 0.01 0.05"/></geometry></collision></link>
  <joint name="f{i}_j2" type="revolute"><parent link="f{i}_prox"/><child link="f{i}_dist"/>
    <origin xyz="0 0 0.05"/><axis xyz="1 0 0"/>
    <limit lower="0" upper="1.5" effort="5" velocity="1"/>
    <mimic joint="f{i}_j1" multiplier="0.5"/></joint>"""


def write_tri_hand(folder: Path) -> Path:
    """Write the three-finger box hand; returns the path of its hand.yaml.

    Finger i sits at angle 90 + 120 i degrees on a 4 cm circle (finger 0 at +y), its joint
    axis tangent so that positive angles bend the finger toward the hand's z axis.
    """
    fingers = []
    for i in range(3):
        ang = math.radians(90 + 120 * i)
        # yaw: the finger's local +y points away from the centre, so a positive rotation
        # about its local +x bends the tip inward.
        fingers.append(
            FINGER.format(
                i=i, x=0.04 * math.cos(ang), y=0.04 * math.sin(ang), yaw=ang - math.pi / 2
            )
        )
    (folder / "tri.urdf").write_text(URDF.format(fingers="\n".join(fingers)))
    joints = []
    for i in range(3):
        joints.append({"name": f"f{i}_j1", "actuated": True})
        joints.append(
            {
                "name": f"f{i}_j2",
                "actuated": False,
                "mimic": {"joint": f"f{i}_j1", "multiplier": 0.5},
            }
        )
    desc = {
        "format": "taskgrasp-hand",
        "version": 1,
        "name": "tri",
        "urdf": "tri.urdf",
        "root_link": "palm",
        "mount": {"xyz": [0, 0, 0], "rpy": [0, 0, 0]},
        "tcp": {"xyz": [0, 0, 0.06], "rpy": [0, 0, 0]},
        "joints": joints,
        "actuators": {f"f{i}_j1": {"kp": 10.0, "force_limit": 5.0} for i in range(3)},
        "eigengrasps": {
            "names": ["close"],
            "origin": [0.0] * 6,
            "basis": [[1.0, 0.5] * 3],
            "amplitude_range": [[0.0, 1.5]],
            "close": "close",
        },
        "fingers": [
            {
                "name": f"f{i}",
                "joints": [f"f{i}_j1", f"f{i}_j2"],
                "links": [f"f{i}_prox", f"f{i}_dist"],
                "contact_links": [f"f{i}_prox", f"f{i}_dist"],
            }
            for i in range(3)
        ],
        "palm_links": ["palm"],
        "max_force_n": 5.0,
        "source": "test fixture",
    }
    path = folder / "hand.yaml"
    path.write_text(yaml.safe_dump(desc, sort_keys=False))
    return path


@pytest.fixture(scope="module")
def tri_path(tmp_path_factory: pytest.TempPathFactory) -> Path:
    return write_tri_hand(tmp_path_factory.mktemp("tri"))


@pytest.fixture(scope="module")
def tri(tri_path: Path) -> EigengraspHand:
    return EigengraspHand(description=str(tri_path))


def cylinder(radius: float = 0.02, z0: float = -0.04, z1: float = 0.04) -> SurfaceCloud:
    th, z = np.meshgrid(np.linspace(0, 2 * np.pi, 160, endpoint=False), np.arange(z0, z1, 0.002))
    th, z = th.ravel(), z.ravel()
    pts = np.c_[radius * np.cos(th), radius * np.sin(th), z]
    nrm = np.c_[np.cos(th), np.sin(th), np.zeros_like(th)]
    return SurfaceCloud(pts, nrm, np.zeros(len(pts)), np.zeros(len(pts)))


# -- descriptions -----------------------------------------------------------------------------


def test_description_postures_follow_mimics_and_limits(tri: EigengraspHand):
    spec = tri.spec
    assert spec.joint_names[:2] == ("f0_j1", "f0_j2")
    q = spec.posture([1.0])
    assert q[:2] == pytest.approx([1.0, 0.5])  # the distal joint mimics at 0.5
    assert spec.posture([10.0])[0] == pytest.approx(1.5)  # clipped to the joint limit
    assert spec.posture(np.array([[0.0], [1.0]])).shape == (2, 6)


def test_forward_kinematics_of_a_finger_by_hand(tri: EigengraspHand):
    spec = tri.spec
    a = 0.6
    poses = link_poses(spec, spec.posture([a])[None])
    # Finger 0 stands at (0, 0.04, 0) and bends about the world x axis toward -y.
    T = poses["f0_dist"][0]
    tip = T[:3, :3] @ [0, 0, 0.05] + T[:3, 3]
    base = np.array([0.0, 0.04, 0.0])
    prox_dir = rotation_about((1, 0, 0), a) @ [0, 0, 1.0]
    dist_dir = rotation_about((1, 0, 0), a + 0.5 * a) @ [0, 0, 1.0]
    assert tip == pytest.approx(base + 0.05 * prox_dir + 0.05 * dist_dir, abs=1e-9)
    assert prox_dir[1] < 0  # toward the centre


def _write(tmp: Path, tri_path: Path, **changes) -> Path:
    data = yaml.safe_load(tri_path.read_text())
    for key, value in changes.items():
        node = data
        *parents, last = key.split(".")
        for p in parents:
            node = node[p]
        node[last] = value
    (tmp / "tri.urdf").write_text((tri_path.parent / "tri.urdf").read_text())
    out = tmp / "hand.yaml"
    out.write_text(yaml.safe_dump(data))
    return out


@pytest.mark.parametrize(
    ("change", "message"),
    [
        ({"urdf": "nope.urdf"}, "does not exist"),
        ({"eigengrasps.basis": [[1.0, 0.5]]}, "eigengrasps.basis must be 1 x 6"),
        ({"root_link": "nowhere"}, "has no child joints"),
        ({"eigengrasps.origin": [3.0, 0, 0, 0, 0, 0]}, "outside the joint limits"),
        ({"version": 7}, "version 1"),
        ({"eigengrasps.close": "squeeze"}, "is not one of"),
    ],
)
def test_bad_descriptions_name_file_and_key(tmp_path: Path, tri_path: Path, change, message):
    path = _write(tmp_path, tri_path, **change)
    with pytest.raises(InputError, match=message) as err:
        load_hand(path)
    assert str(path) in str(err.value)


def test_bad_joint_name_is_refused(tmp_path: Path, tri_path: Path):
    data = yaml.safe_load(tri_path.read_text())
    data["joints"][0]["name"] = "f9_j1"
    (tmp_path / "tri.urdf").write_text((tri_path.parent / "tri.urdf").read_text())
    (tmp_path / "hand.yaml").write_text(yaml.safe_dump(data))
    with pytest.raises(InputError, match="'f9_j1' is not a movable joint"):
        load_hand(tmp_path / "hand.yaml")


def test_unknown_shipped_hand_lists_the_shipped_ones():
    with pytest.raises(ConfigError, match="gripper.description"):
        EigengraspHand(description="octopus")


# -- closing ----------------------------------------------------------------------------------


def test_three_fingers_close_on_a_cylinder(tri: EigengraspHand):
    g = tri.close_on(cylinder(), np.eye(4), support_z_m=-1.0)
    assert g is not None, tri.last_rejection
    assert set(g.contact_fingers) == {"f0", "f1", "f2"}
    radial = np.linalg.norm(g.contacts_world[:, :2], axis=1)
    assert radial == pytest.approx(np.full(3, 0.02), abs=0.0025)
    # Each finger presses into the surface: against the outward normal.
    press = np.einsum("ij,ij->i", g.finger_directions_world, g.contact_normals_world)
    assert np.all(press < -0.8)
    # Every finger stopped where it touched, not at the end of its range.
    assert np.all(g.joint_positions[::2] < 1.4)
    assert g.pregrasp_joint_positions == pytest.approx(np.zeros(6))


def test_closing_rejects_collision_support_and_nothing_to_touch(tri: EigengraspHand):
    cloud = cylinder()
    assert tri.close_on(cloud, make_pose(t=(0, 0, 0.07)), -1.0) is None  # palm in the object
    assert tri.last_rejection == "collision"
    assert tri.close_on(cloud, np.eye(4), support_z_m=0.0) is None  # palm below the table
    assert tri.last_rejection == "support"
    assert tri.close_on(cloud, make_pose(t=(0.5, 0, 0)), -1.0) is None
    assert tri.last_rejection == "no contact"


def test_band_grid_agrees_with_distances():
    rng = np.random.default_rng(3)
    pts = rng.uniform(-0.05, 0.05, (400, 3))
    grid = BandGrid(pts, band_m=0.004)
    probe = rng.uniform(-0.06, 0.06, (3000, 3))
    d = np.min(np.linalg.norm(probe[:, None] - pts[None], axis=2), axis=1)
    hit = grid.touches(probe)
    assert np.all(hit[d < 0.004 - 0.002 * math.sqrt(3)])  # inside the band, minus a voxel
    assert not np.any(hit[d > 0.004 + 0.002 * math.sqrt(3)])


# -- criteria for k contacts ------------------------------------------------------------------


def _context(spec, cloud=None) -> ScoringContext:
    cloud = cloud or cylinder()
    return ScoringContext(cloud, spec, -1.0, "handover", "cylinder")


def _grasp(directions: np.ndarray, normals: np.ndarray, q: np.ndarray) -> Grasp:
    k = len(directions)
    return Grasp(np.eye(4), np.zeros(1), q, np.zeros((k, 3)), normals, directions)


def test_eq3_contact_angle_for_two_and_three_contacts(tri: EigengraspHand):
    crit = ContactAngle(cone_angle_deg=70.0)
    theta = math.radians(70.0)
    n = np.array([[0, 0, 1.0]] * 3)
    tilt = [math.radians(10.0), math.radians(20.0), 0.0]
    d = np.array([[0, math.sin(t), -math.cos(t)] for t in tilt])
    # eq. 3: P1 = sum_i (1 - (2/theta)|pi - alpha_i|) / k, with |pi - alpha_i| = tilt_i
    two = (1 - 2 / theta * tilt[0] + 1 - 2 / theta * tilt[1]) / 2
    three = (1 - 2 / theta * tilt[0] + 1 - 2 / theta * tilt[1] + 1) / 3
    q = tri.spec.posture([0.0])
    assert crit(_grasp(d[:2], n[:2], q), _context(tri.spec)) == pytest.approx(two)
    assert crit(_grasp(d, n, q), _context(tri.spec)) == pytest.approx(three)
    d_out = d.copy()
    d_out[2] = [0, math.sin(math.radians(36)), -math.cos(math.radians(36))]  # outside theta/2
    assert crit(_grasp(d_out, n, q), _context(tri.spec)) == 0.0


@pytest.mark.parametrize("hand", ["panda", "tri"])
def test_table_penetrating_candidate_is_rejected_for_every_hand(hand, tri: EigengraspHand):
    spec = panda_gripper_spec() if hand == "panda" else tri.spec
    q = spec.posture(spec.open_amplitudes())
    down = make_pose(rotation_about((1, 0, 0), math.pi))  # approach straight down
    lowest_tcp = hand_points_world(spec, q, down)[:, 2].min()  # below the TCP, at height 0
    filt = TableClearance(clearance_m=0.003)
    for z_tcp, ok in ((-lowest_tcp + 0.004, True), (-lowest_tcp - 0.002, False)):
        T = down.copy()
        T[2, 3] = z_tcp
        g = Grasp(T, np.zeros(1), q, np.zeros((0, 3)), np.zeros((0, 3)), np.zeros((0, 3)))
        ctx = ScoringContext(cylinder(), spec, 0.0, "handover", "cylinder")
        assert filt(g, ctx) is ok, (hand, z_tcp)


# -- the sampler with a k-finger hand ---------------------------------------------------------


def _generate(tri: EigengraspHand, seed: int):
    cloud = cylinder(radius=0.02, z0=0.0, z1=0.1)
    sampler = SeedSampler(n_seeds=6, refine_iterations=2)

    def score(g: Grasp) -> ScoredGrasp:
        p1 = ContactAngle()(g, _context(tri.spec, cloud))
        return ScoredGrasp(g, {"contact_angle": p1}, p1 + 0.1 * len(g.contacts_world))

    return sampler.generate(
        cloud, tri, -0.5, None, score, lambda g: True, np.random.default_rng(seed)
    )


def test_same_seed_same_grasp_and_refinement_never_lowers(tri: EigengraspHand):
    a, b = _generate(tri, 5), _generate(tri, 5)
    assert a.best is not None and b.best is not None
    assert a.best.grasp.T_world_gripper == pytest.approx(b.best.grasp.T_world_gripper)
    assert a.best.grasp.joint_positions == pytest.approx(b.best.grasp.joint_positions)
    assert a.best.total >= max(c.total for c in a.candidates) - 1e-12
    assert a.n_refined > 0
    assert sum(a.rejected.values()) + a.n_closed == 6 * 3
