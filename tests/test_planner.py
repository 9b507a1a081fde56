"""Hurdle courses: stride adjustment to the take-off point, jumps sized to each bar, refusals."""

import functools

import re

import numpy as np
import pytest

from dog_gait.core.course import parse_course
from dog_gait.core.metrics import metrics
from dog_gait.core import planner
from dog_gait.core.planner import HURDLE_SPEED, PlanError, clear_middle, highest
from dog_gait.core.names import PAW_ORDER
from dog_gait.core.prepare import prepare
from dog_gait.core.simulation import Simulation
from dog_gait.core.tables import gait_table, jump_table
from support import lowest_crossings


@functools.cache
def approach(gait):
    """(free stride, speed, highest bar) of a hurdle approach at this gait, as the planner has them."""
    course = parse_course({"gait": gait})
    stride = gait_table(course.rig, course.gaits, gait).stride_at(course.alpha, course.period)
    speed = stride / course.period
    return stride, speed, highest(jump_table(course, 1.0, max(speed, HURDLE_SPEED)))


def random_course(rng):
    gait = str(rng.choice(["trot", "gallop"]))
    stride, speed, highest = approach(gait)
    distance, hurdles = 5.0 * stride + rng.uniform(0.0, 3.0), []
    for _ in range(int(rng.integers(1, 3))):
        hurdles.append({"distance": round(distance, 2), "height": round(float(rng.uniform(0.0, highest)), 3)})
        distance += 7.0 * stride + rng.uniform(0.5, 3.0)
    return {"gait": gait, "duration": round(distance / speed + 1.5, 1), "hurdles": hurdles}


# `make test-core` runs the first three courses; `make test` all fifty.
@pytest.mark.parametrize("seed", [pytest.param(seed, marks=() if seed < 3 else pytest.mark.slow) for seed in range(50)])
def test_every_body_point_clears_the_bar_and_no_paw_skates(seed):
    course = random_course(np.random.default_rng(seed))
    motion = Simulation(prepare(parse_course(course))).run()
    assert all(clear > 0.0 for clear in lowest_crossings(motion)), (course, lowest_crossings(motion))
    figures = metrics(motion)
    for paw in PAW_ORDER:
        assert figures["skate"][paw]["max_mm"] <= 0.1, (course, figures["skate"])
    assert figures["planted_height_mm"] <= 0.5 and figures["penetration_mm"] <= 1.0
    assert (motion["events"] >= 0).all() and len(motion["events"]) == len(course["hurdles"])


def _takeoff_distance(motion):
    (x, y, _, heading, _), (takeoff, _) = motion["hurdles"][0], motion["events"][0]
    ahead = np.array([np.sin(np.radians(heading)), -np.cos(np.radians(heading))])
    return float(([x, y] - motion["com"][takeoff, :2]) @ ahead)


@pytest.mark.slow
def test_stride_adjustment_brings_the_dog_to_the_same_take_off_point():
    distances = np.linspace(6.0, 8.0, 20)
    planned = [_takeoff_distance(Simulation(prepare(parse_course(
        {"gait": "trot", "duration": 7.0, "hurdles": [{"distance": float(d), "height": 0.2}]}))).run())
        for d in distances]
    assert np.std(planned) <= 0.1
    # Without adjustment the dog would take off from whichever hind step came nearest, so the
    # take-off distance would spread over the half stride between hind steps.
    free = []
    engine = Simulation(prepare(parse_course({"gait": "trot", "duration": 5.0})), legs=False).engine
    ahead = -engine.run()["com"][:, 1]                       # (the engine's samples throughout)
    hind = engine.joints.stance[:, [PAW_ORDER.index("LH"), PAW_ORDER.index("RH")]]
    steps = ahead[np.flatnonzero((hind[1:] & ~hind[:-1]).any(axis=1)) + 1]
    for d in distances:
        takeoff = steps[np.argmin(np.abs(d - np.mean(planned) - steps))]
        free.append(float(d - takeoff))
    assert np.ptp(free) > 0.4 and np.std(free) > np.std(planned)


def test_strides_change_only_in_the_adjustment_zone_and_the_jump():
    course = parse_course({"gait": "trot", "duration": 9.0, "hurdles": [{"distance": 7.3, "height": 0.2}]})
    engine = Simulation(prepare(course)).engine           # (its samples throughout)
    motion = engine.run()
    alpha, period = engine.alpha, engine.period
    adjusted = (np.abs(alpha - course.alpha) > 1e-9) | (np.abs(period - course.period) > 1e-9)
    zone_start = np.flatnonzero(adjusted)[0]
    takeoff, landing = motion["events"][0]
    jump_start, jump_end = engine.joints.jump_spans[0]
    assert np.all(~adjusted[:zone_start]) and np.all(~adjusted[jump_end + 1:])
    # The zone is at least three strides long, to the hind step the gait would have made: the
    # gathered step the jump begins at comes down its gather's distance early.
    stride = int(round(period[jump_start - 1] * engine.fps))
    approach = np.linalg.norm(motion["com"][jump_start, :2] - motion["com"][jump_start - stride, :2]) * engine.fps / stride
    early = engine.joints.timings[0].gather_distance / approach
    assert (jump_start - zone_start) / engine.fps + early >= 3 * period[zone_start] - 1.0 / engine.fps
    assert takeoff >= jump_start and landing < jump_end


def test_a_walk_approach_is_refused():
    with pytest.raises(PlanError, match=r"^<course>: gait: a hurdle course needs a trot or gallop approach, "
                                        r"not a walk$"):
        Simulation(prepare(parse_course({"gait": "walk", "duration": 8, "hurdles": [{"distance": 12, "height": 0.2}]})))


def test_a_hurdle_too_high_for_this_dog_is_refused():
    course = {"gait": "trot", "duration": 8, "hurdles": [{"distance": 6, "height": 0.9}]}
    with pytest.raises(PlanError, match=r"^<course>: hurdles\[0\]: height 0.9 m is more than this dog clears "
                                        r"at a trot \(up to 0\.\d\d m\)$"):
        Simulation(prepare(parse_course(course)))


def test_a_hurdle_too_close_to_the_previous_landing_is_refused_with_the_least_gap_its_adjustment_needs():
    course = {"gait": "gallop", "duration": 8, "hurdles": [{"distance": 10, "height": 0.4}, {"distance": 13.6, "height": 0.4}]}
    with pytest.raises(PlanError, match=r"^<course>: hurdles\[1\]: too close to the previous landing to adjust for: "
                                        r".*; hurdles less than 4\.\d\d m apart are too close for this gallop$"):
        Simulation(prepare(parse_course(course)))


@pytest.mark.parametrize("gap", [3.6, 4.3, 4.4])
def test_a_gap_no_zone_fits_is_refused_with_the_least_gap_that_runs(gap):
    """Issue 21, item 3: a gap that no stride pattern fits is refused with the shortest gap the
    gait can run. Two checks gave two bounds: one before the dog's steps after the landing were
    known (4.29 m for these bars) and one after (none at all: "needs 1.94 m before the step it
    takes off from"), so a gap of the first bound was refused by the second. Now one check, once
    the steps are known: a course at the bound it states is not refused as too close."""
    def course(second):
        return {"gait": "gallop", "duration": 8, "hurdles": [{"distance": 10, "height": 0.4},
                                                             {"distance": 10 + second, "height": 0.4}]}

    with pytest.raises(PlanError) as refused:
        prepare(parse_course(course(gap)))
    found = re.search(r"needs (\d\.\d\d) m before the step it takes off from, (\d\.\d\d) m are left; hurdles "
                      r"less than (\d\.\d\d) m apart are too close for this gallop$", str(refused.value))
    assert found, str(refused.value)
    needs, left, least = map(float, found.groups())
    assert left < needs and least > gap
    try:
        prepare(parse_course(course(least)))
    except PlanError as exc:
        assert "too close" not in str(exc), str(exc)


def test_a_first_bar_too_close_to_a_flying_start_is_refused_with_the_least_distance_that_runs():
    def course(distance):
        return {"gait": "gallop", "duration": 6, "target": {"speed": 3.5},
                "hurdles": [{"distance": distance, "height": 0.5}]}

    with pytest.raises(PlanError) as refused:
        prepare(parse_course(course(3.0)))
    found = re.search(r"too close to the start to adjust for: .*; a first hurdle less than (\d\.\d\d) m from the "
                      r"start is too close for this gallop$", str(refused.value))
    assert found, str(refused.value)
    least = float(found.group(1))
    assert least > 3.0
    prepare(parse_course(course(least)))


@pytest.mark.parametrize("gait, heights, gap", [
    ("trot", (0.2, 0.2), 3.6), ("trot", (0.45, 0.45), 3.6), ("trot", (0.35, 0.4), 5.0),
    ("gallop", (0.4, 0.4), 5.0), ("gallop", (0.4, 0.5), 7.0),
])
def test_hurdles_at_competition_spacing_run_with_one_or_two_adjusted_strides(gait, heights, gap):
    """Issue 21, item 3: hurdles 5 m apart at a gallop and a trot, 3.6 m at a trot (before, the
    three strides of adjustment refused anything closer than about 6.5 m at a trot and 10 m at a
    gallop). The zone between them is run in the whole number of strides whose stride the
    gait's table reaches."""
    first = 10.0 if gait == "gallop" else 6.0
    course = {"gait": gait, "duration": 8 if gait == "gallop" else 10,
              "hurdles": [{"distance": first, "height": heights[0]}, {"distance": first + gap, "height": heights[1]}]}
    motion = Simulation(prepare(parse_course(course))).run()
    assert all(clear > 0.0 for clear in lowest_crossings(motion)), lowest_crossings(motion)
    figures = metrics(motion)
    assert max(figures["skate"][paw]["max_mm"] for paw in PAW_ORDER) <= 0.1
    assert figures["planted_height_mm"] <= 0.5 and figures["penetration_mm"] <= 1.0
    assert (motion["events"] >= 0).all() and len(motion["events"]) == 2


@pytest.mark.parametrize("gait, speed, gap, height", [
    ("gallop", 4.3, 5.0, 0.35), ("gallop", 4.3, 5.0, 0.45), ("trot", 2.0, 3.6, 0.35)])
def test_competition_gaps_run_at_competition_speeds(gait, speed, gap, height):
    """Issue 21, item 3, at 4.3 m/s (the median course speed of 745 competing dogs) and at a
    brisk trot: a 5 m gap at the gallop leaves one stride or two to adjust in, and over 0.45 m
    bars neither fitted at its free speed or its free period: the plan swung from one count to
    the other and was refused ("no jump from this approach clears 0.45 m"). The stride may now
    change speed too, and a short zone changes its count once at most while the count it has
    still reaches. At the trot 3.6 m apart the take-off swung past the bar and back: a jump that
    gathers, or not, moves it by more than the zone moves, so a pass that misses the other way
    now steps back at most half as far as the step before."""
    first = 8.0 if gait == "gallop" else 6.0
    course = {"gait": gait, "duration": 9 if gait == "gallop" else 12, "target": {"speed": speed},
              "hurdles": [{"distance": first + gap * n, "height": height} for n in range(4 if gait == "gallop" else 3)]}
    motion = Simulation(prepare(parse_course(course))).run()
    assert all(clear > 0.0 for clear in lowest_crossings(motion)), lowest_crossings(motion)
    figures = metrics(motion)
    assert max(figures["skate"][paw]["max_mm"] for paw in PAW_ORDER) <= 0.1
    assert figures["planted_height_mm"] <= 0.5 and figures["penetration_mm"] <= 1.0
    assert (motion["events"] >= 0).all() and len(motion["events"]) == len(course["hurdles"])


def test_a_course_that_ends_at_a_hurdles_landing_is_refused():
    # It used to be refused as "no jump clears 0.35 m": the jump was measured without its landing.
    course = {"gait": "trot", "fps": 24, "duration": 3.5, "hurdles": [{"distance": 5.0, "height": 0.35}]}
    with pytest.raises(PlanError, match=r"^<course>: hurdles\[0\]: the course ends 0\.\d\d s after this hurdle's "
                                        r"landing; it needs 1 s to run on$"):
        Simulation(prepare(parse_course(course)))


@pytest.mark.parametrize("gait", ["trot", "gallop"])
def test_the_jump_table_clears_more_with_a_longer_flight(gait):
    table = jump_table(parse_course({"gait": gait}), 1.0, max(approach(gait)[1], HURDLE_SPEED))
    assert np.all(np.diff(table.clearance) > 0) and np.all(np.diff(table.length) > 0)
    assert np.all(np.diff(table.apex) > 0)
    # The large-dog agility bar, 0.65 m, is within this dog's reach from either approach.
    assert highest(table) >= 0.65


@pytest.mark.slow
def test_the_jump_table_is_cached_and_rebuilt_when_the_approach_changes(tmp_path, monkeypatch):
    from dog_gait.core import tables

    monkeypatch.setenv("DOG_GAIT_CACHE", str(tmp_path))
    measured = []
    real = tables.measure_jumps
    monkeypatch.setattr(tables, "measure_jumps",
                        lambda course, *jump: measured.append(course.alpha) or real(course, *jump))
    first = jump_table(parse_course({"gait": "trot"}))
    again = jump_table(parse_course({"gait": "trot"}))
    np.testing.assert_array_equal(first.clearance, again.clearance)
    assert measured == [1.0]
    jump_table(parse_course({"gait": "trot", "alpha": 0.9}))
    assert measured == [1.0, 0.9]


def test_the_take_off_moves_towards_the_clear_span_nearest_the_bar():
    """Issue 19: a gallop over a low bar clears it in two spans; aiming at the middle of both
    (their first to their last) swung the take-off between them until the passes ran out
    ("no jump from this approach clears 0.032 m", best 0.14 m)."""
    distances = np.arange(0.0, 4.0, 0.01)
    clear = ((distances >= 0.54) & (distances < 0.9)) | ((distances >= 3.2) & (distances < 3.7))
    assert clear_middle(clear, distances, bar=0.93) == pytest.approx(0.715)
    assert clear_middle(clear, distances, bar=2.9) == pytest.approx(3.445)
    assert clear_middle(np.zeros_like(clear), distances, bar=1.0) is None


def test_a_clear_span_narrower_than_a_sample_of_travel_is_not_aimed_at():
    """The take-off falls on an engine sample, so a span the take-off cannot be put inside is
    no aim: the wolf's 0.35 m hurdle was clear over 1-3 cm, and its take-off swung a sample
    either side of it until the passes ran out (best 0.36 m, though over a span the body
    cleared 0.39 m). The jump flies longer instead."""
    distances = np.arange(0.0, 4.0, 0.01)
    clear = ((distances >= 1.41) & (distances < 1.44)) | ((distances >= 2.0) & (distances < 2.2))
    assert clear_middle(clear, distances, bar=1.35) == pytest.approx(1.42)
    assert clear_middle(clear, distances, bar=1.35, fewest=11) == pytest.approx(2.095)     # 0.1 m wide
    assert clear_middle(clear, distances, bar=1.35, fewest=31) is None


def test_a_zone_that_starts_on_the_previous_landing_has_its_keys_in_time_order():
    """A hurdle's zone may start on the sample the previous jump ends on, a sample before the key
    that puts the free stride back after that jump: that key is dropped (before, it was kept out
    of time order, after the zone's key; the zone's controls won, as keys are applied in order).
    Each zone's controls are in effect from its first hind step to its jump."""
    course = prepare(parse_course({"gait": "gallop", "target": {"speed": 4.3}, "duration": 10,
                                   "hurdles": [{"distance": d, "height": 0.4} for d in (6.0, 11.5, 17.0)]}))
    times = [key["time"] for key in course.keys]
    assert all(a < b for a, b in zip(times, times[1:])), times
    _, alpha, period, _, _ = course.controls()
    zones = [key for key in course.keys if "alpha" in key and key["alpha"] != course.alpha]
    jumps = [key for key in course.keys if "jump" in key]
    for zone, jump in zip(zones, jumps):
        frames = np.arange(int(round(zone["time"] * course.fps)), int(round(jump["time"] * course.fps)) + 1)
        np.testing.assert_allclose(alpha[frames], zone["alpha"])
        np.testing.assert_allclose(period[frames], zone["period"])


# Hurdle courses whose runs the planner cuts short: flying and standing, short and roomy zones.
CUT_COURSES = [
    {"gait": "trot", "duration": 14.0, "hurdles": [{"distance": 6.0, "height": 0.3}, {"distance": 11.0, "height": 0.4}]},
    {"gait": "gallop", "duration": 10.0, "target": {"speed": 4.3}, "start": {"standing": True},
     "hurdles": [{"distance": 3.0, "height": 0.35}, {"distance": 9.0, "height": 0.5}, {"distance": 15.0, "height": 0.45},
                 {"distance": 20.5, "height": 0.6}]},
]


@pytest.mark.parametrize("course", CUT_COURSES, ids=["trot", "gallop-standing"])
def test_a_hurdles_runs_cut_short_plan_what_whole_runs_plan(course, monkeypatch):
    # The planner cuts each hurdle's runs short of the course's end, reading them only up to
    # SETTLING before their own end: the plan must be the one whole runs give, key for key.
    cut = prepare(parse_course(course)).keys
    monkeypatch.setattr(planner, "_cut", lambda course, until: course)
    assert prepare(parse_course(course)).keys == cut


def test_a_run_cut_short_is_the_whole_courses_up_to_its_settling():
    # What the planner's cut runs rest on: a course ended early runs as the whole course does up
    # to SETTLING before its new end (a gallop with a standing start and two jumps in it).
    course = prepare(parse_course(CUT_COURSES[1])).at_engine_rate()
    whole = Simulation(planner._trial(course, course.keys)).run()["com"]
    for until in (4.0, 6.5):
        cut = Simulation(planner._cut(planner._trial(course, course.keys), until)).run()["com"]
        read = int(round((until - planner.SETTLING) * course.fps))
        assert len(cut) < len(whole) and np.abs(cut[:read] - whole[:read]).max() < 1e-9


def test_close_hurdles_are_planned_in_about_one_pass_each(monkeypatch):
    # A zone of as many strides as the last hurdle's is aimed by the take-off it fell short of
    # there: after the first two, each hurdle of a course of close bars is planned in one pass.
    course = {"gait": "gallop", "duration": 12.0, "target": {"speed": 4.3}, "start": {"standing": True},
              "hurdles": [{"distance": 3.0 + 6.0 * n + 0.5 * (n > 2), "height": height}
                          for n, height in enumerate((0.35, 0.5, 0.45, 0.6, 0.4, 0.55))]}
    runs = []

    class Counted(Simulation):
        def __init__(self, course, legs=True):
            runs.append(legs)
            super().__init__(course, legs)

    monkeypatch.setattr(planner, "Simulation", Counted)
    motion = Simulation(prepare(parse_course(course))).run()
    hurdles = len(course["hurdles"])
    assert runs.count(False) == hurdles                      # one unplanned run per hurdle
    assert runs.count(True) <= hurdles + 1, runs             # and a pass each, but one more
    assert all(clear > 0.0 for clear in lowest_crossings(motion))


def test_a_course_that_carried_shortfalls_leave_too_close_is_planned_without_them():
    # Found in review: the 0.65 m bar's two-stride shortfall, carried to the bars after it, landed
    # the fourth a little later, and the fifth, 4.75 m on, was refused as too close (it plans,
    # as it did before shortfalls were carried, with its own passes alone).
    course = {"gait": "gallop", "duration": 12, "target": {"speed": 4.3},
              "hurdles": [{"distance": d, "height": h} for d, h in
                          ((8, 0.35), (13, 0.65), (18.5, 0.35), (23.5, 0.6), (28.25, 0.3), (33.5, 0.55))]}
    motion = Simulation(prepare(parse_course(course))).run()
    assert all(clear > 0.0 for clear in lowest_crossings(motion)), lowest_crossings(motion)
    assert len(motion["events"]) == len(course["hurdles"])
