"""What the Dog panel reads out of a simulated course at a frame (no bpy): the stride and speed
there, the next hurdle ahead and how far before it the dog takes off."""

from __future__ import annotations

import weakref

import numpy as np

from .path import make_path
from .simulation import Simulation

# Each simulation's centre of mass along its course at every engine sample, once it is asked for.
_ALONG: weakref.WeakKeyDictionary = weakref.WeakKeyDictionary()


def readouts(simulation: Simulation, frame: int, hurdles: list) -> dict:
    """At course ``frame`` (clipped to the course): ``stride`` (m) and ``speed`` (m/s) over the
    stride before it, and, of ``hurdles`` [(name, distance m along the path)] in course order,
    the ``next`` one ahead as (name, m ahead) and the ``takeoff`` distance before it (m), the
    distances measured along the course's path (or its straight line) as its hurdles' are."""
    frame = int(np.clip(frame, 0, simulation.frame_count - 1))
    period = float(simulation.period[frame])
    back = min(frame, max(1, int(round(period * simulation.fps))))
    here = simulation.pose(frame).com
    travel = float(np.linalg.norm((here - simulation.pose(frame - back).com)[:2]))
    speed = travel * simulation.fps / back if back else 0.0
    out = {"stride": speed * period, "speed": speed}
    engine = simulation.engine
    along = _along(simulation)
    now = float(np.interp(frame / simulation.fps, engine.time, along))
    # The take-off as the engine has it, at its sample, whatever the frames that sample it.
    for (name, distance), (takeoff, _) in zip(hurdles, engine.events()):
        if distance > now:
            out["next"] = (name, distance - now)
            if takeoff >= 0:
                out["takeoff"] = float(distance - along[int(takeoff)])
            break
    return out


def _along(simulation: Simulation) -> np.ndarray:
    """(S,) m the centre of mass has come along the course's path (or, without one, along its
    straight line from its start) at each of the engine's samples: the path's distance, found
    sample after sample so that a path that passes near itself is followed, not jumped."""
    if simulation not in _ALONG:
        engine, course = simulation.engine, simulation.course
        com = (engine.legs.com if engine.solved else engine.run()["com"])[:, :2]
        if course.path is not None:
            _ALONG[simulation] = make_path(course.path).project(com)[0]
        else:
            _ALONG[simulation] = (com - np.asarray(course.start_position)) @ course.direction
    return _ALONG[simulation]
