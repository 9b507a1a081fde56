"""The motion figures of issue 19: smoothness in time, the lowest skin, paws skimming the ground,
and how far two frame rates of one course are apart."""

import json

import numpy as np
import pytest

from dog_gait.__main__ import main
from dog_gait.core.course import parse_course
from dog_gait.core.metrics import MotionError, difference, smoothness
from dog_gait.core.prepare import prepare
from dog_gait.core.simulation import Simulation


def motion_at(fps, duration=2.0, com_z=lambda t: 0.5 + 0.01 * np.sin(2 * np.pi * t), turn_deg_s=300.0,
              paw_z=0.001, paw_speed=1.0, shift=0.0):
    """A made-up motion sampled at ``fps``: a body bobbing as ``com_z``, one bone turning about x at
    ``turn_deg_s``, its paws sliding at ``paw_speed`` at a height ``paw_z``, a point sitting on the
    ground with its skin 15 mm into it."""
    t = np.arange(int(round(duration * fps)) + 1) / fps
    F = len(t)
    half = np.radians(turn_deg_s) * t / 2
    rotations = np.zeros((F, 2, 4))
    rotations[:, 0, 0] = 1.0
    rotations[:, 1] = np.stack([np.cos(half), np.sin(half), 0 * t, 0 * t], axis=1)
    points = np.zeros((F, 2, 3))
    points[:, 0] = [0.0, shift, 0.5]
    points[:, 1] = [0.1, 0.0, 0.01]
    paws = np.zeros((F, 4, 3))
    paws[..., 1] = paw_speed * t[:, None]
    paws[..., 2] = paw_z
    com = np.zeros((F, 3))
    com[:, 2] = com_z(t)
    return {"fps": np.float64(fps), "time": t, "com": com, "contact": np.ones((F, 4), dtype=bool),
            "gait": np.array(["trot"] * F), "rotations": rotations, "bone_names": np.array(["pelvis", "femur.L"]),
            "points": points, "radii": np.array([0.05, 0.025]), "point_names": np.array(["pelvis", "toe"]),
            "paws": paws, "heading": np.zeros(F)}


@pytest.mark.parametrize("fps", [24, 60, 120])
def test_the_figures_are_rates_in_time_not_steps_per_frame(fps):
    figures = smoothness(motion_at(fps))
    # A 1 cm bob once a second: (2 pi)^2 cm/s^2 at most, whatever the frame rate.
    assert figures["com_vertical_acceleration"]["trot"] == pytest.approx(0.01 * (2 * np.pi) ** 2, rel=0.03)
    assert figures["bone_angular_speed"]["deg_s"] == pytest.approx(300.0, rel=1e-6)
    assert figures["bone_angular_speed"]["bone"] == "femur.L"
    assert figures["lowest_skin"]["mm"] == pytest.approx(-15.0) and figures["lowest_skin"]["point"] == "toe"
    assert figures["paw_speed_near_ground"]["m_s"] == pytest.approx(1.0)


def test_a_paw_off_the_ground_does_not_skim_and_jumps_and_flights_are_left_out():
    assert smoothness(motion_at(60, paw_z=0.01))["paw_speed_near_ground"] is None
    motion = motion_at(60, com_z=lambda t: 0.5 - 4.9 * t * t)
    motion["contact"][30:40] = False                      # a flight: free fall is no acceleration figure
    motion["gait"][:30] = "jump"
    motion["gait"][40:] = "walk"
    assert set(smoothness(motion)["com_vertical_acceleration"]) == {"walk"}
    assert smoothness(motion)["com_vertical_acceleration"]["walk"] == pytest.approx(9.8, rel=1e-6)


def test_two_rates_of_one_motion_are_compared_at_the_instants_they_share():
    same = difference(motion_at(24), motion_at(120))
    assert same["shared_instants"] == 49 and same["largest_point_mm"] == pytest.approx(0.0, abs=1e-9)
    moved = difference(motion_at(24, shift=0.004), motion_at(120))
    assert moved["largest_point_mm"] == pytest.approx(4.0) and moved["point"] == "pelvis"
    with pytest.raises(MotionError, match="share no instant"):
        difference(motion_at(24), {**motion_at(24), "time": motion_at(24)["time"] + 0.01})


def test_the_metrics_command_compares_two_rates_of_a_course(tmp_path, capsys):
    course = {"rig": "labrador", "duration": 2.0, "gait": "trot", "alpha": 1.0, "period": 0.5}
    paths = {}
    for fps in (30, 60):
        (tmp_path / f"{fps}.json").write_text(json.dumps({**course, "fps": fps}))
        paths[fps] = tmp_path / f"{fps}.npz"
        assert main(["simulate", str(tmp_path / f"{fps}.json"), "-o", str(paths[fps])]) == 0
    capsys.readouterr()
    assert main(["metrics", str(paths[30]), "--against", str(paths[60]), "--json"]) == 0
    figures = json.loads(capsys.readouterr().out)
    motions = [Simulation(prepare(parse_course({**course, "fps": fps}))).run() for fps in (30, 60)]
    assert figures["against"] == pytest.approx(difference(*motions))
    assert figures["against"]["shared_instants"] == 61
    assert set(figures["com_vertical_acceleration"]) == {"trot"}
    assert main(["metrics", str(paths[30]), "--against", str(paths[60])]) == 0
    assert "shared instants; points at most" in capsys.readouterr().out


def test_a_comparison_that_cannot_be_made_is_one_line_and_exit_code_2(tmp_path, capsys):
    course = tmp_path / "course.json"
    course.write_text(json.dumps({"rig": "labrador", "duration": 1.0, "gait": "trot", "fps": 30}))
    assert main(["simulate", str(course), "-o", str(tmp_path / "a.npz")]) == 0
    capsys.readouterr()
    assert main(["metrics", str(tmp_path / "a.npz"), "--against", str(tmp_path / "missing.npz")]) == 2
    err = capsys.readouterr().err
    assert len(err.splitlines()) == 1 and "missing.npz" in err


def test_a_stride_is_measured_between_steps_in_time_and_an_older_files_between_frames(tmp_path):
    """The stride comes from the engine's steps, where each one stands: the same at 24 fps as
    at 30, though a left hind step of one sample (0 s planted) after this hurdle falls between
    24 fps frames. A file written before steps said where still reads, and measures between
    its planted frames."""
    from dog_gait.core.metrics import load_motion, metrics, save_motion

    course = {"gait": "trot", "duration": 6.0, "hurdles": [{"distance": 8.0, "height": 0.35}]}
    motions = {fps: Simulation(prepare(parse_course({**course, "fps": fps}))).run() for fps in (24, 30)}
    assert metrics(motions[24])["stride_m"] == pytest.approx(metrics(motions[30])["stride_m"], rel=1e-6)
    motion = motions[24]
    save_motion(tmp_path / "older.npz", {**motion, "steps": motion["steps"][:, :3]})
    older = load_motion(tmp_path / "older.npz")
    assert older["steps"].shape[1] == 3
    lh = motion["paws"][np.flatnonzero(np.diff(np.r_[0, motion["contact"][:, 2].astype(int)]) == 1), 2, :2]
    assert metrics(older)["stride_m"] == pytest.approx(np.linalg.norm(np.diff(lh, axis=0), axis=1).mean())


@pytest.mark.parametrize("fps", [24, 60])
def test_each_jump_reports_its_push_its_landing_and_the_trunks_pitch(fps):
    """Issue 20, item 4: ``metrics`` gives the centre of mass's vertical acceleration on frames
    with their neighbours down, jumps included, each jump's push and landing peaks, and the
    trunk's pitch (the pelvis to the base of the neck) at take-off, apex and touchdown."""
    # A body that bobs 1 cm once a second on the ground and flies from 0.8 to 1.2 s; its trunk
    # line turns evenly, from 10 degrees nose-up at take-off to 10 nose-down at touchdown.
    takeoff, touchdown = 0.8, 1.2
    motion = motion_at(fps, com_z=lambda t: 0.5 + 0.01 * np.sin(2 * np.pi * t)
                       + np.where((t > takeoff) & (t < touchdown), 0.05, 0.0))
    t = motion["time"]
    motion["contact"][(t > takeoff) & (t < touchdown)] = False
    motion["jumps"] = np.array([[takeoff, touchdown]])
    pitch = np.radians(10.0 - 20.0 * (t - takeoff) / (touchdown - takeoff))
    neck = np.stack([np.zeros_like(t), -0.5 * np.cos(pitch), 0.5 + 0.5 * np.sin(pitch)], axis=1)
    motion["points"] = np.concatenate([motion["points"], neck[:, None]], axis=1)
    motion["point_names"] = np.array(["pelvis", "toe", "neck.001"])
    motion["radii"] = np.r_[motion["radii"], 0.05]
    figures = smoothness(motion)
    bob = 0.01 * (2 * np.pi) ** 2
    assert figures["supported_acceleration"]["m_s2"] == pytest.approx(bob, rel=0.03)
    (jump,) = figures["jumps"]
    # The frames either side of the flight see its 5 cm step; frames in it are left out.
    step = 0.05 * fps * fps
    assert jump["push_m_s2"] == pytest.approx(step, rel=0.05) and jump["landing_m_s2"] == pytest.approx(step, rel=0.05)
    assert jump["pitch_deg"]["takeoff"] == pytest.approx(10.0, abs=0.3)
    assert jump["pitch_deg"]["touchdown"] == pytest.approx(-10.0, abs=0.3)
    # The apex is the flight's highest frame: with the centre of mass on a parabola that peaks
    # half-way, the trunk there is level.
    air = (t > takeoff) & (t < touchdown)
    motion["com"][air, 2] += 0.2 - 0.8 * (t[air] - 0.5 * (takeoff + touchdown)) ** 2 / (touchdown - takeoff) ** 2
    assert smoothness(motion)["jumps"][0]["pitch_deg"]["apex"] == pytest.approx(0.0, abs=20.0 / (0.4 * fps))
