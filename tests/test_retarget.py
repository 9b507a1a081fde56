"""Driving other armatures (no bpy): bone maps found automatically, the rig made of the armature's
bones, and poses turned into its own bone frames."""

import json

import numpy as np
import pytest

from dog_gait.core.automap import RIGIFY_WOLF, auto_map, split_side
from dog_gait.core.course import parse_course
from dog_gait.core.metrics import metrics
from dog_gait.core.tables import jump_table
from dog_gait.core.retarget import Armature, MapError, retarget
from dog_gait.core.rigspec import load_rig
from dog_gait.core.prepare import prepare
from dog_gait.core.simulation import Simulation
from dog_gait.core.skeleton import Skeleton, bone_rest_matrix
from support import REPO, assert_planted_paws_hold, lowest_crossings

BASE = load_rig("labrador")
TRUNK = {"pelvis": "hips", "spine.001": "spine_01", "spine.002": "spine_02", "spine.003": "chest",
         "neck.001": "neck_01", "neck.002": "neck_02", "head": "head", "jaw": "jaw",
         "tail.001": "tail_01", "tail.002": "tail_02", "tail.003": "tail_03"}
LIMBS = {"ear": "ear", "scapula": "shoulder", "humerus": "upper_arm", "radius": "forearm", "metacarpus": "hand",
         "fore_digits": "fingers", "femur": "thigh", "tibia": "shin", "metatarsus": "foot", "hind_digits": "toe"}


def renamed(joint: str) -> str:
    if joint in TRUNK:
        return TRUNK[joint]
    bone, side = joint.rsplit(".", 1)
    return f"{LIMBS[bone]}_{side}"


def armature(names=None, roll=0.0, scale=1.0, rig=BASE, name="dog") -> Armature:
    """The rig as an armature: its bones renamed by ``names``, rolled by ``roll`` more (radians,
    a different amount per bone) and scaled."""
    rolls = rig.roll + roll * np.linspace(0.2, 1.0, rig.bone_count)
    matrix = np.stack([bone_rest_matrix(rig.head[j] * scale, rig.tail[j] * scale, rolls[j])
                       for j in range(rig.bone_count)])
    return Armature(name, tuple(map(names, rig.names)) if names else rig.names, rig.parent, matrix, rig.length * scale)


def wolf() -> Armature:
    bones = json.loads((REPO / "tests" / "data" / "rigify_wolf.json").read_text())["bones"]
    names = tuple(bone["name"] for bone in bones)
    return Armature("metarig", names, np.array([names.index(b["parent"]) if b["parent"] else -1 for b in bones]),
                    np.array([bone["matrix"] for bone in bones]), np.array([bone["length"] for bone in bones]))


def armature_pose(arm, mapped, simulation, frames):
    """World matrices of the armature's bones, posed as Blender poses them from the retarget."""
    local = simulation.local_rotations(frames)
    basis = np.linalg.inv(simulation.skeleton.rest[0]) @ simulation.root[frames]
    return arm.forward(*mapped.pose(local, basis))


def test_split_side_reads_the_usual_conventions():
    assert split_side("upper_arm_L") == ("L", "upper_arm")
    assert split_side("thigh.R") == ("R", "thigh")
    assert split_side("LeftUpLeg") == ("L", "up_leg")
    assert split_side("L_forearm") == ("L", "forearm")
    assert split_side("front_foot.l") == ("L", "front_foot")
    assert split_side("spine.003") == ("", "spine")


def test_a_rig_of_this_add_on_maps_to_itself_and_runs_exactly_as_its_rig_file():
    found = auto_map(armature())
    assert found.mapping == {joint: joint for joint in BASE.names} and found.how["pelvis"] == "canonical names"
    rig = retarget(BASE, armature(), found.mapping).rig
    course = {"gait": "trot", "duration": 4, "turn": 10, "keys": [{"time": 1.5, "jump": {"flight": 0.4}}]}
    ours, theirs = Simulation(prepare(parse_course(course, rig=rig))).run(), Simulation(prepare(parse_course(course))).run()
    np.testing.assert_allclose(ours["paws"], theirs["paws"], atol=1e-12)


def test_renamed_bones_with_other_rolls_map_by_name_and_move_exactly_as_the_original():
    arm = armature(renamed, roll=2.5)
    found = auto_map(arm)
    assert found.mapping == {joint: renamed(joint) for joint in BASE.names}
    assert set(found.how.values()) == {"names"}
    mapped = retarget(BASE, arm, found.mapping)
    course = {"gait": "trot", "duration": 4, "turn": 12}
    simulation = Simulation(prepare(parse_course(course, rig=mapped.rig)))
    frames = np.arange(0, simulation.frame_count, 3)
    world = armature_pose(arm, mapped, simulation, frames)
    original = Simulation(prepare(parse_course(course))).run()
    # Every bone's head where the original's is, and its axes the original's turned by its own roll.
    np.testing.assert_allclose(world[..., :3, 3], original["points"][frames][:, : BASE.bone_count], atol=1e-9)
    tails = world[..., :3, 3] + world[..., :3, 1] * arm.length[None, :, None]
    leaf_tails = original["points"][frames][:, BASE.bone_count:]
    leaves = [j for j in range(BASE.bone_count) if j not in BASE.parent]
    np.testing.assert_allclose(tails[:, leaves], leaf_tails, atol=1e-9)


def test_bones_found_by_shape_alone():
    arm = armature(lambda joint: f"Bone.{BASE.index(joint):03d}")
    found = auto_map(arm)
    assert not found.missing and set(found.how.values()) == {"shape"}
    for joint, bone in found.mapping.items():
        assert bone == f"Bone.{BASE.index(joint):03d}", joint


def test_a_bigger_dog_strides_in_proportion():
    scale = 1.2
    arm = armature(renamed, roll=1.0, scale=scale)
    mapped = retarget(BASE, arm, auto_map(arm).mapping)
    course = {"gait": "walk", "duration": 6}
    big = Simulation(prepare(parse_course(course, rig=mapped.rig))).run()
    small = Simulation(prepare(parse_course(course))).run()
    np.testing.assert_array_equal(big["contact"], small["contact"])
    planted = small["contact"]
    np.testing.assert_allclose(big["paws"][planted], scale * small["paws"][planted], atol=1e-3)
    assert metrics(big)["stride_m"] == pytest.approx(scale * metrics(small)["stride_m"], rel=0.005)
    # Paws lift as high, in proportion.
    assert big["paws"][..., 2].max() == pytest.approx(scale * small["paws"][..., 2].max(), rel=0.03)


@pytest.mark.slow
def test_each_rig_has_its_own_lookup_tables(tmp_path, monkeypatch):
    monkeypatch.setenv("DOG_GAIT_CACHE", str(tmp_path))
    arm = wolf()
    rig = retarget(BASE, arm, auto_map(arm).mapping).rig
    course = {"gait": "trot", "duration": 8}
    ours, theirs = jump_table(parse_course(course, rig=rig)), jump_table(parse_course(course))
    files = sorted(path.name.split("-")[0] for path in (tmp_path / "tables").glob("*-jumps-*.npz"))
    assert files == ["labrador", "metarig"]
    # The wolf's longer legs carry it further in the air for the same flight.
    assert np.all(ours.length > 1.2 * theirs.length)


@pytest.mark.slow
def test_the_wolf_maps_by_its_table_and_runs_a_hurdle_course():
    arm = wolf()
    found = auto_map(arm)
    assert found.mapping == RIGIFY_WOLF and not found.missing
    mapped = retarget(BASE, arm, found.mapping)
    # spine.007 continues spine.002 and shares its rotation; the toes come along unposed.
    assert mapped.rig.spans == {"spine.002": ("~spine.007",)}
    assert "~f_middle.03.L" in mapped.rig.names and mapped.driven[arm.index("f_middle.03.L")] == -1
    course = {"gait": "trot", "fps": 24, "duration": 13.7,
              "hurdles": [{"distance": 9.3, "height": 0.35}, {"distance": 20.2, "height": 0.45}]}
    simulation = Simulation(prepare(parse_course(course, rig=mapped.rig)))
    motion = simulation.run()
    figures = assert_planted_paws_hold(motion)
    assert figures["flight_com_error_mm"] <= 1.0
    assert all(clear > 0.0 for clear in lowest_crossings(motion))
    # The wolf's own bones, toes and all, posed from the rig: on or above the ground.
    frames = np.arange(simulation.frame_count)
    world = armature_pose(arm, mapped, simulation, frames)
    tails = world[..., :3, 3] + world[..., :3, 1] * arm.length[None, :, None]
    assert min(world[..., 2, 3].min(), tails[..., 2].min()) >= -1e-3


def test_a_retargeted_rig_has_no_skin_below_the_ground_at_rest():
    # The canonical radii, scaled to the wolf, put its toes' skin 26 mm into the ground at rest.
    rig = retarget(BASE, wolf(), RIGIFY_WOLF).rig
    skeleton = Skeleton(rig)
    rest = skeleton.points(skeleton.rest[None])[0]
    assert (rest[:, 2] - skeleton.point_radii).min() >= -1e-9
    # Only bones near the ground lose skin: the trunk keeps the canonical radii, scaled.
    scale = rig.radius[rig.index("pelvis")] / BASE.radius[BASE.index("pelvis")]
    trunk = [name for name in ("spine.001", "spine.002", "spine.003") if name in rig.names]
    np.testing.assert_allclose([rig.radius[rig.index(name)] for name in trunk],
                               [BASE.radius[BASE.index(name)] * scale for name in trunk])
    assert len(trunk) == 3 and scale > 1.0
    # A rig whose bones the canonical radii fit keeps them, scaled.
    bigger = retarget(BASE, armature(scale=1.6), auto_map(armature(scale=1.6)).mapping).rig
    np.testing.assert_allclose(bigger.radius, BASE.radius[[BASE.index(name) for name in bigger.names]] * 1.6)


def test_a_leg_without_a_metacarpus_turns_as_the_segments_it_spans():
    # The forearm reaches down to the paw: radius and metacarpus in one bone.
    names = [n for n in BASE.names if not n.startswith("metacarpus")]
    keep = [BASE.index(n) for n in names]
    head, tail = BASE.head[keep].copy(), BASE.tail[keep].copy()
    for side in "LR":
        tail[names.index(f"radius.{side}")] = BASE.tail[BASE.index(f"metacarpus.{side}")]
    parent = np.array([names.index(BASE.names[BASE.parent[j]].replace("metacarpus", "radius"))
                       if BASE.parent[j] >= 0 else -1 for j in keep])
    matrix = np.stack([bone_rest_matrix(h, t, BASE.roll[j]) for h, t, j in zip(head, tail, keep)])
    arm = Armature("short", tuple(names), parent, matrix, np.linalg.norm(tail - head, axis=1))
    found = auto_map(arm)
    assert "metacarpus.L" not in found.mapping and not found.missing
    mapped = retarget(BASE, arm, found.mapping)
    assert "metacarpus.L" in mapped.rig.held and mapped.rig.length[mapped.rig.index("metacarpus.L")] < 0.01
    simulation = Simulation(prepare(parse_course({"gait": "trot", "duration": 4, "turn": 8}, rig=mapped.rig)))
    motion = simulation.run()
    assert_planted_paws_hold(motion)
    # The armature posed from the rig is the rig: its forearm carries the paw where the core put it.
    frames = np.arange(0, simulation.frame_count, 5)
    world = armature_pose(arm, mapped, simulation, frames)
    rig_bones = mapped.driven[mapped.driven >= 0]
    np.testing.assert_allclose(world[:, mapped.driven >= 0][..., :3, 3], motion["points"][frames][:, rig_bones],
                               atol=1e-9)


def test_a_leg_whose_metacarpus_is_left_unmapped_below_an_unmapped_bone_runs():
    """Rigify's horse metarig with its forefoot left out of the map: the forefoot continues the
    forearm and the metacarpus is a stub below it, so the bones the leg IK bends are not one run
    (issue 17: a shape mismatch in the IK, a traceback from every frame change)."""
    arm = armature(lambda name: name.replace("metacarpus", "forefoot"))
    bone_map = {joint: joint for joint in BASE.names if not joint.startswith("metacarpus")}
    mapped = retarget(BASE, arm, bone_map)
    assert {"metacarpus.L", "~forefoot.L"} <= set(mapped.rig.names)
    simulation = Simulation(prepare(parse_course({"gait": "trot", "duration": 4, "turn": 8}, rig=mapped.rig)))
    motion = simulation.run()
    assert_planted_paws_hold(motion)
    assert np.ptp(motion["com"][:, 1]) > 6.0
    frames = np.arange(0, simulation.frame_count, 5)
    world = armature_pose(arm, mapped, simulation, frames)
    rig_bones = mapped.driven[mapped.driven >= 0]
    np.testing.assert_allclose(world[:, mapped.driven >= 0][..., :3, 3], motion["points"][frames][:, rig_bones],
                               atol=1e-9)


def test_a_rig_without_a_neck_or_a_head_runs_and_jumps():
    """Found by a review of issue 20's change: an armature mapped without its neck and head has no
    ``neck.001`` (nothing hangs below it to make a stub), and the jump's trunk line, measured
    from the pelvis to the neck, failed every course with a KeyError. It runs from the tail of
    the last spine bone, which every rig has."""
    headless = ("neck", "head", "jaw", "ear")
    bone_map = {joint: joint for joint in BASE.names if not joint.startswith(headless)}
    mapped = retarget(BASE, armature(), bone_map)
    assert "neck.001" not in mapped.rig.names
    simulation = Simulation(prepare(parse_course({"gait": "trot", "duration": 5,
                                                  "keys": [{"time": 2.0, "jump": {"flight": 0.4}}]}, rig=mapped.rig)))
    motion = simulation.run()
    assert_planted_paws_hold(motion)
    assert len(motion["jumps"]) == 1
    assert metrics(motion)["jumps"][0].get("pitch_deg") is None     # no neck to measure the trunk line by


def test_a_missing_leg_is_refused_naming_its_joints():
    right_hind = [n for n in BASE.names if n.endswith(".R") and n.split(".")[0] in
                  ("femur", "tibia", "metatarsus", "hind_digits")]
    keep = [j for j, n in enumerate(BASE.names) if n not in right_hind]
    names = tuple(renamed(BASE.names[j]) for j in keep)
    parent = np.array([keep.index(BASE.parent[j]) if BASE.parent[j] >= 0 else -1 for j in keep])
    full = armature(renamed)
    arm = Armature("three-legged", names, parent, full.matrix[keep], full.length[keep])
    found = auto_map(arm)
    assert found.missing == ("femur.R", "tibia.R")
    with pytest.raises(MapError, match=r"^three-legged: bone map: required joints not mapped: femur\.R, tibia\.R$"):
        retarget(BASE, arm, found.mapping)


@pytest.mark.parametrize("change, message", [
    (lambda m: m.update({"femur.L": "shin_L", "tibia.L": "thigh_L"}),
     r"joint 'tibia\.L' -> 'thigh_L' is not below 'femur\.L' -> 'shin_L' in the armature"),
    (lambda m: m.update({"jaw": "head"}), r"bone 'head' is mapped to more than one joint"),
    (lambda m: m.update({"jaw": "muzzle"}), r"joint 'jaw' names bone 'muzzle', which it does not have"),
    (lambda m: m.update({"tongue": "jaw"}), r"'tongue' is not a joint of rig 'labrador'"),
], ids=["swapped", "twice", "no-such-bone", "no-such-joint"])
def test_a_bad_bone_map_is_refused_in_one_line(change, message):
    arm = armature(renamed)
    bone_map = auto_map(arm).mapping
    change(bone_map)
    with pytest.raises(MapError, match=r"^dog: bone map: " + message + "$"):
        retarget(BASE, arm, bone_map)


def test_an_armature_that_faces_plus_y_or_floats_is_refused():
    flipped = armature(renamed)
    turned = flipped.matrix.copy()
    turned[:, :3, :] = np.diag([-1.0, -1.0, 1.0]) @ turned[:, :3, :]
    with pytest.raises(MapError, match="it must face -Y at rest"):
        retarget(BASE, Armature("dog", flipped.names, flipped.parent, turned, flipped.length), auto_map(flipped).mapping)
    lifted = flipped.matrix.copy()
    lifted[:, 2, 3] += 0.3
    with pytest.raises(MapError, match=r"must stand on z = 0 in armature space \(its lowest paw is at 0\.32"):
        retarget(BASE, Armature("dog", flipped.names, flipped.parent, lifted, flipped.length), auto_map(flipped).mapping)
