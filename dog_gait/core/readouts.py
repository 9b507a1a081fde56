"""What the Dog panel reads out of a simulated course at a frame (no bpy): the stride and speed
there, the next hurdle ahead and how far before it the dog takes off."""

from __future__ import annotations

import numpy as np

from .simulation import Simulation


def readouts(simulation: Simulation, frame: int, hurdles: list) -> dict:
    """At course ``frame`` (clipped to the course): ``stride`` (m) and ``speed`` (m/s) over the
    stride before it, and, of ``hurdles`` [(name, distance m along the path)] in course order,
    the ``next`` one ahead as (name, m ahead) and the ``takeoff`` distance before it (m)."""
    frame = int(np.clip(frame, 0, simulation.frame_count - 1))
    period = float(simulation.period[frame])
    back = min(frame, max(1, int(round(period * simulation.fps))))
    here = simulation.pose(frame).com
    travel = float(np.linalg.norm((here - simulation.pose(frame - back).com)[:2]))
    speed = travel * simulation.fps / back if back else 0.0
    out = {"stride": speed * period, "speed": speed}
    start = simulation.course.start_position
    along = float(start[1] - here[1])
    # The take-off as the engine has it, at its sample, whatever the frames that sample it.
    engine = simulation.engine
    for (name, distance), (takeoff, _) in zip(hurdles, engine.events()):
        if distance > along:
            out["next"] = (name, distance - along)
            if takeoff >= 0:
                out["takeoff"] = float(distance - (start[1] - engine.pose(int(takeoff)).com[1]))
            break
    return out
