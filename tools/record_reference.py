"""Record the engine's motion for the courses the test suite runs, the demo and the benchmark's,
so that a change that must not change the motion (issue 18's refactor) can be checked against it
(`tests/test_reference.py`).

    .venv/bin/python tools/record_reference.py [--out tests/data/reference.npz]

The courses are found by running the test modules of ``TESTS`` (those that simulate courses)
with a plugin that notes every course a test module hands to ``Simulation`` (the planner's and
the tables' own runs are not noted), each once.
For each, the file keeps the course (JSON, with any control tracks per frame or per engine sample), and its motion's
centre of mass and contact at every frame, and every point at every 25th frame (every 50th for
the ten-minute benchmark course): enough to see any change in the motion, in a few MB.
"""

from __future__ import annotations

import argparse
import hashlib
import json
import sys
from pathlib import Path

import numpy as np

REPO = Path(__file__).resolve().parents[1]
sys.path[:0] = [str(REPO), str(REPO / "tests")]

POINT_STRIDE = 25
LONG_POINT_STRIDE = 50
LONG = 6000            # frames: a course this long keeps its points every LONG_POINT_STRIDE frames
# The tests whose courses are noted: the core's (the Blender tests build theirs from scenes).
TESTS = ("tests/test_simulation.py", "tests/test_jump.py", "tests/test_planner.py", "tests/test_tracks.py",
         "tests/test_gait.py", "tests/test_tables.py", "tests/test_extract.py", "tests/test_bad_input.py",
         "tests/test_rates.py", "tests/test_standing.py")


class Noted:
    """A pytest plugin: every course a test module gives ``Simulation``, as (data, tracks)."""

    def __init__(self):
        self.courses: dict[str, tuple[dict, dict]] = {}

    def pytest_configure(self, config):
        from dog_gait.core.simulation import Simulation

        original = Simulation.__init__
        noted = self.courses

        def noting(simulation, course, *args, **kwargs):
            original(simulation, course, *args, **kwargs)     # (a course refused is not noted)
            caller = sys._getframe(1).f_globals.get("__name__", "")
            # (Courses with gait files of their own name temporary files: they cannot be run again.)
            if (caller.split(".")[-1].startswith("test_") and isinstance(course.data, dict) and course.data
                    and "gaits" not in course.data):
                try:
                    text = json.dumps(course.data, sort_keys=True)
                except (TypeError, ValueError):
                    text = None
                if text is not None and course.rig.path.name == "labrador.toml" and course.rig.name == "labrador":
                    # (A path's turn track is the steering's, which the course's prepare gives again.)
                    steered = {"turn"} if course.path is not None else set()
                    tracks = {name: np.asarray(values).tolist() for name, values in course.tracks.items()
                              if name not in steered}
                    tracks.update({f"samples.{name}": np.asarray(values).tolist()
                                   for name, values in course.sample_tracks.items() if name not in steered})
                    key = hashlib.sha256((text + json.dumps(tracks, sort_keys=True)).encode()).hexdigest()[:16]
                    noted.setdefault(key, (course.data, tracks))

        Simulation.__init__ = noting


def demo_and_bench() -> list[tuple[dict, dict]]:
    sys.path.insert(0, str(REPO / "bench"))
    from bench import long_course

    return [(json.loads((REPO / "demo" / "demo.json").read_text()), {}), (long_course(10), {})]


def record(courses, out: Path) -> None:
    from dog_gait.core.course import parse_course
    from dog_gait.core.prepare import prepare
    from dog_gait.core.simulation import Simulation
    from support import tracked

    arrays, index = {}, []
    for n, (data, tracks) in enumerate(courses):
        motion = Simulation(prepare(tracked(parse_course(data), tracks))).run()
        stride = LONG_POINT_STRIDE if len(motion["com"]) > LONG else POINT_STRIDE
        arrays[f"{n}.com"] = motion["com"]
        arrays[f"{n}.contact"] = np.packbits(motion["contact"], axis=None)
        arrays[f"{n}.points"] = motion["points"][::stride]
        index.append({"course": data, "tracks": tracks, "frames": len(motion["com"]), "point_stride": stride})
        print(f"recorded {n + 1}/{len(courses)}: {len(motion['com'])} frames", file=sys.stderr)
    arrays["index"] = np.array(json.dumps(index))
    np.savez_compressed(out, **arrays)


def main(argv=None) -> int:
    parser = argparse.ArgumentParser(description=__doc__.splitlines()[0])
    parser.add_argument("--out", default=str(REPO / "tests" / "data" / "reference.npz"))
    args = parser.parse_args(argv)
    import pytest

    plugin = Noted()
    code = pytest.main(["-q", "-p", "no:cacheprovider", "-x", *[str(REPO / t) for t in TESTS]], plugins=[plugin])
    if code != 0:
        print("record_reference: the tests failed; nothing recorded", file=sys.stderr)
        return 1
    courses = sorted(plugin.courses.values(), key=lambda item: json.dumps(item, sort_keys=True)) + demo_and_bench()
    record(courses, Path(args.out))
    print(f"wrote {args.out}: {len(courses)} courses")
    return 0


if __name__ == "__main__":
    sys.exit(main())
