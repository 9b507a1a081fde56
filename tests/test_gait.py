"""Gait functions, the three control parameters and the gait data against the literature."""

import math
import re

import numpy as np
import pytest
import tomllib
from hypothesis import given, settings
from hypothesis import strategies as st
from scipy.signal import find_peaks

from dog_gait.core.gait import (
    GaitError, GaitFunction, PeriodicFunction, choose_gait, load_gait, load_gaits, soft_limit,
    stance_schedule)
from dog_gait.core.joints import JointTrack
from dog_gait.core.names import PAW_ORDER
from dog_gait.core.rigspec import load_rig
from dog_gait.core.skeleton import Skeleton, euler_xyz_matrix

FPS = 30.0


@pytest.fixture(scope="module")
def rig():
    return load_rig("labrador")


@pytest.fixture(scope="module")
def gaits(rig):
    return load_gaits(rig)


@pytest.fixture(scope="module")
def track(rig, gaits):
    return JointTrack(rig, gaits)


# --- sampling-theorem reconstruction --------------------------------------------------------

@settings(max_examples=30, deadline=None)
@given(st.integers(20, 40), st.integers(0, 2**32 - 1))
def test_reconstruction_is_exact_band_limited_and_differentiable(n, seed):
    samples = np.random.default_rng(seed).normal(size=(n, 3))
    f = PeriodicFunction(samples)
    np.testing.assert_allclose(f(np.arange(n) / n), samples, atol=1e-10)
    fine = 8 * n
    spectrum = np.fft.rfft(f(np.arange(fine) / fine), axis=0) / fine
    assert np.abs(spectrum[n // 2 + 1:]).max() < 1e-10          # nothing above Nyquist
    phase = np.random.default_rng(seed + 1).random(50)
    h = 1e-6
    numeric = (f(phase + h) - f(phase - h)) / (2 * h)
    np.testing.assert_allclose(f.derivative(phase), numeric, rtol=1e-5, atol=1e-5)


def test_jump_postures_do_not_ring(gaits, rig):
    jump = gaits["jump"]
    f = GaitFunction(jump, rig)
    values = f.raw(np.linspace(0, 1, 2001))
    for c in range(values.shape[1]):
        for k in range(len(jump.knots) - 1):
            inside = (np.linspace(0, 1, 2001) >= jump.knots[k]) & (np.linspace(0, 1, 2001) <= jump.knots[k + 1])
            low, high = sorted(jump.samples[k:k + 2, c])
            assert values[inside, c].min() >= low - 1e-12 and values[inside, c].max() <= high + 1e-12


# --- control 1 and 2 ---------------------------------------------------------------------------

def _steady(track, gait, alpha, period, turn, frames=300):
    return track.evaluate([gait] * frames, [alpha] * frames, [period] * frames, [turn] * frames, FPS)


@pytest.mark.parametrize("gait", ["walk", "trot", "pace", "gallop"])
def test_period_rescales_time_exactly(track, gaits, rig, gait):
    data_period, new_period = gaits[gait].period, gaits[gait].period * 1.3
    motion = _steady(track, gait, 1.0, new_period, 0.0)
    t = np.arange(300) / FPS
    f = GaitFunction(gaits[gait], rig)
    # Farg2(t) = Farg(t T / T2), with Farg(t) = samples read at phase t / T.
    expected = f.raw((t * data_period / new_period) / data_period)
    got = motion.angles[:, gaits[gait].channel_bone, gaits[gait].channel_axis]
    np.testing.assert_allclose(got, expected, atol=1e-9)


@pytest.mark.parametrize("gait", ["walk", "trot", "pace", "gallop"])
def test_alpha_one_is_the_identity_and_motion_is_linear_in_alpha(gaits, rig, gait):
    f = GaitFunction(gaits[gait], rig)
    phase = np.linspace(0, 1, 97)
    np.testing.assert_allclose(f.angles(phase, 1.0), f.raw(phase), atol=1e-12)
    a, b = f.unclamped(phase, 0.6), f.unclamped(phase, 1.4)
    np.testing.assert_allclose(f.unclamped(phase, 1.0), 0.5 * (a + b), atol=1e-12)
    np.testing.assert_allclose(f.unclamped(phase, 1.2) - f.unclamped(phase, 1.0),
                               0.5 * (f.unclamped(phase, 1.4) - f.unclamped(phase, 1.0)), atol=1e-12)


@pytest.mark.parametrize("gait", ["walk", "trot", "pace", "gallop", "jump"])
@pytest.mark.parametrize("alpha", [0.5, 0.75, 1.25, 1.5])
def test_joints_stay_within_the_rig_limits(gaits, rig, gait, alpha):
    f = GaitFunction(gaits[gait], rig)
    angles = f.angles(np.linspace(0, 1, 501), alpha)
    assert np.all(angles >= f.low) and np.all(angles <= f.high)


def test_soft_limit_is_smooth_and_bounded():
    change = np.linspace(-3, 3, 6001)
    out = soft_limit(np.zeros_like(change), change, -1.0, 0.5)
    assert out.min() > -1.0 and out.max() < 0.5
    slope = np.diff(out) / np.diff(change)
    assert np.all(slope > 0) and np.abs(np.diff(slope)).max() < 1e-2     # no kink
    np.testing.assert_allclose(soft_limit(np.array([0.2]), np.array([0.0]), -1.0, 0.5), [0.2])


def _largest_step(motion):
    values = np.concatenate([motion.angles.reshape(len(motion.angles), -1), motion.yaw], axis=1)
    return np.abs(np.diff(values, axis=0)).max(axis=1)      # (F - 1,): the largest joint change


CHANGES = {
    "period up": dict(period=(0.50, 0.65)), "period down": dict(period=(0.60, 0.42)),
    "alpha up": dict(alpha=(1.0, 1.4)), "alpha down": dict(alpha=(1.4, 0.7)),
    "turn on": dict(turn=(0.0, 25.0)), "turn off": dict(turn=(25.0, 0.0)),
    "turn reversed": dict(turn=(-20.0, 20.0)),
}


@pytest.mark.parametrize("case", sorted(CHANGES))
@pytest.mark.parametrize("switch", [100, 107, 113])
def test_mid_cycle_changes_cause_no_jump(track, case, switch):
    controls = {"alpha": (1.0, 1.0), "period": (0.5, 0.5), "turn": (0.0, 0.0)} | CHANGES[case]
    frames = 600
    per_frame = {k: np.where(np.arange(frames) < switch, v[0], v[1]) for k, v in controls.items()}
    motion = track.evaluate(["trot"] * frames, per_frame["alpha"], per_frame["period"], per_frame["turn"], FPS)
    steps = _largest_step(motion)
    around = steps[switch - 1: switch + 30].max()   # from the step into the switch frame on
    elsewhere = steps[switch + 60:].max()          # the new setting, well after the switch
    assert around <= elsewhere + 1e-12, (case, around, elsewhere)


@pytest.mark.parametrize("old,new", [("walk", "trot"), ("trot", "gallop"), ("gallop", "trot"), ("trot", "pace")])
def test_gait_change_blends_without_a_jump(track, gaits, old, new):
    frames, switch = 400, 150
    names = [old] * switch + [new] * (frames - switch)
    period = [gaits[old].period] * switch + [gaits[new].period] * (frames - switch)
    motion = track.evaluate(names, [1.0] * frames, period, [0.0] * frames, FPS)
    steps = _largest_step(motion)
    normal = max(steps[20:switch - 5].max(), steps[switch + 80:].max())
    assert steps[switch - 5: switch + 80].max() <= normal + 1e-12
    assert np.isfinite(motion.angles).all()


# --- stance schedule and the gait data against the literature ----------------------------------

@pytest.mark.parametrize("gait", ["walk", "trot", "pace", "gallop"])
def test_footfall_is_what_the_file_declares_and_within_the_literature(gaits, gait):
    g = gaits[gait]
    literature = tomllib.loads(g.path.read_text())["literature"]
    phase = np.arange(20000) / 20000
    stance, _ = stance_schedule(phase, g.offsets, g.duty)
    touchdown = [phase[np.flatnonzero(stance[:, k] & ~np.roll(stance[:, k], 1))[0]] for k in range(4)]
    np.testing.assert_allclose(stance.mean(axis=0), g.duty, atol=1e-3)
    np.testing.assert_allclose(touchdown, g.offsets, atol=1e-3)
    low, high = literature["duty"]
    assert np.all((g.duty >= low) & (g.duty <= high))
    for paw, (low, high) in literature.get("phase", {}).items():
        value = g.offsets[PAW_ORDER.index(paw)]
        value = value - 1.0 if value > high and low < 0 else value
        assert low <= value <= high, (gait, paw, value)
    if "order" in literature:
        order = sorted(PAW_ORDER, key=lambda p: (g.offsets[PAW_ORDER.index(p)] - g.offsets[PAW_ORDER.index(literature["order"][0])]) % 1.0)
        assert order == literature["order"]
    if "frequency" in literature:
        low, high = literature["frequency"]
        assert low <= 1.0 / g.period <= high


def _extension_peaks(rig, gait, bone):
    joint, rest, sign = rig.anatomical[bone]
    f = GaitFunction(gait, rig)
    angle = np.degrees(rest + sign * f.raw(np.arange(720) / 720)[:, gait.channel_names.index(f"{bone}.x")])
    start = np.argmin(angle)
    cycle = np.r_[np.roll(angle, -start), angle[start]]
    return len(find_peaks(cycle, prominence=2.0)[0])


# Allen, DeCamp, Braden, Balms 1994: two extension peaks per trot stride for elbow, stifle and
# tarsus, one for carpus, shoulder and hip.
TROT_PEAKS = {"radius": 2, "tibia": 2, "metatarsus": 2, "metacarpus": 1, "humerus": 1, "femur": 1}


@pytest.mark.parametrize("bone", sorted(TROT_PEAKS))
@pytest.mark.parametrize("side", ["L", "R"])
def test_trot_extension_peaks_match_the_literature(rig, gaits, bone, side):
    assert _extension_peaks(rig, gaits["trot"], f"{bone}.{side}") == TROT_PEAKS[bone]


def test_jump_flexes_stifle_and_hock_in_flight_and_extends_the_carpus_at_landing(rig, gaits):
    jump = gaits["jump"]
    f = GaitFunction(jump, rig)
    u = np.linspace(0, 1, 1001)
    raw = f.raw(u)

    def anatomical(bone):
        joint, rest, sign = rig.anatomical[bone]
        return np.degrees(rest + sign * raw[:, jump.channel_names.index(f"{bone}.x")])

    flight = (u >= jump.phases["flight"][0]) & (u <= jump.phases["flight"][1])
    landing = (u >= jump.phases["landing"][0])
    for bone in ("tibia.L", "metatarsus.L", "tibia.R", "metatarsus.R"):
        assert flight[np.argmin(anatomical(bone))], bone
    assert anatomical("tibia.L").min() == pytest.approx(57, abs=2)      # police German Shepherds
    assert anatomical("metatarsus.L").min() == pytest.approx(55, abs=2)
    for bone in ("metacarpus.L", "metacarpus.R"):
        assert landing[np.argmax(anatomical(bone))], bone


def test_choose_gait_by_froude_number(gaits):
    hip = 0.52
    assert choose_gait(0.8, hip, gaits) == "walk"
    assert choose_gait(2.0, hip, gaits) == "trot"
    assert choose_gait(5.0, hip, gaits) == "gallop"
    fr = 1.3 * 9.81 * hip
    assert choose_gait(math.sqrt(fr) - 0.01, hip, gaits) == "trot"
    assert choose_gait(math.sqrt(fr) + 0.01, hip, gaits) == "gallop"


def test_leg_twist_turns_each_leg_in_its_own_phase(track):
    motion = _steady(track, "trot", 1.0, 0.5, 20.0)
    yaw, stance = motion.yaw, motion.stance
    planted = np.diff(yaw, axis=0)[stance[1:] & stance[:-1]]
    assert np.all(planted < 0)                            # untwisting while planted turns the body
    assert not np.allclose(yaw[:, 0], yaw[:, 1])          # diagonal legs differ in phase
    np.testing.assert_allclose(yaw[:, 0], yaw[:, 3], atol=1e-12)   # LF with RH (a diagonal pair)


# --- malformed gait files ----------------------------------------------------------------------

BAD_GAITS = {
    "unknown bone": (lambda t: t.replace('"tibia.L.x"', '"tibbia.L.x"'), "joint 'tibbia.L.x': unknown bone 'tibbia.L'"),
    "bad axis": (lambda t: t.replace('"tibia.L.x"', '"tibia.L.w"'), "joint 'tibia.L.w': name must be '<bone>.<axis>'"),
    "too few samples": (lambda t: t.replace('"tibia.L.x" = [', '"tibia.L.x" = [1.0, 2.0] # ['), "has 2 samples; a cyclic gait has 20 to 1000"),
    "ragged": (lambda t: t.replace('"tibia.L.x" = [', '"tibia.L.x" = [0.0, '), "joint 'tibia.L.x': has 25 samples, the other joints have 24"),
    "outside limits": (lambda t: re.sub(r'"tibia.L.x" = \[[-\d.]+', '"tibia.L.x" = [150.0', t),
                       "joint 'tibia.L.x': angles"),
    "missing paw": (lambda t: t.replace("RH = { phase", "XX = { phase"), "footfall 'RH': missing"),
    "bad duty": (lambda t: t.replace("LF = { phase = 0.50, duty = 0.40 }", "LF = { phase = 0.50, duty = 1.40 }"),
                 "footfall 'LF': field 'duty' = 1.4 is outside [0.05, 0.95]"),
    "not a number": (lambda t: t.replace('"tibia.L.x" = [', '"tibia.L.x" = ["a", '), "joint 'tibia.L.x': must be a list of numbers"),
    "period outside range": (lambda t: t.replace("period = 0.5  #", "period = 0.9  #"), "field 'period' = 0.9 is outside its period_range"),
}


@pytest.mark.parametrize("case", sorted(BAD_GAITS))
def test_bad_gait_file_gives_one_clear_line(tmp_path, rig, gaits, case):
    mutate, expected = BAD_GAITS[case]
    path = tmp_path / "trot.toml"
    path.write_text(mutate(gaits["trot"].path.read_text()))
    with pytest.raises(GaitError) as caught:
        load_gait(path, rig)
    message = str(caught.value)
    assert "\n" not in message and message.startswith(str(path))
    assert expected in message, message


# Fischer & Lilje 2011: the scapula moves parallel to the forearm and the femur parallel to the
# metatarsus. The hind chain is solved with it strictly; the forelimb keeps it as a preference so
# that the shoulder can keep its single trot extension peak (see tools/generate_gaits.py).
PANTOGRAPH = {"fore": ("scapula", "radius", 12.0), "hind": ("femur", "metatarsus", 0.5)}


@pytest.mark.parametrize("limb", sorted(PANTOGRAPH))
@pytest.mark.parametrize("gait", ["walk", "trot", "pace", "gallop"])
@pytest.mark.parametrize("side", ["L", "R"])
def test_pantograph_keeps_the_upper_segment_parallel_to_the_lower(rig, gaits, gait, limb, side):
    """Measured on the posed skeleton, so that the spine's own motion, which carries the
    shoulders, is part of it."""
    upper, lower, bound = PANTOGRAPH[limb]
    g = gaits[gait]
    skeleton = Skeleton(rig)
    angles = np.zeros((len(g.samples), rig.bone_count, 3))
    angles[:, g.channel_bone, g.channel_axis] = g.samples
    world = skeleton.forward(euler_xyz_matrix(angles), np.broadcast_to(skeleton.rest_root(), (len(angles), 4, 4)))

    def swing(bone):
        """The bone's sagittal inclination from its rest inclination, degrees."""
        j = rig.index(f"{bone}.{side}")
        posed, rest = world[:, j, :3, 1], skeleton.rest[j, :3, 1]
        return np.degrees(np.arctan2(posed[:, 1], -posed[:, 2]) - np.arctan2(rest[1], -rest[2]))

    a, b = swing(upper), swing(lower)
    assert np.max(np.abs(a - b)) <= bound
    assert np.corrcoef(a, b)[0, 1] >= 0.95
    assert np.ptp(a) >= 4 * bound
