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


def test_an_auto_trot_walks_round_a_bend_too_tight_for_it():
    motion = Simulation(prepare(parse_course({"gait": "auto", "duration": 20.0, "target": {"speed": 2.0},
                                              "path": u_bend(2.0)}))).run()
    gait, along = gaits_along(motion)
    assert set(gait[(along > 8.0) & (along < 8.0 + np.pi * 2.0)]) == {"walk"} and "trot" in set(gait[along < 6.0])
    off = path_deviation(motion)
    assert off["max_mm"] <= MAX_OFF and off["rms_mm"] <= RMS_OFF, off


def s_of_u_bends(radius, between):
    """10 m, a U-bend to the left, ``between`` m back, a U-bend to the right, 10 m on."""
    left = u_bend(radius, straight=10.0)[:-5]                   # up to the first point after the turn
    x, y = left[-1]
    ys = np.arange(y + 1.0, y + between + 1e-9, 1.0)
    right = [[x + radius - radius * np.cos(a), ys[-1] + radius * np.sin(a)]
             for a in np.linspace(0.0, np.pi, int(np.pi * radius / 0.8) + 1)][1:]
    x2, y2 = right[-1]
    return left + [[x, float(v)] for v in ys] + right + [[x2, y2 - d] for d in (2.0, 4.0, 6.0, 8.0, 10.0)]


def test_bends_too_close_for_the_gallop_to_come_back_between_are_trotted_as_one():
    # Two U-bends 3 m apart: the gallop would come back for less than a stride between them.
    course = prepare(parse_course({"gait": "auto", "duration": 16.0, "target": {"speed": 4.3},
                                   "path": s_of_u_bends(2.5, 3.0)}))
    assert [key["gait"] for key in course.keys] == ["trot", "gallop"]
    motion = Simulation(course).run()
    off = path_deviation(motion)
    assert off["max_mm"] <= MAX_OFF and off["rms_mm"] <= RMS_OFF, off


def test_a_stop_just_after_a_bend_is_made_in_the_slower_gait():
    # Two metres after the bend the gallop would have no stride to run before the stop lets it go.
    data = {"gait": "auto", "duration": 14.0, "target": {"speed": 4.3}, "path": u_bend(3.0, straight=12.0)[:-5],
            "start": {"standing": True}, "finish": "stand"}
    course = prepare(parse_course(data))
    assert [key["gait"] for key in course.keys] == ["trot"]
    motion = Simulation(course).run()
    assert motion["gait"][-1] == "stand"
    off = path_deviation(motion)
    assert off["max_mm"] <= MAX_OFF and off["rms_mm"] <= RMS_OFF, off


def test_a_bend_too_soon_after_a_standing_start_to_slow_for_is_refused():
    data = {"gait": "auto", "duration": 14.0, "target": {"speed": 4.3}, "path": u_bend(3.0, straight=1.8),
            "start": {"standing": True}}
    with pytest.raises(CourseError, match=r"^<course>: path: bends tighter than the gallop follows \d+\.\d m along it, "
                                          r"too soon after the standing start to slow for: the gallop is up to speed "
                                          r"at \d+\.\d\d s, \d+\.\d m along it, and takes a stride to slow \(a "
                                          r"straighter start lets it\)$"):
        prepare(parse_course(data))
