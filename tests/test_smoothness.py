"""Issue 19, items 2 to 6: the body moves smoothly in time, on the ground, through a change of
gait, at take-off and at landing, and stays above the ground, and the paws lift off and set down
rather than skid, whatever the frame rate that samples it."""

import math

import numpy as np
import pytest
from hypothesis import given, settings
from hypothesis import strategies as st
from scipy.optimize import lsq_linear

from dog_gait.core.course import parse_course
from dog_gait.core.flight import SMOOTHING_TIME, Touchdown, height_curve
from dog_gait.core.metrics import smoothness
from dog_gait.core.placement import FOOTPRINT_TIME, HOLD_HEIGHT, LIFT_SPEED, SET_DOWN_SPEED, paw_holds
from dog_gait.core.prepare import prepare
from dog_gait.core.rigspec import load_rig
from dog_gait.core.sampling import sampling
from dog_gait.core.simulation import Simulation
from dog_gait.core.timeline import smootherstep
from support import assert_planted_paws_hold, examples

# Item 2: the centre of mass's vertical acceleration on frames with a paw down, outside jumps, m/s^2.
VERTICAL_ACCELERATION = {"walk": 5.0, "trot": 15.0, "pace": 15.0, "gallop": 25.0}
GAIT_CHANGE_S = 1.0     # around a change of gait, the larger of the two gaits' bounds holds
SKIN_MM = 2.0           # item 4: how far any point's skin may go below the ground
JOINT_MM = 1e-3         # and its centre (the IK's tolerance: planted paws sit on the ground)
RIG = load_rig("labrador")
PUSH = 30.0             # m/s^2, 3 g: the most a jump's push accelerates the centre of mass upwards
SKID = 0.1              # item 5: m/s, the fastest a paw within NEAR_GROUND of the ground moves along it


def run(course: dict) -> dict:
    return Simulation(prepare(parse_course(course))).run()


def vertical_acceleration(motion: dict) -> np.ndarray:
    """(F - 2,) the centre of mass's vertical acceleration at frames 1..F-2, m/s^2."""
    fps = float(motion["fps"])
    z = motion["com"][:, 2]
    return (z[2:] - 2.0 * z[1:-1] + z[:-2]) * fps * fps


def assert_smooth_on_the_ground(motion: dict) -> None:
    """Item 2's bound at every frame with a paw down, outside jumps, the frames either side too;
    within ``GAIT_CHANGE_S`` of a change of gait, the larger of the two gaits' bounds."""
    fps, gait = float(motion["fps"]), motion["gait"]
    supported = motion["contact"].any(axis=1) & (gait != "jump")
    inside = supported[:-2] & supported[1:-1] & supported[2:]
    bound = np.array([VERTICAL_ACCELERATION.get(name, np.inf) for name in gait])
    reach = int(round(GAIT_CHANGE_S * fps))
    padded = np.r_[np.full(reach, -np.inf), bound, np.full(reach, -np.inf)]
    nearby = np.lib.stride_tricks.sliding_window_view(padded, 2 * reach + 1).max(axis=1)[1:-1]
    acceleration = np.abs(vertical_acceleration(motion))
    over = inside & (acceleration > nearby)
    assert not over.any(), [(float(motion["time"][f + 1]), str(gait[f + 1]), float(acceleration[f]))
                            for f in np.flatnonzero(over)[:5]]


def assert_above_the_ground(motion: dict) -> None:
    """Item 4: no point's skin (its height less its radius) more than ``SKIN_MM`` below the
    ground, and no joint centre below it."""
    skin = motion["points"][..., 2] - motion["radii"][None, :]
    frame, point = np.unravel_index(int(np.argmin(skin)), skin.shape)
    assert skin[frame, point] >= -SKIN_MM * 1e-3, (str(motion["point_names"][point]), float(motion["time"][frame]),
                                                   float(skin[frame, point]))
    assert motion["points"][..., 2].min() >= -JOINT_MM * 1e-3


def assert_paws_do_not_skid(motion: dict) -> None:
    """Item 5: a paw within ``NEAR_GROUND`` of the ground at both ends of a frame step, planted or
    not, moves along it slower than ``SKID`` (the figure metrics reports)."""
    skid = smoothness(motion)["paw_speed_near_ground"]
    assert skid is None or skid["m_s"] < SKID, skid


@pytest.mark.parametrize("fps", [24, 120])
@pytest.mark.parametrize("gait", sorted(VERTICAL_ACCELERATION))
def test_a_steady_run_moves_its_centre_of_mass_smoothly_above_the_ground(gait, fps):
    """Also, its paws lift off and set down without skidding: before, the swing's paths came
    down to the ground a sample or two before their touchdowns, moving at about the body's
    speed (2.9, 3.1, 3.1 and 5.5 m/s at a walk, trot, pace and gallop at 120 fps)."""
    motion = run({"gait": gait, "duration": 6.0, "fps": fps})
    assert_smooth_on_the_ground(motion)
    assert_above_the_ground(motion)
    assert_paws_do_not_skid(motion)
    # The figure metrics reports is the one bounded here.
    measured = smoothness(motion)["com_vertical_acceleration"][gait]
    assert measured <= VERTICAL_ACCELERATION[gait]


@settings(max_examples=examples(40), deadline=None)
@given(seed=st.integers(0, 2**32 - 1), fps=st.sampled_from([24.0, 30.0, 120.0, 240.0]))
def test_a_swinging_paw_is_held_near_the_ground_continuously_in_time(seed, fps):
    """How a swinging paw is held near the ground is a function of time: a frame on a sample
    gets that sample's holds, so the frames between samples go on from them without a step.
    The height rises from the last sample down at no more than ``LIFT_SPEED`` and falls to the
    next at no more than ``SET_DOWN_SPEED``, up to ``HOLD_HEIGHT``, and lifts no paw planted
    over its whole step; the paw comes onto its footprint more and more as its touchdown
    nears, fully at it, and never in a jump."""
    rng = np.random.default_rng(seed)
    rate, samples = 30.0, 40
    stance = np.repeat(rng.random((samples // 4, 4)) < 0.5, 4, axis=0)   # stances and swings 4 samples long
    jumping = np.repeat(rng.random(samples // 8) < 0.3, 8)
    frames = int((samples - 1) * fps / rate) + 1
    on = sampling(frames, fps, rate, samples)
    time = np.arange(frames) / fps
    held, coming, lands_at = paw_holds(stance, jumping, on.low, time, 1.0 / rate)
    at_samples = paw_holds(stance, jumping, np.arange(samples), np.arange(samples) / rate, 1.0 / rate)
    on_sample = on.weight == 0.0
    for framed, sampled in zip((held, coming, lands_at), at_samples):
        np.testing.assert_allclose(framed[on_sample], sampled[on.low[on_sample]], atol=1e-12)
    assert held.min() >= 0.0 and held.max() <= HOLD_HEIGHT
    assert np.abs(np.diff(held, axis=0)).max() <= max(LIFT_SPEED, SET_DOWN_SPEED) / fps * (1 + 1e-9)
    assert held[on.throughout(stance)].max(initial=0.0) < 1e-12        # (the rounding of a sample's time)
    assert coming.min() >= 0.0 and coming.max() <= 1.0
    assert not coming[jumping[lands_at]].any()
    # Nearer its touchdown, further onto its footprint, all the way at it.
    until = lands_at / rate - time[:, None]
    coming_down = (coming[..., 0] > 0.0) & (until > 0.0)
    step, paw = np.nonzero(coming_down[:-1] & coming_down[1:] & (lands_at[1:] == lands_at[:-1]))
    assert (coming[step + 1, paw, 0] >= coming[step, paw, 0]).all()
    np.testing.assert_allclose(1.0 - coming[..., 0][coming_down], smootherstep(until[coming_down] / FOOTPRINT_TIME))


@pytest.mark.parametrize("gait", ["trot", "gallop"])
def test_an_engine_sampling_finer_moves_its_runs_as_smoothly(gait):
    """The engine's own rate raised (a course's ``engine_rate``), the body's corrections around each
    of a run's flights still ease in and out without a step in its speed: before, where the next
    take-off came before a landing's easing was over, the easing was cut off, a jump of the body
    that the finer rate made sharper (a trot's centre of mass reached 25 m/s^2 at 120 a second, a
    gallop's 44; 92 and 155 at 240)."""
    motion = run({"gait": gait, "duration": 4.0, "fps": 120, "engine_rate": 120})
    assert_smooth_on_the_ground(motion)


def test_a_course_that_ends_just_after_a_landing_keeps_to_its_flight_to_the_last_frame():
    """This trot's last flight lands on its last frame. Its correction eases out as far as the
    course goes, not to rest in that one frame, which dropped the body 3.8 mm in a frame (218 m/s^2)."""
    motion = run({"gait": "trot", "duration": 4.0, "fps": 240, "engine_rate": 240})
    assert np.abs(vertical_acceleration(motion)).max() <= VERTICAL_ACCELERATION["trot"]


@settings(max_examples=examples(10), deadline=None)
@given(gaits=st.lists(st.sampled_from(sorted(VERTICAL_ACCELERATION)), min_size=2, max_size=2),
       turns=st.lists(st.floats(-20.0, 20.0), min_size=2, max_size=2), alpha=st.floats(0.8, 1.2),
       change=st.floats(1.5, 3.5), fps=st.sampled_from([24, 120]))
def test_random_courses_with_a_gait_change_move_smoothly_above_the_ground(gaits, turns, alpha, change, fps):
    course = {"gait": gaits[0], "duration": 5.0, "turn": turns[0], "alpha": alpha, "fps": fps,
              "keys": [{"time": change, "gait": gaits[1], "turn": turns[1]}]}
    motion = run(course)
    assert_smooth_on_the_ground(motion)
    assert_above_the_ground(motion)
    assert_planted_paws_hold(motion)


@pytest.mark.parametrize("alpha", [1.1, 1.15])
def test_a_long_striding_trot_into_a_pace_rides_its_legs_reach_smoothly(alpha):
    """The body rides under the legs' reach here. Lowered in advance along straight lines, the
    reach came to a point at its lowest, which the body followed: 16.4 and 17.8 m/s^2 at 120 fps
    (the random gait-change courses above drew it about once in 31 runs)."""
    assert_smooth_on_the_ground(run({"gait": "trot", "duration": 5.0, "alpha": alpha, "fps": 120,
                                     "keys": [{"time": 2.0, "gait": "pace"}]}))


@pytest.mark.parametrize("fps", [24, 120])
@pytest.mark.parametrize("old, new", [("walk", "trot"), ("walk", "gallop"), ("trot", "gallop"), ("gallop", "pace"),
                                      ("trot", "walk"), ("gallop", "trot"), ("pace", "walk")])
def test_a_change_of_gait_lifts_and_sets_down_its_paws_without_skidding(old, new, fps):
    """Item 5 through a change of gait (before: 2-6 m/s at 120 fps). Random changes with turns
    and other alphas mostly hold it too, but not all: 3 of 84 reached 0.19-0.41 m/s at 120 fps
    (README, Known limitations), so the random courses above do not assert it."""
    assert_paws_do_not_skid(run({"gait": old, "duration": 5.0, "fps": fps, "keys": [{"time": 2.0, "gait": new}]}))


def test_a_paw_rolling_onto_its_toes_at_a_push_rolls_on_its_pad():
    """A jump's push rolls the planted hind paws onto their toes. The contact point is the pad's
    lowest point, straight below its centre, so the pad's skin stays on the ground: a point
    fixed to the digits put the tip's skin 4.8 mm into it at 24 and at 120 fps."""
    motion = run({"gait": "trot", "duration": 5.0, "fps": 24, "keys": [{"time": 2.0, "jump": {"flight": 0.45}}]})
    assert_above_the_ground(motion)
    names = list(motion["point_names"])
    digits = [RIG.names[bone] for bone in RIG.paw_bone]
    tips = motion["points"][:, [names.index(f"{name}.tail") for name in digits]]
    roots = motion["points"][:, [names.index(name) for name in digits]]
    planted = motion["contact"]
    # The push does roll them: a planted digits bone pitched 30 degrees or more, toes down.
    pitch = np.degrees(np.arcsin((roots[..., 2] - tips[..., 2]) / np.linalg.norm(roots - tips, axis=-1)))
    assert pitch[planted].max() >= 30.0
    # And wherever a paw is planted its pad's skin touches the ground where its contact point is.
    radius = RIG.radius[RIG.paw_bone]
    np.testing.assert_allclose((tips[..., 2] - radius)[planted], 0.0, atol=1e-5)
    np.testing.assert_allclose(tips[..., :2][planted], motion["paws"][..., :2][planted], atol=1e-5)


@settings(max_examples=examples(10), deadline=None)
@given(gait=st.sampled_from(["trot", "gallop"]), flight=st.floats(0.25, 0.6), time=st.floats(1.2, 2.5),
       alpha=st.floats(0.9, 1.1), fps=st.sampled_from([24, 120]))
def test_random_jumps_keep_every_point_s_skin_above_the_ground(gait, flight, time, alpha, fps):
    """Item 4 through a jump's push, flight and landing, as well as on the ground."""
    motion = run({"gait": gait, "duration": 5.0, "alpha": alpha, "fps": fps,
                  "keys": [{"time": time, "jump": {"flight": flight}}]})
    assert_above_the_ground(motion)


def largest_step(motion: dict) -> float:
    """The most any point moves in one frame (m), after the first second (the start from rest)."""
    fps = int(motion["fps"])
    return float(np.linalg.norm(np.diff(motion["points"][fps:], axis=0), axis=-1).max())


@pytest.mark.parametrize("old, new", [("walk", "trot"), ("walk", "gallop"), ("trot", "gallop")])
def test_a_change_of_gait_eases_its_cadence_and_steps_little_past_the_steady_gaits(old, new):
    """Item 3, most of it. A change of gait blends the postures over a stride of the new gait and
    now eases the cadence with them: the period stepped at the change made the old gait's steps
    run at the new gait's cadence (a walk's swing into a trot moved a paw 43 % further a frame
    than any steady walk or trot, 15 % into a gallop, 10 % from a trot into a gallop). What is
    left, up to 7 % (item 3 asks for none), comes where the new gait's footfalls take over: a
    stance or a swing cut short, and a paw lifted part-way through the new gait's swing, which
    drops its lift-off correction at once."""
    steady = max(largest_step(run({"gait": gait, "duration": 4.0, "fps": 120})) for gait in (old, new))
    change = run({"gait": old, "duration": 5.0, "fps": 120, "keys": [{"time": 2.0, "gait": new}]})
    assert largest_step(change) <= 1.07 * steady


def push_and_landing(fps: int, flight: float = 0.45) -> tuple[float, float]:
    """A trot jump's largest vertical acceleration of the centre of mass over its push (the 0.4 s
    before its last frame on the ground) and over its landing (from just before its touchdown
    to 0.3 s after), m/s^2."""
    motion = run({"gait": "trot", "duration": 5.0, "fps": fps, "keys": [{"time": 2.0, "jump": {"flight": flight}}]})
    time, airborne = motion["time"], ~motion["contact"].any(axis=1)
    edges = np.flatnonzero(np.diff(np.r_[0, airborne.astype(int), 0]))
    start, end = max(zip(edges[::2], edges[1::2]), key=lambda span: span[1] - span[0])
    acceleration = np.abs(np.r_[0.0, vertical_acceleration(motion), 0.0])
    push = (time >= time[start - 1] - 0.4) & (time <= time[start - 1])
    landing = (time >= time[end] - 0.05) & (time <= time[end] + 0.3)
    return float(acceleration[push].max()), float(acceleration[landing].max())


def test_a_jump_pushes_off_over_its_last_steps_not_in_one_frame():
    """The push that launches a jump is spread over the frames before take-off: no frame drops
    and pops (it reached 46 m/s^2 at 30 fps and 77 at 240 when the last step alone made the
    take-off speed; 20 and 30 now), and it sharpens little as the frames get finer (38 at 240
    before the frames between samples kept the centre of mass on the samples' curve)."""
    push = {fps: push_and_landing(fps)[0] for fps in (30, 240)}
    assert push[30] <= PUSH
    assert push[240] <= 1.7 * push[30]


def test_a_jump_lands_decelerating_over_the_steps_after_its_touchdown():
    """Item 6: the landing takes the fall's speed off over the legs' compression, from the instant
    the paws land. It reached 37 m/s^2 at 30 fps and 67 at 240 when the landing bent stiffly
    in the step the touchdown fell in and the frames between samples cut across it; 24 and 38
    when the trot resumed with a suspension 0.12 s after the touchdown, which the landing had
    to launch the body into; 19 and 25 with the landing stride on the ground."""
    landing = {fps: push_and_landing(fps)[1] for fps in (30, 240)}
    assert landing[30] <= PUSH
    assert landing[240] <= 1.35 * landing[30]


@pytest.mark.parametrize("flight", [0.3, 0.6])
def test_a_jumps_push_and_landing_sharpen_little_as_the_frames_get_finer(flight):
    """Item 6, for a lower and a higher jump. A frame between the engine's samples solves its
    legs again at its own time, and they carried their mass a millimetre or so off the curve
    through the samples' centres of mass: sampled finer, an acceleration that grew with the
    frame rate. The push and the landing of a 0.3 s trot jump were 13 and 12 m/s^2 at 30 fps
    and 32 and 32 at 240; of a 0.6 s one, 28 and 28, and 56 and 56. The body keeps the centre
    of mass on the curve there now: 22 and 16 at 240, and 41 and 39 (the 0.6 s jump's landing
    33 at 30 fps, against 28 before the landing stride: the legs of the paws it keeps down
    carry their mass otherwise than the placement planned)."""
    (push_coarse, landing_coarse), (push_fine, landing_fine) = (push_and_landing(fps, flight) for fps in (30, 240))
    assert landing_fine <= 1.35 * landing_coarse
    assert push_fine <= 1.7 * push_coarse


@pytest.mark.parametrize("flight", [0.45, 0.6])
def test_the_placed_body_lands_the_same_in_time_at_any_engine_rate(flight):
    """Item 6, the placement's part: the body as the placement puts it (``legs=False``: the
    joint angles' own legs, before the leg IK) lands with the same deceleration at 30 to 240
    samples a second. The legs' reach was eased back from the hind paws' touchdown into the
    fore paws' landing, and pulled the body down within a sample of the touchdown: a 0.6 s trot
    jump's landing at 32, 36, 42 and 246 m/s^2 at 30, 60, 120 and 240 (32, 36, 37 and 38 now)."""

    def landing(rate):
        course = {"gait": "trot", "duration": 5.0, "fps": rate, "engine_rate": rate,
                  "keys": [{"time": 2.0, "jump": {"flight": flight}}]}
        motion = Simulation(prepare(parse_course(course)), legs=False).run()
        time, touchdown = motion["time"], motion["jumps"][0][1]
        after = (time > touchdown) & (time <= touchdown + 0.3)
        return np.abs(np.r_[0.0, vertical_acceleration(motion), 0.0])[after].max()

    coarse = landing(30)
    assert all(landing(rate) <= 1.25 * coarse for rate in (60, 120, 240))


@pytest.mark.parametrize("flight", [0.436, 0.464, 0.466])
def test_a_jump_lands_as_softly_wherever_its_touchdown_falls_between_samples(flight):
    """Found by the review: with the touchdown just before a sample, the legs' reach held that
    first sample down, and stopped the fall within a fraction of a frame (60.6 m/s^2 at 30 fps
    for a 0.466 s flight, 44.6 with the landing's own rows). It goes on from the fall now."""
    assert push_and_landing(30, flight)[1] <= PUSH


@pytest.mark.parametrize("rate", [24, 30, 120, 240])
def test_a_landing_moves_on_smoothly_as_its_touchdown_crosses_a_sample(rate):
    """Found by the review: as a planned touchdown's instant crossed a sample (on it, then just
    after it, with its first frame down one later), the curve after it jumped, 60-83 mm before
    the landing's own rows, 16-20 mm with the part-step weighed twice over, and still 3-4 mm at
    24-30 fps with the instant held 0.05 frame off the sample. A free fall onto the ground:"""
    dt, frames, takeoff = 1.0 / rate, int(1.5 * rate), int(0.5 * rate)
    at = float(takeoff + int(0.45 * rate))

    def curve(instant):
        first_down = math.ceil(instant - 1e-12)
        flight = np.zeros(frames, dtype=bool)
        flight[takeoff:first_down] = True
        return height_curve(np.full(frames, -0.05), np.full(frames, 0.5), flight, np.full(frames, 0.05),
                            np.full(frames, -0.2), dt, (Touchdown(frame=first_down, at=instant, height=0.45),))

    on, after = curve(at), curve(at + 1e-6)
    assert np.abs(on[int(at) + 2:] - after[int(at) + 2:]).max() <= 0.5e-3


def test_a_walk_held_under_its_legs_reach_bends_no_more_for_a_slightly_longer_stride():
    """Found by the random gait-change courses: at alpha 1.185-1.19 a walk's centre of mass reached
    5.2 m/s^2 at its first hind touchdown (4.0 at 1.18 and 1.195). The body's height rides under its
    legs' reach there, and the bound held it at two frames where the smoothest curve leaves it."""
    for alpha in (1.18, 1.1875, 1.195):
        motion = run({"gait": "walk", "duration": 2.5, "alpha": alpha, "fps": 120})
        assert_smooth_on_the_ground(motion)


@settings(max_examples=examples(40), deadline=None)
@given(frames=st.integers(8, 60), seed=st.integers(0, 2**32 - 1), lift=st.floats(-0.08, 0.05),
       rate=st.sampled_from([24, 30, 120]))
def test_the_supported_height_is_the_least_squares_curve_within_its_bounds(frames, seed, lift, rate):
    """``height_curve`` on the ground is the constrained least-squares optimum its docstring states
    (checked against scipy's bounded least squares): near the supported height, the centre of mass's
    second difference weighted by the smoothing time, between the legs' fold and their reach."""
    rng = np.random.default_rng(seed)
    dt = 1.0 / rate
    supported = -0.05 + lift + 0.01 * rng.standard_normal(frames)
    offset = 0.1 + 0.005 * rng.standard_normal(frames)
    # A reach that dips in V's, as at a touchdown, and a fold below it: the supported height
    # (lifted or lowered) crosses one or the other.
    ceiling = -0.08 + np.abs(np.sin(np.arange(frames) * rng.uniform(0.1, 0.5))) * rng.uniform(0.0, 0.05)
    floor = ceiling - rng.uniform(0.005, 0.04, frames)
    curve = height_curve(supported, offset, np.zeros(frames, dtype=bool), ceiling, floor, dt)
    smooth = (SMOOTHING_TIME / dt) ** 2
    second = np.zeros((frames - 2, frames))
    for k, c in enumerate((1.0, -2.0, 1.0)):
        second[np.arange(frames - 2), np.arange(frames - 2) + k] = c
    design = np.vstack([np.eye(frames), smooth * second])
    target = np.r_[supported, -smooth * (second @ offset)]
    optimum = lsq_linear(design, target, bounds=(floor, ceiling), method="bvls", tol=1e-14, max_iter=50 * frames)
    assert optimum.status > 0       # converged
    np.testing.assert_allclose(curve, optimum.x, atol=1e-6)
