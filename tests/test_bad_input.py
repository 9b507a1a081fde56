"""Bad input on the command line (issue 17, item 7): each case gives exit code 2 and one line
naming the file, the field and the allowed range, writes nothing, and stays within seconds and a
few hundred MB; the cases that used to run away run in a process of their own, under a memory
limit and a timeout."""

import json
import os
import re
import resource
import subprocess
import sys
import zipfile
from pathlib import Path

import numpy as np
import pytest

from dog_gait.__main__ import main
from dog_gait.core.bvh import write_simulation
from dog_gait.core.course import parse_course
from dog_gait.core.rigspec import load_rig
from dog_gait.core.simulation import Simulation
from support import REPO

RIG = load_rig("labrador")
OK_COURSE = {"gait": "trot", "duration": 2.0}


@pytest.fixture(scope="module")
def clip(tmp_path_factory):
    """A good BVH clip of a trot and its map: the bad ones are edits of it."""
    folder = tmp_path_factory.mktemp("clip")
    write_simulation(folder / "trot.bvh", Simulation(parse_course({"gait": "trot", "duration": 3, "fps": 60})))
    (folder / "map.toml").write_text("[map]\n" + "".join(f'"{j}" = "{j}"\n' for j in RIG.names))
    return folder


def write_course(folder: Path, data, name="course.json") -> str:
    path = folder / name
    path.write_text(data if isinstance(data, str) else json.dumps(data))
    return str(path)


def edited_clip(clip: Path, folder: Path, edit) -> str:
    path = folder / "bad.bvh"
    path.write_text(edit(clip.joinpath("trot.bvh").read_text()))
    return str(path)


def extract_args(clip, bvh, folder, *extra, gait="trot2"):
    return ["extract", bvh, "--map", str(clip / "map.toml"), "--gait", gait, "-o", str(folder / "out.toml"), *extra]


def sparse(folder: Path, size=5 << 30, name="huge") -> str:
    """A file of ``size`` bytes that takes no room on the disk (5 GB: the issue's read)."""
    path = folder / name
    with open(path, "wb") as handle:
        handle.truncate(size)
    return str(path)


# Each case: (the command line made in a folder, with the good clip, and the one line it must give).
def _simulate(course_of, out="out.npz"):
    return lambda folder, clip: ["simulate", course_of(folder), "-o", str(folder / out)]


def _course(data):
    return _simulate(lambda folder: write_course(folder, data))


NESTED = '{"keys": ' + "[" * 10000 + "]" * 10000 + "}"


def _motion_edit(edit_header=None, edit_lines=None):
    """An edit of a BVH clip: of its HIERARCHY's text and of its MOTION's lines ("Frames:",
    "Frame Time:", then one line per frame)."""
    def edit(text):
        header, motion = text.split("MOTION\n")
        lines = motion.splitlines()
        header = edit_header(header) if edit_header else header
        lines = edit_lines(lines) if edit_lines else lines
        return header + "MOTION\n" + "\n".join(lines) + "\n"
    return edit


def _first_number(word):
    return lambda lines: lines[:2] + [" ".join([word] + lines[2].split()[1:])] + lines[3:]


BVH_EDITS = {
    "bvh-not-a-number": (_motion_edit(edit_lines=_first_number("abc")), r"line 192: 'abc' is not a number"),
    "bvh-truncated-number": (_motion_edit(edit_lines=lambda lines: lines[:-1] + [lines[-1].rsplit(" ", 1)[0] + " 1.5e"]),
                             r"line 372: '1\.5e' is not a number"),
    "bvh-inf": (_motion_edit(edit_lines=_first_number("inf")), r"line 192: frame 0 has a value that is not finite"),
    "bvh-frames-abc": (_motion_edit(edit_lines=lambda lines: ["Frames: abc"] + lines[1:]),
                       r"line 190: Frames must be a number, got 'abc'"),
    "bvh-frame-time-abc": (_motion_edit(edit_lines=lambda lines: lines[:1] + ["Frame Time: abc"] + lines[2:]),
                           r"line 191: Frame Time must be a number, got 'abc'"),
    "bvh-missing-offset": (_motion_edit(edit_header=lambda h: h.replace("    OFFSET 0.000000 0.000000 0.000000\n", "", 1)),
                           r"line \d+: 'spine\.001' has no OFFSET"),
    "bvh-stray-brace": (_motion_edit(edit_header=lambda h: h.replace("HIERARCHY\n", "HIERARCHY\n}\n", 1)),
                        r"line 2: a '}' with no '{' before it"),
    "bvh-no-root": (_motion_edit(edit_header=lambda h: h.replace("ROOT pelvis", "JOINT pelvis", 1)),
                    r"line 2: the HIERARCHY must begin with ROOT"),
    "bvh-no-channels": (_motion_edit(edit_header=lambda h: "\n".join(line for line in h.splitlines()
                                                                      if "CHANNELS" not in line) + "\n",
                                     edit_lines=lambda lines: ["Frames: 100000000000", lines[1]]),
                        r"no joint has CHANNELS: nothing in the clip moves"),
    "bvh-zero-frames": (_motion_edit(edit_lines=lambda lines: ["Frames: 0", lines[1]]),
                        r"line 190: Frames: 0: a clip needs at least one frame"),
    "bvh-one-frame": (_motion_edit(edit_lines=lambda lines: ["Frames: 1", lines[1], lines[2]]),
                      r"no usable strides: the clip has 1 frame\(s\)"),
}


CASES = {
    # Course files.
    "nested-json": (_course(NESTED), r"course\.json: not a course: its JSON is nested too deeply"),
    "fps-400-digits": (_course('{"fps": ' + "9" * 400 + "}"), r"fps: a 400-digit number is out of range \[1, 240\]"),
    "fps-5000-digits": (_course('{"fps": ' + "9" * 5000 + "}"), r"fps: an infinite number is out of range \[1, 240\]"),
    "duplicate-field": (_course('{"fps": 30, "fps": 60}'), r"course\.json: field 'fps' is given twice in one object"),
    **{f"hurdle-at-{d}-m": (_course({"duration": 10, "hurdles": [{"distance": d, "height": 0.3}]}),
                            rf"hurdles\[0\]: distance {d} m is out of reach: the dog runs 19\.\d m in the "
                            r"course's 10 s")
       for d in (30, 60, 500)},
    **{f"jump-at-{fps}-fps": (_course({"fps": fps, "duration": 6, "keys": [{"time": 1.5, "jump": {"flight": 0.4}}]}),
                              rf"fps: {fps} is too few frames a second for the jump of keys\[0\]: jumps and hurdles "
                              r"need at least 20 fps")
       for fps in (4, 5)},
    **{f"hurdle-at-{fps}-fps": (_course({"fps": fps, "duration": 10, "hurdles": [{"distance": 8, "height": 0.3}]}),
                                rf"fps: {fps} is too few frames a second for hurdles")
       for fps in (1, 5, 8)},
    "huge-motion": (_course({"duration": 3600, "fps": 240}),
                    r"duration: 3600 s at 240 fps is 864001 frames; a course has at most 36000"),
    "rig-dev-zero": (_course({"rig": "/dev/zero"}), r"rig: cannot load '/dev/zero': /dev/zero: cannot read rig file: "
                                                    r"not a regular file"),
    "gait-dev-zero": (_course({"gaits": ["/dev/zero"]}), r"gaits\[0\]: /dev/zero: cannot read gait file: not a regular"),
    "course-dev-zero": (_simulate(lambda folder: "/dev/zero"), r"/dev/zero: cannot read course file: not a regular file"),
    "rig-5-gb": (lambda folder, clip: ["simulate", write_course(folder, {"rig": sparse(folder, name="big.toml")}), "-o",
                                       str(folder / "out.npz")],
                 r"big\.toml: cannot read rig file: 5120\.0 MB; a rig file is at most 4 MB"),
    "gait-5-gb": (lambda folder, clip: ["simulate", write_course(folder, {"gaits": [sparse(folder)]}), "-o",
                                        str(folder / "out.npz")],
                  r"gaits\[0\]: .*huge: cannot read gait file: 5120\.0 MB; a gait file is at most 4 MB"),
    "course-5-gb": (_simulate(lambda folder: sparse(folder)), r"huge: cannot read course file: 5120\.0 MB"),
    "bvh-dev-zero": (lambda folder, clip: extract_args(clip, "/dev/zero", folder),
                     r"/dev/zero: cannot read BVH file: not a regular file"),
    "bvh-5-gb": (lambda folder, clip: extract_args(clip, sparse(folder), folder),
                 r"huge: cannot read BVH file: 5120\.0 MB; a BVH file is at most 128 MB"),
    "map-dev-zero": (lambda folder, clip: ["extract", str(clip / "trot.bvh"), "--map", "/dev/zero", "--gait", "x",
                                           "-o", str(folder / "out.toml")],
                     r"/dev/zero: cannot read map file: not a regular file"),
    # Where the output goes.
    "output-missing-folder": (_simulate(lambda f: write_course(f, OK_COURSE), out="missing/out.npz"),
                              r"-o: .*missing/out\.npz: the folder .*missing does not exist"),
    "output-under-proc": (lambda folder, clip: ["simulate", write_course(folder, OK_COURSE), "-o", "/proc/out.npz"],
                          r"-o: /proc/out\.npz: cannot write in the folder /proc \("),
    "output-a-folder": (lambda folder, clip: ["simulate", write_course(folder, OK_COURSE), "-o", str(folder)],
                        r"-o: .* the file to write must end in \.npz or \.bvh"),
    "output-a-folder-npz": (lambda folder, clip: ["simulate", write_course(folder, OK_COURSE), "-o",
                                                  _folder(folder, "made.npz")],
                            r"-o: .*made\.npz is a folder; give the file to write in it"),
    "output-txt": (_simulate(lambda f: write_course(f, OK_COURSE), out="x.txt"),
                   r"-o: .*x\.txt: the file to write must end in \.npz or \.bvh"),
    "output-no-suffix": (_simulate(lambda f: write_course(f, OK_COURSE), out="x"),
                         r"-o: .*x: the file to write must end in \.npz or \.bvh"),
    "output-empty": (lambda folder, clip: ["simulate", write_course(folder, OK_COURSE), "-o", ""],
                     r"-o: give the file to write \(\.npz or \.bvh\)"),
    "extract-output-npz": (lambda folder, clip: extract_args(clip, str(clip / "trot.bvh"), folder)[:-1]
                           + [str(folder / "gait.npz")], r"-o: .*gait\.npz: the file to write must end in \.toml"),
    # BVH clips.
    **{name: ((lambda edit: lambda folder, clip: extract_args(clip, edited_clip(clip, folder, edit), folder))(edit),
              message)
       for name, (edit, message) in BVH_EDITS.items()},
    "samples-a-million": (lambda folder, clip: extract_args(clip, str(clip / "trot.bvh"), folder, "--samples",
                                                            "1000000"),
                          r"argument --samples: '1000000' is not a whole number of points per stride in \[20, 240\]"),
    "gait-name-quotes": (lambda folder, clip: extract_args(clip, str(clip / "trot.bvh"), folder, gait='tr"ot'),
                         r"argument --gait: .*a gait's name is 1 to 32 letters"),
    "gait-name-newline": (lambda folder, clip: extract_args(clip, str(clip / "trot.bvh"), folder, gait="tr\not"),
                          r"argument --gait: .*a gait's name is 1 to 32 letters"),
    # Motion files.
    "metrics-truncated": (lambda folder, clip: ["metrics", _truncated_motion(folder)],
                          r"truncated\.npz: cannot read motion file"),
    "metrics-shapes": (lambda folder, clip: ["metrics", _misshapen_motion(folder)],
                       r"misshapen\.npz: not a dog_gait motion file: 'paws' has shape \(61, 3\) float64, "
                       r"not \(F, 4, 3\)"),
    "metrics-dev-zero": (lambda folder, clip: ["metrics", "/dev/zero"],
                         r"/dev/zero: cannot read motion file: not a regular file"),
}


def _folder(folder: Path, name: str) -> str:
    (folder / name).mkdir(exist_ok=True)
    return str(folder / name)


def _good_motion(folder: Path) -> Path:
    path = folder / "good.npz"
    assert main(["simulate", write_course(folder, OK_COURSE, "good.json"), "-o", str(path)]) == 0
    return path


def _truncated_motion(folder: Path) -> str:
    data = _good_motion(folder).read_bytes()
    path = folder / "truncated.npz"
    path.write_bytes(data[: len(data) // 2])
    return str(path)


def _misshapen_motion(folder: Path) -> str:
    with np.load(_good_motion(folder)) as data:
        motion = {key: data[key] for key in data.files}
    motion["paws"] = motion["paws"][:, 0]
    path = folder / "misshapen.npz"
    np.savez(path, **motion)
    return str(path)


def _files(folder: Path) -> set:
    return {path.relative_to(folder) for path in folder.rglob("*")}


@pytest.mark.parametrize("case", sorted(CASES))
def test_bad_input_gives_one_line_exit_code_2_and_writes_nothing(tmp_path, capsys, clip, case):
    command, message = CASES[case]
    args = command(tmp_path, clip)
    before = _files(tmp_path)
    capsys.readouterr()
    code = run(args)
    out, err = capsys.readouterr()
    assert code == 2, (out, err)
    assert out == "" and len(err.splitlines()) == 1 and err.startswith("error: "), err
    assert re.search(message, err), err
    assert _files(tmp_path) == before                     # nothing written, not even half a file


def run(args) -> int:
    """The command line's exit code: main's, or argparse's exit for bad arguments."""
    try:
        return main(args)
    except SystemExit as exc:
        return exc.code


# The cases that ran away (a 5 GB read, an endless file, 4.37 TiB allocated, 7.2 GB of motion):
# in a process of their own, limited to 1 GB of memory and a minute.
RUNAWAYS = ("rig-dev-zero", "gait-dev-zero", "course-dev-zero", "bvh-dev-zero", "rig-5-gb", "bvh-5-gb",
            "bvh-no-channels", "huge-motion", "nested-json", "fps-5000-digits")


@pytest.mark.parametrize("case", RUNAWAYS)
def test_bad_input_that_ran_away_stays_within_a_minute_and_a_gigabyte(tmp_path, clip, case):
    command, message = CASES[case]
    limit = 1 << 30

    def limited():
        resource.setrlimit(resource.RLIMIT_AS, (limit, limit))

    result = subprocess.run([sys.executable, "-m", "dog_gait", *command(tmp_path, clip)], cwd=REPO,
                            capture_output=True, text=True, timeout=60, preexec_fn=limited,
                            env={**os.environ, "PYTHONPATH": str(REPO)})
    assert result.returncode == 2 and len(result.stderr.splitlines()) == 1, result.stderr[-2000:]


def test_an_output_is_written_under_exactly_the_name_given(tmp_path, capsys):
    course = write_course(tmp_path, OK_COURSE)
    for name in ("x.NPZ", "y.npz", "clip.BVH"):
        assert main(["simulate", course, "-o", str(tmp_path / name)]) == 0
    assert sorted(p.name for p in tmp_path.iterdir()) == ["clip.BVH", "course.json", "x.NPZ", "y.npz"]
    assert zipfile.is_zipfile(tmp_path / "x.NPZ")
    assert capsys.readouterr().out.splitlines()[0] == f"wrote {tmp_path / 'x.NPZ'}: 61 frames at 30 fps"


def test_a_jump_asked_for_at_time_zero_runs():
    """Issue 17: a NaN approach speed, cast to int. It takes off from the first hind step."""
    motion = Simulation(parse_course({"gait": "trot", "duration": 6, "keys": [{"time": 0, "jump": {"flight": 0.4}}]})).run()
    takeoff, touchdown = motion["jumps"][0]
    assert 0.0 < takeoff < 1.0 and touchdown - takeoff == pytest.approx(0.4, abs=0.02)


def test_jumps_and_hurdles_run_from_the_least_frame_rate_on():
    from support import assert_planted_paws_hold

    for course in ({"fps": 20, "duration": 6, "keys": [{"time": 1.5, "jump": {"flight": 0.4}}]},
                   {"fps": 20, "duration": 10, "hurdles": [{"distance": 8, "height": 0.4}]}):
        figures = assert_planted_paws_hold(Simulation(parse_course(course)).run())
        assert figures["flight_com_error_mm"] <= 1.0


def test_a_corrupt_or_foreign_table_in_the_cache_is_built_again_with_a_warning(tmp_path, monkeypatch, capsys):
    from dog_gait.core.tables import CacheWarning, cache_dir, gait_table
    from dog_gait.core.gait import load_gaits

    monkeypatch.setenv("DOG_GAIT_CACHE", str(tmp_path))
    gaits = load_gaits(RIG)
    table = gait_table(RIG, gaits, "walk")
    (path,) = cache_dir().glob("labrador-walk-*.npz")
    good = path.read_bytes()
    foreign = {"alpha": np.zeros(3), "period": np.zeros(7), "stride": np.zeros((3, 7))}
    pickled = {**foreign, "alpha": np.array([object()] * 11, dtype=object)}
    for case in ("truncated", "junk", "foreign", "pickled"):
        if case in ("foreign", "pickled"):
            np.savez(path, **(foreign if case == "foreign" else pickled))
        else:
            path.write_bytes(good[: len(good) // 3] if case == "truncated" else b"not a table at all")
        bad = path.read_bytes()
        with pytest.warns(CacheWarning, match="a cached table that cannot be used"):
            again = gait_table(RIG, gaits, "walk")
        np.testing.assert_array_equal(again.stride, table.stride)
        assert path.read_bytes() != bad, case
    # On the command line the warning is one line, and the course runs.
    path.write_bytes(b"junk")
    course = write_course(tmp_path, {"gait": "walk", "duration": 2, "target": {"stride": 0.8}})
    result = subprocess.run([sys.executable, "-m", "dog_gait", "simulate", course, "-o", str(tmp_path / "out.npz")],
                            cwd=REPO, capture_output=True, text=True, timeout=120,
                            env={**os.environ, "PYTHONPATH": str(REPO), "DOG_GAIT_CACHE": str(tmp_path)})
    assert result.returncode == 0, result.stderr
    (line,) = result.stderr.splitlines()
    assert re.fullmatch(f"warning: {re.escape(str(path))}: a cached table that cannot be used \\(.+\\); building it "
                        "again", line), line
