"""The body's placement, the course file, the simulation API, the motion file and the metrics CLI."""

import json
import math

import numpy as np
import pytest
from hypothesis import given, settings
from hypothesis import strategies as st

from dog_gait.__main__ import main
from dog_gait.core.course import CourseError, jump_end, parse_course
from dog_gait.core.metrics import MOTION_FIELDS, airborne, flight_error, load_motion, metrics
from dog_gait.core.prepare import prepare
from dog_gait.core.simulation import Simulation
from dog_gait.core.skeleton import skeleton_of
from support import assert_planted_paws_hold, examples


def run(course: dict):
    return Simulation(prepare(parse_course(course))).run()


def test_walk_with_three_paws_down_has_zero_skate():
    motion = run({"gait": "walk", "duration": 8, "turn": 10})
    assert (motion["contact"].sum(axis=1) == 3).mean() > 0.3
    assert_planted_paws_hold(motion, skate_mm=0.01)


@pytest.mark.parametrize("course", [
    {"gait": "trot", "duration": 6, "keys": [{"time": 2.1, "period": 0.4}, {"time": 3.3, "alpha": 1.3, "turn": -15}]},
    {"gait": "pace", "duration": 5, "alpha": 0.8, "turn": 12},
    {"gait": "walk", "duration": 8, "keys": [{"time": 3, "gait": "trot"}, {"time": 6, "period": 0.6}]},
], ids=["trot-keys", "pace-turn", "walk-to-trot"])
def test_planted_paws_stay_put_and_nothing_goes_below_ground(course):
    assert_planted_paws_hold(run(course))


# Found by a wider random search of the property below: a pace-to-trot change at a high alpha
# once left a leg unconverged at a joint limit (3.5 mm skate) and a flight 1.2-1.5 mm off its
# parabola.
@pytest.mark.parametrize("course", [
    {"gait": "pace", "duration": 3.0, "alpha": 1.25, "period": 0.625, "keys": [{"time": 0.4, "gait": "trot"}]},
    {"gait": "pace", "duration": 3.0, "alpha": 1.25, "period": 0.625, "turn": 20.0,
     "keys": [{"time": 1.0, "gait": "trot"}]},
    # A take-off on the frame straight after a landing: no room to bend the push, so the flight
    # must follow the launch the curve has (it flew the one it wanted: 21 mm off).
    {"gait": "gallop", "duration": 8.0, "period": 0.46875, "keys": [{"time": 1.062, "gait": "trot"}]},
], ids=["unconverged-leg", "wandering-flight", "no-room-to-push"])
def test_found_gait_changes_hold_their_paws_and_fly_ballistically(course):
    figures = assert_planted_paws_hold(run(course))
    assert figures["flight_com_error_mm"] <= 1.0


# Found by the same search once jumps flew at their own speed: the gait after a landing kept a
# hind paw planted a whole stance longer (24 mm skate); a galloping landing held its forepaws
# for a frame more than their sweep (3-6 mm skate); a galloping take-off held the hind paw that
# was down before the one it leaves from through the whole push (1.5-2.8 mm skate).
@pytest.mark.parametrize("course", [
    {"gait": "trot", "duration": 6.0, "alpha": 1.375, "period": 0.5,
     "keys": [{"time": 1.0, "jump": {"flight": 0.25, "alpha": 0.875}}]},
    {"gait": "gallop", "duration": 6.0, "period": 0.40625, "turn": 6.0,
     "keys": [{"time": 1.0, "jump": {"flight": 0.25}}]},
    {"gait": "gallop", "duration": 6.0, "period": 0.5, "turn": 21.0,
     "keys": [{"time": 1.0, "jump": {"flight": 0.25, "alpha": 0.875}}]},
    {"gait": "gallop", "duration": 6.0, "alpha": 0.75, "period": 0.5, "turn": 25.0,
     "keys": [{"time": 1.0, "jump": {"flight": 0.5}}]},
    {"gait": "gallop", "duration": 8.0, "alpha": 0.84375, "period": 0.5436631776755714, "turn": 20.0,
     "keys": [{"time": 1.125, "jump": {"flight": 0.5}}]},
    # A one-frame push: the speed in the air must be reached by the last frame down (64 mm off).
    {"gait": "gallop", "duration": 8.0, "period": 0.4, "keys": [{"time": 0.812, "jump": {"flight": 0.5, "alpha": 0.875}}]},
    # A push drawn out by most of a frame to leave on a frame outran its paw's reach (0.7 mm).
    {"gait": "gallop", "duration": 8.0, "period": 0.5, "turn": 15.0,
     "keys": [{"time": 1.0, "alpha": 0.609375}, {"time": 2.0, "jump": {"flight": 0.5, "alpha": 1.125}}]},
    # A galloping push of one frame straight after the gallop's suspension: no room to launch,
    # so the flight fell from the take-off frame into the ground (1.2 m) or, raised, left the
    # paw in the air (46 mm).
    {"gait": "gallop", "duration": 8.0, "alpha": 1.25, "period": 0.53125,
     "keys": [{"time": 1.0, "jump": {"flight": 0.5, "alpha": 0.875}}]},
    {"gait": "gallop", "duration": 8.0, "alpha": 1.125, "period": 0.4375,
     "keys": [{"time": 1.0, "jump": {"flight": 0.5}}]},
], ids=["stance-after-landing", "short-gallop-landing", "held-forepaws", "held-hind-paw", "held-hind-paw-2",
        "one-frame-push", "drawn-out-push", "no-room-to-launch", "no-room-to-launch-2"])
def test_found_jumps_hold_their_paws_and_fly_ballistically(course):
    figures = assert_planted_paws_hold(run(course))
    assert figures["flight_com_error_mm"] <= 1.0


# Found by the wide search: a strong turn with a long flight lands, or takes off again, where the
# forelegs cannot reach their planted paws (the scapulae at their abduction limit), and the paws
# slid 0.8-3.6 mm. The body moves into reach; at a take-off the whole suspension moves with it.
@pytest.mark.parametrize("course", [
    {"gait": "trot", "duration": 8, "turn": 19, "keys": [{"time": 1, "jump": {"flight": 0.625, "alpha": 0.80078125}}]},
    {"gait": "gallop", "duration": 8, "period": 0.400390625, "turn": 14, "keys": [{"time": 1, "jump": {"flight": 0.5}}]},
    {"gait": "gallop", "duration": 8.0, "alpha": 0.609375, "period": 0.40625, "turn": 21.0,
     "keys": [{"time": 1.0, "jump": {"flight": 0.75, "alpha": 0.8125}}]},
    # A jump's push whose last frame is far shorter of its hind paw than the frame before: the
    # suspension moved by the first frame's shortfall, not the most, and the paw slid 9 mm.
    {"gait": "trot", "duration": 8.0, "alpha": 0.6332951419556628, "period": 0.4195079563215452,
     "turn": -26.92471962240859, "keys": [
         {"time": 0.488, "jump": {"flight": 0.5523838009214206, "alpha": 1.1468588897484067, "speed": 2.4340190133004294}},
         {"time": 3.305, "gait": "gallop"}]},
], ids=["landing-out-of-reach", "take-off-out-of-reach", "take-off-out-of-reach-2", "push-out-of-reach"])
def test_planted_paws_out_of_reach_bring_the_body_to_them(course):
    figures = assert_planted_paws_hold(run(course))
    assert figures["flight_com_error_mm"] <= 1.0


def test_trot_suspension_is_a_ballistic_flight():
    # At 60 fps, so that the suspensions (two of the engine's samples) have frames enough to be
    # measured, between the samples as well as on them.
    motion = run({"gait": "trot", "duration": 6, "fps": 60, "turn": 10, "keys": [{"time": 2.5, "period": 0.42}]})
    assert motion["airborne"].sum() >= 40
    figures = metrics(motion)
    assert figures["flights_measured"] >= 8
    assert figures["flight_com_error_mm"] <= 1.0
    assert_planted_paws_hold(motion)


# A run keeps what the leg IK last gave each frame (the legs' points, the paws, the centre of
# mass) and moves it with the body where a body in the air needs no new IK: it must stay the
# pose of the angles it reports, through flights, jumps and moves into a planted leg's reach.
@pytest.mark.parametrize("course", [
    {"gait": "trot", "duration": 6, "turn": 10, "keys": [{"time": 2.5, "period": 0.42}]},
    {"gait": "gallop", "duration": 6.0, "alpha": 1.25, "period": 0.53125,
     "keys": [{"time": 1.0, "jump": {"flight": 0.5, "alpha": 0.875}}]},
    {"gait": "trot", "duration": 8, "turn": 19, "keys": [{"time": 1, "jump": {"flight": 0.625, "alpha": 0.80078125}}]},
], ids=["trot-suspensions", "gallop-jump", "jump-out-of-reach"])
def test_a_run_is_the_forward_kinematics_of_its_angles(course):
    simulation = Simulation(prepare(parse_course(course)))
    motion = simulation.run()
    skeleton, track, engine = simulation.skeleton, simulation.track, simulation.engine
    world = skeleton.forward(simulation.local_rotations(), simulation.root)
    np.testing.assert_allclose(motion["points"], skeleton.points(world), atol=1e-9, rtol=0)
    np.testing.assert_allclose(motion["paws"], skeleton.paws(world), atol=1e-9, rtol=0)
    np.testing.assert_allclose(motion["com"], skeleton.centre_of_mass(world), atol=1e-9, rtol=0)
    np.testing.assert_allclose(motion["rotations"],
                               track.compose_quaternions(skeleton, engine.angles, engine.joints.yaw),
                               atol=1e-12, rtol=0)


@pytest.mark.parametrize("fps", [24, 30])
def test_a_key_leaves_the_motion_well_before_it_as_it_was(fps):
    """A course keyed at 4.1 s moves as the same course without the key until 2 s before it
    (to a micrometre, where the smoothing of the body's height has died away). The passes that
    keep each flight on its parabola went on for every flight until the worst one converged,
    so a flight's shift depended on the flights after it: 8 micrometres off at the start."""
    course = {"gait": "trot", "duration": 199 / 24, "fps": fps}
    free = run(course)
    keyed = run(dict(course, keys=[{"time": 99 / 24, "alpha": 1.3}]))
    before = free["time"] < 99 / 24 - 2.0
    assert np.abs(free["points"][before] - keyed["points"][before]).max() < 1e-6


def test_seek_equals_sequential():
    course = parse_course({"gait": "trot", "duration": 3, "turn": 8, "keys": [{"time": 1.2, "alpha": 1.2}]})
    sequential = Simulation(prepare(course)).run()
    backwards = Simulation(prepare(course))
    frames = range(sequential["points"].shape[0] - 1, -1, -1)
    for frame in frames:
        pose = backwards.pose(frame)
        np.testing.assert_allclose(pose.points, sequential["points"][frame], atol=1e-9, rtol=0)
        np.testing.assert_allclose(pose.rotations, sequential["rotations"][frame], atol=1e-9, rtol=0)
    alone = Simulation(prepare(course)).pose(47)
    np.testing.assert_allclose(alone.points, sequential["points"][47], atol=1e-9, rtol=0)
    np.testing.assert_allclose(alone.root, sequential["root"][47], atol=1e-9, rtol=0)


def test_constant_turn_walks_a_circle_of_the_expected_radius():
    turn = 15.0
    motion = run({"gait": "walk", "duration": 24, "turn": turn})
    figures = metrics(motion)
    assert figures["heading_per_stride_deg"] == pytest.approx(turn, rel=0.10)
    xy = motion["com"][:, :2]
    # Least-squares circle through the ground track: x^2 + y^2 = 2 a x + 2 b y + c.
    A = np.c_[2 * xy, np.ones(len(xy))]
    (a, b, c), *_ = np.linalg.lstsq(A, (xy ** 2).sum(axis=1), rcond=None)
    radius = math.sqrt(c + a * a + b * b)
    spread = np.linalg.norm(xy - [a, b], axis=1)
    assert spread.std() < 0.02 * radius
    assert radius == pytest.approx(figures["stride_m"] / math.radians(turn), rel=0.10)


BAD_COURSES = {
    "unknown-field": ({"gait": "trot", "speed": 3}, "speed: unknown field"),
    "wrong-type": ({"alpha": "fast"}, "alpha: must be a number in [0.5, 1.5]"),
    "alpha-range": ({"alpha": 1.8}, "alpha: 1.8 is out of range [0.5, 1.5]"),
    "period-range": ({"gait": "trot", "period": 2.0}, "period: 2 is out of range [0.36, 0.7]"),
    "turn-range": ({"turn": 90}, "turn: 90 is out of range [-45, 45]"),
    "key-order": ({"keys": [{"time": 3, "alpha": 1.1}, {"time": 2, "alpha": 0.9}]},
                  "keys[1].time: 2 is not after the previous key's 3"),
    "key-field": ({"keys": [{"time": 1, "speed": 2}]}, "keys[0].speed: unknown field"),
    "key-time": ({"duration": 5, "keys": [{"time": 9, "turn": 2}]}, "keys[0].time: 9 is out of range [0, 5]"),
    "unknown-gait": ({"gait": "canter"}, 'gait: unknown gait "canter" (allowed: gallop, pace, trot, walk, auto)'),
    "auto-without-a-speed": ({"gait": "auto", "target": {"stride": 1.0}},
                             'gait: "auto" chooses the gait from the speed: give "target": {"speed": m/s}'),
    "auto-in-a-key": ({"keys": [{"time": 1.0, "gait": "auto"}]},
                      'keys[0].gait: unknown gait "auto" (allowed: gallop, pace, trot, walk)'),
    "unknown-rig": ({"rig": "poodle"}, "rig: cannot load 'poodle'"),
    "hurdle-spacing": ({"hurdles": [{"distance": 8, "height": 0.2}, {"distance": 10, "height": 0.2}]},
                       "hurdles[1].distance: 10 m is 2.00 m after the previous hurdle; hurdles stand at least 3.6 m apart"),
    "hurdle-height": ({"hurdles": [{"distance": 8, "height": 1.5}]}, "hurdles[0].height: 1.5 is out of range [0, 1]"),
    "hurdle-keys": ({"keys": [{"time": 1, "turn": 5}], "hurdles": [{"distance": 8, "height": 0.2}]},
                    "hurdles: a hurdle course runs straight on, without keys or a turn"),
    "hurdle-too-high": ({"duration": 8, "hurdles": [{"distance": 8, "height": 0.9}]},
                        "hurdles[0]: height 0.9 m is more than this dog clears at a trot"),
    "start": ({"start": {"position": [0]}}, "start.position: must be [x, y] in metres"),
}


@pytest.mark.parametrize("case", sorted(BAD_COURSES))
def test_bad_course_file_gives_one_line_and_exit_code_2(tmp_path, capsys, case):
    data, expected = BAD_COURSES[case]
    path = tmp_path / "course.json"
    path.write_text(json.dumps(data))
    assert main(["simulate", str(path), "-o", str(tmp_path / "out.npz")]) == 2
    err = capsys.readouterr().err.strip()
    assert "\n" not in err and f"{path}: {expected}" in err, err
    assert not (tmp_path / "out.npz").exists()


def test_not_json_is_refused(tmp_path, capsys):
    path = tmp_path / "course.json"
    path.write_text("{gait: trot")
    assert main(["simulate", str(path), "-o", str(tmp_path / "m.npz")]) == 2
    assert "not valid JSON" in capsys.readouterr().err


def test_course_error_is_a_value_error_with_the_source():
    with pytest.raises(CourseError, match=r"^<course>: fps: 0 is out of range \[1, 240\]$"):
        parse_course({"fps": 0})


def test_simulate_writes_every_motion_field_and_metrics_reads_it(tmp_path, capsys):
    course = tmp_path / "course.json"
    course.write_text(json.dumps({"gait": "walk", "duration": 3, "fps": 24, "start": {"position": [1, 2], "heading": 90}}))
    out = tmp_path / "motion.npz"
    assert main(["simulate", str(course), "-o", str(out)]) == 0
    motion = load_motion(out)
    F = 3 * 24 + 1
    assert set(MOTION_FIELDS) <= set(motion)
    P = len(motion["point_names"])
    shapes = {"time": (F,), "points": (F, P, 3), "radii": (P,), "paws": (F, 4, 3), "contact": (F, 4),
              "com": (F, 3), "root": (F, 4, 4), "heading": (F,), "phase": (F,), "gait": (F,),
              "alpha": (F,), "period": (F,), "turn": (F,), "hurdles": (0, 5), "events": (0, 2)}
    for key, shape in shapes.items():
        assert motion[key].shape == shape, key
    assert motion["contact"].dtype == bool and motion["gait"][0] == "walk"
    assert motion["heading"][0] == pytest.approx(90.0)
    np.testing.assert_allclose(motion["com"][0, :2], [1, 2], atol=0.05)
    # Heading 90 faces +X: the dog walks towards +X.
    assert motion["com"][-1, 0] - motion["com"][0, 0] > 1.5
    capsys.readouterr()
    assert main(["metrics", str(out), "--json"]) == 0
    figures = json.loads(capsys.readouterr().out)
    assert figures == json.loads(json.dumps(metrics(motion)))


def _hand_made_motion():
    """30 fps: LH planted for frames 0-9, a 10-frame flight, then LH planted again."""
    fps, F = 30.0, 31
    dt = 1 / fps
    contact = np.zeros((F, 4), bool)
    contact[:10, 2] = contact[20:, 2] = True
    com = np.zeros((F, 3))
    com[:10] = [[0.0, -0.5 * n * dt, 0.5 + 0.6 * n * dt] for n in range(10)]
    v = (com[9] - com[8]) / dt
    for n in range(10, 20):
        tau = (n - 9) * dt
        com[n] = com[9] + v * tau + [0, 0, -0.5 * 9.81 * tau * tau]
    com[20:] = com[19]
    paws = np.full((F, 4, 3), 0.1)
    paws[:, 2] = [0.2, 0.3, 0.0]
    paws[20:, 2, 0] = 0.2 + 0.0004 * np.arange(11)   # skates 0.4 mm a frame
    points = np.full((F, 3, 3), 0.2)
    points[25, 1, 2] = -0.003                         # 3 mm below ground
    return dict(fps=np.float64(fps), time=np.arange(F) * dt, point_names=np.array(["a", "b", "c"]),
                points=points, radii=np.ones(3), paws=paws, contact=contact, com=com, root=np.tile(np.eye(4), (F, 1, 1)),
                heading=np.zeros(F), phase=np.zeros(F), gait=np.array(["trot"] * F), alpha=np.ones(F),
                period=np.full(F, 0.5), turn=np.zeros(F), hurdles=np.zeros((0, 5)), events=np.zeros((0, 2), int))


def test_metrics_match_a_hand_made_motion():
    motion = _hand_made_motion()
    figures = metrics(motion)
    assert figures["skate"]["LH"]["max_mm"] == pytest.approx(0.4)
    assert figures["skate"]["LH"]["mean_mm"] == pytest.approx(0.4 * 10 / 19)
    assert figures["skate"]["LF"]["max_mm"] == 0.0
    assert figures["penetration_mm"] == pytest.approx(3.0)
    assert figures["flight_com_error_mm"] == pytest.approx(0.0, abs=1e-9)
    assert figures["duty"]["LH"] == pytest.approx(21 / 31)
    assert figures["speed_m_s"] == pytest.approx(0.5 * 19 / 30)   # 0.5 m/s for 19 of 30 frame steps
    motion["com"][14, 2] += 0.002
    # The fit over the flight's ten frames takes up the bump's leverage at its fifth frame,
    # 1/10 + (4 - 4.5)^2 / 82.5 (the frames' spread about their mean): the rest is left.
    assert flight_error(motion["com"], airborne(motion), 30.0) == (pytest.approx(0.002 * (1 - 0.1 - 0.25 / 82.5)), 1)


PERIODS = {"walk": (0.50, 1.10), "trot": (0.36, 0.70), "pace": (0.38, 0.70), "gallop": (0.40, 0.55)}


@st.composite
def courses(draw):
    gait = draw(st.sampled_from(sorted(PERIODS)))
    course = {"gait": gait, "duration": 8.0, "alpha": draw(st.floats(0.6, 1.4)),
              "period": draw(st.floats(*PERIODS[gait])), "turn": draw(st.floats(-30, 30)), "keys": []}
    time = 0.0
    for _ in range(draw(st.integers(0, 2))):
        time += draw(st.floats(0.4, 1.2))
        control = draw(st.sampled_from(["alpha", "period", "turn", "gait", "jump"]))
        if control == "jump" and gait in ("trot", "gallop"):
            jump = {"flight": draw(st.floats(0.2, 0.75)), "alpha": draw(st.floats(0.8, 1.2))}
            if draw(st.booleans()):
                jump["speed"] = draw(st.floats(1.0, 5.5))
            course["keys"].append({"time": round(time, 3), "jump": jump})
            # The next key comes after the jump, which lasts as long as its approach makes it.
            parsed = parse_course(course)
            time = jump_end(parsed, parsed.keys[-1])
            continue
        if control == "jump":
            continue
        if control == "gait":
            gait = draw(st.sampled_from(sorted(PERIODS)))
            key = {"gait": gait}
        elif control == "period":
            key = {"period": draw(st.floats(*PERIODS[gait]))}
        elif control == "alpha":
            key = {"alpha": draw(st.floats(0.6, 1.4))}
        else:
            key = {"turn": draw(st.floats(-30, 30))}
        course["keys"].append({"time": round(time, 3), **key})
    return course


@settings(max_examples=examples(40), deadline=None, derandomize=True)
@given(courses(), st.integers(0, 90))
def test_any_course_holds_its_paws_flies_ballistically_and_seeks(course, frame):
    simulation = Simulation(prepare(parse_course(course)))
    motion = simulation.run()
    figures = assert_planted_paws_hold(motion)
    assert figures["flight_com_error_mm"] <= 1.0
    alone = Simulation(prepare(parse_course(course))).pose(frame)
    np.testing.assert_allclose(alone.points, motion["points"][frame], atol=1e-9, rtol=0)


def test_gallop_suspensions_follow_the_parabola():
    motion = run({"gait": "gallop", "duration": 6, "keys": [{"time": 2.0, "period": 0.5}, {"time": 4.0, "alpha": 1.2}]})
    airborne = ~motion["contact"].any(axis=1)
    flights = np.flatnonzero(np.diff(airborne.astype(int)) == 1)
    assert len(flights) >= 20 and airborne.mean() > 0.3
    assert metrics(motion)["flight_com_error_mm"] <= 1.0
    assert_planted_paws_hold(motion)
    # The centre of mass rises after take-off: the push-off gives it an upward speed.
    com = motion["com"][:, 2]
    assert np.mean([com[n + 2] - com[n] > 0 for n in flights]) > 0.9


def test_a_control_track_runs_like_the_keys_it_stands_for():
    """A keyframed Blender property arrives as a value per frame: the same step as a key."""
    from dog_gait.core.course import with_tracks

    keyed = parse_course({"gait": "trot", "duration": 4, "keys": [{"time": 2.0, "alpha": 1.3}]})
    plain = parse_course({"gait": "trot", "duration": 4})
    alpha = np.where(np.arange(plain.frame_count) / plain.fps >= 2.0 - 1e-9, 1.3, 1.0)
    tracked = with_tracks(plain, alpha=alpha)
    np.testing.assert_array_equal(tracked.controls()[1], keyed.controls()[1])
    np.testing.assert_allclose(Simulation(prepare(tracked)).run()["points"], Simulation(prepare(keyed)).run()["points"], atol=1e-12)


@pytest.mark.parametrize("tracks, expected", [
    ({"alpha": np.full(121, 1.6)}, "alpha: 1.6 at frame 0 is out of range [0.5, 1.5]"),
    ({"period": np.r_[np.full(60, 0.5), np.full(61, 0.9)]}, "period: 0.9 at frame 60 is out of range [0.36, 0.7]"),
    ({"turn": np.zeros(7)}, "turn: a track needs one value per frame (121) of alpha, period or turn"),
])
def test_a_track_out_of_range_is_refused_naming_its_first_frame(tracks, expected):
    from dog_gait.core.course import with_tracks

    with pytest.raises(CourseError, match="^<course>: " + expected.replace("[", r"\[").replace("]", r"\]")
                       .replace("(", r"\(").replace(")", r"\)")):
        with_tracks(parse_course({"gait": "trot", "duration": 4}), **tracks)


def test_a_hurdle_course_refuses_changing_controls():
    from dog_gait.core.course import with_tracks

    course = parse_course({"gait": "trot", "duration": 8, "hurdles": [{"distance": 6, "height": 0.3}]})
    with pytest.raises(CourseError, match="^<course>: hurdles: a hurdle course runs with steady controls; "
                                          "alpha may not change over it$"):
        with_tracks(course, alpha=np.full(course.frame_count, 1.1))


def test_a_run_is_the_same_whatever_ran_before_it():
    # The runs of one rig share its skeleton and its joint track (what they measure on first
    # use is measured once): nothing one run does may reach the next. A jump course, then
    # others at other jump alphas, gaits and rates, then the first again, bit for bit.
    first = {"gait": "gallop", "duration": 4.0, "keys": [{"time": 1.0, "jump": {"flight": 0.4}}]}
    others = [{"gait": "trot", "duration": 4.0, "fps": 24, "keys": [{"time": 1.0, "jump": {"flight": 0.3, "alpha": 1.2}}]},
              {"gait": "walk", "duration": 3.0, "alpha": 0.8, "turn": 10.0}]
    rig = parse_course(first).rig                # (each course parsed alone loads a rig of its own)
    before = Simulation(prepare(parse_course(first, rig=rig))).run()
    for course in others:
        Simulation(prepare(parse_course(course, rig=rig))).run()
    after = Simulation(prepare(parse_course(first, rig=rig))).run()
    assert skeleton_of.cache_info().hits >= 3            # the runs did share the rig's skeleton
    for field in ("com", "points", "root", "rotations"):
        if field in before:
            assert np.array_equal(before[field], after[field]), field
