"""The Dog panel's dog in headless Blender: live posing, keyframed settings, hurdles, bake, files."""

import math

import numpy as np
import pytest

from support import (ADDON_MODULE, RecordingLayout, addon_module, assert_evaluated_paws_hold, evaluated_bones,
                     hurdle_course, lowest_crossings, play)
from dog_gait.core.rigspec import load_rig
from dog_gait.core.skeleton import Skeleton

RIG = load_rig("labrador")
SKELETON = Skeleton(RIG)


def paws_of(bones):
    """(..., 4, 3) the paws' contact points of the dog's bones (..., J, 4, 4)."""
    return SKELETON.contacts(bones[..., RIG.paw_bone, :, :])


def play_dog(bpy, frames):
    """Set each frame in turn; per frame, the active dog's evaluated bones (J, 4, 4) and paws (4, 3)."""
    bones = play(bpy, bpy.context.active_object, frames, RIG.names)
    return bones, paws_of(bones)


def entry_of(dog):
    return addon_module("cache").entry(dog, dog.users_scene[0])


@pytest.fixture
def live_dog(blender, dog):
    scene = blender.context.scene
    scene.frame_start, scene.frame_end = 1, 200
    dog.dog_gait.start_frame = 1
    dog.dog_gait.live = True
    return dog


def test_live_posing_moves_the_dog_and_its_paws_hold_in_blenders_own_pose(blender, live_dog):
    live_dog.dog_gait.turn = math.radians(10.0)
    frames = range(1, 201)
    bones, paws = play_dog(blender, frames)
    simulation = entry_of(live_dog).simulation
    # Blender's evaluated pose is the core's, bone for bone, every frame.
    points = np.stack([simulation.pose(f - 1).points[: RIG.bone_count] for f in frames])
    np.testing.assert_allclose(bones[:, :, :3, 3], points, atol=1e-5)
    assert np.ptp(bones[:, 0, 1, 3]) > 3.0                       # it travels
    assert_evaluated_paws_hold(paws, simulation.contact[: len(frames)])
    assert paws[..., 2].min() >= -1e-3


def test_a_keyframed_joint_ratio_lengthens_the_stride_from_its_frame_on(blender, live_dog):
    scene = blender.context.scene
    settings = live_dog.dog_gait
    settings.alpha = 1.0
    settings.keyframe_insert("alpha", frame=1)
    settings.alpha = 1.3
    settings.keyframe_insert("alpha", frame=100)
    fcurve = addon_module("scene").fcurve_for(live_dog, "dog_gait.alpha")
    for point in fcurve.keyframe_points:
        point.interpolation = "CONSTANT"
    _, paws = play_dog(blender, range(1, 201))
    simulation = entry_of(live_dog).simulation
    np.testing.assert_allclose(simulation.alpha[:99], 1.0, atol=1e-6)     # Blender's keys are float32
    np.testing.assert_allclose(simulation.alpha[99:], 1.3, atol=1e-6)
    com = np.stack([simulation.pose(f).com for f in range(200)])
    before = np.linalg.norm(com[90, :2] - com[60, :2])
    after = np.linalg.norm(com[190, :2] - com[160, :2])
    assert after > 1.15 * before
    # Well before the key the dog moves as it would without it.
    from dataclasses import replace

    from dog_gait.core.prepare import prepare
    from dog_gait.core.simulation import Simulation

    free = Simulation(prepare(replace(simulation.course, tracks={}, sample_tracks={})))
    np.testing.assert_allclose(np.stack([free.pose(f).points for f in range(60)]),
                               np.stack([simulation.pose(f).points for f in range(60)]), atol=1e-5)
    # Editing a key replans; playing the keys does not.
    scene.frame_set(150)
    assert entry_of(live_dog).simulation is simulation
    fcurve.keyframe_points[1].co.y = 1.2
    scene.frame_set(151)
    np.testing.assert_allclose(entry_of(live_dog).simulation.alpha[99:], 1.2, atol=1e-6)


@pytest.mark.parametrize("end", [-45.0, 45.0])
def test_the_turn_slider_at_its_end_runs_and_bakes(blender, live_dog, end):
    """Blender keeps the Turn slider's ends as float32 radians, 45.0000017 degrees, and the dog
    at either end stood still with "turn: 45 is out of range [-45, 45]", set or keyed."""
    settings = live_dog.dog_gait
    settings.turn = math.radians(end)
    bones, _ = play_dog(blender, range(1, 41))
    assert entry_of(live_dog).error == ""
    assert np.ptp(bones[:, 0, 1, 3]) > 0.5                       # it travels
    settings.turn = 0.0
    settings.keyframe_insert("turn", frame=1)
    settings.turn = math.radians(end)
    settings.keyframe_insert("turn", frame=100)
    assert blender.ops.dog_gait.bake() == {"FINISHED"}
    assert entry_of(live_dog).error == ""


@pytest.mark.parametrize("name, first, last", [("alpha", 1.0, 1.13), ("turn", 0.0, math.radians(10.0)),
                                               ("period", 0.5, 0.6)])
def test_a_slider_eased_between_two_keys_runs_the_dog(blender, live_dog, name, first, last):
    """Blender's default keys are Bezier: the value changes on every frame between them (issue
    17: the dog trotted on the spot, 0.06 m in 300 frames, its stride read-out 0.004 m)."""
    scene = blender.context.scene
    scene.frame_end = 300
    settings = live_dog.dog_gait
    setattr(settings, name, first)
    settings.keyframe_insert(name, frame=1)
    setattr(settings, name, last)
    settings.keyframe_insert(name, frame=200)
    fcurve = addon_module("scene").fcurve_for(live_dog, f"dog_gait.{name}")
    assert {point.interpolation for point in fcurve.keyframe_points} == {"BEZIER"}
    frames = range(1, 301)
    bones, paws = play_dog(blender, frames)
    simulation = entry_of(live_dog).simulation
    values = getattr(simulation, name)
    assert len(np.unique(values[1:199])) > 150        # a new value on (nearly) every frame
    travel = np.linalg.norm(np.diff(bones[:, 0, :2, 3], axis=0), axis=1).sum()
    assert travel > 0.8 * 2.0 * 300 / 24               # trotting at 1.6-2 m/s for 300 frames at 24 fps
    assert_evaluated_paws_hold(paws, simulation.contact[: len(frames)])
    scene.frame_set(150)
    figures = addon_module("panel").readouts(live_dog, scene)
    assert 0.8 < figures["stride"] < 1.5, figures


def test_the_dog_is_posed_the_same_at_24_and_60_fps_keys_and_all(blender, live_dog):
    """Issue 19: a scene blocked at 24 fps and rendered at 60 is one motion. Bezier keys on Joint
    Ratio and Turn at the same instants; Blender's evaluated bones at the instants both rates have
    a frame at (every 1/12 s) agree, and a change of Engine Rate runs the dog again."""
    scene, settings = blender.context.scene, live_dog.dog_gait
    posed = {}
    for fps in (24, 60):
        scene.render.fps = fps
        scene.frame_end = 1 + 4 * fps
        live_dog.animation_data_clear()         # the keys of the other rate
        for name, values in (("alpha", (1.0, 1.25)), ("turn", (0.0, math.radians(12.0)))):
            for second, value in zip((1.0, 3.0), values):
                setattr(settings, name, value)
                settings.keyframe_insert(name, frame=1 + second * fps)
        posed[fps] = play_dog(blender, range(1, 2 + 4 * fps, fps // 12))[0]
    assert posed[24].shape == posed[60].shape == (49, RIG.bone_count, 4, 4)
    assert np.ptp(posed[24][:, 0, 1, 3]) > 5.0                       # it runs
    np.testing.assert_allclose(posed[24], posed[60], atol=2e-5)
    first = entry_of(live_dog).simulation
    settings.engine_rate = 60
    again = entry_of(live_dog).simulation
    assert again is not first and again.engine.frame_count == 241 and first.engine.frame_count == 121
    # A rate keyed would run the dog again at every frame: it is a setting, not an animated one.
    assert not type(settings).bl_rna.properties["engine_rate"].is_animatable


def test_a_bake_plays_back_the_live_pose_and_keeps_the_users_action(blender, live_dog):
    dog = live_dog
    user_action = blender.data.actions.new("Sniffing")
    dog.animation_data_create().action = user_action
    if hasattr(user_action, "slots"):
        dog.animation_data.action_slot = user_action.slots.new(id_type="OBJECT", name=dog.name)
    dog.keyframe_insert("location", index=2, frame=1)
    user_keys = [tuple(p.co) for fc in _fcurves(dog) for p in fc.keyframe_points]
    hurdle_course(blender, dog)
    assert len(dog.dog_gait.course.objects) == 3
    entry = entry_of(dog)
    assert entry.error == "" and len(entry.simulation.engine.joints.jump_spans) == 3
    live_bones, _ = play_dog(blender, range(1, 331))

    assert blender.ops.dog_gait.bake() == {"FINISHED"}
    assert not dog.dog_gait.live
    action = dog.animation_data.action
    assert action.name == dog.dog_gait.baked_action == f"{dog.name} Gait" and action is not user_action
    baked_bones, _ = play_dog(blender, range(1, 331))
    np.testing.assert_allclose(baked_bones, live_bones, atol=1e-5)
    # The user's Action is there as it was.
    assert blender.data.actions.get("Sniffing") is user_action and user_action.use_fake_user
    dog.animation_data.action = user_action
    if hasattr(user_action, "slots"):
        dog.animation_data.action_slot = user_action.slots[0]
    assert [tuple(p.co) for fc in _fcurves(dog) for p in fc.keyframe_points] == user_keys


def _fcurves(dog):
    animation = dog.animation_data
    if hasattr(animation, "action_slot"):
        from bpy_extras import anim_utils

        return list(anim_utils.animdata_get_channelbag_for_assigned_slot(animation).fcurves)
    return list(animation.action.fcurves)


def test_moving_or_raising_a_hurdle_replans_the_course(blender, live_dog):
    scene = hurdle_course(blender, live_dog, heights=(0.3,))
    first = entry_of(live_dog)
    (hurdle,) = live_dog.dog_gait.course.objects
    hurdle.location.y -= 1.0
    scene.frame_set(10)
    moved = entry_of(live_dog)
    assert moved is not first and moved.hurdles[0][1] == pytest.approx(first.hurdles[0][1] + 1.0, abs=1e-6)
    hurdle.dog_gait_hurdle.height = 0.5
    raised = entry_of(live_dog)
    assert raised is not moved
    top = max(v.co.z for v in list(hurdle.data.vertices)[16:])      # the bar, after the two posts
    assert top == pytest.approx(0.5, abs=1e-6)           # the bar follows its height


def test_a_saved_file_poses_live_again_when_opened(blender, live_dog, tmp_path):
    live_dog.dog_gait.engine_rate = 60
    path = str(tmp_path / "dog.blend")
    blender.ops.wm.save_as_mainfile(filepath=path)
    blender.ops.wm.open_mainfile(filepath=path)
    dog = blender.data.objects["Labrador"]
    blender.context.view_layer.objects.active = dog
    assert dog.dog_gait.live and dog.dog_gait.engine_rate == 60
    scene = blender.context.scene
    scene.frame_set(1)
    at_start = evaluated_bones(blender, dog, RIG.names)[0].copy()
    scene.frame_set(40)
    assert np.linalg.norm(evaluated_bones(blender, dog, RIG.names)[0][:3, 3] - at_start[:3, 3]) > 0.5


def test_one_handler_of_ours_whatever_the_enable_cycles(blender):
    def ours():
        return [h for h in blender.app.handlers.frame_change_post if h.__module__.startswith(ADDON_MODULE)]

    assert len(ours()) == 1
    for _ in range(10):
        blender.ops.preferences.addon_disable(module=ADDON_MODULE)
        assert ours() == []
        blender.ops.preferences.addon_enable(module=ADDON_MODULE)
        assert len(ours()) == 1


def test_the_panel_draws_the_sliders_and_the_buttons_for_a_dog(blender, dog):
    panel_type = blender.types.DOGGAIT_PT_main
    log = []
    panel = type("Panel", (), {"layout": RecordingLayout(log)})()
    panel_type.draw(panel, blender.context)
    props = [name for kind, name in log if kind == "prop"]
    operators = [name for kind, name in log if kind == "operator"]
    assert {"alpha", "period", "turn", "gait", "live", "engine_rate"} <= set(props)
    assert {"dog_gait.add_dog", "dog_gait.add_hurdle", "dog_gait.bake", "dog_gait.preset"} <= set(operators)
    assert any(kind == "label" and text.startswith("Stride ") for kind, text in log)
    assert panel_type.poll(blender.context)
    blender.ops.mesh.primitive_cube_add()
    assert not panel_type.poll(blender.context)


def test_an_impossible_course_shows_the_planners_message(blender, dog):
    hurdle_course(blender, dog, heights=(0.3,))
    (hurdle,) = dog.dog_gait.course.objects
    hurdle.dog_gait_hurdle.height = 0.95
    log = []
    blender.types.DOGGAIT_PT_main.draw(type("Panel", (), {"layout": RecordingLayout(log)})(), blender.context)
    shown = " ".join(text for kind, text in log if kind == "label")
    assert f"Labrador: hurdle '{hurdle.name}': height 0.95 m is more than this dog clears at a trot" in shown


def bake_report(blender):
    """The bake's result and the error it reported (Blender raises a reported error in Python)."""
    try:
        return blender.ops.dog_gait.bake(), ""
    except RuntimeError as exc:
        return {"CANCELLED"}, str(exc)


def test_bad_cases_are_refused_with_a_message(blender, dog):
    assert bake_report(blender) == ({"FINISHED"}, "")
    # An impossible course.
    hurdle_course(blender, dog, heights=(0.3,))
    (hurdle,) = dog.dog_gait.course.objects
    hurdle.dog_gait_hurdle.height = 0.95
    result, message = bake_report(blender)
    assert result == {"CANCELLED"}
    assert message.startswith(f"Error: Labrador: hurdle '{hurdle.name}': height 0.95 m is more than this dog clears")
    # A rig missing a bone.
    blender.context.view_layer.objects.active = dog
    blender.ops.object.mode_set(mode="EDIT")
    dog.data.edit_bones.remove(dog.data.edit_bones["tibia.L"])
    blender.ops.object.mode_set(mode="OBJECT")
    result, message = bake_report(blender)
    assert result == {"CANCELLED"} and "Labrador lacks 1 of the rig's bones (tibia.L)" in message
    # Not a dog at all.
    blender.ops.mesh.primitive_cube_add()
    result, message = bake_report(blender)
    assert result == {"CANCELLED"} and "Select a dog's armature" in message


def test_dragging_a_slider_reposes_the_dog_at_once(blender, live_dog):
    scene = blender.context.scene
    scene.frame_set(60)
    before = evaluated_bones(blender, live_dog, RIG.names)
    live_dog.dog_gait.alpha = 1.3          # no frame change: the update callback poses it
    after = evaluated_bones(blender, live_dog, RIG.names)
    assert np.abs(after[:, :3, 3] - before[:, :3, 3]).max() > 0.01
    np.testing.assert_allclose(after[:, :3, 3], entry_of(live_dog).simulation.pose(59).points[: RIG.bone_count],
                               atol=1e-5)


def test_a_fault_of_ours_is_shown_on_the_panel_and_never_leaves_a_callback_or_handler(blender, live_dog, capfd,
                                                                                   monkeypatch):
    """Issue 17: a fault in the core came out of the Live toggle's callback, every frame change
    and the panel's read-outs as a traceback. Now the panel names it and the console has its
    traceback once."""
    live, cache = addon_module("live"), addon_module("cache")

    class Broken:
        def __init__(self, course):
            raise ValueError("shape mismatch: value array of shape (91,4,3)\nsecond line")

    monkeypatch.setattr(cache, "Simulation", Broken)
    live_dog.dog_gait.alpha = 1.2                  # the update callback runs the core
    scene = blender.context.scene
    for frame in (5, 6, 7):
        scene.frame_set(frame)
    live.dog_gait_frame_change(scene)              # the handler itself, called as Blender calls it
    properties = addon_module("properties")
    properties._changed(live_dog.dog_gait, blender.context)
    properties._live_changed(live_dog.dog_gait, blender.context)
    line = ("Labrador: dog_gait failed (ValueError: shape mismatch: value array of shape (91,4,3)); "
            "the console has the details")
    assert addon_module("panel").readouts(live_dog, scene) == {"error": line}
    log = []
    blender.types.DOGGAIT_PT_main.draw(type("Panel", (), {"layout": RecordingLayout(log)})(), blender.context)
    assert " ".join(text for kind, text in log if kind == "label").endswith(line)
    assert capfd.readouterr().err.count("Traceback") == 1


@pytest.mark.parametrize("start, end, rate, message", [
    (250, 200, 30, "Labrador: Start Frame 250 is not before the scene's End 200: set Start Frame before 200, "
               "or the scene's End after 250"),
    (200, 200, 30, "Labrador: Start Frame 200 is not before the scene's End 200: set Start Frame before 200, "
               "or the scene's End after 200"),
    (200, 201, 30, "Labrador: from Start Frame 200 to the scene's End 201 is 0.04 s; the dog needs at least 0.1 s "
               "(3 frames at 24 fps): set Start Frame 198 or earlier, or the scene's End 203 or later"),
    (1, 86412, 30, "Labrador: from Start Frame 1 to the scene's End 86412 is 3600.46 s; at an Engine Rate of 30 a dog "
               "runs at most 600 s: lower Engine Rate, set Start Frame 72012 or later, or the scene's End 14401 or "
               "earlier"),
    (1, 14402, 30, "Labrador: from Start Frame 1 to the scene's End 14402 is 600.042 s; at an Engine Rate of 30 a dog "
               "runs at most 600 s: lower Engine Rate, set Start Frame 2 or later, or the scene's End 14401 or earlier"),
    # At an Engine Rate of 20 the engine would run 900 s: the frames are the limit.
    (1, 18002, 20, "Labrador: from Start Frame 1 to the scene's End 18002 is 750.042 s, 18002 frames; a dog runs at most "
               "750 s (18001 frames at 24 fps): set Start Frame 2 or later, or the scene's End 18001 or earlier"),
], ids=["after-the-end", "at-the-end", "too-short", "too-long", "one-sample-too-many", "one-frame-too-many"])
def test_a_start_frame_the_scene_cannot_run_says_what_to_change(blender, live_dog, start, end, rate, message):
    """Issue 17: 'duration: 0.0416667 is out of range [0.1, 3600]'."""
    scene = blender.context.scene
    scene.frame_end = end
    live_dog.dog_gait.start_frame = start
    live_dog.dog_gait.engine_rate = rate
    assert addon_module("panel").readouts(live_dog, scene) == {"error": message}
    assert bake_report(blender) == ({"CANCELLED"}, f"Error: {message}\n")


def test_a_hurdle_course_is_the_same_motion_at_12_and_24_fps(blender, live_dog):
    """Issue 19: the motion is one function of time; a scene at 12 fps (hurdles were refused below
    20 fps) samples the same jump as one at 24 fps, every other frame."""
    scene = hurdle_course(blender, live_dog, heights=(0.3,))
    motions = {}
    for fps in (24, 12):
        scene.render.fps = fps
        scene.frame_end = 1 + 10 * fps
        made = entry_of(live_dog)
        assert made.error == ""
        motions[fps] = made.simulation.run()
    assert motions[12]["time"][-1] == motions[24]["time"][-1] == 10.0
    np.testing.assert_allclose(motions[12]["points"], motions[24]["points"][::2], atol=1e-9, rtol=0)
    assert lowest_crossings(motions[12])[0] > 0.0


def test_the_dog_jumps_a_hurdle_as_it_is_drawn_scaled_or_not(blender, live_dog):
    """Issue 17: a hurdle scaled up in Z looked higher than the bar the planner jumped."""
    scene = hurdle_course(blender, live_dog, heights=(0.3,))
    (hurdle,) = live_dog.dog_gait.course.objects
    hurdle.scale = (2.0, 1.0, 1.5)
    blender.context.view_layer.update()          # as the viewport does before it draws
    made = entry_of(live_dog)
    assert made.error == ""
    motion = made.simulation.run()
    np.testing.assert_allclose(motion["hurdles"][0, [2, 4]], [0.45, 2.4], atol=1e-6)
    assert lowest_crossings(motion)[0] > 0.0                  # over the bar as drawn
    log = []
    blender.types.DOGGAIT_PT_hurdle.draw(type("Panel", (), {"layout": RecordingLayout(log)})(),
                                         type("Context", (), {"active_object": hurdle})())
    assert ("label", "As drawn: 0.45 m high, 2.40 m wide") in log
    # Its scale applied to the mesh, the same hurdle.
    blender.context.view_layer.objects.active = hurdle
    hurdle.select_set(True)
    blender.ops.object.transform_apply(location=False, rotation=False, scale=True)
    assert tuple(hurdle.scale) == (1.0, 1.0, 1.0)
    np.testing.assert_allclose(entry_of(live_dog).simulation.run()["hurdles"][0, [2, 4]], [0.45, 2.4], atol=1e-6)
    # Too high as drawn: refused, naming the hurdle and the range.
    hurdle.scale.z = 4.0
    blender.context.view_layer.update()
    assert addon_module("panel").readouts(live_dog, scene) == {
        "error": f"Labrador: hurdle '{hurdle.name}': height 1.8 is out of range [0, 1]"}


def test_the_panel_says_when_a_bake_has_gone_stale(blender, live_dog):
    # A bake stays assigned after later edits and plays the motion as it was (a user trial):
    # the panel says so once a setting changes, and no longer once baked again.
    scene, settings = blender.context.scene, live_dog.dog_gait
    bake_note = addon_module("panel").bake_note
    assert bake_note(live_dog, scene) is None                    # (nothing baked yet)
    assert blender.ops.dog_gait.bake() == {"FINISHED"}
    assert bake_note(live_dog, scene) == (f"Baked into Action '{settings.baked_action}'", "CHECKMARK")
    settings.alpha = 1.2
    text, icon = bake_note(live_dog, scene)
    assert icon == "ERROR" and text.startswith(f"Action '{settings.baked_action}' was baked before the last change")
    assert blender.ops.dog_gait.bake() == {"FINISHED"}
    assert bake_note(live_dog, scene)[1] == "CHECKMARK"
