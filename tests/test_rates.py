"""Issue 19: one course is one motion in time, whatever the frame rate that samples it."""

import math

import numpy as np
import pytest
from hypothesis import given, settings
from hypothesis import strategies as st

from dog_gait.core.armature_pose import pose_arrays
from dog_gait.core.course import ENGINE_RATE, parse_course, with_tracks
from dog_gait.core.leg_ik import IK_TOLERANCE
from dog_gait.core.metrics import metrics
from dog_gait.core.names import PAW_ORDER
from dog_gait.core.prepare import prepare
from dog_gait.core.sampling import catmull_rom_tangents, sampling
from dog_gait.core.simulation import Simulation
from dog_gait.core.skeleton import quaternion_matrix
from support import assert_planted_paws_hold, examples

RATES = (24, 25, 30, 60, 120)
POINT_MM = 5.0          # item 1: every point at the instants two rates share
FIGURE = 0.005          # item 1: strides, speeds, duty factors and jump sizes, relative

COURSES = {
    "straight": {"gait": "trot", "duration": 10.0},
    "turning": {"gait": "trot", "duration": 10.0, "turn": 12.0},
    "keyed": {"gait": "trot", "duration": 10.0, "keys": [{"time": 2.5, "alpha": 1.2, "turn": -10.0},
                                                         {"time": 6.0, "period": 0.42, "turn": 15.0}]},
    "gait-change": {"gait": "walk", "duration": 10.0, "keys": [{"time": 3.0, "gait": "gallop", "turn": 15.0}]},
    "jump": {"gait": "trot", "duration": 10.0, "turn": 8.0, "keys": [{"time": 3.0, "jump": {"flight": 0.5}},
                                                                     {"time": 6.5, "alpha": 1.1}]},
    "hurdles": {"gait": "trot", "duration": 10.0, "hurdles": [{"distance": 8.0, "height": 0.35}]},
}


def shared(a: dict, b: dict):
    """The frames of motions ``a`` and ``b`` at the instants they share: two index arrays."""
    fa, fb = float(a["fps"]), float(b["fps"])
    common = math.gcd(int(fa), int(fb))
    frames = np.arange(0, int(min(a["time"][-1], b["time"][-1]) * common + 1e-9) + 1)
    return frames * int(fa) // common, frames * int(fb) // common


def assert_one_motion(motions: dict):
    """Item 1's bounds between every pair of ``motions`` (one course at several rates)."""
    figures = {fps: metrics(motion) for fps, motion in motions.items()}
    base = RATES[-1] if RATES[-1] in motions else max(motions)
    for fps, motion in motions.items():
        ia, ib = shared(motion, motions[base])
        assert len(ia) >= 2
        np.testing.assert_allclose(motion["time"][ia], motions[base]["time"][ib], atol=1e-9)
        apart = np.abs(motion["points"][ia] - motions[base]["points"][ib]).max() * 1e3
        assert apart <= POINT_MM, (fps, apart)
        mine, theirs = figures[fps], figures[base]
        for name in ("stride_m", "speed_m_s"):
            assert mine[name] == pytest.approx(theirs[name], rel=FIGURE), (fps, name)
        for paw in PAW_ORDER:
            assert mine["duty_in_time"][paw] == pytest.approx(theirs["duty_in_time"][paw], rel=FIGURE), (fps, paw)
        np.testing.assert_allclose(motion["jumps"], motions[base]["jumps"], rtol=FIGURE, atol=0)
        np.testing.assert_allclose(motion["hurdles"], motions[base]["hurdles"], rtol=FIGURE, atol=1e-9)


# `make test-core` runs the keyed jump; `make test` all six.
@pytest.mark.parametrize("name", [pytest.param(name, marks=() if name == "jump" else pytest.mark.slow)
                                  for name in COURSES])
def test_a_course_is_one_motion_at_24_25_30_60_and_120_fps(name):
    motions = {fps: Simulation(prepare(parse_course({**COURSES[name], "fps": fps}))).run() for fps in RATES}
    assert_one_motion(motions)
    for motion in motions.values():
        assert_planted_paws_hold(motion)


def test_a_keyframed_slider_is_one_motion_at_any_rate():
    """A setting keyed to ramp and step, as Blender's F-curves give it at the engine's samples,
    moves the same dog at 24 and at 60 fps."""
    course = {"gait": "trot", "duration": 6.0}
    samples = np.arange(int(6.0 * ENGINE_RATE) + 1) / ENGINE_RATE
    alpha = np.interp(samples, [1.0, 3.0], [1.0, 1.3])
    turn = np.where(samples < 4.0, 0.0, 12.0)
    motions = {}
    for fps in (24, 60):
        tracked = with_tracks(parse_course({**course, "fps": fps}), at_samples=True, alpha=alpha, turn=turn)
        motions[fps] = Simulation(prepare(tracked)).run()
    assert_one_motion(motions)


def test_jumps_run_at_any_frame_rate_even_below_the_engines():
    """Jumps and hurdles were refused below 20 fps; now frames sample the engine's motion, so an
    8 fps preview is the 24 fps motion at every third of its frames."""
    course = {"gait": "trot", "duration": 10.0, "hurdles": [{"distance": 8.0, "height": 0.4}]}
    low, high = (Simulation(prepare(parse_course({**course, "fps": fps}))).run() for fps in (8, 24))
    np.testing.assert_allclose(low["points"], high["points"][::3], atol=1e-9, rtol=0)
    np.testing.assert_array_equal(low["jumps"], high["jumps"])


def test_a_frame_between_samples_is_posed_at_its_own_time():
    """At 25 fps most frames fall between the engine's samples: the bones and the points agree
    there, planted paws hold still exactly, the body in the air flies its parabola, and a frame
    posed alone is the frame of a whole run."""
    simulation = Simulation(prepare(parse_course({"gait": "gallop", "duration": 4.0, "fps": 25})))
    motion = simulation.run()
    assert (simulation.sampling.weight > 0).mean() > 0.75      # four frames in five
    skeleton = simulation.skeleton
    world = skeleton.forward(simulation.local_rotations(), simulation.root)
    np.testing.assert_allclose(motion["points"], skeleton.points(world), atol=1e-9, rtol=0)
    held = motion["contact"][1:] & motion["contact"][:-1]
    slide = np.linalg.norm(np.diff(motion["paws"], axis=0), axis=2)[held]
    assert slide.max() <= 2 * IK_TOLERANCE        # each end pinned within the IK's tolerance
    assert metrics(motion)["flight_com_error_mm"] <= 1.0
    alone = Simulation(prepare(parse_course({"gait": "gallop", "duration": 4.0, "fps": 25}))).pose(37)
    np.testing.assert_allclose(alone.points, motion["points"][37], atol=1e-9, rtol=0)
    np.testing.assert_allclose(alone.rotations, motion["rotations"][37], atol=1e-9, rtol=0)


def test_the_engine_rate_sets_how_finely_the_motion_is_resolved():
    """A course's ``engine_rate`` is the engine's: at 120 the 120 fps frames are its samples, and
    a gallop's paws stand longer in time than at the default 30 (a stance starts and ends on its
    grid), nearer the gait's own duty factor."""
    course = {"gait": "gallop", "duration": 6.0, "fps": 120}
    coarse = Simulation(prepare(parse_course(course)))
    fine = Simulation(prepare(parse_course({**course, "engine_rate": 120})))
    assert coarse.engine.frame_count == 181 and fine.engine.frame_count == 721
    duty = coarse.course.gaits["gallop"].duty.mean()
    stand = [np.mean(list(metrics(s.run())["duty_in_time"].values())) for s in (coarse, fine)]
    assert stand[0] < stand[1] < duty
    assert duty - stand[1] < 0.5 * (duty - stand[0])


@settings(max_examples=examples(10), deadline=None)
@given(gait=st.sampled_from(["walk", "trot", "pace", "gallop"]), turn=st.floats(-20.0, 20.0),
       alpha=st.floats(0.8, 1.2), fps=st.sampled_from([24, 25, 50, 60]))
def test_random_courses_are_one_motion_at_their_rate_and_at_120_fps(gait, turn, alpha, fps):
    course = {"gait": gait, "duration": 3.0, "turn": turn, "alpha": alpha}
    motions = {rate: Simulation(prepare(parse_course({**course, "fps": rate}))).run() for rate in (fps, 120)}
    assert_one_motion(motions)
    assert_planted_paws_hold(motions[fps])


def test_the_cubic_between_samples_carries_a_parabola_exactly_and_a_turn_closely():
    rate, fps = 30.0, 24.0
    on = sampling(49, fps, rate, 61)
    assert on.low[1] == 1 and on.weight[1] == pytest.approx(0.25) and on.nearest[1] == 1
    assert not on.weight[::4].any()                       # every fourth frame is a sample
    t_samples, t_frames = np.arange(61) / rate, np.arange(49) / fps
    fall = np.stack([2.0 * t_samples, 0 * t_samples, 1.0 + 3.0 * t_samples - 4.905 * t_samples ** 2], axis=1)
    expected = np.stack([2.0 * t_frames, 0 * t_frames, 1.0 + 3.0 * t_frames - 4.905 * t_frames ** 2], axis=1)
    inside = (on.low >= 1) & (on.low + 2 <= 60)           # the cubic's four samples inside the course
    np.testing.assert_allclose(on.values(fall)[inside], expected[inside], atol=1e-12)
    # A steady turn about z (2 rad/s), its quaternions given on either side of the sphere, turns
    # steadily: the normalised cubic is not a rotation's own curve, but within 2e-6 of it here.
    half = 0.5 * 2.0 * t_samples
    q = np.stack([np.cos(half), 0 * half, 0 * half, np.sin(half)], axis=1) * np.where(np.arange(61) % 2, -1, 1)[:, None]
    turned = quaternion_matrix(on.quaternions(q))
    angle = 2.0 * t_frames
    expected = np.zeros((49, 3, 3))
    expected[:, 0, 0] = expected[:, 1, 1] = np.cos(angle)
    expected[:, 1, 0], expected[:, 0, 1], expected[:, 2, 2] = np.sin(angle), -np.sin(angle), 1.0
    np.testing.assert_allclose(turned, expected, atol=2e-6)


@settings(max_examples=examples(40), deadline=None)
@given(samples=st.integers(2, 12), fps=st.sampled_from([7.0, 24.0, 60.0, 100.0, 240.0]),
       rate=st.sampled_from([30.0, 33.0]), seed=st.integers(0, 2**32 - 1), shape=st.sampled_from([(), (3,), (2, 4)]))
def test_the_hermite_with_catmull_rom_tangents_is_the_cubic_between_samples(samples, fps, rate, seed, shape):
    """The frames between samples that carry a flight's landing use the Hermite cubic with some
    tangents set; with Catmull-Rom's everywhere it is the cubic every other frame takes, first
    and last steps included."""
    values = np.random.default_rng(seed).standard_normal((samples,) + shape)
    frames = int((samples - 1) * fps / rate) + 1
    on = sampling(frames, fps, rate, samples)
    np.testing.assert_allclose(on.hermite(values, catmull_rom_tangents(values)), on.values(values), atol=1e-12)


@pytest.mark.parametrize("fps", [24, 120])
def test_a_rig_is_posed_where_the_motion_is_at_frames_between_samples(fps):
    """Found by the review: posing a frame between samples moves the body (its legs, solved at
    the frame's own time, keep the centre of mass on the samples' curve), and the pose a rig
    was given, live or baked, took the root from before it (a trot jump's root 0.73 mm from the
    motion's at 24 fps and 0.83 at 120, its planted paws 0.86 mm)."""
    course = prepare(parse_course({"gait": "trot", "duration": 5.0, "fps": fps,
                                   "keys": [{"time": 2.0, "jump": {"flight": 0.45}}]}))
    fresh = Simulation(course)
    posed = pose_arrays(None, fresh, np.arange(fresh.frame_count))
    motion = Simulation(course).run()
    basis = np.linalg.inv(fresh.skeleton.rest[0]) @ motion["root"]
    np.testing.assert_allclose(posed.locations[:, 0], basis[:, :3, 3], atol=1e-9, rtol=0)
    np.testing.assert_allclose(quaternion_matrix(posed.rotations[:, 0]), basis[:, :3, :3], atol=1e-9, rtol=0)


@pytest.mark.parametrize("gait", ["walk", "trot", "gallop"])
def test_a_frame_a_hair_off_a_sample_is_posed_as_the_sample(gait):
    """At a frame rate a hair below the engine's, each frame falls just before a sample (up to
    4e-5 s): its paws are where the sample's are, less the way they move in that time (to
    0.3 mm). The frames between samples put a paw coming down onto its footprint again on top
    of the samples' own share of it, 0.5-4.6 mm from the sample."""
    rate = 120.0
    course = {"gait": gait, "duration": 2.0, "engine_rate": rate}
    on = Simulation(prepare(parse_course(dict(course, fps=rate)))).run()
    off = Simulation(prepare(parse_course(dict(course, fps=rate / (1 - 2e-5))))).run()
    n = min(len(on["time"]), len(off["time"]))
    lag = on["time"][:n] - off["time"][:n]
    speed = np.linalg.norm(np.gradient(on["paws"][:n], axis=0), axis=2) * rate
    assert (np.linalg.norm(on["paws"][:n] - off["paws"][:n], axis=2) - speed * lag[:, None]).max() < 3e-4


def test_a_state_holds_over_a_frame_only_if_it_holds_at_both_its_samples():
    on = sampling(5, 20.0, 30.0, 7)                      # frames at samples 0, 1.5, 3, 4.5, 6
    planted = np.array([True, True, False, True, True, True, False])
    np.testing.assert_array_equal(on.throughout(planted), [True, False, True, True, False])
    np.testing.assert_array_equal(on.states(planted), planted[[0, 2, 3, 4, 6]])
    np.testing.assert_array_equal(on.around()[:, -1], [5, 6, 6, 6])    # the last sample repeated


@pytest.mark.parametrize("fps, duration", [(24, 249 / 24), (60, 301 / 60), (240, 2.02), (8, 21 / 8)])
def test_the_first_and_last_frames_move_at_the_courses_pace(fps, duration):
    """A course whose end falls between two samples runs the engine to the sample after it, so
    its last frames are posed at their own times (they stood still on the last sample before);
    and past its first and last samples the cubic goes on as the course was going, so the first
    and last steps keep their speed (they were halved)."""
    simulation = Simulation(prepare(parse_course({"gait": "trot", "duration": duration, "fps": fps})))
    assert simulation.engine.time[-1] >= simulation.time[-1] - 1e-9
    steps = np.linalg.norm(np.diff(simulation.run()["root"][:, :2, 3], axis=0), axis=1)
    middle = np.median(steps)
    assert steps[:3].min() > 0.8 * middle and steps[-3:].min() > 0.8 * middle, (steps[:3], steps[-3:], middle)


def test_a_control_given_again_per_frame_or_per_sample_replaces_the_first():
    course = parse_course({"gait": "trot", "duration": 2.0, "fps": 24})
    samples = np.full(course.engine_sample_count, 1.2)
    again = with_tracks(with_tracks(course, at_samples=True, alpha=samples), alpha=np.full(course.frame_count, 0.8))
    assert "alpha" not in again.sample_tracks and again.controls()[1][0] == 0.8
    np.testing.assert_allclose(again.at_engine_rate().controls()[1], 0.8)
    back = with_tracks(again, at_samples=True, alpha=samples)
    assert "alpha" not in back.tracks
    np.testing.assert_allclose(back.at_engine_rate().controls()[1], 1.2)


def test_the_take_off_read_out_is_the_same_at_any_frame_rate():
    from dog_gait.core.readouts import readouts

    course = {"gait": "trot", "duration": 10.0, "hurdles": [{"distance": 8.0, "height": 0.35}]}
    figures = []
    for fps in (8, 24, 25, 30, 60):
        simulation = Simulation(prepare(parse_course({**course, "fps": fps})))
        figures.append(readouts(simulation, int(1.0 * fps), [("bar", 8.0)])["takeoff"])
    np.testing.assert_allclose(figures, figures[3], atol=1e-9)
