"""Controls given per frame, as a keyframed Blender slider gives them: ramps eased between keys,
values that change on every frame, steps and noise (issue 17)."""

import numpy as np
import pytest
from hypothesis import HealthCheck, given, settings
from hypothesis import strategies as st

from dog_gait.core.course import parse_course, with_tracks
from dog_gait.core.prepare import prepare
from dog_gait.core.simulation import Simulation
from dog_gait.core.tables import jump_size
from support import assert_planted_paws_hold, examples
from test_simulation import courses


def ground_path(motion) -> float:
    """m the centre of mass travels over the ground."""
    return float(np.linalg.norm(np.diff(motion["com"][:, :2], axis=0), axis=1).sum())


def run_tracked(course, **tracks):
    return Simulation(prepare(with_tracks(course, **tracks))).run()


def test_the_issues_alpha_ramp_travels_as_far_as_the_dog_runs():
    """The report: keys 1.0 and 1.13, 199 frames apart, eased between: 0.08 m in 12.5 s."""
    course = parse_course({"rig": "labrador", "fps": 24, "duration": 12.5, "gait": "trot", "alpha": 1.0,
                           "period": 0.5})
    ramp = np.interp(np.arange(course.frame_count), [0, 199], [1.0, 1.13])
    motion = run_tracked(course, alpha=ramp)
    assert ground_path(motion) > 24.0
    assert_planted_paws_hold(motion)


# Each setting ramped from one value to another: slowly (eased keys 200 frames apart), in half a
# stride (keys a few frames apart), and changing on every frame of the course (a driver's sine).
RAMPS = {"alpha": (0.85, 1.3), "turn": (0.0, 20.0), "period": (0.42, 0.62)}


def ramp(kind, low, high, frames, fps):
    f = np.arange(frames)
    if kind == "slow":
        return np.interp(f, [fps, fps + 200], [low, high])
    if kind == "fast":
        return np.interp(f, [2 * fps, 2 * fps + 0.25 * fps], [low, high])
    return low + (high - low) * 0.5 * (1.0 - np.cos(2.0 * np.pi * f / (3.0 * fps)))


# `make test-core` ramps at 24 fps only; `make test` at 60 fps too.
@pytest.mark.parametrize("fps", [24, pytest.param(60, marks=pytest.mark.slow)])
@pytest.mark.parametrize("kind", ["slow", "fast", "every frame"])
@pytest.mark.parametrize("name", sorted(RAMPS))
def test_a_ramped_setting_runs_between_its_two_ends(name, kind, fps):
    """A setting that moves from one value to another gives a run between the runs at either
    value held, with its paws holding."""
    course = parse_course({"gait": "trot", "duration": 10.0, "fps": fps})
    low, high = RAMPS[name]
    track = ramp(kind, low, high, course.frame_count, fps)
    motion = run_tracked(course, **{name: track})
    ends = [ground_path(run_tracked(course, **{name: np.full(course.frame_count, v)})) for v in (low, high)]
    assert 0.97 * min(ends) <= ground_path(motion) <= 1.03 * max(ends), (ground_path(motion), ends)
    assert_planted_paws_hold(motion)
    if name == "turn":
        # It turns as far as its mean turn, held, would.
        steady = run_tracked(course, turn=np.full(course.frame_count, high))["heading"][-1] * track.mean() / high
        assert abs(motion["heading"][-1] - steady) <= 0.1 * steady, (motion["heading"][-1], steady)


def test_a_ramp_is_followed_exactly_and_a_step_is_rate_limited():
    """Where a slider eases between keys the joints follow the controls as given; where it steps
    the motion is limited to the new setting's own per-frame changes, as before."""
    course = parse_course({"gait": "trot", "duration": 8.0, "fps": 30})
    F = course.frame_count
    smooth = Simulation(prepare(with_tracks(course, alpha=np.interp(np.arange(F), [30, 150], [1.0, 1.3]))))
    track = smooth.track
    gait, alpha, period, turn, _ = smooth.course.controls()
    exact = track._steady("trot", smooth.engine.joints.phase, alpha, turn)[0]
    np.testing.assert_allclose(smooth.engine.joints.angles, exact, atol=1e-12)
    stepped = Simulation(prepare(with_tracks(course, alpha=np.where(np.arange(F) < 100, 1.0, 1.4))))
    values = np.concatenate([stepped.engine.joints.angles.reshape(F, -1), stepped.engine.joints.yaw], axis=1)
    steps = np.abs(np.diff(values, axis=0)).max(axis=1)
    assert steps[99:130].max() <= steps[160:].max() + 1e-12


@st.composite
def tracked_courses(draw):
    """A random course and a track of each control over it: smooth (eased keys), stepped
    (constant keys), or noisy (a value per frame around a level), inside the ranges."""
    course = parse_course(draw(courses()))
    F = course.frame_count
    gait = course.controls()[0]
    low = np.array([course.gaits[g].period_range[0] for g in gait])
    high = np.array([course.gaits[g].period_range[1] for g in gait])
    frames = np.arange(F)
    tracks = {}
    for name, (lo, hi) in (("alpha", (0.6, 1.4)), ("turn", (-30.0, 30.0)), ("period", (0.0, 1.0))):
        kind = draw(st.sampled_from(["none", "smooth", "stepped", "noisy"]))
        if kind == "none":
            continue
        keys = sorted(draw(st.lists(st.integers(0, F - 1), min_size=2, max_size=6, unique=True)))
        values = draw(st.lists(st.floats(lo, hi), min_size=len(keys), max_size=len(keys)))
        if kind == "smooth":
            # Blender's automatic Bezier keys ease in and out: smoothstep between the values.
            at = np.clip(np.searchsorted(keys, frames, side="right") - 1, 0, len(keys) - 2)
            u = np.clip((frames - np.take(keys, at)) / np.diff(keys)[at], 0.0, 1.0)
            u = u * u * (3.0 - 2.0 * u)
            track = np.take(values, at) + u * (np.take(values, at + 1) - np.take(values, at))
        elif kind == "stepped":
            track = np.take(values, np.clip(np.searchsorted(keys, frames, side="right") - 1, 0, None))
        else:
            spread = 0.03 * (hi - lo)
            seed = draw(st.integers(0, 2 ** 32 - 1))
            track = np.clip(values[0] + spread * np.random.default_rng(seed).standard_normal(F), lo, hi)
        tracks[name] = low + track * (high - low) if name == "period" else track
    return course, tracks


@settings(max_examples=examples(30), deadline=None, derandomize=True, suppress_health_check=[HealthCheck.too_slow])
@given(tracked_courses())
def test_any_control_tracks_travel_hold_their_paws_and_fly_ballistically(case):
    course, tracks = case
    motion = run_tracked(course, **tracks)
    figures = assert_planted_paws_hold(motion)
    assert figures["flight_com_error_mm"] <= 1.0
    assert np.isfinite(motion["com"]).all() and np.isfinite(motion["rotations"]).all()
    # As far as the mean of each control, held, takes it (a period track at its mean place in
    # the range of the gait in effect).
    gait = course.controls()[0]
    means = {}
    for name, track in tracks.items():
        if name == "period":
            low = np.array([course.gaits[g].period_range[0] for g in gait])
            high = np.array([course.gaits[g].period_range[1] for g in gait])
            means[name] = low + np.mean((track - low) / (high - low)) * (high - low)
        else:
            means[name] = np.full(course.frame_count, np.mean(track))
    steady = run_tracked(course, **means)
    assert ground_path(motion) >= 0.8 * ground_path(steady), (ground_path(motion), ground_path(steady))


def test_a_sized_jump_in_a_tracked_course_is_sized_from_its_keys_approach():
    """A jump sized by height in a course whose alpha is a track: its table is the one its first
    flight came from, the approach its keys set (the tracks once reached the table's own 4 s
    runs and broke them: a shape mismatch)."""
    course = parse_course({"gait": "trot", "duration": 6, "keys": [{"time": 2.0, "jump": {"height": 0.6}}]})
    course = with_tracks(course, alpha=np.full(course.frame_count, 1.1))
    motion = Simulation(prepare(course)).run()
    assert jump_size(motion, 0)[1] == pytest.approx(0.6, rel=0.02)
    assert_planted_paws_hold(motion)
