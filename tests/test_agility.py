"""Issue 21, item 9: demo/agility.json, a course like a competition's, runs with every bound of
the path and hurdle issues held. Along an 80 m serpentine with twelve bars it was refused: the
steering's passes drifted 1.8-12 m off the path and did not come back."""

import math
from pathlib import Path

import numpy as np
import pytest

from dog_gait.core.course import load_course
from dog_gait.core.metrics import metrics, path_deviation
from dog_gait.core.path import make_path
from dog_gait.core.prepare import prepare
from dog_gait.core.simulation import Simulation
from dog_gait.core.standing import SQUARING
from support import assert_planted_paws_hold, lowest_crossings
from test_path import MAX_OFF, RMS_OFF, crossing_angles
from test_smoothness import assert_above_the_ground, assert_paws_do_not_skid, assert_smooth_on_the_ground
from test_standing import REST_ON_THE_END, assert_stands_square

AGILITY = Path(__file__).resolve().parents[1] / "demo" / "agility.json"
TAKEOFF_SPREAD = 0.1        # m: the issue's bound on the take-off distances' std for bars of one height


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
