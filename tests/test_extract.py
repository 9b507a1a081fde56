"""Gait files from motion capture (no bpy): BVH in and out, contacts, strides and the round trip."""

import numpy as np
import pytest

from dog_gait.__main__ import main
from dog_gait.core.bvh import BvhError, read_bvh, write_simulation
from dog_gait.core.course import parse_course
from dog_gait.core.extract import ExtractError, clip_from_bvh, detect_contacts, extract
from dog_gait.core.gait import load_gait, load_gaits
from dog_gait.core.metrics import metrics
from dog_gait.core.names import PAW_ORDER
from dog_gait.core.rigspec import load_rig
from dog_gait.core.prepare import prepare
from dog_gait.core.simulation import Simulation
from support import assert_planted_paws_hold, lowest_crossings

RIG = load_rig("labrador")
GAITS = load_gaits(RIG)
IDENTITY = {joint: joint for joint in RIG.names}


# A stride of no whole number of frames, as in a real clip: the touch-downs fall anywhere between frames.
OFF_GRID = 1.03


def simulated_clip(tmp_path, gait, fps=120.0, duration=8.0):
    """The gait at a mocap frame rate and a period of ``OFF_GRID`` its own, through a BVH file. The
    engine runs at the clip's rate, so that touchdowns and lift-offs fall as finely as the clip
    samples them (at the engine's 30 a second a stance would start and end on a 33 ms grid)."""
    course = {"gait": gait, "duration": duration, "fps": fps, "engine_rate": fps,
              "period": OFF_GRID * GAITS[gait].period}
    simulation = Simulation(prepare(parse_course(course)))
    path = tmp_path / f"{gait}.bvh"
    write_simulation(path, simulation)
    return simulation, clip_from_bvh(read_bvh(path))


def reference_curves(simulation, strides, samples=24):
    """The simulated joint angles (degrees) at each phase of the gait's own clock, averaged over
    the cycles inside ``strides``."""
    engine = simulation.engine           # the joint angles as the engine made them, at its samples
    phase, per_frame = engine.joints.phase, simulation.rate / simulation.fps
    cycles = np.arange(int(np.ceil(phase[round(strides[0][0] * per_frame)])),
                       int(np.floor(phase[round((strides[-1][1] - 1) * per_frame)])))
    grid = np.arange(samples) / samples
    return {f"{bone}.{axis}": np.degrees(np.mean([np.interp(c + grid, phase, engine.angles[:, j, a])
                                                  for c in cycles], axis=0))
            for j, bone in enumerate(RIG.names) for a, axis in enumerate("xyz")}


def test_a_bvh_written_and_read_back_is_the_motion(tmp_path):
    simulation = Simulation(prepare(parse_course({"gait": "trot", "duration": 2, "turn": 15})))
    write_simulation(tmp_path / "clip.bvh", simulation)
    clip = read_bvh(tmp_path / "clip.bvh")
    assert (clip.up, clip.units, round(clip.fps, 6)) == ("y", "cm", 30.0)
    world = simulation.skeleton.forward(simulation.local_rotations(), simulation.root)
    order = [clip.names.index(name) for name in RIG.names]
    np.testing.assert_allclose(clip.positions[:, order], world[..., :3, 3], atol=1e-5)
    turned = world[..., :3, :3] @ np.swapaxes(simulation.skeleton.rest[:, :3, :3], -1, -2)[None]
    np.testing.assert_allclose(clip.rotations[:, order], turned, atol=1e-4)
    # Given rather than detected, the same.
    again = read_bvh(tmp_path / "clip.bvh", units="cm", up="y")
    np.testing.assert_array_equal(again.positions, clip.positions)


@pytest.mark.parametrize("gait", ["walk", "trot", "pace", "gallop"])
def test_a_simulated_gait_comes_back_from_its_bvh(tmp_path, gait):
    simulation, clip = simulated_clip(tmp_path, gait)
    result = extract(clip, RIG, IDENTITY, gait)
    original = GAITS[gait]
    for k, paw in enumerate(PAW_ORDER):
        assert abs((result.phase[paw] - original.offsets[k] + 0.5) % 1.0 - 0.5) <= 0.03, (paw, result.phase)
        assert abs(result.duty[paw] - original.duty[k]) <= 0.03, (paw, result.duty)
    assert result.period == pytest.approx(OFF_GRID * original.period, rel=0.02)
    assert result.stride == pytest.approx(metrics(simulation.run())["stride_m"], rel=0.02)
    reference = reference_curves(simulation, result.strides)
    for channel, values in result.samples.items():
        rms = np.sqrt(np.mean((values - reference[channel]) ** 2))
        assert rms <= 2.0, (channel, rms)
    assert not result.rejected
    # It is a gait file like the built-in ones.
    (tmp_path / "out.toml").write_text(result.text)
    loaded = load_gait(tmp_path / "out.toml", RIG)
    assert loaded.name == gait and loaded.period == pytest.approx(result.period, abs=1e-4)


def test_noise_and_single_frame_glitches_move_no_contact_by_more_than_a_frame(tmp_path):
    simulation, clip = simulated_clip(tmp_path, "trot", fps=60.0)
    paws = np.stack([clip.tips[:, clip.names.index(f"{'fore' if p[1] == 'F' else 'hind'}_digits.{p[0]}")]
                     for p in PAW_ORDER], axis=1)
    body_speed = 1.9
    clean = detect_contacts(paws, body_speed, clip.fps)
    rng = np.random.default_rng(7)
    noisy = paws + rng.normal(0.0, 0.0005, paws.shape)                 # optical motion capture's
    for k in range(4):
        # Single frames off by centimetres, at least five frames apart.
        for frame in rng.choice(np.arange(5, len(paws) - 5, 5), 12, replace=False) + rng.integers(0, 2):
            noisy[frame, k] += rng.normal(0.0, 0.03, 3)
    detected = detect_contacts(noisy, body_speed, clip.fps)
    for k in range(4):
        edges_clean = np.flatnonzero(np.diff(clean[:, k].astype(int)))
        edges_noisy = np.flatnonzero(np.diff(detected[:, k].astype(int)))
        assert len(edges_clean) == len(edges_noisy), PAW_ORDER[k]
        assert np.abs(edges_clean - edges_noisy).max() <= 1, PAW_ORDER[k]


@pytest.mark.parametrize("fps", [60.0, 120.0, 240.0])
def test_a_paw_that_sets_down_softly_is_down_from_its_landing_not_before(fps):
    """A retracted swing comes down still over the ground, its last millimetres at 0.25 m/s. The
    paw is down from the frame it lands on (or the one before, by rounding): before, its speed
    along the ground alone, over a thirtieth of a second, counted the frames of its last 7 mm
    down as planted. Rising, as a planted paw's point does when it rolls onto its toes, it is
    down until it is clear of the ground's band (0.6 m/s through 6.8 mm here)."""
    time = np.arange(int(fps)) / fps
    land, leave = 0.4, 0.7
    height = np.where(time < land, 0.25 * (land - time), 0.6 * np.maximum(time - leave, 0.0)).clip(0.0, 0.08)
    paws = np.zeros((len(time), 4, 3))
    paws[..., 0] = 0.1 * np.arange(4)
    paws[..., 2] = height[:, None]
    down = np.flatnonzero(detect_contacts(paws, 1.9, fps)[:, 0])
    assert round(land * fps) - 1 <= down[0] <= round(land * fps), down[0]
    assert round(leave * fps) <= down[-1] <= (leave + 0.0068 / 0.6) * fps, down[-1]


def test_strides_off_the_median_are_rejected_and_reported(tmp_path):
    course = {"gait": "trot", "duration": 8, "fps": 120, "keys": [{"time": 3.0, "period": 0.66}, {"time": 4.5, "period": 0.5}]}
    simulation = Simulation(prepare(parse_course(course)))
    write_simulation(tmp_path / "clip.bvh", simulation)
    result = extract(clip_from_bvh(read_bvh(tmp_path / "clip.bvh")), RIG, IDENTITY, "trot")
    assert result.rejected and all("duration" in why for _, _, why in result.rejected)
    assert result.period == pytest.approx(0.5, rel=0.02)
    assert "rejected frames" in result.report and "spread between strides" in result.report


@pytest.mark.slow
def test_an_extracted_trot_drives_a_hurdle_course(tmp_path):
    _, clip = simulated_clip(tmp_path, "trot")
    gait_file = tmp_path / "trot.toml"
    gait_file.write_text(extract(clip, RIG, IDENTITY, "trot").text)
    course = parse_course({"gait": "trot", "duration": 12, "gaits": ["trot.toml"],
                           "hurdles": [{"distance": 7, "height": 0.35}, {"distance": 14.5, "height": 0.45}]},
                          base=tmp_path)
    assert course.gaits["trot"].path == gait_file
    motion = Simulation(prepare(course)).run()
    figures = assert_planted_paws_hold(motion)
    assert figures["flight_com_error_mm"] <= 1.0
    assert all(clear > 0.0 for clear in lowest_crossings(motion))


def test_a_clip_that_stands_still_has_no_usable_strides(tmp_path):
    simulation = Simulation(prepare(parse_course({"gait": "trot", "duration": 1})))
    write_simulation(tmp_path / "clip.bvh", simulation)
    motion = read_bvh(tmp_path / "clip.bvh")
    still = clip_from_bvh(motion)
    frozen = type(still)(**{**still.__dict__, "positions": np.repeat(still.positions[:1], len(still.positions), 0),
                            "tips": np.repeat(still.tips[:1], len(still.tips), 0)})
    with pytest.raises(ExtractError, match=r"clip\.bvh: no usable strides: the dog does not travel"):
        extract(frozen, RIG, IDENTITY, "trot")
    with pytest.raises(ExtractError, match=r"map: required joints not mapped: pelvis"):
        extract(still, RIG, {k: v for k, v in IDENTITY.items() if k != "pelvis"}, "trot")


def test_a_broken_bvh_is_refused_naming_its_line(tmp_path):
    path = tmp_path / "bad.bvh"
    path.write_text("HIERARCHY\nROOT hips\n{\n  OFFSET 0 0\n")
    with pytest.raises(BvhError, match=r"bad\.bvh: line 4: OFFSET needs three numbers"):
        read_bvh(path)


def test_the_extract_command_writes_a_gait_file_and_reports(tmp_path, capsys):
    _, clip = simulated_clip(tmp_path, "walk", duration=6)
    (tmp_path / "map.toml").write_text("[map]\n" + "".join(f'"{j}" = "{j}"\n' for j in RIG.names))
    out = tmp_path / "walk2.toml"
    assert main(["extract", str(tmp_path / "walk.bvh"), "--map", str(tmp_path / "map.toml"), "--gait", "walk2",
                 "-o", str(out)]) == 0
    printed = capsys.readouterr().out
    assert "strides found" in printed and "footfall:" in printed and f"wrote {out}" in printed
    assert load_gait(out, RIG).name == "walk2"
    assert main(["extract", str(tmp_path / "walk.bvh"), "--map", str(tmp_path / "nothing.toml"), "--gait", "x",
                 "-o", str(out)]) == 2
