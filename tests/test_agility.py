"""Issue 21, item 9: demo/agility.json, a course like a competition's, runs with every bound of
the path and hurdle issues held. Along an 80 m serpentine with twelve bars it was refused: the
steering's passes drifted 1.8-12 m off the path and did not come back."""

import math
import re
from pathlib import Path

import numpy as np
import pytest
from hypothesis import HealthCheck, assume, event, example, given, settings
from hypothesis import strategies as st

from dog_gait.core.course import CourseError, load_course, parse_course
from dog_gait.core.metrics import metrics, path_deviation
from dog_gait.core.path import direction_of, make_path
from dog_gait.core.prepare import prepare
from dog_gait.core.simulation import Simulation
from dog_gait.core.standing import SQUARING
from support import assert_planted_paws_hold, examples, lowest_crossings
from test_path import MAX_OFF, RMS_OFF, crossing_angles
from test_smoothness import assert_above_the_ground, assert_paws_do_not_skid, assert_smooth_on_the_ground
from test_standing import REST_ON_THE_END, assert_stands_square

AGILITY = Path(__file__).resolve().parents[1] / "demo" / "agility.json"
TAKEOFF_SPREAD = 0.1        # m: the issue's bound on the take-off distances' std for bars of one height
GENTLE = 10.0               # m: the tightest bend near a bar the random courses draw (see below)
PUSH_OFF = 3.5              # m before a bar that a gallop's push-off and the stride before it run
# What a random course may be refused for: a gap, or a first bar, too close for the gait's
# adjustment, or a bar where the path bends tighter than 5 m.
REFUSALS = (r"hurdles\[\d+\]: too close to (the previous landing|the start) to adjust for|"
            r"hurdles\[\d+\]\.distance: .* stands where the path bends|is too close to the standing start")


@pytest.fixture(scope="module")
def agility():
    course = prepare(load_course(AGILITY))
    return course, Simulation(course).run()


def test_the_agility_course_is_laid_out_as_a_competitions():
    course = load_course(AGILITY)
    distances = np.array([hurdle["distance"] for hurdle in course.hurdles])
    heights = [hurdle["height"] for hurdle in course.hurdles]
    assert len(distances) == 12 and min(heights) == 0.35 and max(heights) == 0.65
    assert np.diff(distances).min() >= 5.0 and np.diff(distances).max() <= 7.0
    assert distances[0] == 3.0 and course.standing and course.finish == "stand"
    assert course.gait == "gallop" and course.target == {"stride": None, "speed": 4.3}
    path = make_path(course.path)
    assert 75.0 <= path.length <= 90.0
    bends = path.curvature[(path.s > 1.0) & (path.s < path.length - 1.0)]
    assert bends.max() > 0.05 and bends.min() < -0.05          # it turns left and right


def test_the_agility_course_runs_with_every_bound_held(agility):
    course, motion = agility
    assert min(lowest_crossings(motion)) > 0.0, lowest_crossings(motion)
    assert max(crossing_angles(motion)) <= 15.0
    off = path_deviation(motion)
    assert off["max_mm"] <= MAX_OFF and off["rms_mm"] <= RMS_OFF, off
    figures = metrics(motion)
    assert figures["planted_height_mm"] <= 0.5 and figures["penetration_mm"] <= 1.0
    assert figures["flight_com_error_mm"] <= 1.0 and figures["flights_measured"] >= 12
    assert_planted_paws_hold(motion)
    assert_smooth_on_the_ground(motion)
    assert_above_the_ground(motion)
    assert_paws_do_not_skid(motion)
    # It stands square at the start and comes to rest at the path's end, standing.
    moves, rests = motion["start_stop"]
    assert_stands_square(motion, slice(0, moves + 1))
    fps = float(motion["fps"])
    assert_stands_square(motion, slice(math.ceil((course.stop + SQUARING) * fps), len(motion["time"])))
    path = make_path(course.path)
    assert np.linalg.norm(motion["com"][-1, :2] - path.at(np.array([path.length]))[0][0]) <= REST_ON_THE_END


def test_the_agility_courses_take_offs_spread_little_for_bars_of_one_height(agility):
    course, motion = agility
    path = make_path(course.path)
    takeoff = np.stack([np.interp(motion["jumps"][:, 0], motion["time"], motion["com"][:, axis]) for axis in (0, 1)],
                       axis=1)
    along, _ = path.project(takeoff)
    before = np.array([hurdle["distance"] for hurdle in course.hurdles]) - along
    heights = np.array([hurdle["height"] for hurdle in course.hurdles])
    for height in np.unique(heights):
        assert np.std(before[heights == height]) <= TAKEOFF_SPREAD, (height, before[heights == height])


@pytest.mark.slow
@settings(max_examples=examples(6), deadline=None, derandomize=True,
          suppress_health_check=[HealthCheck.too_slow, HealthCheck.filter_too_much])
@example("gallop", 0.8, [6.0, 6.5, 6.0, 6.5, 6.0], 6.0, [0.2, -0.2], True, 24, [0.35, 0.45, 0.55, 0.4] * 3)
# Found by a sweep: a stride aimed by a carried shortfall out of the gallop's reach (1.008 m) at
# the second bar, which planned before shortfalls were carried (and does again: planned without).
@example("gallop", 0.0946, [4.3822, 9.7908, 4.5861], 7.4548, [-0.1987, 0.4928], True, 24,
         [0.373, 0.4111, 0.208, 0.3647, 0.3493, 0.4412, 0.3103, 0.348, 0.2077, 0.4077, 0.4898, 0.4341])
# Found by the same sweep (and refused before this session too): a standing start that is its
# first bar's zone changed its count on every pass, its stride swinging 1.25 <-> 2.16 m and its
# take-off past the bar's clear span each time ("no jump clears 0.40 m ... (best 0.45 m)").
@example("auto", 0.4244, [5.3314, 3.6809, 4.6934, 7.0752, 4.2521, 3.9457, 4.4761, 8.8791, 9.7953], 3.6760,
         [0.0584, 0.1806, -0.4295, 0.3801], True, 60,
         [0.4043, 0.3441, 0.4370, 0.4475, 0.2857, 0.2711, 0.4950, 0.3454, 0.3238, 0.4804, 0.4164, 0.4240])
@given(st.sampled_from(["trot", "gallop", "auto"]), st.floats(0.0, 1.0), st.lists(st.floats(3.6, 10.0), max_size=11),
       st.floats(3.0, 8.0), st.lists(st.floats(-0.5, 0.5), min_size=1, max_size=4), st.booleans(),
       st.sampled_from([24, 30, 60]), st.lists(st.floats(0.2, 0.5), min_size=12, max_size=12))
def test_random_agility_courses_are_refused_in_a_line_or_run_within_the_bounds(gait, pace, gaps, first, bends,
                                                                              standing, fps, heights):
    """Issue 21's randomised courses: paths with bends, 1-12 bars 3.6-10 m apart, a trot, a
    gallop or "auto", a flying or a standing start. Each is refused in one line naming the field
    (a gap shorter than the gait runs, a bar on too tight a bend) or runs with every bar cleared,
    no paw skating, planted paws on the ground, flights on their parabola and the centre of mass
    within the path's bounds. Bars stand where the path bends no tighter than ``GENTLE`` within
    1.5 m after them and ``PUSH_OFF`` before: on tighter bends (5-10 m) a push-off strays up to
    about 10 cm (the README). The first example is the issue's agility case, a gallop at 4.3 m/s
    from a standing start over six bars 6-6.5 m apart along an S."""
    low, high = {"trot": (1.6, 2.4), "gallop": (3.5, 4.5), "auto": (2.0, 4.5)}[gait]
    speed = round(low + pace * (high - low), 2)
    distances = np.round(first + np.r_[0.0, np.cumsum(gaps)], 2)
    length = float(distances[-1]) + 12.0
    leg, heading, points = length / (len(bends) + 1), 0.0, [np.zeros(2)]
    for bend in [0.0, *bends]:
        heading += bend
        points.append(points[-1] + leg * direction_of(heading))
    path = make_path(np.round(points, 2))
    # Within 1.5 m of a bar, and over the push-off before it (a gallop's centre of mass takes
    # off up to 1.5 m before the bar, its gather a stride before that).
    ahead = path.s[:, None] - distances[None, :]
    near = ((ahead >= -PUSH_OFF) & (ahead <= 1.5)).any(axis=1)
    assume(np.abs(path.curvature[near]).max() <= 1.0 / GENTLE)
    data = {"gait": gait, "fps": fps, "duration": float(np.ceil(length / speed + 6.0)), "target": {"speed": speed},
            "path": np.round(points, 2).tolist(),
            "hurdles": [{"distance": float(d), "height": h} for d, h in zip(distances, heights)]}
    if standing:
        data["start"] = {"standing": True}
    try:
        course = prepare(parse_course(data))
    except CourseError as refused:
        message = str(refused)
        assert "\n" not in message and message.startswith("<course>: "), message
        assert re.search(REFUSALS, message), message
        event(f"refused: {message.split(': ')[1]}")
        return
    event("ran")
    motion = Simulation(course).run()
    assert min(lowest_crossings(motion)) > 0.0, lowest_crossings(motion)
    off = path_deviation(motion)
    assert off["max_mm"] <= MAX_OFF and off["rms_mm"] <= RMS_OFF, off
    figures = metrics(motion)
    assert figures["planted_height_mm"] <= 0.5 and figures["penetration_mm"] <= 1.0
    assert figures["flight_com_error_mm"] <= 1.0
    assert_planted_paws_hold(motion)
