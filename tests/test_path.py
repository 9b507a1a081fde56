"""A course along a path (issue 21, item 1): the curve through the points, and the dog steered
along it by the turn control alone, its planted paws still, its centre of mass on the path."""

import math
from dataclasses import replace

import numpy as np
import pytest
from hypothesis import HealthCheck, given, settings
from hypothesis import strategies as st

from dog_gait.core import steering
from dog_gait.core.course import CourseError, parse_course
from dog_gait.core.metrics import MotionError, format_metrics, load_motion, metrics, path_deviation, save_motion
from dog_gait.core.path import direction_of, make_path
from dog_gait.core.placement import heading_steps
from dog_gait.core.prepare import prepare
from dog_gait.core.simulation import Simulation
from support import examples, lowest_crossings

# The bounds on the centre of mass's ground track, a paw down.
MAX_OFF, RMS_OFF = 50.0, 20.0     # mm
SKATE = 0.1                       # mm a frame, a planted paw
S_BEND = [[0, 0], [0, -4], [2, -8], [6, -9], [9, -7], [10, -3], [12, 0], [16, 0]]


def run(data):
    course = prepare(parse_course(data))
    return course, Simulation(course).run()


def skate(motion):
    return max(v["max_mm"] for v in metrics(motion)["skate"].values())


# The curve.

def test_the_curve_passes_through_every_point_in_order():
    points = np.array(S_BEND, dtype=float)
    path = make_path(points)
    at, _ = path.at(path.knots)
    assert np.allclose(at, points, atol=1e-5)               # (the curve is sampled every centimetre)
    assert np.all(np.diff(path.knots) > 0)
    # It leaves the first point towards the second: (0, 0) -> (0, -4) faces -Y.
    assert path.heading[0] == pytest.approx(0.0, abs=1e-3)


def test_a_path_of_straight_legs_leaves_along_its_first_and_ends_along_its_last():
    """An L: the curve leaves along its first leg and reaches the end along its last (a phantom
    end mirroring the corner started it 45 degrees off the leg, the review found); it rounds the
    corner over the legs beside it, as a Catmull-Rom curve does (these 10 and 8 m legs bow out
    by up to 0.5 m and the corner by 0.6 m: points either side of a corner keep it tighter)."""
    path = make_path([[0, 0], [0, -10], [8, -10]])
    assert path.heading[0] == pytest.approx(0.0, abs=1e-3)
    assert math.degrees(path.heading[-1]) == pytest.approx(90.0, abs=0.1)


def test_points_on_a_circle_give_its_curvature_and_stay_on_it():
    angles = np.linspace(0.0, np.pi, 9)
    path = make_path(np.c_[4 * np.cos(angles), 4 * np.sin(angles)])
    assert path.length == pytest.approx(4 * np.pi, rel=0.002)
    # Away from its ends (which leave along their end segments) it is the circle's.
    inner = (path.s > path.knots[2]) & (path.s < path.knots[-3])
    assert np.all(np.abs(path.curvature[inner] - 0.25) < 0.04)         # counter-clockwise: positive
    assert np.abs(np.linalg.norm(path.xy[inner], axis=1) - 4.0).max() < 0.005


def test_two_points_are_a_straight_line_and_the_path_runs_on_straight_past_its_ends():
    path = make_path([[1, 1], [4, 5]])
    assert path.length == pytest.approx(5.0)
    assert np.abs(path.curvature).max() < 1e-9
    xy, heading = path.at([-1.0, 6.0])
    assert np.allclose(xy, [[1 - 0.6, 1 - 0.8], [1 + 6 * 0.6, 1 + 6 * 0.8]])
    assert np.allclose(direction_of(heading), [[0.6, 0.8], [0.6, 0.8]])
    assert path.curvature_at(7.0) == 0.0


@settings(max_examples=40, deadline=None)
@given(st.lists(st.tuples(st.floats(-3, 3), st.floats(1.0, 4.0)), min_size=1, max_size=5),
       st.floats(-0.5, 0.5))
def test_a_point_beside_the_path_projects_to_its_distance_along_and_its_offset(turns, offset):
    points, heading = [np.zeros(2)], 0.0
    for bend, length in turns:                       # bends of under a radian: no sharp corners
        heading += bend / 3
        points.append(points[-1] + length * direction_of(heading))
    path = make_path(points)
    along = np.linspace(0.1, path.length - 0.1, 25)
    xy, at = path.at(along)
    left = np.stack([-direction_of(at)[:, 1], direction_of(at)[:, 0]], axis=1)
    if np.abs(path.curvature).max() * abs(offset) > 0.5:
        return                                       # beside a bend tighter than the offset: two nearest points
    found, off = path.project(xy + offset * left)
    assert np.allclose(off, offset, atol=2e-3)
    assert np.allclose(found, along, atol=0.02 + abs(offset) * np.abs(path.curvature).max() * 0.5)


def test_a_path_that_passes_near_itself_is_followed_not_jumped():
    """A loop comes back within 0.3 m of where it went out: points travelling along it keep to
    their own part of it."""
    path = make_path([[0, 0], [0, -6], [3, -9], [6, -6], [3, -3], [0.3, -3], [0.3, 3]])
    along = np.arange(0.0, path.length, 0.05)
    xy, _ = path.at(along)
    found, off = path.project(xy)
    assert np.allclose(found, along, atol=0.02) and np.abs(off).max() < 0.005
    # Points 0.3 m to their left, where the other part of the loop is nearer than their own:
    # they keep to their own part all the same.
    _, heading = path.at(along)
    beside = xy + 0.3 * np.stack([np.cos(heading), np.sin(heading)], axis=-1)
    elsewhere = np.array([abs(path.locate(point)[0] - s) > 1.0 for point, s in zip(beside, along)])
    assert elsewhere.sum() > 100                    # (the nearest of all the samples is on the other part)
    found, off = path.project(beside)
    assert np.allclose(found, along, atol=0.02) and np.allclose(off, 0.3, atol=0.005)


# The dog on it.

@pytest.mark.parametrize("gait, duration", [("trot", 12.0), ("walk", 14.0), ("gallop", 8.0), ("pace", 12.0)])
def test_a_dog_follows_a_bending_path_by_the_turn_control_with_its_paws_still(gait, duration):
    scale = {"walk": 0.6, "trot": 1.0, "pace": 1.0, "gallop": 2.2}[gait]        # bends the gait can take
    data = {"gait": gait, "duration": duration, "fps": 30, "path": (np.array(S_BEND) * scale).tolist()}
    course, motion = run(data)
    assert course.start_position == (0.0, 0.0)
    assert course.start_heading == pytest.approx(math.degrees(make_path(course.path).heading[0]))
    off = path_deviation(motion)
    assert off["max_mm"] <= MAX_OFF and off["rms_mm"] <= RMS_OFF, off
    assert skate(motion) <= SKATE
    # It turned, through the turn control: the heading changed by the path's, the turn track with it.
    turned = motion["heading"][-1] - motion["heading"][0]
    assert np.abs(motion["turn"]).max() > 10.0 and abs(turned) > 40.0
    assert "off the path:" in format_metrics(metrics(motion))


def u_bend(radius, straight=8.0):
    """Points of a path: ``straight`` m, a half circle of ``radius`` to the left, and back."""
    turn = [[radius - radius * math.cos(a), -straight - radius * math.sin(a)]
            for a in np.linspace(0.0, math.pi, max(5, int(math.pi * radius / 0.8)) + 1)]
    return ([[0.0, -y] for y in np.arange(0.0, straight, 2.0)] + turn
            + [[2.0 * radius, -straight + y] for y in np.arange(2.0, straight + 0.1, 2.0)])


def test_a_gallop_round_a_u_bend_keeps_near_it():
    # The centre of mass's lead on a curve, before the steering modelled it, put a gallop 214 mm
    # off a U-bend of 8 m radius at 4.3 m/s (89 mm RMS); 74 mm now (32 RMS): short of the issue's
    # 50 mm still (README).
    _, motion = run({"gait": "gallop", "duration": 12.0, "target": {"speed": 4.3}, "path": u_bend(8.0)})
    off = path_deviation(motion)
    assert off["max_mm"] <= 80.0 and off["rms_mm"] <= 35.0, off
    assert skate(motion) <= SKATE


def test_a_trot_round_a_tight_u_bend_keeps_to_it():
    # The lead, modelled, costs a trot on tight bends (it nearly cancels at a trot, and the
    # passes' correction misses by more): 17.5 mm here before it was modelled, 30 now (README).
    _, motion = run({"gait": "trot", "duration": 12.0, "path": u_bend(2.5)})
    off = path_deviation(motion)
    assert off["max_mm"] <= MAX_OFF and off["rms_mm"] <= RMS_OFF, off
    assert skate(motion) <= SKATE


def test_a_gallop_that_trots_round_a_tight_bend_keeps_to_it():
    # Keys slow a gallop into a trot for a 2.5 m U-bend and back: 127 mm off the path (53 RMS)
    # before the lead was modelled, as the turn's passes all came out worse than the first.
    data = {"gait": "gallop", "duration": 14.0, "period": 0.4518, "path": u_bend(2.5, straight=12.0),
            "keys": [{"time": 2.0, "gait": "trot", "period": 0.4019}, {"time": 6.2, "gait": "gallop", "period": 0.4518}]}
    _, motion = run(data)
    off = path_deviation(motion)
    assert off["max_mm"] <= MAX_OFF and off["rms_mm"] <= RMS_OFF, off
    assert skate(motion) <= SKATE
    assert set(motion["gait"][(motion["time"] > 3.3) & (motion["time"] < 5.5)]) == {"trot"}


def test_a_dog_that_reaches_the_paths_end_runs_on_along_its_last_direction():
    course, motion = run({"gait": "trot", "duration": 10.0, "fps": 24, "path": [[0, 0], [0, -5], [4, -9]]})
    path = make_path(course.path)
    along, offset = path.project(motion["com"][:, :2])
    assert along[-1] > path.length + 5.0                     # 20 m run, 11 m of path: well past its end
    past = along > path.length + 1.0
    assert np.abs(offset[past]).max() < MAX_OFF / 1000
    _, heading = path.at(path.length)
    assert math.radians(motion["heading"][-1]) == pytest.approx(float(heading), abs=math.radians(3.0))


def test_a_path_is_steered_at_the_engines_rate_the_same_at_any_frame_rate():
    tracks = []
    for fps in (24, 60):
        course = prepare(parse_course({"gait": "trot", "duration": 6.0, "fps": fps, "path": S_BEND}))
        tracks.append(course.at_engine_rate().tracks["turn"])
    assert np.array_equal(tracks[0], tracks[1])


def test_a_path_starting_anywhere_facing_any_way_is_followed():
    points = np.array(S_BEND, dtype=float)
    angle = np.radians(130.0)
    rotated = points @ np.array([[np.cos(angle), np.sin(angle)], [-np.sin(angle), np.cos(angle)]]) + [40.0, -12.0]
    course, motion = run({"gait": "trot", "duration": 10.0, "fps": 30, "path": rotated.tolist(),
                          "start": {"position": rotated[0].tolist()}})
    assert course.start_heading == pytest.approx(130.0 + math.degrees(make_path(points).heading[0]), abs=0.01)
    off = path_deviation(motion)
    assert off["max_mm"] <= MAX_OFF and off["rms_mm"] <= RMS_OFF, off


@settings(max_examples=6, deadline=None, suppress_health_check=[HealthCheck.too_slow])
@given(st.sampled_from(["trot", "gallop"]), st.sampled_from([24, 30, 60]),
       st.lists(st.floats(-1.0, 1.0), min_size=1, max_size=3), st.integers(0, 3))
def test_random_paths_are_followed_within_the_bounds(gait, fps, bends, seed):
    """Paths of straight legs joined at bends within the gait's reach, at three frame rates: the
    curve through a corner of b radians between legs of L m bends to a radius of about L / (3 b),
    so a bend is kept under 0.3 L over the gait's tightest radius."""
    speed = {"trot": 2.0, "gallop": 4.5}[gait]
    duration = 8.0
    leg = speed * duration / (len(bends) + 1)
    largest = min(0.9, 0.3 * leg / {"trot": 1.6, "gallop": 3.16}[gait])
    points, heading = [np.zeros(2)], float(seed)
    for bend in [0.0, *bends]:
        heading += bend * largest
        points.append(points[-1] + leg * direction_of(heading))
    course = parse_course({"gait": gait, "duration": duration, "fps": fps, "path": np.round(points, 3).tolist()})
    motion = Simulation(prepare(course)).run()
    off = path_deviation(motion)
    assert off["max_mm"] <= MAX_OFF and off["rms_mm"] <= RMS_OFF, off
    assert skate(motion) <= SKATE


def test_a_jump_sized_by_its_length_or_height_runs_on_a_path():
    """It was sized on the path course before it was steered, which the engine refused (a
    traceback; the review found it): now sized as if the path ran straight, as hurdles are."""
    for size in ({"length": 1.2}, {"height": 0.7}):
        _, motion = run({"gait": "trot", "duration": 8.0, "path": [[0, 0], [0, -10], [4, -18]],
                         "keys": [{"time": 2.0, "jump": size}]})
        assert len(motion["jumps"]) == 1 and path_deviation(motion)["max_mm"] <= MAX_OFF


def test_a_jump_whose_heading_crosses_180_degrees_lands_going_on():
    """The landing eased the track's direction from the flight's to the heading's, both read as
    angles: where the heading crossed 180 degrees inside it, the blend swept a whole turn and the
    dog stopped and turned back for a few frames (0.15 m/s; the review found it)."""
    course = {"gait": "trot", "duration": 7.0, "turn": 20.05, "keys": [{"time": 4.4, "jump": {"flight": 0.45}}]}
    motion = Simulation(prepare(parse_course(course))).run()
    takeoff, touchdown = motion["jumps"][0]
    speed = np.linalg.norm(np.gradient(motion["com"][:, :2], 1.0 / motion["fps"], axis=0), axis=1)
    around = (motion["time"] > takeoff - 0.3) & (motion["time"] < touchdown + 0.5)
    assert speed[around].min() > 1.0


def test_a_hurdle_at_the_paths_end_leaves_the_dog_on_its_run_on():
    course, motion = run({"gait": "trot", "duration": 12.0, "path": [[0, 0], [0, -6], [3, -10]],
                          "hurdles": [{"distance": 10.7, "height": 0.3}]})
    path = make_path(course.path)
    along, offset = path.project(motion["com"][:, :2])
    after = along > path.length + 3.0
    assert after.any() and np.abs(offset[after]).max() < MAX_OFF / 1000


def test_a_path_that_turns_back_within_a_sample_is_refused():
    with pytest.raises(CourseError, match="path: bends to a radius of"):
        prepare(parse_course({"gait": "trot", "duration": 12.0, "path": [[0, 0], [0, -10], [0, -5]]}))


def test_a_path_the_passes_cannot_steer_the_dog_along_is_refused_not_run_astray(monkeypatch):
    monkeypatch.setattr(steering, "PASSES", 1)       # one pass: the first guess alone,
    monkeypatch.setattr(steering, "STRAY", 0.001)    # held to a millimetre
    with pytest.raises(CourseError, match=r"path: the dog could not be steered along it: after 1 pass it strays"):
        prepare(parse_course({"gait": "gallop", "duration": 12.0,
                              "path": [[0, 0], [0, -10], [5, -20], [15, -26], [28, -26], [40, -20]]}))


@settings(max_examples=examples(6), deadline=None, suppress_health_check=[HealthCheck.too_slow])
@given(st.sampled_from(["walk", "trot", "pace", "gallop"]), st.integers(0, 2 ** 32 - 1), st.booleans())
def test_the_steering_model_is_the_placements_heading_for_any_turn(gait, seed, standing):
    """What the steering corrects by: under a turn that changes as a path's does, the heading
    the planted legs give the placement (its heading steps) is the model's, from each leg's
    twist under a unit turn in proportion to the turn, through a jump's push, flight and
    landing, a standing start and a stop. (The model departs from it only where the joints'
    transient limiter clips a twist changing faster than the gait's own: 0.5-0.9 % of the
    heading's swing here.) The steering's old model, a jump not turning and a turn
    reaching the heading 0.1 s later at the gait's rate, strayed 1.8-12 m along an 80 m
    serpentine with twelve bars."""
    data = {"gait": gait, "duration": 8.0, "fps": 30}
    if gait in ("trot", "gallop"):
        data["keys"] = [{"time": 3.5, "jump": {"flight": 0.35}}]
    if standing:
        data.update(start={"standing": True}, finish="stand")
    course = prepare(parse_course(data)).at_engine_rate()
    rng = np.random.default_rng(seed)
    time = np.arange(course.frame_count) / course.fps
    turn = sum(rng.uniform(-8.0, 8.0) * np.sin(2 * np.pi * rng.uniform(0.05, 0.3) * time + rng.uniform(0, 6.3))
               for _ in range(3))

    def joints(track):
        steered = replace(course, sample_tracks={**course.sample_tracks, "turn": track})
        return Simulation(steered, legs=False).engine.joints

    unit, turned = joints(np.ones(len(time))), joints(turn)
    now, then, source = steering._heading_response(unit.yaw, unit.stance)
    model = np.where(source >= 1, now[source] * turn[source] + then[source] * turn[np.maximum(source - 1, 0)], 0.0)
    heading = np.cumsum(heading_steps(turned.stance, turned.yaw))
    assert np.abs(np.cumsum(model) - heading).max() <= 0.02 * np.ptp(heading)


def test_a_motion_file_keeps_its_path_and_metrics_reads_it_back(tmp_path):
    _, motion = run({"gait": "trot", "duration": 4.0, "fps": 24, "path": [[0, 0], [0, -4], [3, -8]]})
    save_motion(tmp_path / "m.npz", motion)
    loaded = load_motion(tmp_path / "m.npz")
    assert np.array_equal(loaded["path"], [[0, 0], [0, -4], [3, -8]])
    assert path_deviation(loaded) == path_deviation(motion)
    loaded["path"] = loaded["path"][:1]
    save_motion(tmp_path / "bad.npz", loaded)
    with pytest.raises(MotionError, match="'path' must be 2 or more points"):
        load_motion(tmp_path / "bad.npz")


def test_a_course_without_a_path_has_none_in_its_motion_and_no_deviation():
    _, motion = run({"gait": "trot", "duration": 2.0})
    assert "path" not in motion and path_deviation(motion) is None
    assert "off the path" not in format_metrics(metrics(motion))


# Hurdles on it (issue 21, item 2).

U_BEND = [[0, 0], [0, -8], [6, -14], [14, -14], [20, -8], [20, 0]]


def crossing_angles(motion):
    """For each bar, the angle (degrees) between the centre of mass's way over the ground where
    it crosses the bar's plane and the bar's own crossing direction."""
    out = []
    for x, y, _, heading, _ in motion["hurdles"]:
        across = direction_of(np.radians(heading))
        ahead = (motion["com"][:, :2] - [x, y]) @ across
        k = int(np.flatnonzero((ahead[:-1] < 0) & (ahead[1:] >= 0))[0])
        way = motion["com"][k + 1, :2] - motion["com"][k, :2]
        out.append(math.degrees(math.acos(np.clip(way @ across / np.linalg.norm(way), -1.0, 1.0))))
    return out


@pytest.mark.parametrize("gait, fps, path, hurdles", [
    ("trot", 24, U_BEND, [{"distance": 11, "height": 0.35}, {"distance": 19, "height": 0.45}]),
    ("trot", 30, [[0, 0], [0, -6], [2, -10], [6, -13], [12, -14], [20, -14]],
     [{"distance": 9, "height": 0.3}, {"distance": 17, "height": 0.4}]),
    ("gallop", 60, [[0, 0], [0, -15], [12, -25], [25, -25], [35, -12], [35, 5]],
     [{"distance": 12, "height": 0.35}, {"distance": 28, "height": 0.6}, {"distance": 45, "height": 0.4}]),
])
def test_hurdles_on_a_bending_path_stand_across_it_and_are_cleared_squarely(gait, fps, path, hurdles):
    course, motion = run({"gait": gait, "duration": 14.0, "fps": fps, "path": path, "hurdles": hurdles})
    curve = make_path(course.path)
    at, heading = curve.at([h["distance"] for h in hurdles])
    np.testing.assert_allclose(motion["hurdles"][:, :2], at, atol=1e-9)
    np.testing.assert_allclose(motion["hurdles"][:, 3], np.degrees(heading), atol=1e-9)
    assert all(clear > 0.0 for clear in lowest_crossings(motion)), lowest_crossings(motion)
    assert max(crossing_angles(motion)) <= 15.0
    assert skate(motion) <= SKATE
    figures = metrics(motion)
    assert figures["planted_height_mm"] <= 0.5 and figures["penetration_mm"] <= 1.0
    # On the path but in the jumps' flights, which fly straight across its bends; the gallop's
    # strayed 118-185 mm (56-76 mm RMS) when the steering took a jump not to turn.
    off = path_deviation(motion)
    assert off["max_mm"] <= MAX_OFF and off["rms_mm"] <= RMS_OFF, off


def test_hurdles_on_a_straight_path_are_the_straight_courses():
    straight = {"gait": "trot", "duration": 12.0, "hurdles": [{"distance": 7, "height": 0.3}, {"distance": 15, "height": 0.4}]}
    _, plain = run(straight)
    course, along = run({**straight, "path": [[0, 0], [0, -30]]})
    np.testing.assert_allclose(along["hurdles"], plain["hurdles"], atol=1e-9)
    assert [k for k in course.keys if "jump" in k] == [k for k in prepare(parse_course(straight)).keys if "jump" in k]
    # The same ground covered in the same time; the path's course keeps to its line, the plain
    # one drifts a little sideways over its jumps.
    assert np.abs(along["com"][:, 1] - plain["com"][:, 1]).max() < 0.01
    assert np.abs(along["com"][:, 0]).max() < np.abs(plain["com"][:, 0]).max()
    assert all(clear > 0.0 for clear in lowest_crossings(along))


def test_a_path_of_any_points_is_sampled_within_a_bounded_budget():
    """Blender's Path reaches make_path before a course's length is checked: a thousand points
    10,000 km apart in all took 24 GB before the samples were budgeted (found by a review)."""
    path = make_path(np.random.default_rng(0).uniform(-1e4, 1e4, (1000, 2)))
    assert len(path.s) <= 2_000_001 and path.length > 1e7


def test_the_panels_read_outs_measure_along_the_path():
    # The next hurdle and the take-off distance were read off the straight line from the start
    # (along -Y): with a Path, 7.8 m to a hurdle 3.1 m ahead, and a hurdle named next after the
    # dog had passed both (found in a user trial).
    from dog_gait.core.readouts import readouts

    hurdles = [{"distance": 11.0, "height": 0.35}, {"distance": 19.0, "height": 0.45}]
    course, motion = run({"gait": "trot", "duration": 14.0, "fps": 24, "path": U_BEND, "hurdles": hurdles})
    simulation = Simulation(course)
    along, _ = make_path(course.path).project(motion["com"][:, :2])
    named = [("A", 11.0), ("B", 19.0)]
    # The take-off as the engine has it, at its own sample (the same at any frame rate).
    engine = simulation.engine
    engine_along, _ = make_path(course.path).project(engine.run()["com"][:, :2])
    takeoffs = engine.events()[:, 0]
    for frame in (48, 96, 144, 200, 260):
        figures = readouts(simulation, frame, named)
        ahead = [(name, distance - along[frame]) for name, distance in named if distance > along[frame]]
        if not ahead:
            assert "next" not in figures, (frame, figures)
            continue
        (name, distance), n = ahead[0], [h[0] for h in named].index(ahead[0][0])
        assert figures["next"][0] == name and figures["next"][1] == pytest.approx(distance, abs=0.02), (frame, figures)
        assert figures["takeoff"] == pytest.approx(named[n][1] - engine_along[takeoffs[n]], abs=1e-6)
