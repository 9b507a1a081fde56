"""Command line: ``python -m dog_gait simulate COURSE.json -o MOTION.npz`` (or ``-o CLIP.bvh``),
``python -m dog_gait metrics MOTION.npz [--json]``, ``python -m dog_gait extract CLIP.bvh --map
MAP.toml --gait NAME -o GAIT.toml`` and ``python -m dog_gait render COURSE.json --out DIR``
(needs bpy: the bpy module, or Blender itself with ``blender -b --python-expr``). Bad input exits
with code 2 and one line."""

from __future__ import annotations

import argparse
import json
import re
import sys
import warnings
from pathlib import Path

from .core.bvh import BvhError, read_bvh, write_simulation
from .core.course import CourseError, load_course
from .core.extract import SAMPLES_RANGE, ExtractError, clip_from_bvh, extract, read_map
from .core.files import FileError, exists, output_path, write_atomically
from .core.gait import GAIT_NAME
from .core.rigspec import RigError, load_rig
from .core.metrics import (
    MotionError, difference, format_difference, format_metrics, load_motion, metrics, save_motion)
from .core.prepare import prepare
from .core.simulation import Simulation

_PROGRESS_FRAMES = 3000   # courses longer than this print progress


def _simulate(args) -> int:
    output = output_path(args.output, (".npz", ".bvh"))
    course = load_course(args.course)
    simulation = Simulation(prepare(course))

    def progress(done, total):
        if done == total or done % (32 * 64) == 0:
            print(f"simulate: frame {done}/{total}", file=sys.stderr, flush=True)

    if output.suffix.lower() == ".bvh":
        write_simulation(output, simulation)
    else:
        save_motion(output, simulation.run(progress if simulation.frame_count > _PROGRESS_FRAMES else None))
    print(f"wrote {output}: {simulation.frame_count} frames at {course.fps:g} fps")
    return 0


def _metrics(args) -> int:
    motion = load_motion(args.motion)
    figures = metrics(motion)
    against = None
    if args.against is not None:
        other = load_motion(args.against)
        try:
            against = difference(motion, other, figures)
        except MotionError as exc:
            raise MotionError(f"{args.motion} --against {args.against}: {exc}") from None
    if args.json:
        print(json.dumps(figures if against is None else {**figures, "against": against}, indent=2))
    else:
        print(format_metrics(figures) + ("" if against is None else "\n" + format_difference(against)))
    return 0


def _extract(args) -> int:
    output = output_path(args.output, (".toml",))
    rig = load_rig(args.rig)
    clip = clip_from_bvh(read_bvh(args.clip, units=args.units, up=args.up))
    result = extract(clip, rig, read_map(args.map), args.gait, samples=args.samples)
    text = result.text.encode()
    write_atomically(output, lambda handle: handle.write(text))
    print(result.report)
    print(f"wrote {output}")
    return 0


def _samples(text: str) -> int:
    return _whole(text, SAMPLES_RANGE, "points per stride")


def _gait_name(text: str) -> str:
    if not re.fullmatch(GAIT_NAME, text):
        raise argparse.ArgumentTypeError(f"{text[:40]!r}: a gait's name is 1 to 32 letters, digits, '_' or '-', "
                                         "beginning with a letter")
    return text


def _frames(text: str):
    first, _, last = text.partition(":")
    try:
        return int(first), int(last)
    except ValueError:
        raise argparse.ArgumentTypeError(f"{text!r} is not A:B (first and last frame)") from None


RESOLUTION_RANGE = (16, 8192)    # pixels, each way
SAMPLES_RENDER_RANGE = (1, 4096)


def _resolution(text: str):
    width, _, height = text.lower().partition("x")
    try:
        size = int(width), int(height)
    except ValueError:
        size = None
    low, high = RESOLUTION_RANGE
    if size is None or not all(low <= n <= high for n in size):
        raise argparse.ArgumentTypeError(f"{text!r} is not WxH in pixels, each {low} to {high}")
    return size


def _render_samples(text: str) -> int:
    return _whole(text, SAMPLES_RENDER_RANGE, "render samples")


def _whole(text: str, bounds, what: str) -> int:
    try:
        value = int(text)
    except ValueError:
        value = None
    if value is None or not bounds[0] <= value <= bounds[1]:
        raise argparse.ArgumentTypeError(f"{text!r} is not a whole number of {what} in [{bounds[0]}, {bounds[1]}]")
    return value


def _render(args) -> int:
    """The course loaded, its frames and the folder checked and the course simulated (hurdles
    planned) before bpy is loaded or anything made, so that bad input leaves nothing behind."""
    course = load_course(args.course)
    first, last = args.frames or (1, course.frame_count)
    if not 1 <= first <= last <= course.frame_count:
        raise CourseError(f"{args.course}: --frames {first}:{last}: the course's frames are 1 to {course.frame_count}, "
                          "the first no later than the last")
    out = Path(args.out)
    if exists(out) and not out.is_dir():
        raise FileError(f"--out: {out} is a file, not a folder")
    simulation = Simulation(prepare(course))

    from .blender import register, unregister   # needs bpy: the bpy module, or Blender running this
    from .blender.render import render

    registered = False
    try:
        register()
        registered = True
    except (ValueError, RuntimeError):
        pass   # inside a Blender with the extension enabled: its classes serve
    try:
        try:
            (out / "frames").mkdir(parents=True, exist_ok=True)
        except OSError as exc:
            raise FileError(f"--out: {out}: cannot make the folder ({exc.strerror or exc})") from None
        render(simulation, out, Path(args.course).stem, engine=args.engine, frames=(first, last),
               resolution=args.resolution, samples=args.samples, progress=lambda line: print(line, flush=True))
    finally:
        if registered:
            unregister()
    return 0


class _Parser(argparse.ArgumentParser):
    """Bad arguments in one line, with exit code 2, as every other bad input."""

    def error(self, message):
        self.exit(2, f"error: {self.prog}: {one_line(message)} (see --help)\n")


def main(argv=None) -> int:
    parser = _Parser(prog="python -m dog_gait", description="Procedural dog locomotion.")
    commands = parser.add_subparsers(dest="command", required=True)
    simulate = commands.add_parser("simulate", help="run a course file into a motion file (.npz)")
    simulate.add_argument("course")
    simulate.add_argument("-o", "--output", required=True)
    simulate.set_defaults(run=_simulate)
    figures = commands.add_parser("metrics", help="print a motion file's quality figures")
    figures.add_argument("motion")
    figures.add_argument("--json", action="store_true")
    figures.add_argument("--against", metavar="OTHER.npz",
                         help="a motion file of the same course at another frame rate: how far they are apart")
    figures.set_defaults(run=_metrics)
    clip = commands.add_parser("extract", help="make a gait file from a motion capture clip (BVH)")
    clip.add_argument("clip")
    clip.add_argument("--map", required=True, help="TOML: [map] joint = \"clip joint\" for the rig's joints")
    clip.add_argument("--gait", required=True, type=_gait_name, help="the new gait's name")
    clip.add_argument("-o", "--output", required=True, help="the gait file to write (.toml)")
    clip.add_argument("--rig", default="labrador", help="the rig whose joints and convention it is in")
    clip.add_argument("--units", choices=("auto", "m", "cm", "mm"), default="auto")
    clip.add_argument("--up", choices=("auto", "y", "z"), default="auto", help="the clip's up axis")
    clip.add_argument("--samples", type=_samples, default=24, help="points per stride (default 24)")
    clip.set_defaults(run=_extract)
    render = commands.add_parser("render", help="build a scene from a course file and render it (needs bpy)")
    render.add_argument("course")
    render.add_argument("--out", required=True, help="output directory")
    render.add_argument("--engine", choices=("workbench", "eevee", "cycles"), default="workbench")
    render.add_argument("--frames", type=_frames, default=None, help="A:B, first and last frame (default: all)")
    render.add_argument("--resolution", type=_resolution, default=(640, 360), help="WxH (default 640x360)")
    render.add_argument("--samples", type=_render_samples, default=16, help="render samples (EEVEE, Cycles)")
    render.set_defaults(run=_render)
    args = parser.parse_args(argv)
    try:
        return args.run(args)
    except (CourseError, BvhError, ExtractError, RigError, FileError, MotionError) as exc:
        print(f"error: {one_line(str(exc))}", file=sys.stderr)
        return 2


def one_line(text: str) -> str:
    """``text`` with what would break it or garble it (a newline in a file's name) escaped."""
    return "".join(c if c.isprintable() else c.encode("unicode_escape").decode("ascii") for c in text)


if __name__ == "__main__":
    # A warning (a cached table built again, say) is one line too.
    warnings.formatwarning = lambda message, *_args, **_kwargs: f"warning: {one_line(str(message))}\n"
    sys.exit(main())
