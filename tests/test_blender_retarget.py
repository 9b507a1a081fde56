"""The user's own armature in headless Blender: Rigify's wolf and renamed rigs, auto-mapped and
driven live and baked."""


import numpy as np
import pytest

from support import (RecordingLayout, addon_module, assert_evaluated_paws_hold, evaluated_bones, hurdle_course,
                     lowest_crossings, play)
from dog_gait.core.automap import RIGIFY_WOLF



@pytest.fixture
def wolf(blender, empty_scene, rigify):
    assert blender.ops.object.armature_wolf_metarig_add() == {"FINISHED"}
    return blender.context.active_object


def evaluated_paws(obj, simulation, bones):
    """(F, 4, 3) the paws' contact points as Blender posed the armature's bones (F, B, 4, 4):
    each pad's centre, carried by its paw bone, less the pad's height (the core's rule)."""
    rig, mapped = simulation.rig, addon_module("scene").retarget_of(obj)
    paw_bones = [int(np.flatnonzero(mapped.driven == j)[0]) for j in rig.paw_bone]
    rest = np.array([np.array(obj.data.bones[b].matrix_local) for b in paw_bones])
    skeleton = simulation.skeleton
    pads = rig.tail[rig.paw_bone] + rig.paw_offset + np.c_[np.zeros((4, 2)), skeleton.pad_height]
    local = np.einsum("kab,kb->ka", np.linalg.inv(rest), np.c_[pads, np.ones(4)])[:, :3]
    paw_world = bones[:, paw_bones]
    paws = np.einsum("fkab,kb->fka", paw_world[..., :3, :3], local) + paw_world[..., :3, 3]
    paws[..., 2] -= skeleton.pad_height
    return paws


def test_the_wolf_metarig_maps_exactly_and_runs_a_hurdle_course_live_and_baked(blender, wolf):
    scene = blender.context.scene
    assert blender.ops.dog_gait.auto_map() == {"FINISHED"}
    mapping = addon_module("scene").bone_map_of(wolf)
    assert mapping == RIGIFY_WOLF
    settings = wolf.dog_gait
    settings.start_frame, settings.gait = 1, "trot"
    hurdle_course(blender, wolf, heights=(0.35, 0.45))
    settings.live = True
    made = addon_module("cache").entry(wolf, scene)
    assert made.error == "" and made.simulation is not None
    simulation = made.simulation
    frames = range(1, 331)
    bones = play(blender, wolf, frames)

    # Blender's pose of the wolf is the core's: every mapped bone's head where the rig has it.
    mapped = addon_module("scene").retarget_of(wolf)
    driven = np.flatnonzero(mapped.driven >= 0)
    rig_bone = mapped.driven[driven]
    motion = simulation.run()
    # Blender's matrices are single precision: 40 m from the origin, where this course ends, one step
    # of a float32 is 3.8 um, and a chain of bones rounds at each, so a few of those are allowed too.
    # (Frames on the engine's samples, which are the engine's own poses, are 15 um off there too.)
    np.testing.assert_allclose(bones[:, driven][..., :3, 3], motion["points"][: len(frames), rig_bone], atol=1e-5,
                               rtol=4 * np.finfo(np.float32).eps)

    assert_evaluated_paws_hold(evaluated_paws(wolf, simulation, bones), simulation.contact[: len(frames)])
    # Nothing goes below the ground: every bone of the wolf, digits and all, heads and tails.
    lengths = np.array([bone.length for bone in wolf.data.bones])
    tails = bones[..., :3, 3] + bones[..., :3, 1] * lengths[None, :, None]
    assert min(bones[..., 2, 3].min(), tails[..., 2].min()) >= -1e-3
    assert len(simulation.events()) == 2 and all(clear > 0.0 for clear in lowest_crossings(motion))

    assert blender.ops.dog_gait.bake() == {"FINISHED"}
    assert not settings.live
    baked = play(blender, wolf, frames)
    np.testing.assert_allclose(baked[..., :3, 3], bones[..., :3, 3], atol=1e-5)


# Rigify's horse, as a user maps it: Auto Map takes its hip bones for the pelvis and its chest
# for the withers, so the trunk is mapped by hand; its forefoot matches no joint, so the
# metacarpus stays empty and is a stub (issue 17).
HORSE_TRUNK = {"pelvis": "spine.001", "spine.001": "spine.002", "spine.002": "spine.003", "spine.003": "spine.005"}


def test_rigifys_horse_with_its_metacarpus_unmapped_runs_live_without_a_traceback(blender, empty_scene, rigify,
                                                                                 capfd):
    assert blender.ops.object.armature_horse_metarig_add() == {"FINISHED"}
    horse = blender.context.active_object
    assert blender.ops.dog_gait.auto_map() == {"FINISHED"}
    for item in horse.data.dog_gait_map.joints:
        item.bone = HORSE_TRUNK.get(item.joint, item.bone)
    assert "metacarpus.L" not in addon_module("scene").bone_map_of(horse)
    scene = blender.context.scene
    scene.frame_start, scene.frame_end = 1, 120
    horse.dog_gait.start_frame = 1
    horse.dog_gait.live = True
    bones = play(blender, horse, range(1, 121))
    assert "Traceback" not in capfd.readouterr().err
    made = addon_module("cache").entry(horse, scene)
    assert made.error == "" and made.simulation is not None
    assert "error" not in addon_module("panel").readouts(horse, scene)
    assert_evaluated_paws_hold(evaluated_paws(horse, made.simulation, bones), made.simulation.contact[:120])
    assert np.ptp(bones[:, 0, 1, 3]) > 5.0          # a horse trots about 5 m/s


def test_messages_name_the_object_the_user_sees_and_its_data_only_where_the_data_is_wrong(blender, wolf):
    """Issue 17: a map problem named the armature data ('metarig'), not the object."""
    wolf.name = "Rex"
    assert wolf.data.name == "metarig"
    assert blender.ops.dog_gait.auto_map() == {"FINISHED"}
    joints = {item.joint: item for item in wolf.data.dog_gait_map.joints}
    joints["tibia.L"].bone, joints["femur.L"].bone = joints["femur.L"].bone, joints["tibia.L"].bone
    problem = addon_module("operators").dog_problem(wolf)
    assert problem.startswith("Rex: bone map: joint 'tibia.L' -> ") and "metarig" not in problem
    joints["tibia.L"].bone, joints["femur.L"].bone = joints["femur.L"].bone, joints["tibia.L"].bone
    assert addon_module("operators").dog_problem(wolf) is None
    # The rest pose is the armature data's: it is named too.
    blender.ops.object.mode_set(mode="EDIT")
    for bone in wolf.data.edit_bones:
        bone.head.z += 0.5
        bone.tail.z += 0.5
    blender.ops.object.mode_set(mode="OBJECT")
    assert addon_module("operators").dog_problem(wolf).startswith(
        "Rex (armature 'metarig'): its rest pose must stand on z = 0 in armature space")


RENAMED = {"scapula": "shoulder", "humerus": "upper_arm", "radius": "forearm", "metacarpus": "hand",
           "fore_digits": "fingers", "femur": "thigh", "tibia": "shin", "metatarsus": "foot", "hind_digits": "toe",
           "ear": "ear"}


def renamed(name: str) -> str:
    if "." not in name or name.startswith(("spine", "neck", "tail")):
        return name.replace(".", "_")
    bone, side = name.rsplit(".", 1)
    return f"{RENAMED[bone]}_{side}"


def renamed_copy(bpy, dog, drop=()):
    """A copy of the dog's armature with its bones renamed ``_L/_R`` style, each rolled by its
    own amount, and the bones ``drop`` deleted."""
    copy = dog.copy()
    copy.data = dog.data.copy()
    copy.animation_data_clear()
    bpy.context.scene.collection.objects.link(copy)
    for bone in copy.data.bones:
        bone.name = renamed(bone.name)
    bpy.context.view_layer.objects.active = copy
    bpy.ops.object.mode_set(mode="EDIT")
    for n, bone in enumerate(copy.data.edit_bones):
        bone.roll += 0.4 + 0.1 * n
    for name in drop:
        copy.data.edit_bones.remove(copy.data.edit_bones[renamed(name)])
    bpy.ops.object.mode_set(mode="OBJECT")
    return copy


def test_a_renamed_rig_with_other_rolls_maps_by_names_and_moves_as_the_original(blender, dog):
    scene = blender.context.scene
    scene.frame_start, scene.frame_end = 1, 120
    dog.dog_gait.turn = 0.2
    copy = renamed_copy(blender, dog)
    copy.dog_gait.turn = 0.2
    assert blender.ops.dog_gait.auto_map() == {"FINISHED"}
    mapping = addon_module("scene").bone_map_of(copy)
    assert mapping == {name: renamed(name) for name in (b.name for b in dog.data.bones)}
    dog.dog_gait.live = copy.dog_gait.live = True
    ours, theirs = [], []
    order = [copy.data.bones.find(renamed(b.name)) for b in dog.data.bones]
    for frame in range(1, 121, 4):
        scene.frame_set(frame)
        ours.append(evaluated_bones(blender, copy)[order])
        theirs.append(evaluated_bones(blender, dog))
    ours, theirs = np.array(ours), np.array(theirs)
    np.testing.assert_allclose(ours[..., :3, 3], theirs[..., :3, 3], atol=1e-5)
    assert np.ptp(theirs[:, 0, 1, 3]) > 2.0
    # The renamed bones' own axes turn with them: the same motion in their other rolls.
    rolls = np.array([np.array(copy.data.bones[renamed(b.name)].matrix_local)[:3, :3].T
                      @ np.array(b.matrix_local)[:3, :3] for b in dog.data.bones])
    np.testing.assert_allclose(ours[..., :3, :3] @ rolls[None], theirs[..., :3, :3], atol=1e-4)


def test_a_rig_missing_a_leg_is_refused_naming_the_missing_joints(blender, dog):
    copy = renamed_copy(blender, dog, drop=("hind_digits.R", "metatarsus.R", "tibia.R", "femur.R"))
    assert blender.ops.dog_gait.auto_map() == {"FINISHED"}
    log = []
    blender.types.DOGGAIT_PT_main.draw(type("Panel", (), {"layout": RecordingLayout(log)})(), blender.context)
    shown = " ".join(entry[1] for entry in log if entry[0] == "label")
    assert "map the required joints femur.R, tibia.R" in shown
    with pytest.raises(RuntimeError, match=r"map the required joints femur\.R, tibia\.R"):
        blender.ops.dog_gait.bake()
    assert copy.animation_data is None or copy.animation_data.action is None


def test_the_bone_map_panel_lists_every_joint_with_a_bone_search(blender, wolf):
    assert blender.ops.dog_gait.auto_map() == {"FINISHED"}
    panel_type = blender.types.DOGGAIT_PT_bone_map
    assert panel_type.poll(blender.context)
    log = []
    panel_type.draw(type("Panel", (), {"layout": RecordingLayout(log)})(), blender.context)
    assert ("operator", "dog_gait.auto_map") in log and ("template_list", "DOGGAIT_UL_bone_map", "joints") in log
    joints = wolf.data.dog_gait_map.joints
    assert len(joints) == 31
    row = []
    ui_list = blender.types.DOGGAIT_UL_bone_map
    ui_list.draw_item(None, blender.context, RecordingLayout(row), wolf.data.dog_gait_map, joints[0], 0, None, "", 0)
    assert ("label", "pelvis *") in row and ("prop_search", "bone", "bones") in row


def assert_same_footfall(path, gait, period):
    """The gait file at ``path`` has the built-in ``gait``'s phases and duty factors, to 0.03."""
    from dog_gait.core.gait import load_gait, load_gaits
    from dog_gait.core.names import PAW_ORDER
    from dog_gait.core.rigspec import load_rig

    rig = load_rig("labrador")
    extracted, original = load_gait(path, rig), load_gaits(rig)[gait]
    for k, paw in enumerate(PAW_ORDER):
        assert abs((extracted.offsets[k] - original.offsets[k] + 0.5) % 1.0 - 0.5) <= 0.03, paw
        assert abs(extracted.duty[k] - original.duty[k]) <= 0.03, paw
    assert extracted.period == pytest.approx(period, rel=0.02)


def test_a_gait_extracted_from_an_action_runs_like_the_gait_it_came_from(blender, dog, tmp_path):
    from dog_gait.core.course import parse_course

    scene = blender.context.scene
    scene.render.fps, scene.frame_start, scene.frame_end = 120, 1, 960
    dog.dog_gait.period = 0.515                 # strides of no whole number of frames
    # The engine at the Action's rate, as a mocap-like clip is made (README, Gaits from motion
    # capture): at 30 a second its stances stand a sample short of the gait's duty factor.
    dog.dog_gait.engine_rate = 120
    dog.dog_gait.live = True
    assert blender.ops.dog_gait.bake() == {"FINISHED"}
    path = tmp_path / "trot2.toml"
    assert blender.ops.dog_gait.extract_gait(filepath=str(path), gait="trot2") == {"FINISHED"}
    assert_same_footfall(path, "trot", period=0.515)
    course = parse_course({"gait": "trot2", "duration": 4, "gaits": [str(path)]})
    assert course.gaits["trot2"].path == path
    # Live on, the dog's Action cannot be measured.
    dog.dog_gait.live = True
    with pytest.raises(RuntimeError, match="turn Live off first"):
        blender.ops.dog_gait.extract_gait(filepath=str(path), gait="again")


def test_a_bvh_through_blenders_own_importer_gives_back_its_gait(blender, empty_scene, tmp_path):
    from dog_gait.core.bvh import write_simulation
    from dog_gait.core.course import parse_course
    from dog_gait.core.prepare import prepare
    from dog_gait.core.simulation import Simulation

    clip = tmp_path / "pace.bvh"
    # A mocap-like clip: the engine at the clip's rate, so that its stances start and end as finely.
    write_simulation(clip, Simulation(prepare(parse_course({"gait": "pace", "duration": 6, "fps": 120, "engine_rate": 120,
                                                            "period": 0.515}))))
    assert blender.ops.import_anim.bvh(filepath=str(clip), global_scale=0.01, update_scene_fps=True,
                                       update_scene_duration=True) == {"FINISHED"}
    imported = blender.context.active_object
    assert blender.ops.dog_gait.auto_map() == {"FINISHED"}
    assert addon_module("scene").bone_map_of(imported)["pelvis"] == "pelvis"
    path = tmp_path / "pace2.toml"
    assert blender.ops.dog_gait.extract_gait(filepath=str(path), gait="pace2") == {"FINISHED"}
    assert_same_footfall(path, "pace", period=0.515)
