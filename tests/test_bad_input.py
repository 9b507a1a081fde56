"""Bad input on the command line (issue 17, item 7): each case gives exit code 2 and one line
naming the file, the field and the allowed range, writes nothing, and stays within seconds and a
few hundred MB; the cases that used to run away run in a process of their own, under a memory
limit and a timeout."""

import json
import os
import re
import resource
import shutil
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
from dog_gait.core.prepare import prepare
from dog_gait.core.simulation import Simulation
from support import REPO

RIG = load_rig("labrador")
OK_COURSE = {"gait": "trot", "duration": 2.0}


@pytest.fixture(scope="module")
def clip(tmp_path_factory):
    """A good BVH clip of a trot and its map: the bad ones are edits of it."""
    folder = tmp_path_factory.mktemp("clip")
    write_simulation(folder / "trot.bvh", Simulation(prepare(parse_course({"gait": "trot", "duration": 3, "fps": 60}))))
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


def _bvh(edit):
    """The command that extracts a gait from the good clip edited by ``edit``."""
    return lambda folder, clip: extract_args(clip, edited_clip(clip, folder, edit), folder)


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
    # Paths (issue 21, items 1 and 8).
    "path-one-point": (_course({"path": [[0, 0]]}), r"path: must be a list of 2 to 1000 points \[x, y\] in metres, got 1"),
    "path-not-a-list": (_course({"path": {"x": 1}}), r"path: must be a list of 2 to 1000 points"),
    "path-nan": (_course('{"path": [[0, 0], [NaN, -5]]}'), r"path\[1\]\[0\]: must be a number in \[-10000, 10000\], got NaN"),
    "path-point-of-three": (_course({"path": [[0, 0], [0, -5, 1]]}), r"path\[1\]: must be \[x, y\] in metres"),
    "path-repeated-point": (_course({"path": [[0, 0], [0, -5], [0, -5], [3, -9]]}),
                            r"path\[2\]: \[0, -5\] repeats the point before it \(points must be at least 1 cm apart\)"),
    "path-too-tight": (_course({"gait": "gallop", "duration": 4, "path": [[0, 0], [0, -6], [2, -8], [4, -6]]}),
                       r"path: bends to a radius of \d\.\d\d m at \d+\.\d m along it \(between points \d and \d\); "
                       r"a gallop at this stride follows no tighter than 3\.\d\d m"),
    "path-ten-kilometres-out": (_course({"path": [[-1e4, -1e4], [1e4, 1e4], [-1e4, 1e4]]}),
                                r"path: 48\.3 km from point to point; a course runs at most 25 km"),
    "path-and-turn": (_course({"path": [[0, 0], [0, -5]], "turn": 10}),
                      r"turn: a course with a path steers along it; give no turn"),
    "path-and-key-turn": (_course({"path": [[0, 0], [0, -5]], "keys": [{"time": 1, "turn": 10}]}),
                          r"keys\[0\]\.turn: a course with a path steers along it; a key may not turn"),
    "path-start-elsewhere": (_course({"path": [[0, 0], [0, -5]], "start": {"position": [1, 0]}}),
                             r"start\.position: \[1, 0\] is not the path's first point \[0, 0\]"),
    "path-start-facing-away": (_course({"path": [[0, 0], [0, -5]], "start": {"heading": 90}}),
                               r"start\.heading: 90 is not the path's own heading at its start \(0\.00\)"),
    "path-hurdle-beyond-its-end": (_course({"path": [[0, 0], [0, -10]], "duration": 10,
                                             "hurdles": [{"distance": 12, "height": 0.3}]}),
                                   r"hurdles\[0\]\.distance: 12 m is beyond the path's end \(10\.00 m along it\)"),
    "path-hurdle-on-a-tight-bend": (_course({"path": [[0, 0], [0, -8], [2, -10], [4, -10], [12, -10]], "duration": 10,
                                             "hurdles": [{"distance": 9, "height": 0.3}]}),
                                    r"hurdles\[0\]\.distance: 9 m stands where the path bends to a radius of "
                                    r"\d\.\d\d m; within 1\.5 m of a bar it bends no tighter than 5 m"),
    # A standing start and a finish (issue 21, items 4 and 8).
    "standing-not-a-bool": (_course({"start": {"standing": "yes"}}), r'start\.standing: must be true or false, got "yes"'),
    "standing-off-its-path": (_course({"path": [[0, 0], [0, -5]], "start": {"standing": True, "position": [1, 0]}}),
                              r"start\.position: \[1, 0\] is not the path's first point \[0, 0\]"),
    "standing-facing-away": (_course({"path": [[0, 0], [0, -5]], "start": {"standing": True, "heading": 90}}),
                             r"start\.heading: 90 is not the path's own heading at its start \(0\.00\)"),
    "finish-unknown": (_course({"finish": "sit"}), r'finish: unknown finish "sit" \(allowed: stand\)'),
    "finish-out-of-reach": (_course({"duration": 5, "finish": "stand", "path": [[0, 0], [0, -50]]}),
                            r"finish: the dog runs 10\.\d m of the path's 50\.0 m in the course's 5 s; it cannot stop"),
    "jump-within-a-standing-start": (_course({"duration": 5, "start": {"standing": True},
                                              "keys": [{"time": 1.0, "jump": {"flight": 0.3}}]}),
                                     r"keys\[0\]\.time: 1 s is within the standing start, which runs into the trot "
                                     r"until 1\.75 s: a jump must come after it"),
    **{f"engine-rate-{rate}": (_course({"engine_rate": rate}), rf"engine_rate: {rate} is out of range \[20, 240\]")
       for rate in (5, 19, 241)},
    "engine-rate-too-long": (_course({"engine_rate": 240, "duration": 100}),
                             r"duration: 100 s is more than a course runs at an engine rate of 240: at most 75 s"),
    "huge-motion": (_course({"duration": 3600, "fps": 240}),
                    r"duration: 3600 s at 240 fps is 864001 frames; a course has at most 18001 \(10 min at 30 fps\)"),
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
                          r"/proc/out\.npz: (the folder /proc )?cannot (write|be written)"),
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
    **{name: (_bvh(edit), message) for name, (edit, message) in BVH_EDITS.items()},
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
                       r"misshapen\.npz: not a dog_gait motion file: 'paws' has shape \(61, 3\), not \(F, 4, 3\)"),
    "metrics-dev-zero": (lambda folder, clip: ["metrics", "/dev/zero"],
                         r"/dev/zero: cannot read motion file: not a regular file"),
}


# Found by a wider search of bad input (917 inputs, after the cases above were fixed).
def _rig(edit, name="myrig"):
    """A copy of the Labrador's rig file (and its gaits) edited, named in a course."""
    def command(folder, clip):
        rig = folder / f"{name}.toml"
        rig.write_text(edit((REPO / "rigs" / "labrador.toml").read_text()))
        shutil.copytree(REPO / "rigs" / "labrador", folder / name)
        return ["simulate", write_course(folder, {"rig": str(rig), "duration": 2}), "-o", str(folder / "out.npz")]
    return command


def _gait(edit, source="jump", course=None):
    """A copy of one of the Labrador's gait files edited, added to a course."""
    def command(folder, clip):
        gait = folder / "g.toml"
        gait.write_text(edit((REPO / "rigs" / "labrador" / "gaits" / f"{source}.toml").read_text()))
        data = course or {"duration": 6, "keys": [{"time": 1, "jump": {"flight": 0.4}}]}
        return ["simulate", write_course(folder, {**data, "gaits": [str(gait)]}), "-o", str(folder / "out.npz")]
    return command


def _motion(edit, name="edited.npz"):
    """A good motion file with its arrays edited (a dict of them in, a dict out)."""
    def command(folder, clip):
        with np.load(_good_motion(folder)) as data:
            motion = edit({key: data[key] for key in data.files})
        np.savez(folder / name, **motion)
        return ["metrics", str(folder / name)]
    return command


def _npz_members(members: dict, name="members.npz"):
    """A zip of raw members (name -> bytes), as a motion file."""
    def command(folder, clip):
        _good_motion(folder)
        with zipfile.ZipFile(folder / name, "w") as archive:
            with zipfile.ZipFile(folder / "good.npz") as good:
                for entry in good.namelist():
                    archive.writestr(entry, members.get(entry, good.read(entry)))
        return ["metrics", str(folder / name)]
    return command


def _npy_header(shape):
    """An npy member's bytes that declare ``shape`` of float64 but hold nothing."""
    header = repr({"descr": "<f8", "fortran_order": False, "shape": shape}).encode()
    header += b" " * (63 - (10 + len(header)) % 64) + b"\n"
    return b"\x93NUMPY\x01\x00" + len(header).to_bytes(2, "little") + header


def _long_clip(frames, joints):
    """A BVH clip of one moving root and ``joints`` End Sites under it, ``frames`` long."""
    def command(folder, clip):
        sites = "".join("  End Site\n  {\n    OFFSET 0 -1 0\n  }\n" for _ in range(joints))
        text = (f"HIERARCHY\nROOT hips\n{{\n  OFFSET 0 0 0\n  CHANNELS 1 Xposition\n{sites}}}\nMOTION\n"
                f"Frames: {frames}\nFrame Time: 0.01\n" + "0\n" * 10)
        (folder / "long.bvh").write_text(text)
        return extract_args(clip, str(folder / "long.bvh"), folder)
    return command


def _replace(old, new, count=1):
    return lambda text: text.replace(old, new, count)


def _longer(motion, frames=20_000):
    """The motion made ``frames`` long, its first frame held (in small types: only its length counts)."""
    count = len(motion["time"])
    return {key: (np.repeat(value[:1], frames, axis=0).astype(np.float16 if value.dtype.kind == "f" else value.dtype)
                  if value.ndim and len(value) == count else value) for key, value in motion.items()}


def _loop(folder: Path) -> str:
    (folder / "loop.npz").symlink_to(folder / "loop.npz")
    return str(folder / "loop.npz")


def _npz_flag(flag):
    """A good motion file whose members carry zip flag bits ``flag`` (1: encrypted)."""
    def command(folder, clip):
        data = bytearray(_good_motion(folder).read_bytes())
        for signature, at in ((b"PK\x03\x04", 6), (b"PK\x01\x02", 8)):
            start = 0
            while (start := data.find(signature, start)) >= 0:
                data[start + at] |= flag
                start += 4
        (folder / "flagged.npz").write_bytes(bytes(data))
        return ["metrics", str(folder / "flagged.npz")]
    return command


FOUND = {
    "output-name-too-long": (_simulate(lambda f: write_course(f, OK_COURSE), out="o" * 300 + ".npz"),
                             r"-o: .*\.npz: cannot write it \(File name too long\)"),
    "output-trailing-slash": (lambda folder, clip: ["simulate", write_course(folder, OK_COURSE), "-o",
                                                    f"{folder}/out.npz/"],
                              r"-o: .*out\.npz/: the file to write must end in \.npz or \.bvh"),
    "output-in-a-file": (lambda folder, clip: ["simulate", write_course(folder, OK_COURSE), "-o",
                                               write_course(folder, OK_COURSE, "plain.json") + "/x.npz"],
                         r"-o: .*plain\.json/x\.npz: .*plain\.json is not a folder"),
    "rig-name-too-long": (_course({"rig": "a" * 300}), r"rig: cannot load 'a+': .*cannot read rig file \(File name too long\)"),
    "rig-name-nul": (_rig(_replace('name = "labrador"', 'name = "r\\u0000x"')),
                     r"myrig\.toml: \[rig\]: field 'name' must be 1 to 64 printable characters"),
    "rig-bone-not-a-table": (_rig(lambda t: "bone = [1, 2]\n" + t[t.index("[rig]"):t.index("[[bone]]")]),
                             r"myrig\.toml: bone #1: must be a \[\[bone\]\] table"),
    "rig-paw-bone-list": (_rig(_replace('LF = { bone = "fore_digits.L"', 'LF = { bone = ["fore_digits.L"]')),
                          r"paw 'LF': field 'bone' names unknown bone"),
    "rig-paw-off-its-leg": (_rig(_replace('LF = { bone = "fore_digits.L"', 'LF = { bone = "pelvis"')),
                            r"paw 'LF': field 'bone' names 'pelvis', which is not in the leg below 'scapula\.L'"),
    "rig-paws-swapped": (_rig(lambda t: t.replace('LF = { bone = "fore_digits.L"', 'LF = { bone = "hind_digits.L"')),
                         r"paw 'LF': field 'bone' names 'hind_digits\.L', which is not in the leg"),
    "rig-missing-humerus": (_rig(lambda t: t.replace('"humerus.L"', '"arm.L"')),
                            r"myrig\.toml: bone 'humerus\.L' is missing: a dog's rig has the legs' bones"),
    "rig-huge-coordinate": (_rig(_replace("head = [0.0, 0.01, 0.525]", "head = [1e200, 0.01, 0.525]")),
                            r"field 'head' must be within 100 m of the origin"),
    "jump-gait-phases-a-list": (_gait(lambda t: "phases = [1, 2]\n" + t.replace("[phases]", "[old_phases]")),
                                r"g\.toml: \[phases\]: must be a table"),
    "jump-gait-contact-a-list": (_gait(lambda t: "contact = [1, 2]\n" + t.replace("[contact]", "[old_contact]")),
                                 r"g\.toml: \[contact\]: must be a table"),
    "jump-gait-time-strings": (_gait(lambda t: t.replace("time = [0.0, 0.08", 'time = ["a", 0.08')),
                               r"g\.toml: time: must be 13 increasing normalised times"),
    "jump-gait-time-nan": (_gait(lambda t: t.replace("0.08, 0.16", "nan, 0.16")),
                           r"g\.toml: time: must be 13 increasing normalised times"),
    "jump-gait-phase-strings": (_gait(lambda t: t.replace("takeoff = [0.0, 0.30]", 'takeoff = ["a", "b"]')),
                                r"g\.toml: phases 'takeoff': must be \[start, end\] within \[0, 1\]"),
    "jump-gait-contact-strings": (_gait(lambda t: t.replace("LF = [[0.0, 0.1], [0.8, 1.0]]", 'LF = [["a", "b"], [0.8, 1.0]]')),
                                  r"g\.toml: contact 'LF': must be \[start, end\] within \[0, 1\]"),
    "jump-gait-contact-inverted": (_gait(lambda t: t.replace("LF = [[0.0, 0.1], [0.8, 1.0]]", "LF = [[0.0, 0.1], [1.0, 0.8]]")),
                                   r"g\.toml: contact 'LF': must be \[start, end\] within \[0, 1\]"),
    "jump-gait-pitch-too-large": (_gait(lambda t: re.sub(r"takeoff_pitch = [0-9.]+", "takeoff_pitch = 45.0", t)),
                                  r"g\.toml: \[flight\]: field 'takeoff_pitch' = 45\.0 is outside \[0\.0, 20\.0\]"),
    "jump-gait-flight-a-list": (_gait(lambda t: "flight = [1, 2]\n" + t.replace("[flight]", "[old_flight]")),
                                r"g\.toml: \[flight\]: must be a table"),
    "gait-huge-list": (_gait(lambda t: re.sub(r'"femur\.L\.x" = \[[^\]]*\]', '"femur.L.x" = [' + ", ".join(["10.0"] * 200_000) + "]", t),
                             source="trot", course={"duration": 2}),
                       r"g\.toml: joint 'femur\.L\.x': has 200000 samples; a cyclic gait has 20 to 1000"),
    "gait-one-period": (_gait(lambda t: re.sub(r"period_range = \[[^\]]*\]", "period_range = [0.5, 0.5]", t),
                              source="trot", course={"duration": 2}),
                        r"g\.toml: \[gait\]: field 'period_range' = \[0\.5, 0\.5\] must span periods"),
    "gait-name-a-list": (_gait(lambda t: re.sub(r'name = "trot"', 'name = ["a"]', t), source="trot",
                               course={"duration": 2}),
                         r"g\.toml: \[gait\]: field 'name' must be 1 to 32 letters"),
    "rig-without-gaits": (lambda folder, clip: ["simulate", write_course(folder, {"rig": _bare_rig(folder)}), "-o",
                                                str(folder / "out.npz")],
                          r"rig: 'labrador' has no gait files to run \(they belong in .*bare/gaits\)"),
    "bvh-underscore-number": (_bvh(_motion_edit(edit_lines=_first_number("0_0"))), r"line 192: '0_0' is not a number"),
    "bvh-unicode-digit": (_bvh(_motion_edit(edit_lines=_first_number("\u0661"))), r"line 192: '.' is not a number"),
    "bvh-huge-value": (_bvh(_motion_edit(edit_lines=_first_number("1e300"))), r"line 192: frame 0 has a value beyond 1e\+07"),
    "bvh-frame-time-tiny": (_bvh(_motion_edit(edit_lines=lambda lines: lines[:1] + ["Frame Time: 0.0001"] + lines[2:])),
                            r"line 191: Frame Time 0\.0001 s is out of range \[0\.001, 1\]"),
    "bvh-frame-time-1e-320": (_bvh(_motion_edit(edit_lines=lambda lines: lines[:1] + ["Frame Time: 1e-320"] + lines[2:])),
                              r"line 191: Frame Time 9\.99989e-321 s is out of range"),
    "bvh-root-without-a-name": (_bvh(_motion_edit(edit_header=lambda h: h.replace("ROOT pelvis", "ROOT", 1))),
                                r"line 3: ROOT needs a name"),
    "bvh-end-without-site": (_bvh(_motion_edit(edit_header=lambda h: h.replace("End Site", "End Place", 1))),
                             r"'End' must be followed by 'Site'"),
    "bvh-slow-frame-time": (_bvh(_motion_edit(edit_lines=lambda lines: lines[:1] + ["Frame Time: 0.5"] + lines[2:])),
                            r"its strides last 14\.\d+ s; a gait's last 0\.07-7\.14 s \(is the clip's Frame Time right\?\)"),
    "bvh-many-end-sites": (_long_clip(100_000, 4000), r"Frames: 100000 frames of 4001 joints; a clip has at most "
                                                      r"1,000,000 joint-frames"),
    "bvh-five-million-frames": (_long_clip(5_000_000, 1), r"Frames: 5000000 frames of 2 joints"),
    "motion-no-points": (_motion(lambda m: {**m, "point_names": m["point_names"][:0], "points": m["points"][:, :0],
                                            "radii": m["radii"][:0]}),
                         r"edited\.npz: not a dog_gait motion file: it has no frames or no points"),
    "motion-steps-backwards": (_motion(lambda m: {**m, "steps": m["steps"][:, [0, 2, 1]]}),
                               r"edited\.npz: not a dog_gait motion file: 'steps' must each be a paw \(0-3\) and its "
                               r"first and last planted instants, in that order, within 'time'"),
    "motion-steps-paw-7": (_motion(lambda m: {**m, "steps": m["steps"] + [7.0, 0.0, 0.0, 0.0, 0.0]}),
                           r"'steps' must each be a paw \(0-3\)"),
    "motion-steps-four-columns": (_motion(lambda m: {**m, "steps": m["steps"][:, :4]}),
                                  r"'steps' has shape \(\d+, 4\), not \(S, 5\) as the other fields have"),
    "motion-member-not-an-array": (_npz_members({"fps.npy": b"not an array"}),
                                   r"members\.npz: cannot read motion file \(the magic string is not correct"),
    "motion-header-huge-shape": (_npz_members({"time.npy": _npy_header((100_000_000_000,))}),
                                 r"members\.npz: cannot read motion file: its arrays take 7629\d\d MB; a motion file's "
                                 r"take at most 256 MB"),
    "motion-complex-fps": (_motion(lambda m: {**m, "fps": np.array(30 + 1j)}),
                           r"'fps' holds complex128, not real numbers"),
    "motion-timedelta-paws": (_motion(lambda m: {**m, "paws": m["paws"].astype("m8[s]")}),
                              r"'paws' holds timedelta64\[s\], not real numbers"),
    "motion-inf-com": (_motion(lambda m: {**m, "com": np.where(np.arange(len(m["com"]))[:, None] == 3, np.inf, m["com"])}),
                       r"'com' has values that are not finite"),
    "motion-nan-paws": (_motion(lambda m: {**m, "paws": m["paws"] * np.nan}), r"'paws' has values that are not finite"),
    "motion-fps-subnormal": (_motion(lambda m: {**m, "fps": np.float64(5e-324)}),
                             r"'fps' is 4\.94066e-324, not within \[1, 1000\]"),
    "motion-fps-text": (_motion(lambda m: {**m, "fps": np.array("30")}), r"'fps' holds <U2, not real numbers"),
    # And by a second search, after those were fixed.
    "output-newline-in-name": (_simulate(lambda f: write_course(f, {"duration": -1}), out="a\nb.npz"),
                               r"course\.json: duration: -1 is out of range"),
    "course-newline-in-name": (_simulate(lambda f: write_course(f, {"duration": -1}, "a\nb.json")),
                               r"a\\nb\.json: duration: -1 is out of range \[0\.1, 3600\]"),
    "output-link-loop": (lambda folder, clip: ["simulate", write_course(folder, OK_COURSE), "-o", _loop(folder)],
                         r"-o: .*loop\.npz: cannot write it"),
    "output-slash-dot": (lambda folder, clip: ["simulate", write_course(folder, OK_COURSE), "-o", f"{folder}/o.npz/."],
                         r"-o: .*o\.npz/\.: the file to write must end in \.npz or \.bvh"),
    "bvh-motion-and-more": (_bvh(_motion_edit(edit_header=lambda h: h + "MOTION extra\n")),
                            r"unexpected 'extra' after MOTION"),
    "bvh-more-lines-than-frames": (_bvh(_motion_edit(edit_lines=lambda lines: ["Frames: 1"] + lines[1:3] + ["0"] * 5000)),
                                   r"line 190: Frames: 1, but the MOTION has 5002 lines: one frame a line"),
    "motion-bool-paws": (_motion(lambda m: {**m, "paws": m["paws"] > 0}), r"'paws' holds bool, not real numbers"),
    "motion-huge-paws": (_motion(lambda m: {**m, "paws": m["paws"] * 1e300}),
                         r"'paws' has values that are not finite numbers within 1e\+07"),
    "motion-too-many-frames": (_motion(_longer), r"edited\.npz: not a dog_gait motion file: it has 20000 frames; a "
                                                 r"course has at most 18001"),
    "motion-encrypted": (_npz_flag(0x1), r"cannot read motion file \(File <ZipInfo"),
}
CASES.update(FOUND)




def _bare_rig(folder: Path) -> str:
    """The Labrador's rig file with no gaits beside it."""
    (folder / "bare").mkdir()
    shutil.copy(REPO / "rigs" / "labrador.toml", folder / "bare.toml")
    return str(folder / "bare.toml")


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


@pytest.mark.slow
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
    longest = "n" * 251 + ".npz"            # as long as the folder takes
    for name in ("x.NPZ", "y.npz", "clip.BVH", longest):
        assert main(["simulate", course, "-o", str(tmp_path / name)]) == 0
    assert sorted(p.name for p in tmp_path.iterdir()) == ["clip.BVH", "course.json", longest, "x.NPZ", "y.npz"]
    assert zipfile.is_zipfile(tmp_path / "x.NPZ")
    assert capsys.readouterr().out.splitlines()[0] == f"wrote {tmp_path / 'x.NPZ'}: 61 frames at 30 fps"


def test_a_jump_asked_for_at_time_zero_runs():
    """Issue 17: a NaN approach speed, cast to int. It takes off from the first hind step."""
    motion = Simulation(prepare(parse_course({"gait": "trot", "duration": 6, "keys": [{"time": 0, "jump": {"flight": 0.4}}]}))).run()
    takeoff, touchdown = motion["jumps"][0]
    assert 0.0 < takeoff < 1.0 and touchdown - takeoff == pytest.approx(0.4, abs=0.02)


def test_jumps_and_hurdles_run_from_the_least_frame_rate_on():
    from support import assert_planted_paws_hold

    for course in ({"fps": 20, "duration": 6, "keys": [{"time": 1.5, "jump": {"flight": 0.4}}]},
                   {"fps": 20, "duration": 10, "hurdles": [{"distance": 8, "height": 0.4}]}):
        figures = assert_planted_paws_hold(Simulation(prepare(parse_course(course))).run())
        assert figures["flight_com_error_mm"] <= 1.0


@pytest.mark.slow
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


def test_a_clip_with_a_byte_order_mark_or_old_mac_line_endings_reads_as_the_plain_one(tmp_path, clip):
    from dog_gait.core.bvh import read_bvh

    plain = read_bvh(clip / "trot.bvh")
    text = (clip / "trot.bvh").read_text()
    for name, edited in (("bom.bvh", "\ufeff" + text), ("mac.bvh", text.replace("\n", "\r")),
                         ("windows.bvh", text.replace("\n", "\r\n"))):
        (tmp_path / name).write_text(edited, newline="")
        np.testing.assert_array_equal(read_bvh(tmp_path / name).positions, plain.positions)


def test_a_clip_in_the_wrong_units_is_refused_not_written_as_a_gait_no_course_can_load(tmp_path, clip, capsys):
    assert run(extract_args(clip, str(clip / "trot.bvh"), tmp_path, "--units", "m")) == 2
    assert re.search(r"trot\.bvh: it travels (19|20)\d\.\d m/s; a gait runs at most 30 m/s \(are the clip's units right\? "
                     r"--units\)", capsys.readouterr().err)
    assert not (tmp_path / "out.toml").exists()


def test_an_output_that_is_read_only_is_not_replaced_and_a_link_is_written_through(tmp_path, capsys):
    course = write_course(tmp_path, OK_COURSE)
    kept = tmp_path / "kept.npz"
    kept.write_bytes(b"the user's")
    kept.chmod(0o444)
    assert run(["simulate", course, "-o", str(kept)]) == 2
    assert "kept.npz is read-only; it is not replaced" in capsys.readouterr().err
    assert kept.read_bytes() == b"the user's"
    target = tmp_path / "real.npz"
    target.write_bytes(b"old")
    (tmp_path / "link.npz").symlink_to(target)
    assert run(["simulate", course, "-o", str(tmp_path / "link.npz")]) == 0
    assert (tmp_path / "link.npz").is_symlink() and zipfile.is_zipfile(target)


@pytest.mark.slow
def test_a_rig_named_like_a_path_keeps_its_tables_in_the_cache(tmp_path, monkeypatch):
    """Found by the search: a rig called '../../escaped' wrote its table outside the cache."""
    monkeypatch.setenv("DOG_GAIT_CACHE", str(tmp_path / "cache"))
    rig = (REPO / "rigs" / "labrador.toml").read_text().replace('name = "labrador"', 'name = "../../escaped"')
    (tmp_path / "deep" / "er").mkdir(parents=True)
    (tmp_path / "deep" / "er" / "dog.toml").write_text(rig)
    shutil.copytree(REPO / "rigs" / "labrador", tmp_path / "deep" / "er" / "dog")
    course = write_course(tmp_path, {"rig": str(tmp_path / "deep" / "er" / "dog.toml"), "gait": "walk",
                                     "duration": 2, "target": {"stride": 0.8}})
    assert run(["simulate", course, "-o", str(tmp_path / "out.npz")]) == 0
    tables = sorted(p.relative_to(tmp_path) for p in tmp_path.rglob("*.npz") if p.name != "out.npz")
    assert [p.parent for p in tables] == [Path("cache/tables")] and tables[0].name.startswith("escaped-walk-")
