"""The engine's motion, course for course, as recorded by `tools/record_reference.py` before the
core was reorganised (issue 18): the courses the test suite runs, the demo's and the benchmark's.
A change that means to change the motion records them again, in the same commit."""

import json
from pathlib import Path

import numpy as np
import pytest

from dog_gait.core.course import parse_course
from dog_gait.core.prepare import prepare
from dog_gait.core.simulation import Simulation
from support import tracked

REFERENCE = Path(__file__).resolve().parent / "data" / "reference.npz"
TOLERANCE = 1e-9      # m


@pytest.fixture(scope="module")
def reference():
    with np.load(REFERENCE) as data:
        return {key: data[key] for key in data.files}


def _index():
    with np.load(REFERENCE) as data:
        return json.loads(str(data["index"]))


INDEX = _index()


# `make test-core` compares every sixty-fourth course; `make test` all of them.
@pytest.mark.parametrize("n", [pytest.param(n, marks=() if n % 64 == 0 else pytest.mark.slow)
                               for n in range(len(INDEX))], ids=lambda n: f"{n}-{INDEX[n]['frames']}f")
def test_the_motion_is_the_recorded_one(reference, n):
    entry = INDEX[n]
    motion = Simulation(prepare(tracked(parse_course(entry["course"]), entry["tracks"]))).run()
    assert len(motion["com"]) == entry["frames"]
    np.testing.assert_array_equal(np.packbits(motion["contact"], axis=None), reference[f"{n}.contact"])
    np.testing.assert_allclose(motion["com"], reference[f"{n}.com"], atol=TOLERANCE, rtol=0)
    np.testing.assert_allclose(motion["points"][::entry["point_stride"]], reference[f"{n}.points"], atol=TOLERANCE,
                               rtol=0)
