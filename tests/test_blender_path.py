"""A Path curve in headless Blender (issue 21, item 7): the dog follows it, live and baked."""

import math

import numpy as np
import pytest

from support import RecordingLayout, addon_module, lowest_crossings, play
from dog_gait.core.metrics import path_deviation
from dog_gait.core.rigspec import load_rig

RIG = load_rig("labrador")
BEND = [(0.0, 0.0), (0.0, -4.0), (1.0, -8.0), (4.0, -11.0), (8.0, -12.0), (12.0, -12.0), (16.0, -11.0)]


def path_curve(bpy, points, location=(0.0, 0.0, 0.0)):
    """A poly curve object through ``points`` (x, y) on the ground, linked to the scene."""
    data = bpy.data.curves.new("Path", type="CURVE")
    spline = data.splines.new("POLY")
    spline.points.add(len(points) - 1)
    for point, (x, y) in zip(spline.points, points):
        point.co = (x, y, 0.0, 1.0)
    curve = bpy.data.objects.new("Path", data)
    curve.location = location
    bpy.context.scene.collection.objects.link(curve)
    return curve


def entry_of(dog):
    return addon_module("cache").entry(dog, dog.users_scene[0])


def walking_dog(bpy, dog, frames=200):
    scene = bpy.context.scene
    scene.frame_start, scene.frame_end = 1, frames
    dog.dog_gait.start_frame = 1
    dog.dog_gait.live = True
    return scene


def test_a_dog_follows_its_path_curve_live_and_its_bake_plays_the_same(blender, dog):
    walking_dog(blender, dog)
    dog.location = (3.0, 2.0, 0.0)
    dog.rotation_euler.z = math.radians(30.0)
    curve = path_curve(blender, BEND, location=(3.0, 2.0, 0.0))
    dog.dog_gait.path = curve
    blender.context.view_layer.objects.active = dog
    entry = entry_of(dog)
    assert entry.error == "", entry.error
    motion = entry.simulation.run()
    off = path_deviation(motion)
    assert off["max_mm"] <= 50.0 and off["rms_mm"] <= 20.0, off
    # In the world, the dog's centre of mass runs along the curve as drawn (the dog's own
    # placement and turn do not move the course: the curve does).
    world = np.array(dog.matrix_world)
    followed = np.c_[motion["path"], np.zeros(len(motion["path"]))] @ world[:3, :3].T + world[:3, 3]
    drawn = np.array([curve.matrix_world @ p.co.xyz for p in curve.data.splines[0].points])
    np.testing.assert_allclose(followed[:, :2], drawn[:, :2], atol=1e-5)
    com = motion["com"][:, :3] @ world[:3, :3].T + world[:3, 3]
    assert np.linalg.norm(com[0, :2] - drawn[0, :2]) < 0.01
    live = play(blender, dog, range(1, 201), RIG.names)
    assert blender.ops.dog_gait.bake() == {"FINISHED"}
    baked = play(blender, dog, range(1, 201), RIG.names)
    np.testing.assert_allclose(baked, live, atol=1e-5)


def test_editing_the_path_curve_replans_and_the_turn_slider_gives_way(blender, dog):
    walking_dog(blender, dog, frames=120)
    curve = path_curve(blender, BEND)
    dog.dog_gait.path = curve
    blender.context.view_layer.objects.active = dog
    first = entry_of(dog).simulation.run()["com"]
    curve.data.splines[0].points[3].co.x += 1.0
    second = entry_of(dog)
    assert second.error == ""
    assert np.abs(second.simulation.run()["com"] - first).max() > 0.05
    # The Turn slider (and its keys) does not steer a dog on a path; the panel greys it.
    dog.dog_gait.turn = math.radians(20.0)
    dog.dog_gait.keyframe_insert("turn", frame=1)
    assert entry_of(dog).error == ""
    log = []
    blender.types.DOGGAIT_PT_main.draw(type("Panel", (), {"layout": RecordingLayout(log)})(), blender.context)
    assert ("prop", "path") in log


def test_a_path_of_one_point_is_named_in_the_panel(blender, dog):
    walking_dog(blender, dog, frames=60)
    dog.dog_gait.path = path_curve(blender, [(0.0, 0.0), (0.0, -0.001)])
    blender.context.view_layer.objects.active = dog
    assert "path: must be a list of 2 to 1000 points" in entry_of(dog).error


def test_add_hurdle_puts_it_across_the_path_and_the_dog_clears_it(blender, dog):
    scene = walking_dog(blender, dog, frames=300)
    straight_then_bend = [(0.0, 0.0), (0.0, -8.0), (0.5, -12.0), (2.0, -16.0), (4.5, -20.0), (8.0, -24.0)]
    dog.dog_gait.path = path_curve(blender, straight_then_bend)
    blender.context.view_layer.objects.active = dog
    assert blender.ops.dog_gait.add_hurdle(distance=7.0, height=0.3) == {"FINISHED"}
    blender.context.view_layer.objects.active = dog
    assert blender.ops.dog_gait.add_hurdle(distance=15.0, height=0.35) == {"FINISHED"}
    blender.context.view_layer.objects.active = dog
    entry = entry_of(dog)
    assert entry.error == "", entry.error
    motion = entry.simulation.run()
    scene_module = addon_module("scene")
    hurdles = sorted(scene_module.hurdles_of(dog), key=lambda h: scene_module.path_distance(dog, h.matrix_world.translation))
    for hurdle, (x, y, _, heading, _) in zip(hurdles, motion["hurdles"]):
        # Square to the path: the hurdle's bar (its local X) across the path's direction there.
        assert abs(math.degrees(hurdle.rotation_euler.z) - heading) < 0.01
        assert np.hypot(hurdle.location.x - x, hurdle.location.y - y) < 1e-4
    assert [round(d, 3) for _, d in entry.hurdles] == [7.0, 15.0]
    assert all(clear > 0.0 for clear in lowest_crossings(motion))
    # A hurdle moved off the path is named, with what to do.
    hurdles[1].location += 2.0 * hurdles[1].matrix_world.to_3x3().col[0].normalized()    # along its bar
    scene.frame_set(2)
    assert f"hurdle '{hurdles[1].name}' stands 2.00 m from the Path" in entry_of(dog).error


def test_a_path_curve_that_is_a_surface_or_empty_is_named_and_add_hurdle_says_so(blender, dog):
    walking_dog(blender, dog, frames=60)
    curve = path_curve(blender, BEND)
    curve.data.bevel_depth = 0.05                        # a tube: its evaluated mesh has faces
    dog.dog_gait.path = curve
    blender.context.view_layer.objects.active = dog
    assert f"Path '{curve.name}' is drawn as a surface (a bevel or an extrusion)" in entry_of(dog).error
    curve.data.bevel_depth = 0.0
    curve.data.splines.remove(curve.data.splines[0])     # no spline at all
    assert f"Path '{curve.name}' has no points to follow" in entry_of(dog).error
    log = []
    blender.types.DOGGAIT_PT_main.draw(type("Panel", (), {"layout": RecordingLayout(log)})(), blender.context)
    with pytest.raises(RuntimeError, match=f"Path '{curve.name}' has no points to follow"):   # reported, not a traceback
        blender.ops.dog_gait.add_hurdle()


def test_a_densely_evaluated_path_keeps_its_shape(blender, dog):
    """A Bezier Path at a high resolution evaluates to points millimetres apart: each is kept
    or dropped against the last one kept (a filter against the point before as drawn dropped
    all but the first, the second review found)."""
    walking_dog(blender, dog, frames=60)
    curve = path_curve(blender, BEND)
    curve.data.splines.remove(curve.data.splines[0])
    spline = curve.data.splines.new("BEZIER")
    spline.bezier_points.add(2)
    for point, (x, y) in zip(spline.bezier_points, [(0.0, 0.0), (0.0, -0.3), (0.1, -6.0)]):
        point.co = (x, y, 0.0)
        point.handle_left_type = point.handle_right_type = "AUTO"
    curve.data.resolution_u = 1024
    dog.dog_gait.path = curve
    points = addon_module("scene").path_points(dog)
    assert len(points) > 100
    assert np.linalg.norm(np.diff(points, axis=0), axis=1).min() >= 0.01


def test_a_standing_start_and_a_stand_at_the_paths_end_from_the_panel_live_and_baked(blender, dog):
    """The panel's two toggles: the dog stands square, starts, follows its Path and comes to rest
    at its end (the motion file's gait track and start_stop say when), and its bake plays the same."""
    scene = walking_dog(blender, dog, frames=420)
    dog.dog_gait.path = path_curve(blender, BEND)
    dog.dog_gait.standing_start = dog.dog_gait.stand_at_end = True
    blender.context.view_layer.objects.active = dog
    log = []
    blender.types.DOGGAIT_PT_main.draw(type("Panel", (), {"layout": RecordingLayout(log)})(), blender.context)
    assert ("prop", "standing_start") in log and ("prop", "stand_at_end") in log
    entry = entry_of(dog)
    assert entry.error == "", entry.error
    motion = entry.simulation.run()
    moves, rests = motion["start_stop"]
    assert 0 < moves < rests < len(motion["time"]) - 1
    assert (motion["gait"][:moves + 1] == "stand").all() and (motion["gait"][rests:] == "stand").all()
    assert np.linalg.norm(motion["com"][-1, :2] - np.array(BEND[-1])) <= 1.0
    off = path_deviation(motion)
    assert off["max_mm"] <= 50.0 and off["rms_mm"] <= 20.0, off
    frames = range(scene.frame_start, scene.frame_end + 1, 3)
    live = play(blender, dog, frames, RIG.names)
    assert blender.ops.dog_gait.bake() == {"FINISHED"}
    np.testing.assert_allclose(play(blender, dog, frames, RIG.names), live, atol=1e-5)
    # Off again, the dog runs on from a flying start: the course changed with the toggles.
    dog.dog_gait.standing_start = dog.dog_gait.stand_at_end = False
    assert (entry_of(dog).simulation.run()["start_stop"] == -1).all()
