"""Jumps: pushed off a planted hind paw, ballistic in the air, landed on planted paws."""

import numpy as np
import pytest

from dog_gait.core.course import CourseError, parse_course
from dog_gait.core.metrics import metrics
from dog_gait.core.rigspec import PAW_ORDER
from dog_gait.core.simulation import Simulation

G = 9.81


def jump(gait, period, flight, alpha):
    course = parse_course({"gait": gait, "period": period, "duration": 5,
                           "keys": [{"time": 2.0, "jump": {"flight": flight, "alpha": alpha}}]})
    return course, Simulation(course).run()


@pytest.mark.parametrize("alpha", [0.8, 1.0])
@pytest.mark.parametrize("flight", [0.25, 0.45])
@pytest.mark.parametrize("gait, period", [("trot", 0.4), ("trot", 0.5), ("gallop", 0.44), ("gallop", 0.52)])
def test_a_jump_holds_its_paws_and_flies_ballistically(gait, period, flight, alpha):
    course, motion = jump(gait, period, flight, alpha)
    figures = metrics(motion)
    for paw in PAW_ORDER:
        assert figures["skate"][paw]["max_mm"] <= 0.1
    assert figures["planted_height_mm"] <= 0.5
    assert figures["penetration_mm"] <= 1.0
    assert figures["flight_com_error_mm"] <= 1.0

    frames = np.flatnonzero(motion["gait"] == "jump")
    assert len(frames) and np.all(np.diff(frames) == 1) and frames[0] >= 2.0 * course.fps
    assert motion["gait"][frames[-1] + 1] == gait                       # back to the gait after it
    contact = motion["contact"]
    hind = [PAW_ORDER.index("LH"), PAW_ORDER.index("RH")]
    start = frames[0]
    assert (contact[start, hind] & ~contact[start - 1, hind]).any()    # it takes off a hind step
    # The longest time in the air is the jump's flight: its centre of mass rises to the apex of
    # the parabola from take-off to touchdown (sampled at frames, so a little under it).
    airborne = ~contact.any(axis=1)
    edges = np.flatnonzero(np.diff(np.r_[0, airborne[frames].astype(int), 0]))
    first, last = max(zip(edges[::2], edges[1::2]), key=lambda span: span[1] - span[0])
    takeoff, touchdown = frames[first] - 1, frames[last]
    airtime = (touchdown - takeoff) / course.fps
    assert abs(airtime - flight) <= 0.12
    z = motion["com"][:, 2]
    climb = (z[takeoff] - z[takeoff - 1]) * course.fps          # the push gave it this speed up
    apex = climb ** 2 / (2 * G)
    assert climb > 0.5
    assert apex - G / course.fps ** 2 / 8 - 1e-3 <= z[takeoff:touchdown].max() - z[takeoff] <= apex + 1e-6


def test_a_longer_flight_jumps_higher_and_further():
    (_, short), (_, long) = jump("trot", 0.5, 0.25, 1.0), jump("trot", 0.5, 0.45, 1.0)

    def size(motion):
        frames = np.flatnonzero(motion["gait"] == "jump")
        com = motion["com"]
        return com[frames, 2].max(), np.linalg.norm(com[frames[-1], :2] - com[frames[0], :2])

    (low, near), (high, far) = size(short), size(long)
    assert high > low + 0.1 and far > near + 0.3


@pytest.mark.parametrize("course, expected", [
    ({"gait": "walk", "keys": [{"time": 2, "jump": {}}]}, "keys[0].jump: a jump needs a trot or gallop approach, not a walk"),
    ({"keys": [{"time": 2, "jump": {"flight": 0.9}}]}, "keys[0].jump.flight: 0.9 is out of range [0.2, 0.45]"),
    ({"keys": [{"time": 2, "jump": {"alpha": 1.3}}]}, "keys[0].jump.alpha: 1.3 is out of range [0.8, 1]"),
    ({"keys": [{"time": 2, "jump": {"height": 1}}]}, "keys[0].jump.height: unknown field"),
    ({"keys": [{"time": 2, "jump": {}, "turn": 5}]}, "keys[0]: a jump key takes only 'time' and 'jump'"),
    ({"keys": [{"time": 2, "jump": {}}, {"time": 2.5, "turn": 5}]}, "keys[1].time: 2.5 falls inside the jump"),
    ({"duration": 3, "keys": [{"time": 2, "jump": {}}]}, "keys[0].jump: may last until"),
])
def test_a_jump_that_cannot_be_run_is_refused(course, expected):
    with pytest.raises(CourseError, match="^<course>: " + expected.replace("[", r"\[").replace("]", r"\]")
                       .replace("(", r"\(").replace(")", r"\)")):
        parse_course(course)
