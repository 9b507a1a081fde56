"""Motion selection for hurdle courses, the paper's figure 2 (no bpy).

Four phases per hurdle: normal running; stride adjustment, so that the dog's take-off step lands
exactly at the ideal distance before the bar; a jump sized to the hurdle; landing and a return to
the free stride. The jump's size comes from a lookup table of jumps measured by running the
engine (clearance of the whole body, skin radii included, over a bar at each distance), and the
adjusted stride from the gait's stride table, both inverted by interpolation. Because a stride
change takes a few frames to settle, the plan is run and its take-off error corrected until it
is within ``TAKEOFF_TOLERANCE``.
"""

from __future__ import annotations

import hashlib
from dataclasses import dataclass, replace

import numpy as np
from scipy.interpolate import PchipInterpolator
from scipy.optimize import brentq

from .course import JUMP_SPEED_RANGE, CourseError
from .gait import G
from .rigspec import PAW_ORDER
from .tables import TargetError, cache_path, cached_arrays, gait_table

MARGIN = 0.03               # m of clear air over the bar for the whole body, skin included
ALLOWANCE = 0.07            # m the adjusted approach may cost a jump against the table's free one
LOWEST_AIM = 0.15           # m: even a low bar gets a jump with a clear span wide enough to aim at
FLIGHTS = np.linspace(0.2, 0.75, 12)  # s, the jump table's grid (the jump's own range)
ZONE_STRIDES = 3            # the adjustment zone is at least this many strides
TAKEOFF_TOLERANCE = 0.02    # m, how close to the ideal take-off point the plan must land
PASSES = 8
RUN_ON = 1.0                # s the course must go on after a hurdle's landing, to measure the jump by
SIZE_TOLERANCE = 0.002      # of the wanted size: how close a jump sized by length or height must come
SIZE_PASSES = 4
JUMP_TABLE_VERSION = 6
APPROACHES = ("trot", "gallop")
HURDLE_SPEED = 3.0          # m/s: the least speed over the ground a hurdle jump flies at, so that the
                            # whole body passes over the bar while the dog is in the air [EST]
_PROFILE_STEP = 0.01        # m between the bar positions the clearance is measured at


class PlanError(CourseError):
    """A hurdle course that cannot be run; the message names the hurdle and the limit."""


@dataclass(frozen=True)
class JumpTable:
    flight: np.ndarray      # (N,) s in the air
    clearance: np.ndarray   # (N,) m, the lowest body point's height over the best bar position
    takeoff: np.ndarray     # (N,) m, that bar position ahead of the centre of mass at take-off
    length: np.ndarray      # (N,) m the centre of mass travels from take-off to touchdown
    apex: np.ndarray        # (N,) m, the top of the centre of mass's parabola above the ground

    def flight_for(self, height: float) -> float | None:
        """The shortest flight whose clearance is ``height`` plus the margin (None if none is)."""
        wanted = height + MARGIN
        if wanted > self.clearance.max():
            return None
        above = np.flatnonzero(self.clearance >= wanted)[0]
        if above == 0:
            return float(self.flight[0])
        f0, f1 = self.flight[above - 1], self.flight[above]
        c0, c1 = self.clearance[above - 1], self.clearance[above]
        return float(f0 + (wanted - c0) * (f1 - f0) / (c1 - c0))

    def flight_giving(self, field: str, wanted: float) -> float:
        """The shortest flight whose jump ``field`` ("length" or "apex") is ``wanted``, from the
        table's monotone cubic interpolant; a TargetError states the reachable range."""
        curve = PchipInterpolator(self.flight, getattr(self, field))
        fine = np.linspace(self.flight[0], self.flight[-1], 200)
        values = curve(fine)
        if not values.min() <= wanted <= values.max():
            raise TargetError(f"{wanted:g} m is out of reach: reachable {values.min():.3f}-{values.max():.3f} m")
        crossing = np.flatnonzero(np.diff(np.sign(values - wanted)) != 0)
        if not crossing.size:                    # wanted is exactly a sampled value
            return float(fine[np.argmin(np.abs(values - wanted))])
        return float(brentq(lambda f: curve(f) - wanted, fine[crossing[0]], fine[crossing[0] + 1], xtol=1e-10))

    def slope(self, flight: float) -> float:
        """d clearance / d flight near ``flight``, m/s."""
        return float(np.interp(flight, 0.5 * (self.flight[1:] + self.flight[:-1]),
                               np.diff(self.clearance) / np.diff(self.flight)))

    def at(self, flight: float, field: str) -> float:
        return float(np.interp(flight, self.flight, getattr(self, field)))

    @property
    def highest(self) -> float:
        """The highest bar this dog is sure to clear from an adjusted approach."""
        return float(self.clearance.max() - MARGIN - ALLOWANCE)


def jump_size(motion: dict, n: int) -> tuple[float, float]:
    """(length, apex) of jump ``n``: how far the centre of mass travels over the ground from the
    take-off instant to the touchdown instant, and the height of its parabola's top."""
    fps = float(motion["fps"])
    takeoff, touchdown = motion["jumps"][n]
    frame = int(np.ceil(takeoff * fps - 1e-9)) - 1          # the last frame on the ground
    com = motion["com"]
    velocity = (com[frame] - com[frame - 1]) * fps
    length = float(np.linalg.norm(velocity[:2]) * (touchdown - takeoff))
    return length, float(com[frame, 2] + max(velocity[2], 0.0) ** 2 / (2 * G))


def clearance_profile(motion: dict, start: int, direction: np.ndarray, distances: np.ndarray) -> np.ndarray:
    """(D,) for a bar at each of ``distances`` ahead of the centre of mass at frame ``start``
    (along the unit ``direction``), the lowest height, skin included, at which any body point
    crosses its vertical plane, the crossing interpolated between frames."""
    ahead = (motion["points"][..., :2] - motion["com"][start, :2]) @ direction          # (F, P)
    height = motion["points"][..., 2] - motion["radii"][None, :]
    d0, d1, h0, h1 = ahead[:-1].ravel(), ahead[1:].ravel(), height[:-1].ravel(), height[1:].ravel()
    low, high = np.minimum(d0, d1), np.maximum(d0, d1)
    out = np.full(len(distances), np.inf)
    for i, x in enumerate(distances):
        crossing = (low <= x) & (high > x)
        if crossing.any():
            t = (x - d0[crossing]) / (d1[crossing] - d0[crossing])
            out[i] = (h0[crossing] + t * (h1[crossing] - h0[crossing])).min()
    return out


def jump_table(course, jump_alpha: float = 1.0, speed: float | None = None) -> JumpTable:
    """Jumps of every flight on the grid at ``jump_alpha`` and air ``speed`` (m/s; None: the
    approach's), from the course's approach gait and controls: from the cache (keyed by the
    rig's and gaits' data, the approach, the jump and the frame rate) or measured."""
    text = (f"{JUMP_TABLE_VERSION}:{course.rig.digest}:{sorted(g.digest for g in course.gaits.values())}:"
            f"{course.gait}:{course.alpha!r}:{course.period!r}:{course.fps!r}:{jump_alpha!r}:{speed!r}:"
            f"{FLIGHTS.tolist()}")
    path = cache_path(f"{course.rig.name}-jumps", hashlib.sha256(text.encode()).hexdigest()[:20])

    def build():
        table = measure_jumps(course, jump_alpha, speed)
        return {name: getattr(table, name) for name in JumpTable.__dataclass_fields__}

    return JumpTable(**cached_arrays(path, {name: FLIGHTS.shape for name in JumpTable.__dataclass_fields__}, build))


def measure_jumps(course, jump_alpha: float = 1.0, speed: float | None = None) -> JumpTable:
    """Run a jump of every flight on the grid from the course's approach and measure it."""
    from .simulation import Simulation

    distances = np.arange(0.0, 4.0, _PROFILE_STEP)
    direction = np.array([0.0, -1.0])
    measured = {name: [] for name in ("clearance", "takeoff", "length", "apex")}
    for flight in FLIGHTS:
        jump = _jump(course, flight, jump_alpha, speed)
        trial = replace(_trial(course, [{"time": 1.0, "jump": jump}]), duration=4.0,
                        start_position=(0.0, 0.0), start_heading=0.0, turn=0.0)
        simulation = Simulation(trial)
        motion = simulation.run()
        start, _ = simulation.joints.jumps[0]
        profile = clearance_profile(motion, start, direction, distances)
        best = int(np.argmax(np.where(np.isfinite(profile), profile, -np.inf)))
        length, apex = jump_size(motion, 0)
        for name, value in (("clearance", profile[best]), ("takeoff", distances[best]), ("length", length),
                            ("apex", apex)):
            measured[name].append(value)
    return JumpTable(flight=FLIGHTS.copy(), **{name: np.array(values) for name, values in measured.items()})


def _jump(course, flight, alpha=1.0, speed=None):
    gait = next(g for g in course.gaits.values() if g.kind == "jump")
    jump = {"gait": gait.name, "flight": float(flight), "alpha": float(alpha), "end": 0.0}
    if speed is not None:
        jump["speed"] = float(speed)
    return jump


def size_jumps(course):
    """The course with each jump that asks for a height or a length given the flight and the
    speed that achieve it. The table's inverse is the first guess; the jump as it comes out of
    its own approach (the hind step it leaves from, where that paw was planted) then corrects it,
    the flight through the table's slope and the speed in proportion, until each size is within
    ``SIZE_TOLERANCE``."""
    from .simulation import Simulation

    keys = [dict(key, jump=dict(key["jump"])) if "jump" in key else key for key in course.keys]
    jump_keys = [key for key in keys if "jump" in key]
    sized = [(n, key["jump"]) for n, key in enumerate(jump_keys) if {"length", "height"} & set(key["jump"])]
    # The tables the course was parsed with: at the speed asked for, or at the approach's.
    tables = {n: jump_table(_approach(course, jump_keys[n]["time"]), jump["alpha"],
                            None if jump.get("length_sets") == "speed" else jump.get("speed"))
              for n, jump in sized}
    for _ in range(SIZE_PASSES):
        motion = Simulation(replace(course, keys=tuple(keys), sized=True)).run()
        worst = 0.0
        for n, jump in sized:
            length, apex = jump_size(motion, n)
            if "height" in jump:
                worst = max(worst, abs(apex - jump["height"]) / jump["height"])
                slope = PchipInterpolator(tables[n].flight, tables[n].apex).derivative()(jump["flight"])
                jump["flight"] = float(np.clip(jump["flight"] + (jump["height"] - apex) / max(slope, 1e-3),
                                               tables[n].flight[0], tables[n].flight[-1]))
            if "length" in jump:
                worst = max(worst, abs(length - jump["length"]) / jump["length"])
                if jump["length_sets"] == "flight":
                    jump["flight"] = float(np.clip(jump["flight"] * jump["length"] / length,
                                                   tables[n].flight[0], tables[n].flight[-1]))
                else:
                    jump["speed"] = float(np.clip(jump["speed"] * jump["length"] / length, *JUMP_SPEED_RANGE))
        if worst <= SIZE_TOLERANCE:
            break
    return replace(course, keys=tuple(keys), sized=True)


def _approach(course, time):
    """The course's gait and controls in effect at ``time``, as a course of their own."""
    gait, alpha, period, _, _ = course.controls()
    frame = min(int(round(time * course.fps)), course.frame_count - 1)
    return replace(course, gait=str(gait[frame]), alpha=float(alpha[frame]), period=float(period[frame]),
                   keys=(), hurdles=())


def plan(course):
    """The course with the keys that run its hurdles: stride adjustments and sized jumps."""
    if course.gait not in APPROACHES:
        raise PlanError(f"{course.source}: gait: a hurdle course needs a {' or '.join(APPROACHES)} approach, "
                        f"not a {course.gait}")
    strides = gait_table(course.rig, course.gaits, course.gait)
    free = strides.stride_at(course.alpha, course.period)
    air = max(free / course.period, HURDLE_SPEED)
    jumps = jump_table(course, 1.0, air)
    heading = np.radians(course.start_heading)
    direction = np.array([np.sin(heading), -np.cos(heading)])        # heading 0 faces -Y
    start = np.asarray(course.start_position, dtype=float)
    keys, landed = [], 0.0
    for i, hurdle in enumerate(course.hurdles):
        where = f"{course.source}: hurdles[{i}]"
        if hurdle["height"] > jumps.highest:
            raise PlanError(f"{where}: height {hurdle['height']:g} m is more than this dog clears at a "
                            f"{course.gait} (up to {jumps.highest:.2f} m)")
        flight = jumps.flight_for(max(hurdle["height"] + ALLOWANCE, LOWEST_AIM)) or float(FLIGHTS[-1])
        ideal = hurdle["distance"] - jumps.at(flight, "takeoff")        # centre of mass at take-off
        if ideal - ZONE_STRIDES * free < landed + 0.5 * free:
            before = "the previous landing" if i else "the start"
            raise PlanError(f"{where}: too close to {before} to adjust for: the stride "
                            f"adjustment needs {ZONE_STRIDES * free + 0.5 * free:.2f} m before the take-off "
                            f"point, {ideal - landed:.2f} m are left")
        keys, landed = _plan_hurdle(course, keys, hurdle, jumps, air, free, strides, start, direction, where)
    return replace(course, keys=tuple(keys), planned=True)


def _plan_hurdle(course, keys, hurdle, jumps, air, free, strides, start, direction, where):
    """Keys for one more hurdle: an alpha change at the first hind step of the adjustment zone
    that fits a whole number of strides to the take-off point, the jump, and the free alpha
    after it. Each pass runs the plan and measures its jump as it really comes out of the
    adjusted approach: how high the body clears a bar at each distance, and where it takes off;
    the flight and the stride are corrected until the bar sits at the jump's best distance with
    the margin over it."""
    from .simulation import Simulation

    fps, period = course.fps, course.period
    # Aim higher than needed: the adjusted approach changes the jump a little.
    flight = jumps.flight_for(max(hurdle["height"] + ALLOWANCE, LOWEST_AIM)) or float(FLIGHTS[-1])
    ideal = hurdle["distance"] - jumps.at(flight, "takeoff")
    motion = Simulation(_trial(course, keys), legs=False)
    hind = [PAW_ORDER.index("LH"), PAW_ORDER.index("RH")]
    stance = motion.joints.stance[:, hind]
    steps = np.flatnonzero((stance[1:] & ~stance[:-1]).any(axis=1)) + 1
    along = (_com_track(motion) - start) @ direction
    # The zone starts at the last hind step that leaves at least three strides to go, after the
    # previous jump has landed.
    settled = motion.joints.jumps[-1][1] if len(motion.joints.jumps) else 0
    if along[-1] < ideal:
        raise _beyond_reach(where, hurdle, along[-1], course)
    candidates = steps[(steps >= settled) & (along[steps] <= ideal - ZONE_STRIDES * free + 1e-9)]
    if not candidates.size:
        before = "the previous landing" if keys else "the start"
        raise PlanError(f"{where}: too close to {before} to adjust for: the stride adjustment needs "
                        f"{ZONE_STRIDES * free:.2f} m before the take-off point")
    first = int(candidates[-1])
    count = max(ZONE_STRIDES, int(round((ideal - along[first]) / free)))

    t0 = first / fps
    distances = np.arange(0.0, 4.0, _PROFILE_STEP)
    wanted = hurdle["height"] + MARGIN
    for _ in range(PASSES):
        stride = (ideal - along[first]) / count
        alpha, adjusted = _controls_for(strides, stride, free / period, period, where)
        trial = keys + [{"time": t0, "alpha": alpha, "period": adjusted},
                        {"time": t0 + (count - 0.25) * adjusted, "jump": _jump(course, flight, 1.0, air)}]
        simulation = Simulation(_trial(course, trial))
        spans = simulation.joints.jumps
        if len(spans) < sum("jump" in key for key in keys) + 1:
            raise _beyond_reach(where, hurdle, along[-1], course)
        jump_start, jump_end = spans[-1]
        motion = simulation.run()
        at = (motion["com"][jump_start, :2] - start) @ direction
        profile = clearance_profile(motion, jump_start, direction, distances)
        bar = hurdle["distance"] - at
        if jump_end + RUN_ON * course.fps > course.frame_count:
            raise PlanError(f"{where}: the course ends {(course.frame_count - jump_end) / course.fps:.2f} s after "
                            f"this hurdle's landing; it needs {RUN_ON:g} s to run on")
        profile = np.where(np.isfinite(profile), profile, 0.0)
        clear = float(np.interp(bar, distances, profile))
        if clear >= wanted:
            break
        window = distances[profile >= wanted]
        if window.size:        # move the take-off so that the bar falls mid-way over the clear span
            miss = (hurdle["distance"] - 0.5 * (window[0] + window[-1])) - at
            ideal += float(np.clip(miss, -0.3 * free, 0.3 * free))   # a step at a time, no skipped step
        else:                  # fly longer by what the clearance lacks (the table's slope)
            flight = float(np.clip(flight + (wanted - profile.max()) / jumps.slope(flight) + 0.01,
                                   FLIGHTS[0], FLIGHTS[-1]))
    else:
        raise PlanError(f"{where}: no jump from this approach clears {hurdle['height']:g} m with "
                        f"{MARGIN:g} m to spare (best {profile.max() - MARGIN:.2f} m)")
    landed = (motion["com"][jump_end - 1, :2] - start) @ direction
    after = jump_end / fps + 1.0 / fps
    trial[-1]["jump"]["end"] = after
    return trial + [{"time": after, "alpha": course.alpha, "period": course.period}], landed


def _beyond_reach(where, hurdle, reach, course):
    return PlanError(f"{where}: distance {hurdle['distance']:g} m is out of reach: the dog runs {reach:.1f} m in "
                     f"the course's {course.duration:g} s, and must take off before the bar, land and run on "
                     f"{RUN_ON:g} s after it")


def _trial(course, keys):
    """The course with these keys and no hurdles, so that it runs as it is, unplanned."""
    return replace(course, keys=tuple(keys), hurdles=())


def _controls_for(strides, stride, speed, period, where):
    """(alpha, period) for an adjusted stride: at the free running speed if the gait's periods
    allow it (the jump that follows depends on the approach speed), else at the free period."""
    try:
        return strides.solve(stride=stride, speed=speed)
    except TargetError:
        pass
    try:
        return strides.solve(stride=stride, period=period)
    except TargetError as exc:
        raise PlanError(f"{where}: the stride adjustment needs a {exc}") from None


def _com_track(simulation):
    return simulation.run()["com"][:, :2]
