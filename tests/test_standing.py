"""A standing start and a stop (issue 21, item 4): the dog stands square on four paws, engages its
gait without dragging a paw and runs on at the gait's own speed; a finish slows it until it stands
square again, at the path's end or at the course's; both show in the motion file."""

import math
import re

import numpy as np
import pytest
from hypothesis import HealthCheck, given, settings
from hypothesis import strategies as st

from dog_gait.core.course import CourseError, parse_course
from dataclasses import replace
from dog_gait.core.metrics import load_motion, path_deviation, save_motion, smoothness
from dog_gait.core.path import direction_of, make_path
from dog_gait.core.prepare import prepare
from dog_gait.core.simulation import Simulation
from dog_gait.core.standing import (
    FINISH_HOLD, SHORTEST_SWING, SQUARING, STAND, STAND_TIME, STOP_STRIDES, engagement, start_end, stop_begins)
from dog_gait.core.tables import bar_clearances, measure_jumps
from dog_gait.core.timeline import runs
from support import assert_planted_paws_hold, examples
from test_path import MAX_OFF, RMS_OFF
from test_smoothness import assert_above_the_ground, assert_paws_do_not_skid, assert_smooth_on_the_ground

GAITS = ("walk", "trot", "pace", "gallop")
BONE_SPEED = 1500.0         # deg/s: issue 19's bound on any bone's turning
SQUARE = 0.01               # m: how far a standing pair's paws may be apart along the body
STILL = (5e-4, 2e-3)        # m: how far the centre of mass may move, over the ground and up or down,
                            # while the dog stands (after the paws have stepped square the body settles
                            # by 0.1 mm over the ground and a millimetre in height)
REST_ON_THE_END = 1.0       # m: issue 21's bound on where a finish comes to rest from the path's end


def run(data):
    course = prepare(parse_course(data))
    return course, Simulation(course).run()


def along_body(motion, frame):
    """(4,) how far forward each paw stands along the body's heading at ``frame``, m."""
    return motion["paws"][frame, :, :2] @ direction_of(math.radians(motion["heading"][frame]))


def assert_stands_square(motion, frames):
    """Over ``frames`` the dog stands still on four planted paws, its fore pair and its hind pair
    each side by side."""
    assert motion["contact"][frames].all()
    com = motion["com"][frames]
    moved = com - com[0]
    assert np.linalg.norm(moved[:, :2], axis=1).max() <= STILL[0] and np.abs(moved[:, 2]).max() <= STILL[1], moved
    for frame in (frames.start, frames.stop - 1):
        lf, rf, lh, rh = along_body(motion, frame)
        assert abs(lf - rf) <= SQUARE and abs(lh - rh) <= SQUARE, (frame, lf - rf, lh - rh)


def assert_smooth_and_held(motion):
    assert_planted_paws_hold(motion)
    assert_smooth_on_the_ground(motion)
    assert_above_the_ground(motion)
    assert_paws_do_not_skid(motion)
    bones = smoothness(motion)["bone_angular_speed"]
    assert bones["deg_s"] <= BONE_SPEED, bones


@pytest.mark.parametrize("fps", [24, 120])
@pytest.mark.parametrize("gait", GAITS)
def test_a_standing_start_and_a_finish_stand_square_and_run_the_gait_between(gait, fps):
    """Standing, starting and stopping within every bound of a steady run; up to the gait's own
    speed between (it runs as fast as the course without them does)."""
    course, motion = run({"gait": gait, "duration": 10.0, "fps": fps, "start": {"standing": True}, "finish": "stand"})
    _, flying = run({"gait": gait, "duration": 10.0, "fps": fps})
    assert course.stop == pytest.approx(10.0 - FINISH_HOLD)
    moves, rests = motion["start_stop"]
    time = motion["time"]
    sample = 1.0 / course.engine_rate        # (the track is the engine's: a frame reads the sample nearest it)
    assert abs(time[moves] - STAND_TIME) <= sample and abs(time[rests] - course.stop) <= sample
    assert_stands_square(motion, slice(0, moves + 1))
    assert_stands_square(motion, slice(math.ceil((course.stop + SQUARING) * fps), len(motion["time"])))
    period = motion["period"]
    assert (motion["gait"][time <= STAND_TIME] == STAND).all() and (motion["gait"][time >= course.stop] == STAND).all()
    assert (motion["gait"][(time >= STAND_TIME + sample) & (time < course.stop - sample)] == gait).all()
    assert_smooth_and_held(motion)
    # Two whole strides once the gait is engaged cover as much ground as two of the course run
    # without a start (any two whole strides of a steady gait do).
    engaged = start_end(time, period)
    strides = (time >= engaged + period[0]) & (time < engaged + 3 * period[0])
    assert (time[strides] < stop_begins(time, period, course.stop)).all()

    def speed(run):
        return np.linalg.norm(np.gradient(run["com"][:, :2], axis=0), axis=1)[strides] * fps

    assert speed(motion).mean() == pytest.approx(speed(flying).mean(), rel=0.01)


@settings(max_examples=examples(30), deadline=None)
@given(gait=st.sampled_from(GAITS), period_share=st.floats(0.0, 1.0), rate=st.sampled_from([30.0, 60.0, 240.0]),
       slower=st.floats(0.0, 1.0))
def test_each_paw_goes_through_its_cycle_forwards_as_the_gait_is_engaged_and_let_go(gait, period_share, rate, slower):
    """No paw is dragged: at every sample of the engine's run, through a start's and a stop's eases
    (and a change of period between them), each paw's progress through its stance or its swing
    only moves on; a swing ends where a stance begins (it is not cut short back into one), and
    lasts at least ``SHORTEST_SWING``. The dog stands on all four paws while the gait is not
    engaged, and on the gait's own duty once it is."""
    own = parse_course({"gait": gait}).gaits[gait]
    low, high = own.period_range
    period = low + period_share * (high - low)
    duration, stop = 12.0, 10.5
    data = {"gait": gait, "period": period, "duration": duration, "fps": rate, "engine_rate": rate,
            "start": {"standing": True}, "keys": [{"time": 3.2, "period": low + slower * (high - low)}]}
    course = replace(parse_course(data), stop=stop)
    joints = Simulation(course, legs=False).engine.joints
    time = np.arange(len(joints.phase)) / rate
    moving = time <= stop + 1e-9              # (at rest the paws step square, out of their cycle)
    stance, progress = joints.stance[moving], joints.progress[moving]
    # The sample that lets the gait go all the way steps its phase at the cadence it ends at, none,
    # while the stance's share still grows over it: there, and only there, a step back, by less
    # than that share's growth (a few hundred-thousandths of a stance at 30 samples a second).
    last = np.r_[(joints.engaged[:-1] > 0.0) & (joints.engaged[1:] == 0.0), False][moving]
    for paw in range(4):
        for runs_of, ends_at in ((stance[:, paw], None), (~stance[:, paw], 0.5)):
            for first, end in runs(runs_of):
                through = progress[first:end, paw]
                steps = np.diff(through)
                allowed = np.where(last[first:end - 1], -joints.engaged[moving][first:end - 1], -1e-12)
                # A stance may run on into the next one where the paw stays down over a swing it
                # does not take (the gait barely engaged): its progress starts again there.
                again = (through[:-1] >= 0.5) & (through[1:] < 0.5) & (ends_at is None)
                assert ((steps >= allowed) | again).all(), (paw, first, steps.min())
                if ends_at is not None and end < len(stance):
                    assert progress[end - 1, paw] >= ends_at and progress[end, paw] <= 0.5, (paw, first, end)
                    assert (end - first) / rate >= SHORTEST_SWING - 1e-9, (paw, first, end)
    still = (joints.engaged == 0.0) & (time <= stop)
    assert joints.stance[still].all()
    full = (joints.engaged == 1.0) & (time > 3.2 + high)
    cycles = full & (joints.phase >= np.ceil(joints.phase[full][0])) & (joints.phase < np.floor(joints.phase[full][-1]))
    np.testing.assert_allclose(joints.stance[cycles].mean(axis=0), own.duty, atol=1.0 / (low * rate) + 1e-9)


def test_a_finish_on_a_path_comes_to_rest_at_its_end_within_the_bounds():
    path = [[0, 0], [0, -6], [4, -10], [8, -12], [14, -12]]
    course, motion = run({"gait": "trot", "duration": 16, "fps": 30, "path": path, "start": {"standing": True},
                          "finish": "stand"})
    end = make_path(course.path).at(np.array([make_path(course.path).length]))[0][0]
    assert np.linalg.norm(motion["com"][-1, :2] - end) <= REST_ON_THE_END
    moves, rests = motion["start_stop"]
    assert 0 < moves < rests < len(motion["time"]) - 1
    assert_stands_square(motion, slice(math.ceil((course.stop + SQUARING) * 30), len(motion["time"])))
    off = path_deviation(motion)
    assert off["max_mm"] <= MAX_OFF and off["rms_mm"] <= RMS_OFF, off
    assert_smooth_and_held(motion)


@settings(max_examples=examples(8), deadline=None, suppress_health_check=[HealthCheck.too_slow])
@given(st.sampled_from(["walk", "trot", "gallop"]), st.sampled_from([24, 30, 60]),
       st.lists(st.floats(-1.0, 1.0), min_size=1, max_size=3), st.integers(0, 3), st.booleans())
def test_random_paths_from_a_standing_start_are_followed_within_the_bounds(gait, fps, bends, seed, finish):
    """Paths of straight legs joined at bends within the gait's reach (as the path tests draw
    them), from a standing start, some to a stop at their end."""
    speed = {"walk": 0.9, "trot": 2.0, "gallop": 4.5}[gait]
    duration = 10.0
    leg = speed * (duration - 4.0) / (len(bends) + 1)
    largest = min(0.9, 0.3 * leg / {"walk": 1.01, "trot": 1.6, "gallop": 3.16}[gait])
    points, heading = [np.zeros(2)], float(seed)
    for bend in [0.0, *bends]:
        heading += bend * largest
        points.append(points[-1] + leg * direction_of(heading))
    data = {"gait": gait, "duration": duration, "fps": fps, "path": np.round(points, 3).tolist(),
            "start": {"standing": True}}
    course, motion = run({**data, "finish": "stand"} if finish else data)
    off = path_deviation(motion)
    assert off["max_mm"] <= MAX_OFF and off["rms_mm"] <= RMS_OFF, off
    assert_smooth_and_held(motion)
    if finish:
        end = make_path(course.path).at(np.array([make_path(course.path).length]))[0][0]
        assert np.linalg.norm(motion["com"][-1, :2] - end) <= REST_ON_THE_END


@pytest.mark.parametrize("gait, speed, bars", [
    ("gallop", 4.3, [3.0, 10.0]),       # the first hurdle 3 m from where the dog stood
    ("trot", None, [3.0, 9.0]),
])
def test_hurdles_from_a_standing_start_are_cleared_and_the_dog_stops_after_them(gait, speed, bars):
    data = {"gait": gait, "duration": 9.0, "fps": 30, "start": {"standing": True}, "finish": "stand",
            "hurdles": [{"distance": d, "height": 0.4} for d in bars]}
    course, motion = run({**data, "target": {"speed": speed}} if speed else data)
    assert (bar_clearances(motion) >= 0.0).all(), bar_clearances(motion)
    times = [key["time"] for key in course.keys]
    assert times == sorted(times)
    assert min(key["time"] for key in course.keys if "jump" in key) >= start_end(motion["time"], motion["period"])
    assert_planted_paws_hold(motion)
    assert_above_the_ground(motion)
    assert_stands_square(motion, slice(math.ceil((course.stop + SQUARING) * 30), len(motion["time"])))


def test_a_standing_start_does_not_change_the_jump_table_its_hurdles_are_planned_from():
    """The table is measured on a flying run of the approach gait (the cache's key holds no start):
    before, a standing course's table was measured with its jumps asked for within the start."""
    flying = parse_course({"gait": "gallop", "duration": 6.0})
    standing = parse_course({"gait": "gallop", "duration": 6.0, "start": {"standing": True}, "finish": "stand"})
    ours, theirs = measure_jumps(standing, 1.0, 4.0), measure_jumps(flying, 1.0, 4.0)
    for name in ("clearance", "takeoff", "length", "apex"):
        np.testing.assert_array_equal(getattr(ours, name), getattr(theirs, name))


@pytest.mark.parametrize("rate", [25, 45])
def test_the_frames_a_motion_file_says_the_dog_stands_on_are_those_its_gait_track_says(rate):
    """At an engine rate other than the frame rate too: before, the frames were worked out from
    the start's and the stop's instants, while the track reads the engine's samples."""
    course, motion = run({"gait": "trot", "duration": 8.0, "fps": 24, "engine_rate": rate,
                          "path": [[0, 0], [0, -9.3]], "start": {"standing": True}, "finish": "stand"})
    moves, rests = motion["start_stop"]
    still = motion["gait"] == STAND
    assert still[:moves + 1].all() and not still[moves + 1] and still[rests:].all() and not still[rests - 1]


def test_a_motion_file_keeps_when_the_dog_stood_and_metrics_reads_it_back(tmp_path):
    _, motion = run({"gait": "trot", "duration": 5.0, "fps": 24, "start": {"standing": True}, "finish": "stand"})
    save_motion(tmp_path / "m.npz", motion)
    np.testing.assert_array_equal(load_motion(tmp_path / "m.npz")["start_stop"], motion["start_stop"])
    _, plain = run({"gait": "trot", "duration": 2.0})
    np.testing.assert_array_equal(plain["start_stop"], [-1, -1])


@pytest.mark.parametrize("data, message", [
    ({"gait": "trot", "duration": 5, "start": {"standing": True}, "keys": [{"time": 1.0, "jump": {"flight": 0.3}}]},
     r"keys\[0\]\.time: 1 s is within the standing start, which runs into the trot until 1\.\d\d s"),
    ({"gait": "gallop", "target": {"speed": 4.3}, "duration": 6, "start": {"standing": True},
      "hurdles": [{"distance": 2.0, "height": 0.4}]},
     r"hurdles\[0\]: distance 2 m is too close to the standing start: .* a first hurdle at least 2\.\d\d m"),
    ({"gait": "trot", "duration": 8, "finish": "stand", "path": [[0, 0], [0, -7.5]],
      "hurdles": [{"distance": 6, "height": 0.3}]},
     r"finish: the stop would begin at \d\.\d\d s, before the last jump has landed"),
    ({"gait": "trot", "duration": 1.0, "start": {"standing": True}, "finish": "stand"},
     r"finish: the stop would begin at -?\d\.\d\d s, before the standing start has ended"),
    ({"duration": 5, "finish": "stand", "path": [[0, 0], [0, -50]]},
     r"finish: the dog runs 10\.\d m of the path's 50\.0 m in the course's 5 s; it cannot stop at the path's end"),
    # A course that ends before its standing start is up to speed (an IndexError before).
    ({"gait": "trot", "duration": 1.5, "start": {"standing": True}, "hurdles": [{"distance": 3, "height": 0.3}]},
     r"hurdles: the course ends at 1\.50 s, before its standing start is up to speed \(1\.75 s\)"),
    # A change of period within the stop's ease (a paw dragged back before).
    ({"gait": "gallop", "period": 0.55, "duration": 8, "finish": "stand", "keys": [{"time": 6.25, "period": 0.4}]},
     r"finish: the gait or its period changes after \d\.\d\d s, when the stop begins"),
    # A change of gait while the dog stands (it moved the standing body 15 mm before).
    ({"gait": "trot", "duration": 6, "start": {"standing": True}, "keys": [{"time": 0.2, "gait": "gallop"}]},
     r"keys\[0\]\.time: 0\.2 s is within the standing start, which runs into the gallop until 1\.6\d s: "
     r"a change of gait must come after it"),
    # A target's period sets how long the start takes (the gait's own period did, before).
    ({"gait": "gallop", "target": {"speed": 5.0}, "duration": 6, "start": {"standing": True},
      "keys": [{"time": 1.45, "jump": {"flight": 0.3}}]},
     r"keys\[0\]\.time: 1\.45 s is within the standing start, which runs into the gallop until 1\.50 s"),
])


def test_a_start_or_finish_that_cannot_be_run_is_refused_naming_why(data, message):
    with pytest.raises(CourseError, match=message):
        prepare(parse_course(data))


def test_the_stop_eases_over_its_strides_to_rest_at_its_instant():
    time = np.arange(0, 6.0, 1 / 30)
    period = np.full(len(time), 0.5)
    engaged = engagement(time, period, False, 5.0)
    assert (engaged[time <= 5.0 - STOP_STRIDES * 0.5] == 1.0).all()
    assert (engaged[time >= 5.0] == 0.0).all()
    assert (np.diff(engaged) <= 0.0).all()
    assert engagement(time, period, False, None) is None


def test_a_standing_start_with_a_target_is_checked_at_the_period_the_target_sets():
    """A jump just after the start at the target's period runs (it was refused before at the gait's own)."""
    course = prepare(parse_course({"gait": "gallop", "target": {"speed": 5.0}, "duration": 6,
                                   "start": {"standing": True}, "keys": [{"time": 1.521, "jump": {"flight": 0.3}}]}))
    assert course.period == pytest.approx(0.4, abs=0.005)


def test_the_least_distance_a_standing_start_refusal_gives_is_beyond_the_hurdle_refused():
    data = {"gait": "gallop", "target": {"speed": 4.3}, "duration": 6, "start": {"standing": True}}
    for distance in (2.0, 2.4, 2.5):
        with pytest.raises(CourseError, match="a first hurdle at least") as refused:
            prepare(parse_course({**data, "hurdles": [{"distance": distance, "height": 0.4}]}))
        least = float(str(refused.value).rsplit("at least ", 1)[1].split(" m")[0])
        assert least > distance


@pytest.mark.parametrize("duration", [11.0, 11.5, 13.2])
def test_a_course_too_short_to_stop_at_its_paths_end_says_how_long_it_must_be(duration):
    # "a longer course lets it" said nothing of how long (a user trial): the course resolved
    # again longer tells when the dog comes to rest and stands square, and that course runs.
    data = {"gait": "trot", "path": [[0, 0], [0, -20]], "start": {"standing": True}, "finish": "stand"}
    with pytest.raises(CourseError, match=r"; a course of at least (\d+\.\d\d) s lets it$") as refused:
        prepare(parse_course({**data, "duration": duration}))
    least = float(re.search(r"at least (\d+\.\d\d) s", str(refused.value)).group(1))
    assert least > duration
    course = prepare(parse_course({**data, "duration": least}))
    assert course.stop is not None and course.stop <= least


def test_a_path_no_course_is_long_enough_to_stop_at_is_refused_without_a_duration():
    # Walked, 3 km takes longer than any course may run: no duration is offered (nor run for).
    with pytest.raises(CourseError, match=r"finish: the dog runs \d+\.\d m of the path's 3000\.0 m in the course's "
                                          r"5 s; it cannot stop at the path's end$"):
        prepare(parse_course({"gait": "walk", "duration": 5.0, "path": [[0, 0], [0, -3000]], "finish": "stand"}))
