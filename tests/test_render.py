"""Headless renders of a course: Workbench in a subprocess (a missing EGL aborts the process),
Cycles in-process, the footfall diagram, and `make demo` on a shortened course."""

import json
import os
import subprocess
import sys

import numpy as np

from support import REPO
from dog_gait.core.course import parse_course
from dog_gait.core.footfall import column_of, footfall_diagram, row_span
from dog_gait.core.path import direction_of
from dog_gait.core.prepare import prepare
from dog_gait.core.simulation import Simulation

SHORT = {"fps": 24, "duration": 5.0, "gait": "trot", "hurdles": [{"distance": 5.0, "height": 0.35}]}
SKY = np.array([0.55, 0.70, 0.90])
HURDLE = np.array([0.85, 0.12, 0.10])
COAT = np.array([0.80, 0.58, 0.30])


def run(args, tmp_path, **kw):
    env = dict(os.environ, HOME=str(tmp_path))
    return subprocess.run(args, cwd=REPO, env=env, capture_output=True, text=True, timeout=900, **kw)


def write_course(tmp_path, course, name="demo"):
    path = tmp_path / f"{name}.json"
    path.write_text(json.dumps(course))
    return path


def read_png(path):
    """(H, W, 4) pixels of a PNG, through Blender in a subprocess (no image library here)."""
    out = path.with_suffix(".npy")
    code = ("import sys, numpy as np, bpy; sys.path.insert(0, %r); from dog_gait.blender.render import read_png; "
            "np.save(%r, read_png(%r))" % (str(REPO), str(out), str(path)))
    subprocess.run([sys.executable, "-c", code], check=True, capture_output=True, env=dict(os.environ, HOME=str(path.parent)))
    return np.load(out)


def classify(pixels):
    """Masks of the dog's coat, the hurdle's red and neither sky nor ground, by colour."""
    r, g, b = pixels[..., 0], pixels[..., 1], pixels[..., 2]
    coat = (r > b + 0.1) & (g > b + 0.06) & (r - g < 0.15)     # yellow: red and green over blue
    red = (r > g + 0.15) & (np.abs(g - b) < 0.08)               # red alone
    return coat, red


def test_two_workbench_frames_show_the_dog_moving_on_and_the_hurdle(tmp_path):
    course = write_course(tmp_path, SHORT)
    result = run([sys.executable, "-m", "dog_gait", "render", str(course), "--out", str(tmp_path / "out"),
                  "--frames", "44:56", "--resolution", "320x180"], tmp_path)
    assert result.returncode == 0, result.stdout[-2000:] + result.stderr[-2000:]
    assert "render: frame 56 (13/13)" in result.stdout
    first, last = (read_png(tmp_path / "out" / "frames" / f"{f:05d}.png") for f in (44, 56))
    (coat0, red0), (coat1, red1) = classify(first), classify(last)
    assert coat0.sum() > 300 and coat1.sum() > 300          # the dog is there in both
    assert red0.sum() > 30 and red1.sum() > 30              # and the hurdle
    # Against the hurdle, which stands still, the dog runs on to the left: the camera is on its
    # left (+X) side and it runs towards -Y.
    def centre(mask):
        return np.flatnonzero(mask.any(axis=0)).mean()

    assert centre(coat1) - centre(red1) < centre(coat0) - centre(red0) - 20


def test_cycles_renders_a_tiny_frame_in_process(blender, tmp_path):
    from importlib import import_module

    render = import_module("bl_ext.user_default.dog_gait.dog_gait.blender.render")
    course = parse_course({**SHORT, "duration": 1.0, "hurdles": []})
    written = render.render(Simulation(prepare(course)), str(tmp_path / "out"), "tiny", engine="cycles", frames=(10, 10),
                            resolution=(64, 36), samples=2, progress=lambda line: None)
    pixels = render.read_png(written["frames"][0])
    assert pixels.shape == (36, 64, 4)
    coat, _ = classify(pixels)
    assert coat.sum() > 5 and np.ptp(pixels[..., :3]) > 0.2


def test_the_gait_diagram_draws_the_motions_contacts(tmp_path):
    motion = Simulation(prepare(parse_course(SHORT))).run()
    image = footfall_diagram(motion["contact"], 24.0, motion["jumps"], scale=3)
    from dog_gait.core.footfall import PAW_COLOURS

    for paw in range(4):
        top, bottom = row_span(paw)
        middle = (top + bottom) // 2
        for frame in range(len(motion["contact"])):
            pixel = image[middle, column_of(frame, 3) + 1, :3]
            on = np.allclose(pixel, PAW_COLOURS[paw])
            assert on == bool(motion["contact"][frame, paw]), (paw, frame)
    # The jump is shaded where no paw is down.
    takeoff, touchdown = motion["jumps"][0]
    airborne = int(np.ceil(takeoff * 24)) + 1
    assert not np.allclose(image[row_span(0)[0] + 2, column_of(airborne, 3) + 1, :3], 1.0)


def test_make_demo_renders_its_courses_side_by_side_each_into_its_folder(tmp_path):
    courses = [write_course(tmp_path, {**SHORT, "duration": 4.5}),
               write_course(tmp_path, {"fps": 24, "duration": 3.0, "gait": "trot", "path": [[0, 0], [0, -3], [2, -6]]},
                            name="bend")]
    out = tmp_path / "out"
    result = run(["make", "--no-print-directory", "demo", f"DEMO_COURSES={' '.join(map(str, courses))}",
                  f"DEMO_OUT={out}", "DEMO_ARGS=--resolution 160x90"], tmp_path)
    assert result.returncode == 0, result.stdout[-2000:] + result.stderr[-2000:]
    for name in ("demo.mp4", "demo.blend", "contact_sheet.png", "jump_strip.png", "gait_diagram.png"):
        assert (out / "demo" / name).stat().st_size > 1000, name
    assert len(list((out / "demo" / "frames").glob("*.png"))) == 109
    assert (out / "demo" / "demo.mp4").read_bytes()[4:8] == b"ftyp"
    assert len(list((out / "bend" / "frames").glob("*.png"))) == 73
    assert "bend: render: frame 73 (73/73)" in result.stdout and "demo: render: frame 109 (109/109)" in result.stdout
    # One course that cannot be run fails the demo, naming it, and the other still renders.
    broken = write_course(tmp_path, {"duration": -1.0}, name="broken")
    result = run(["make", "--no-print-directory", "demo", f"DEMO_COURSES={broken} {courses[1]}",
                  f"DEMO_OUT={tmp_path / 'again'}", "DEMO_ARGS=--resolution 160x90"], tmp_path)
    assert result.returncode != 0 and f"demo: {broken} failed" in result.stdout
    assert "broken: error: " in result.stdout
    assert len(list((tmp_path / "again" / "bend" / "frames").glob("*.png"))) == 73
    # The variable that named the one course before is refused, not quietly ignored.
    result = run(["make", "--no-print-directory", "demo", f"DEMO_COURSE={courses[0]}"], tmp_path)
    assert result.returncode != 0 and "DEMO_COURSE is now DEMO_COURSES" in result.stdout + result.stderr


def test_ctrl_c_on_make_demo_stops_every_render(tmp_path):
    """The renders run in the background, where a shell ignores the terminal's interrupt: they
    went on rendering after make had gone (the review found it)."""
    import signal
    import time

    # Long enough that neither could finish by itself within the wait below.
    courses = [write_course(tmp_path, {**SHORT, "duration": 20.0}), write_course(tmp_path, {**SHORT, "duration": 20.0},
                                                                                 name="other")]
    out = tmp_path / "out dir"                       # (a folder with a space in its name, too)

    def interruptible():
        signal.signal(signal.SIGINT, signal.SIG_DFL)
        os.setsid()

    make = subprocess.Popen(["make", "--no-print-directory", "demo", f"DEMO_COURSES={' '.join(map(str, courses))}",
                             f"DEMO_OUT={out}", "DEMO_ARGS=--resolution 160x90"], cwd=REPO,
                            env=dict(os.environ, HOME=str(tmp_path)), stdout=subprocess.DEVNULL,
                            stderr=subprocess.DEVNULL, preexec_fn=interruptible)
    deadline = time.time() + 600
    while not list(out.glob("*/frames/*.png")) and time.time() < deadline:
        time.sleep(0.5)
    assert list(out.glob("*/frames/*.png")), "no frame rendered"
    os.killpg(make.pid, signal.SIGINT)               # what Ctrl-C sends the terminal's foreground group
    make.wait(timeout=60)

    def group_alive():
        try:
            os.killpg(make.pid, 0)
            return True
        except ProcessLookupError:
            return False

    deadline = time.time() + 10
    while group_alive() and time.time() < deadline:
        time.sleep(0.2)
    assert not group_alive(), "a render went on after Ctrl-C"


def test_the_camera_keeps_the_dog_in_frame_along_a_bending_path(blender):
    """And side on: the camera was turned once for the whole course, with the course's overall
    travel, so along a U-bend it saw the dog head on and from behind."""
    from importlib import import_module

    from bpy_extras.object_utils import world_to_camera_view
    from mathutils import Vector

    render = import_module("bl_ext.user_default.dog_gait.dog_gait.blender.render")
    course = prepare(parse_course({"fps": 24, "duration": 12.0, "gait": "trot", "start": {"standing": True},
                                   "path": [[0, 0], [0, -8], [6, -14], [14, -14], [20, -8], [20, 0]]}))
    simulation = Simulation(course)
    heading = np.radians(simulation.run()["heading"])
    scene, _ = render.build_scene(simulation, progress=lambda line: None)
    for frame in range(1, course.frame_count + 1, 6):
        scene.frame_set(frame)
        com = Vector(simulation.pose(frame - 1).com)
        x, y, depth = world_to_camera_view(scene, scene.camera, com)
        assert 0.2 < x < 0.8 and 0.2 < y < 0.8 and depth > 2.0, (frame, tuple(com), x, y, depth)
        looking = scene.camera.matrix_world.to_3x3() @ Vector((0.0, 0.0, -1.0))
        facing = direction_of(heading[frame - 1])
        assert abs(looking.x * facing[0] + looking.y * facing[1]) < 0.5, (frame, tuple(looking), facing)


def test_bad_render_arguments_are_refused_before_anything_is_made(tmp_path):
    """Found by a search of bad input: the output folder was made before the course was read,
    and frames outside the course ended in an IndexError after the scene was saved."""
    course = write_course(tmp_path, {"duration": 1.0})
    (tmp_path / "a_file").write_text("")
    cases = {
        ("--frames", "5:1"): r"demo\.json: --frames 5:1: the course's frames are 1 to 31, the first no later than the last",
        ("--frames", "1:500"): r"--frames 1:500: the course's frames are 1 to 31",
        ("--resolution", "0x0"): r"argument --resolution: '0x0' is not WxH in pixels, each 16 to 8192",
        ("--resolution", "100000x100000"): r"argument --resolution: '100000x100000' is not WxH in pixels",
        ("--samples", "-1"): r"argument --samples: '-1' is not a whole number of render samples in \[1, 4096\]",
    }
    import re

    for extra, message in cases.items():
        result = run([sys.executable, "-m", "dog_gait", "render", str(course), "--out", str(tmp_path / "out"), *extra],
                     tmp_path)
        assert result.returncode == 2 and len(result.stderr.splitlines()) == 1, result.stderr[-2000:]
        assert re.search(message, result.stderr), result.stderr
    far = write_course(tmp_path, {"duration": 3.0, "hurdles": [{"distance": 50.0, "height": 0.3}]}, "far")
    for course_path, out, message in ((tmp_path / "nope.json", tmp_path / "out", r"nope\.json: cannot read course file"),
                                      (course, tmp_path / "a_file", r"--out: .*a_file is a file, not a folder"),
                                      (far, tmp_path / "out", r"far\.json: hurdles\[0\]: distance 50 m is out of reach")):
        result = run([sys.executable, "-m", "dog_gait", "render", str(course_path), "--out", str(out)], tmp_path)
        assert result.returncode == 2 and re.search(message, result.stderr), result.stderr[-2000:]
        assert result.stdout == ""
    assert not (tmp_path / "out").exists()
