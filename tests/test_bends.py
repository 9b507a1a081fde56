"""An "auto" gait along a path (issue 21, items 1 and 5): where the path bends tighter than the
course's gait follows, the dog slows into a gait that takes the bend, and back after it."""

import numpy as np
import pytest

from dog_gait.core.course import CourseError, parse_course
from dog_gait.core.metrics import metrics, path_deviation
from dog_gait.core.path import make_path
from dog_gait.core.prepare import prepare
from dog_gait.core.simulation import Simulation
from test_path import MAX_OFF, RMS_OFF, S_BEND, SKATE, skate, u_bend


def gaits_along(motion):
    """The gait at each frame, and how far along the path the centre of mass is there."""
    along, _ = make_path(motion["path"]).project(motion["com"][:, :2])
    return motion["gait"], along


@pytest.mark.parametrize("radius, standing", [(2.5, True), (3.0, False)])
def test_an_auto_gallop_trots_round_a_bend_too_tight_for_it(radius, standing):
    data = {"gait": "auto", "duration": 16.0, "target": {"speed": 4.3}, "path": u_bend(radius, straight=12.0)}
    if standing:
        data.update(start={"standing": True}, finish="stand")
    with pytest.raises(CourseError, match=r"path: bends to a radius of .* a gallop at this stride follows no tighter"):
        prepare(parse_course({**data, "gait": "gallop"}))
    motion = Simulation(prepare(parse_course(data))).run()
    gait, along = gaits_along(motion)
    bend = (along > 12.0) & (along < 12.0 + np.pi * radius)
    assert set(gait[bend]) == {"trot"}
    assert "gallop" in set(gait[along < 10.0]) and "gallop" in set(gait[along > 12.0 + np.pi * radius + 4.0])
    off = path_deviation(motion)
    assert off["max_mm"] <= MAX_OFF and off["rms_mm"] <= RMS_OFF, off
    assert skate(motion) <= SKATE
    figures = metrics(motion)
    assert figures["planted_height_mm"] <= 0.5 and figures["penetration_mm"] <= 1.0


def test_an_auto_course_its_gait_follows_is_not_slowed():
    data = {"gait": "auto", "duration": 8.0, "target": {"speed": 4.3}, "path": (np.array(S_BEND) * 2.2).tolist()}
    assert prepare(parse_course(data)).keys == ()


def test_a_bend_no_gait_follows_is_refused_naming_where():
    with pytest.raises(CourseError, match=r'^<course>: path: bends to a radius of 0\.\d\d m \d+\.\d m along it; of the '
                                          r'gaits "auto" chooses, the walk follows the tightest bends, no tighter than '
                                          r'1\.01 m$'):
        prepare(parse_course({"gait": "auto", "duration": 16.0, "target": {"speed": 4.3}, "path": u_bend(0.8)}))
