"""The user's own armature in headless Blender: Rigify's wolf and renamed rigs, auto-mapped and
driven live and baked."""

import sys

import numpy as np
import pytest

from support import ADDON_MODULE, lowest_crossings
from dog_gait.core.automap import RIGIFY_WOLF

SKATE_MM = 0.1


def live_module():
    return sys.modules[f"{ADDON_MODULE}.dog_gait.blender.live"]


@pytest.fixture
def wolf(blender, empty_scene):
    import addon_utils

    addon_utils.enable("rigify", default_set=True)
    assert blender.ops.object.armature_wolf_metarig_add() == {"FINISHED"}
    return blender.context.active_object


def evaluated(bpy, obj):
    """(B, 4, 4) world matrices of the armature's bones as Blender evaluates them."""
    copy = obj.evaluated_get(bpy.context.evaluated_depsgraph_get())
    world = np.array(copy.matrix_world)
    return np.stack([world @ np.array(bone.matrix) for bone in copy.pose.bones])


def contact_points(obj, simulation):
    """The paws' contact points in each paw bone's own frame (the armature's bones)."""
    rig, mapped = simulation.rig, live_module().retarget_of(obj)
    bones = [int(np.flatnonzero(mapped.driven == j)[0]) for j in rig.paw_bone]
    rest = np.array([np.array(obj.data.bones[b].matrix_local) for b in bones])
    points = np.c_[rig.tail[rig.paw_bone] + rig.paw_offset, np.ones(4)]
    return bones, np.einsum("kab,kb->ka", np.linalg.inv(rest), points)[:, :3]


def play(bpy, obj, frames):
    """Per frame, the evaluated bone matrices (F, B, 4, 4)."""
    out = []
    for frame in frames:
        bpy.context.scene.frame_set(frame)
        out.append(evaluated(bpy, obj))
    return np.array(out)


def test_the_wolf_metarig_maps_exactly_and_runs_a_hurdle_course_live_and_baked(blender, wolf):
    scene = blender.context.scene
    assert blender.ops.dog_gait.auto_map() == {"FINISHED"}
    mapping = live_module().bone_map_of(wolf)
    assert mapping == RIGIFY_WOLF
    scene.frame_start, scene.frame_end = 1, 330
    settings = wolf.dog_gait
    settings.start_frame, settings.gait = 1, "trot"
    for height in (0.35, 0.45):
        assert blender.ops.dog_gait.add_hurdle(height=height) == {"FINISHED"}
        blender.context.view_layer.objects.active = wolf
    settings.live = True
    made = live_module().entry(wolf, scene)
    assert made.error == "" and made.simulation is not None
    simulation = made.simulation
    frames = range(1, 331)
    bones = play(blender, wolf, frames)

    # Blender's pose of the wolf is the core's: every mapped bone's head where the rig has it.
    driven = np.flatnonzero(live_module().retarget_of(wolf).driven >= 0)
    rig_bone = live_module().retarget_of(wolf).driven[driven]
    motion = simulation.run()
    np.testing.assert_allclose(bones[:, driven][..., :3, 3], motion["points"][: len(frames), rig_bone], atol=1e-5)

    paw_bones, local = contact_points(wolf, simulation)
    paw_world = bones[:, paw_bones]
    paws = np.einsum("fkab,kb->fka", paw_world[..., :3, :3], local) + paw_world[..., :3, 3]
    contact = simulation.placement.contact[: len(frames)]
    held = contact[1:] & contact[:-1]
    skate = np.linalg.norm(np.diff(paws[..., :2], axis=0), axis=2)[held]
    assert skate.max() * 1e3 <= SKATE_MM
    assert np.abs(paws[..., 2][contact]).max() <= 1e-3
    # Nothing goes below the ground: every bone of the wolf, digits and all, heads and tails.
    lengths = np.array([bone.length for bone in wolf.data.bones])
    tails = bones[..., :3, 3] + bones[..., :3, 1] * lengths[None, :, None]
    assert min(bones[..., 2, 3].min(), tails[..., 2].min()) >= -1e-3
    assert len(simulation.events()) == 2 and all(clear > 0.0 for clear in lowest_crossings(motion))

    assert blender.ops.dog_gait.bake() == {"FINISHED"}
    assert not settings.live
    baked = play(blender, wolf, frames)
    np.testing.assert_allclose(baked[..., :3, 3], bones[..., :3, 3], atol=1e-5)
