"""Forward kinematics, centre of mass and paw points against hand-computed cases."""

import numpy as np
import pytest
from hypothesis import given, settings
from hypothesis import strategies as st

from dog_gait.core.rigspec import load_rig
from dog_gait.core.skeleton import (
    Skeleton, affine_inverse, axis_angle_matrix, bone_rest_matrix, euler_xyz_matrix, inverse_3x3, matrix_to_quaternion)

CHAIN = """
[rig]
name = "chain"
[paws]
LF = { bone = "c" }
RF = { bone = "c" }
LH = { bone = "b" }
RH = { bone = "a", offset = [0.0, 0.0, -1.0] }
[[bone]]
name = "a"
parent = ""
head = [0, 0, 0]
tail = [0, 0, 1]
roll = 0
mass = 0.5
weight = 1
radius = 0.1
limits = { x = [-90, 90] }
[[bone]]
name = "b"
parent = "a"
head = [0, 0, 1]
tail = [0, 0, 2]
roll = 0
mass = 0.25
weight = 1
radius = 0.1
limits = { x = [-90, 90] }
[[bone]]
name = "c"
parent = "b"
head = [0, 0, 2]
tail = [0, 1, 2]
roll = 0
mass = 0.25
weight = 1
radius = 0.1
limits = { x = [-90, 90] }
"""


@pytest.fixture(scope="module")
def chain(tmp_path_factory):
    path = tmp_path_factory.mktemp("rig") / "chain.toml"
    path.write_text(CHAIN)
    return Skeleton(load_rig(path))


def _pose(skeleton, rotations, root=None, frames=1):
    J = skeleton.rig.bone_count
    local = np.broadcast_to(np.eye(3), (frames, J, 3, 3)).copy()
    for j, matrix in rotations.items():
        local[:, j] = matrix
    root = skeleton.rest_root() if root is None else root
    return skeleton.forward(local, np.broadcast_to(root, (frames, 4, 4)))


def test_rest_pose_reproduces_the_spec(chain):
    world = chain.rest_pose()
    np.testing.assert_allclose(chain.heads(world)[0], chain.rig.head, atol=1e-12)
    np.testing.assert_allclose(chain.tails(world)[0], chain.rig.tail, atol=1e-12)


def test_bone_frame_follows_blender_for_a_vertical_bone():
    # A bone along +Z with roll 0: X stays world X, Z points to world -Y (Blender's convention).
    rest = bone_rest_matrix(np.zeros(3), np.array([0.0, 0.0, 1.0]), 0.0)
    np.testing.assert_allclose(rest[:3, :3], [[1, 0, 0], [0, 0, -1], [0, 1, 0]], atol=1e-12)
    rolled = bone_rest_matrix(np.zeros(3), np.array([0.0, 0.0, 1.0]), np.pi / 2)
    np.testing.assert_allclose(rolled[:3, 0], [0, 1, 0], atol=1e-12)   # roll turns X about the bone


def test_bending_the_middle_joint(chain):
    # b turns +90 deg about its local X (= world X): its tip swings from +Z to -Y, and c, which
    # pointed +Y, now points +Z.
    world = _pose(chain, {1: axis_angle_matrix(np.array([1.0, 0, 0]), np.pi / 2)})
    np.testing.assert_allclose(chain.tails(world)[0, 1], [0, -1, 1], atol=1e-12)
    np.testing.assert_allclose(chain.heads(world)[0, 2], [0, -1, 1], atol=1e-12)
    np.testing.assert_allclose(chain.tails(world)[0, 2], [0, -1, 2], atol=1e-12)


def test_two_joints_and_a_moved_root(chain):
    # Root moved to (1, 2, 3) and yawed +90 deg about Z; b bent -90 deg, c twisted about its own axis.
    root = np.eye(4)
    root[:3, :3] = axis_angle_matrix(np.array([0, 0, 1.0]), np.pi / 2) @ chain.rest[0, :3, :3]
    root[:3, 3] = [1, 2, 3]
    world = _pose(chain, {1: axis_angle_matrix(np.array([1.0, 0, 0]), -np.pi / 2),
                          2: axis_angle_matrix(np.array([0, 1.0, 0]), 1.234)}, root=root)
    # Unrotated, b's tip goes to +Y; the root's yaw turns +Y into -X.
    np.testing.assert_allclose(chain.tails(world)[0, 1], [1 - 1, 2, 3 + 1], atol=1e-12)
    # c pointed +Y; b's bend turns it to -Z; the yaw leaves -Z; a twist about itself changes nothing.
    np.testing.assert_allclose(chain.tails(world)[0, 2], [0, 2, 4 - 1], atol=1e-12)


def test_centre_of_mass_by_hand(chain):
    world = _pose(chain, {1: axis_angle_matrix(np.array([1.0, 0, 0]), np.pi / 2)})
    # midpoints: a (0, 0, .5), b (0, -.5, 1), c (0, -1, 1.5); masses .5, .25, .25
    np.testing.assert_allclose(chain.centre_of_mass(world)[0], [0, -0.375, 0.875], atol=1e-12)


def test_paw_points_include_the_offset(chain):
    world = chain.rest_pose()
    np.testing.assert_allclose(chain.paws(world)[0], [[0, 1, 2], [0, 1, 2], [0, 0, 2], [0, 0, 0]], atol=1e-12)


def test_fk_is_vectorised_over_frames(chain):
    angles = np.linspace(-1, 1, 7)
    local = np.broadcast_to(np.eye(3), (7, 3, 3, 3)).copy()
    local[:, 1] = axis_angle_matrix(np.array([1.0, 0, 0]), angles)
    world = chain.forward(local, np.broadcast_to(chain.rest_root(), (7, 4, 4)))
    expected = np.stack([np.zeros(7), -np.sin(angles), 1 + np.cos(angles)], -1)
    np.testing.assert_allclose(chain.tails(world)[:, 1], expected, atol=1e-12)


def test_a_paw_turned_about_its_pad_keeps_its_contact_point():
    """The contact point is the pad's lowest point: a digits bone rolled about its pad's centre
    (toes down, as at heel-off) leaves it where it was, on the ground below the pad."""
    skeleton = Skeleton(load_rig("labrador"))
    world = skeleton.rest_pose()
    bones = world[:, skeleton.rig.paw_bone]
    before = skeleton.contacts(bones)
    pads = before + np.c_[np.zeros((4, 2)), skeleton.pad_height]
    turn = axis_angle_matrix(np.array([1.0, 0.0, 0.0]), np.radians(35.0))
    rolled = bones.copy()
    rolled[..., :3, :3] = turn @ bones[..., :3, :3]
    rolled[..., :3, 3] = pads + np.einsum("ab,fkb->fka", turn, bones[..., :3, 3] - pads)
    np.testing.assert_allclose(skeleton.contacts(rolled), before, atol=1e-12)
    np.testing.assert_allclose(before[..., 2], 0.0, atol=1e-9)


def test_labrador_stands_on_its_paws():
    skeleton = Skeleton(load_rig("labrador"))
    world = skeleton.rest_pose()
    np.testing.assert_allclose(skeleton.paws(world)[0, :, 2], 0.0, atol=1e-9)
    assert skeleton.points(world)[0, :, 2].min() > 0
    # Usherwood 2007: centre of mass about 0.6 of the way from the hips to the shoulders.
    rig = skeleton.rig
    hip, shoulder = rig.head[rig.index("femur.L"), 1], rig.tail[rig.index("scapula.L"), 1]
    com = skeleton.centre_of_mass(world)[0]
    assert (hip - com[1]) / (hip - shoulder) == pytest.approx(0.6, abs=0.03)
    assert len(skeleton.point_names) == skeleton.points(world).shape[1] == len(skeleton.point_radii)


@settings(max_examples=50, deadline=None)
@given(st.lists(st.floats(-np.pi, np.pi), min_size=3, max_size=3))
def test_euler_and_quaternion_conversions_agree(angles):
    matrix = euler_xyz_matrix(np.array(angles))
    expected = (axis_angle_matrix(np.array([0, 0, 1.0]), angles[2])
                @ axis_angle_matrix(np.array([0, 1.0, 0]), angles[1])
                @ axis_angle_matrix(np.array([1.0, 0, 0]), angles[0]))
    np.testing.assert_allclose(matrix, expected, atol=1e-12)
    w, x, y, z = matrix_to_quaternion(matrix)
    rebuilt = np.array([
        [1 - 2 * (y * y + z * z), 2 * (x * y - w * z), 2 * (x * z + w * y)],
        [2 * (x * y + w * z), 1 - 2 * (x * x + z * z), 2 * (y * z - w * x)],
        [2 * (x * z - w * y), 2 * (y * z + w * x), 1 - 2 * (x * x + y * y)],
    ])
    np.testing.assert_allclose(rebuilt, matrix, atol=1e-9)
    assert w >= 0


@settings(max_examples=50, deadline=None)
@given(st.lists(st.floats(-np.pi, np.pi), min_size=3, max_size=3),
       st.lists(st.floats(-np.pi, np.pi), min_size=4, max_size=4))
def test_the_poses_quaternions_are_its_rotation_matrices(angles, yaw):
    from dog_gait.core.gait import load_gaits
    from dog_gait.core.joints import JointTrack

    rig = load_rig("labrador")
    skeleton, track = Skeleton(rig), JointTrack(rig, load_gaits(rig))
    # Every bone turned, each by the drawn angles scaled differently; the legs twisted by yaw.
    per_bone = np.array(angles)[None, None, :] * np.linspace(-1.0, 1.0, rig.bone_count)[None, :, None]
    twist = np.array(yaw)[None, :]
    expected = matrix_to_quaternion(track.compose(skeleton, per_bone, twist))
    found = track.compose_quaternions(skeleton, per_bone, twist)
    # q and -q are one rotation: only w = 0 leaves the sign open, and w >= 0 fixes it elsewhere.
    off = np.minimum(np.abs(found - expected).max(axis=-1), np.abs(found + expected).max(axis=-1))
    assert off.max() <= 1e-12
    assert found[..., 0].min() >= 0.0


@settings(max_examples=50, deadline=None)
@given(st.integers(0, 2**32 - 1))
def test_the_closed_form_inverses_are_numpys(seed):
    """inverse_3x3 and affine_inverse (the body's frames, a run's largest cost when numpy
    inverted each small matrix on its own) give numpy's inverses of well-conditioned matrices."""
    rng = np.random.default_rng(seed)
    # General matrices (sheared too) of condition number under 10, in a batch of two dimensions.
    u, v = np.linalg.qr(rng.normal(size=(2, 5, 4, 3, 3)))[0]
    turns = u * rng.uniform(0.3, 3.0, size=(5, 4, 1, 3)) @ v
    np.testing.assert_allclose(inverse_3x3(turns), np.linalg.inv(turns), rtol=0, atol=1e-12)
    affine = np.broadcast_to(np.eye(4), (5, 4, 4, 4)).copy()
    affine[..., :3, :3], affine[..., :3, 3] = turns, rng.normal(size=(5, 4, 3)) * 10.0
    np.testing.assert_allclose(affine_inverse(affine), np.linalg.inv(affine), rtol=0, atol=1e-11)
