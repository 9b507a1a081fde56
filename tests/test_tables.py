"""Lookup tables: measured by the engine, inverted by interpolation, cached by the data's hash."""

import json
import shutil

import numpy as np
import pytest

from dog_gait.__main__ import main
from dog_gait.core import tables
from dog_gait.core.course import CourseError, parse_course
from dog_gait.core.gait import load_gaits
from dog_gait.core.rigspec import RIGS_DIR, load_rig
from dog_gait.core.prepare import prepare
from dog_gait.core.simulation import Simulation


def achieved_stride(course):
    """Ground the centre of mass covers per stride over whole strides after the first second."""
    simulation = Simulation(prepare(course))
    com = simulation.run()["com"][:, :2]
    strides = int((course.duration - 1.5) / course.period)
    start, stop = 1.0, 1.0 + strides * course.period
    at = [np.array([np.interp(t, simulation.time, com[:, axis]) for axis in (0, 1)]) for t in (start, stop)]
    return float(np.linalg.norm(at[1] - at[0]) / strides)


@pytest.mark.parametrize("gait, target, fps", [
    ("trot", {"stride": 1.2}, 30), ("trot", {"speed": 2.5}, 30), ("trot", {"stride": 0.8, "speed": 1.8}, 24),
    # Their tables are built from nothing: `make test` only.
    pytest.param("walk", {"stride": 0.5}, 30, marks=pytest.mark.slow),
    pytest.param("pace", {"stride": 0.9, "speed": 1.6}, 30, marks=pytest.mark.slow),
    ("gallop", {"speed": 4.2}, 60), ("gallop", {"stride": 2.4, "speed": 5.2}, 30),
])
def test_a_target_stride_or_speed_is_achieved_within_2_percent(gait, target, fps):
    course = prepare(parse_course({"gait": gait, "target": target, "fps": fps, "duration": 6}))
    stride = achieved_stride(course)
    if "stride" in target:
        assert stride == pytest.approx(target["stride"], rel=0.02)
    if "speed" in target:
        assert stride / course.period == pytest.approx(target["speed"], rel=0.02)


@pytest.mark.parametrize("speed, gait", [(0.8, "walk"), (2.0, "trot"), (2.5, "trot"), (3.0, "gallop"), (4.3, "gallop")])
def test_gait_auto_runs_the_gait_whose_froude_band_holds_the_target_speed(speed, gait):
    """Issue 21, item 5: "gait": "auto" with a target speed: walk, trot and gallop by their gait
    files' Froude bands (v^2 / (g h), h the rig's hip height), at that speed."""
    course = prepare(parse_course({"gait": "auto", "target": {"speed": speed}, "duration": 6}))
    assert course.gait == gait
    assert achieved_stride(course) / course.period == pytest.approx(speed, rel=0.02)


def test_gait_auto_over_hurdles_chooses_among_the_gaits_that_jump():
    course = parse_course({"gait": "auto", "target": {"speed": 0.8}, "duration": 8,
                           "hurdles": [{"distance": 6.0, "height": 0.3}]})
    assert course.gait == "trot"


@pytest.mark.parametrize("gait, speed", [("trot", 3.4), ("trot", 1.0), ("gallop", 6.0)])
def test_a_speed_alone_beyond_alpha_1s_periods_sets_alpha_as_well(gait, speed):
    """Issue 21, item 5: a speed the gait reaches at some alpha is not refused (before, a speed
    alone kept alpha 1 and was refused past its periods' reach: a trot's 3.4 m/s)."""
    course = prepare(parse_course({"gait": gait, "target": {"speed": speed}, "duration": 6}))
    assert course.alpha != 1.0
    assert achieved_stride(course) / course.period == pytest.approx(speed, rel=0.02)
    # The course's own alpha holds where the period reaches the speed, and a given alpha is kept.
    assert prepare(parse_course({"gait": gait, "target": {"speed": 2.0 if gait == "trot" else 4.5},
                                 "duration": 6})).alpha == 1.0
    with pytest.raises(CourseError, match="at alpha 1: reachable .* \\(give a stride too to change alpha\\)"):
        prepare(parse_course({"gait": gait, "target": {"speed": speed}, "alpha": 1.0, "duration": 6}))


def test_inversion_interpolates_between_grid_nodes():
    rig = load_rig("labrador")
    table = tables.gait_table(rig, load_gaits(rig), "trot")
    alpha, period = table.solve(stride=0.5 * (table.stride[3, 2] + table.stride[4, 2]), period=table.period[2])
    assert table.alpha[3] < alpha < table.alpha[4]
    assert period == table.period[2]


@pytest.mark.parametrize("target, expected", [
    ({"stride": 3.0}, "target: stride 3 m is out of reach for the trot at period 0.5 s: reachable "),
    ({"speed": 9.0}, "target: speed 9 m/s is out of reach for the trot at any alpha (0.5-1.5): reachable "),
    ({"stride": 1.0, "speed": 0.5}, "target: stride 1 m at speed 0.5 m/s needs a period of 2.000 s; "
                                    "the trot runs at 0.36-0.7 s"),
])
def test_an_unreachable_target_states_the_reachable_range(tmp_path, capsys, target, expected):
    path = tmp_path / "course.json"
    path.write_text(json.dumps({"gait": "trot", "target": target}))
    assert main(["simulate", str(path), "-o", str(tmp_path / "m.npz")]) == 2
    err = capsys.readouterr().err.strip()
    assert "\n" not in err and f"{path}: {expected}" in err, err


@pytest.mark.parametrize("course, expected", [
    ({"target": {"stride": 1.0}, "alpha": 1.1}, "target.stride: sets the alpha, so the course must not give 'alpha' too"),
    ({"target": {"speed": 2.0}, "period": 0.5}, "target.speed: sets the period, so the course must not give 'period' too"),
    ({"target": {"pace": 2.0}}, "target.pace: unknown field (allowed: speed, stride)"),
    ({"target": {}}, "target: must be an object"),
])
def test_a_conflicting_or_malformed_target_is_refused(course, expected):
    with pytest.raises(CourseError, match="^<course>: " + expected.replace("(", r"\(").replace(")", r"\)")):
        parse_course(course)


@pytest.fixture
def own_rig(tmp_path):
    """A copy of the Labrador rig and its gaits that a test may edit."""
    shutil.copy(RIGS_DIR / "labrador.toml", tmp_path / "labrador.toml")
    shutil.copytree(RIGS_DIR / "labrador", tmp_path / "labrador")
    return tmp_path / "labrador.toml"


@pytest.mark.slow
def test_an_unchanged_table_is_reused_and_a_changed_gait_file_rebuilds_it(own_rig, tmp_path, monkeypatch):
    monkeypatch.setenv("DOG_GAIT_CACHE", str(tmp_path / "cache"))
    builds = []
    real_build = tables.build_gait_table

    def counting_build(*args, **kwargs):
        builds.append(args[2])
        return real_build(*args, **kwargs)

    monkeypatch.setattr(tables, "build_gait_table", counting_build)

    def table():
        rig = load_rig(own_rig)
        return tables.gait_table(rig, load_gaits(rig), "pace")

    first = table()
    again = table()
    assert builds == ["pace"]
    np.testing.assert_array_equal(first.stride, again.stride)

    path = own_rig.parent / "labrador" / "gaits" / "pace.toml"
    path.write_text(path.read_text().replace("period = 0.5  #", "period = 0.55  #"))
    changed = table()
    assert builds == ["pace", "pace"] and changed.key != first.key
    assert len(list((tmp_path / "cache" / "tables").glob("*.npz"))) == 2

    rig_path = own_rig
    rig_path.write_text(rig_path.read_text() + "\n# an edit to the rig file\n")
    table()
    assert builds == ["pace", "pace", "pace"]
