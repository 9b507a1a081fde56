"""Lookup tables: what each control setting does, measured by running the engine (no bpy).

The paper's section 4.2.1: the stride and speed that a gait gives at each (alpha, period), and
the clearance, length and height that a jump gives at each flight, are not guessed from the data
but measured, by simulating a straight run at every node of a grid without rendering. At run
time a wanted stride, speed or jump size is turned back into controls by interpolating the
table (bicubic or monotone cubic, then a root find), not by picking the nearest node.

Tables are cached on disk (``$DOG_GAIT_CACHE``, else ``~/.cache/dog_gait``) through one helper,
:func:`cached_arrays`, keyed by a hash of the rig's and gaits' files, the engine's rate the
tables are measured at and this module's table versions (and a jump table's approach), so
editing either rebuilds them.
"""

from __future__ import annotations

import hashlib
import os
import re
import warnings
import zipfile
from dataclasses import dataclass
from pathlib import Path

import numpy as np
from scipy.interpolate import PchipInterpolator, RectBivariateSpline
from scipy.optimize import brentq

from .course import ENGINE_RATE, JUMP_FLIGHT_RANGE, Course
from .files import FileError, write_atomically
from .flight import ballistic_fit
from .gait import G, Gait
from .path import direction_of
from .rigspec import Rig
from .simulation import Simulation

TABLE_VERSION = 10
JUMP_TABLE_VERSION = 25
FLIGHTS = np.linspace(*JUMP_FLIGHT_RANGE, 12)  # s, the jump table's grid (the jump's own range)
# m: the bar positions ahead of the take-off at which a jump's clearance is measured, 1 cm apart.
PROFILE_DISTANCES = np.arange(0.0, 4.0, 0.01)
ALPHA_GRID = np.linspace(0.5, 1.5, 11)
ALPHA_SEARCH = 401      # alphas a speed alone is sought at when the course's own does not reach it
PERIOD_NODES = 7
SETTLE_STRIDES = 2      # strides run before measuring
MEASURED_STRIDES = 3


class TargetError(ValueError):
    """A stride or speed the gait cannot give; the message states the reachable range."""


@dataclass(frozen=True)
class GaitTable:
    gait: str
    alpha: np.ndarray       # (A,)
    period: np.ndarray      # (P,) s
    stride: np.ndarray      # (A, P) m per stride
    key: str

    @property
    def speed(self) -> np.ndarray:
        return self.stride / self.period[None, :]

    def _spline(self, values):
        return RectBivariateSpline(self.alpha, self.period, values, kx=3, ky=3)

    def stride_at(self, alpha, period) -> float:
        return float(self._spline(self.stride)(alpha, period)[0, 0])

    def speed_at(self, alpha, period) -> float:
        return self.stride_at(alpha, period) / period

    def solve(self, stride=None, speed=None, alpha=1.0, period=None, alpha_free=False) -> tuple[float, float]:
        """(alpha, period) giving ``stride`` (m) and/or ``speed`` (m/s). With both, the period is
        stride / speed; with a stride alone the period stays ``period``; with a speed alone alpha
        stays ``alpha`` if the gait's periods reach the speed there, and otherwise, when
        ``alpha_free``, becomes the alpha nearest it at which they do."""
        low, high = self.alpha[0], self.alpha[-1]
        if stride is not None:
            if speed is not None:
                period = stride / speed
                if not self.period[0] <= period <= self.period[-1]:
                    raise TargetError(
                        f"stride {stride:g} m at speed {speed:g} m/s needs a period of {period:.3f} s; "
                        f"the {self.gait} runs at {self.period[0]:g}-{self.period[-1]:g} s")
            return self._invert(lambda a: self.stride_at(a, period), stride, (low, high),
                                f"stride {stride:g} m", f"for the {self.gait} at period {period:g} s", "m"), period
        if speed is None:
            raise TargetError("a target needs a stride or a speed")
        if alpha_free:
            alpha = self._alpha_reaching(speed, alpha)
        found = self._invert(lambda p: self.speed_at(alpha, p), speed, (self.period[0], self.period[-1]),
                             f"speed {speed:g} m/s", f"for the {self.gait} at alpha {alpha:g}", "m/s",
                             " (give a stride too to change alpha)")
        return alpha, found

    def _alpha_reaching(self, speed: float, alpha: float) -> float:
        """``alpha`` if the gait's periods reach ``speed`` there, else the alpha nearest it, on a
        fine grid, at which they do; a speed no alpha reaches is a :class:`TargetError`."""
        ends = np.array([self.period[0], self.period[-1]])
        candidates = np.r_[alpha, np.linspace(self.alpha[0], self.alpha[-1], ALPHA_SEARCH)]
        speeds = np.array([[self.speed_at(a, p) for p in ends] for a in candidates])
        reaches = (speeds.min(axis=1) <= speed) & (speed <= speeds.max(axis=1))
        if not reaches.any():
            raise TargetError(f"speed {speed:g} m/s is out of reach for the {self.gait} at any alpha "
                              f"({self.alpha[0]:g}-{self.alpha[-1]:g}): reachable {speeds.min():.3f}-"
                              f"{speeds.max():.3f} m/s")
        return float(candidates[reaches][np.argmin(np.abs(candidates[reaches] - alpha))])

    @staticmethod
    def _invert(function, wanted, bounds, what, where, unit, hint=""):
        ends = [function(bounds[0]), function(bounds[1])]
        lowest, highest = min(ends), max(ends)
        if not lowest <= wanted <= highest:
            raise TargetError(f"{what} is out of reach {where}: reachable {lowest:.3f}-{highest:.3f} {unit}{hint}")
        return float(brentq(lambda x: function(x) - wanted, *bounds, xtol=1e-10))


def cache_dir() -> Path:
    return Path(os.environ.get("DOG_GAIT_CACHE") or Path.home() / ".cache" / "dog_gait") / "tables"


def cache_path(label: str, key: str) -> Path:
    """Where a table of ``key`` is cached: a file in :func:`cache_dir` named after ``label`` (the
    rig's and the gait's names, which files give, made safe for a file name and cut short)."""
    safe = re.sub(r"[^A-Za-z0-9_.-]+", "_", label).strip("._")[:48] or "table"
    return cache_dir() / f"{safe}-{key}.npz"


def table_key(rig: Rig, gait: Gait, rate: float) -> str:
    text = f"{TABLE_VERSION}:{rig.digest}:{gait.digest}:{ALPHA_GRID.tolist()}:{PERIOD_NODES}:{rate!r}"
    return hashlib.sha256(text.encode()).hexdigest()[:20]


class CacheWarning(UserWarning):
    """A cached table that could not be used or kept: it is built again, and the run goes on."""


def cached_arrays(path: Path, shapes: dict[str, tuple[int, ...]], build) -> dict[str, np.ndarray]:
    """The arrays of the table cached at ``path`` if it holds each of ``shapes`` (name -> shape)
    as finite numbers, else ``build()``'s (a dict of them), cached there for the next run. A
    cached file that is corrupt, foreign or of another shape is built again with a warning; a
    cache that cannot be written is only warned of."""
    if path.exists():
        try:
            with np.load(path, allow_pickle=False) as data:
                arrays = {name: data[name] for name in shapes}
            wrong = [name for name, shape in shapes.items()
                     if arrays[name].shape != shape or not np.issubdtype(arrays[name].dtype, np.floating)
                     or not np.isfinite(arrays[name]).all()]
            if not wrong:
                return arrays
            problem = f"'{wrong[0]}' is not {shape_text(shapes[wrong[0]])} finite numbers"
        except (OSError, EOFError, ValueError, KeyError, zipfile.BadZipFile) as exc:
            problem = str(exc).splitlines()[0][:120] if str(exc) else type(exc).__name__
        warnings.warn(f"{path}: a cached table that cannot be used ({problem}); building it again", CacheWarning)
    arrays = build()
    try:
        path.parent.mkdir(parents=True, exist_ok=True)
        # Whole or absent, even if two builds race.
        write_atomically(path, lambda handle: np.savez(handle, **arrays))
    except (OSError, FileError) as exc:
        warnings.warn(f"{path}: cannot cache the table ({exc})", CacheWarning)
    return arrays


def shape_text(shape) -> str:
    return "(" + ", ".join(str(n) for n in shape) + ")"


def gait_table(rig: Rig, gaits: dict[str, Gait], name: str, rate: float = ENGINE_RATE) -> GaitTable:
    """The table for gait ``name`` as the engine runs it at ``rate`` samples a second, from the
    cache or built (and cached) now."""
    gait = gaits[name]
    key = table_key(rig, gait, rate)
    path = cache_path(f"{rig.name}-{name}", key)

    def build():
        table = build_gait_table(rig, gaits, name, key, rate)
        return {"alpha": table.alpha, "period": table.period, "stride": table.stride}

    arrays = cached_arrays(path, {"alpha": ALPHA_GRID.shape, "period": (PERIOD_NODES,),
                                  "stride": (len(ALPHA_GRID), PERIOD_NODES)}, build)
    return GaitTable(gait=name, key=key, **arrays)


def build_gait_table(rig: Rig, gaits: dict[str, Gait], name: str, key: str = "",
                     rate: float = ENGINE_RATE) -> GaitTable:
    """Run a straight course at every (alpha, period) node, the engine at ``rate``, and measure its stride."""
    gait = gaits[name]
    periods = np.linspace(*gait.period_range, PERIOD_NODES)
    stride = np.empty((len(ALPHA_GRID), len(periods)))
    for i, alpha in enumerate(ALPHA_GRID):
        for j, period in enumerate(periods):
            duration = (SETTLE_STRIDES + MEASURED_STRIDES + 0.5) * period
            course = Course(source=f"<table {name}>", rig=rig, gaits=gaits, fps=rate, duration=duration,
                            gait=name, alpha=float(alpha), period=float(period), turn=0.0,
                            start_position=(0.0, 0.0), start_heading=0.0, engine_rate=rate)
            stride[i, j] = measured_stride(Simulation(course, legs=False), period)
    return GaitTable(gait=name, alpha=ALPHA_GRID.copy(), period=periods, stride=stride, key=key)


def measured_stride(simulation, period: float) -> float:
    """Ground covered by the centre of mass per stride, over the measured strides."""
    com = simulation.run()["com"][:, :2]
    start, stop = SETTLE_STRIDES * period, (SETTLE_STRIDES + MEASURED_STRIDES) * period
    at = [np.array([np.interp(t, simulation.time, com[:, axis]) for axis in (0, 1)]) for t in (start, stop)]
    return float(np.linalg.norm(at[1] - at[0]) / MEASURED_STRIDES)


# --- jump tables: what each flight of the jump gives, from an approach ----------------------------

@dataclass(frozen=True)
class JumpTable:
    flight: np.ndarray      # (N,) s in the air
    clearance: np.ndarray   # (N,) m, the lowest body point's height over the best bar position
    takeoff: np.ndarray     # (N,) m, that bar position ahead of the centre of mass at take-off
    length: np.ndarray      # (N,) m the centre of mass travels from take-off to touchdown
    apex: np.ndarray        # (N,) m, the top of the centre of mass's parabola above the ground
    gather_distance: np.ndarray  # (N,) m from the gathered touchdown a jump begins at to the gait's own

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


def jump_size(motion: dict, n: int) -> tuple[float, float]:
    """(length, apex) of jump ``n``: how far the centre of mass travels over the ground from the
    take-off instant to the touchdown instant, and the height of its parabola's top, from the
    free fall that fits the frames between those instants."""
    fps = float(motion["fps"])
    takeoff, touchdown = motion["jumps"][n]
    first, end = int(np.floor(takeoff * fps + 1e-9)) + 1, int(np.ceil(touchdown * fps - 1e-9))
    position, velocity = ballistic_fit(motion["com"][first:end], 1.0 / fps)
    length = float(np.linalg.norm(velocity[:2]) * (touchdown - takeoff))
    rise = velocity[2] + G * (first / fps - takeoff)          # its vertical speed at the take-off instant
    height = position[2] - velocity[2] * (first / fps - takeoff) - 0.5 * G * (first / fps - takeoff) ** 2
    return length, float(height + max(rise, 0.0) ** 2 / (2 * G))


def clearance_profile(motion: dict, start: int, direction: np.ndarray, distances: np.ndarray) -> np.ndarray:
    """(D,) for a bar at each of ``distances`` ahead of the centre of mass at frame ``start``
    (along the unit ``direction``), the lowest height, skin included, at which any body point
    crosses its vertical plane, the crossing interpolated between frames."""
    ahead = (motion["points"][..., :2] - motion["com"][start, :2]) @ direction          # (F, P)
    height = motion["points"][..., 2] - motion["radii"][None, :]
    low, high = np.minimum(ahead[:-1], ahead[1:]), np.maximum(ahead[:-1], ahead[1:])
    # Only the frame steps in which a point crosses a plane among the distances' (a few of them).
    near = np.flatnonzero(((low <= distances.max()) & (high > distances.min())).any(axis=1))
    d0, d1, h0, h1 = ahead[near].ravel(), ahead[near + 1].ravel(), height[near].ravel(), height[near + 1].ravel()
    low, high = low[near].ravel(), high[near].ravel()
    out = np.full(len(distances), np.inf)
    for i, x in enumerate(distances):
        crossing = (low <= x) & (high > x)
        if crossing.any():
            t = (x - d0[crossing]) / (d1[crossing] - d0[crossing])
            out[i] = (h0[crossing] + t * (h1[crossing] - h0[crossing])).min()
    return out


def bar_clearances(motion: dict) -> np.ndarray:
    """(H,) for each of the motion's hurdles, the lowest height over its bar, skin included, at
    which a body point crosses the bar's vertical plane within the bar's width (-inf where none
    crosses it there: the dog went round it)."""
    out = []
    for x, y, height, heading, width in motion["hurdles"]:
        across = direction_of(np.radians(heading))
        offset = motion["points"][..., :2] - [x, y]
        ahead, side = offset @ across, np.abs(offset @ np.array([-across[1], across[0]]))
        z = motion["points"][..., 2] - motion["radii"][None, :]
        cross = (np.sign(ahead[:-1]) != np.sign(ahead[1:])) & (np.minimum(side[:-1], side[1:]) < width / 2)
        t = ahead[:-1][cross] / (ahead[:-1][cross] - ahead[1:][cross])
        heights = z[:-1][cross] + t * (z[1:][cross] - z[:-1][cross])
        out.append(float(heights.min() - height) if heights.size else -np.inf)
    return np.array(out)


def jump_table(course, jump_alpha: float = 1.0, speed: float | None = None) -> JumpTable:
    """Jumps of every flight on the grid at ``jump_alpha`` and air ``speed`` (m/s; None: the
    approach's), from the course's approach gait and controls: from the cache (keyed by the
    rig's and gaits' data, the approach, the engine's rate and the jump) or measured, at the
    engine's rate."""
    course = course.at_engine_rate()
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
    distances = PROFILE_DISTANCES
    direction = np.array([0.0, -1.0])
    measured = {name: [] for name in ("clearance", "takeoff", "length", "apex", "gather_distance")}
    for flight in FLIGHTS:
        trial = course.bare(keys=({"time": 1.0, "jump": jump_key(flight, jump_alpha, speed)},), duration=4.0)
        simulation = Simulation(trial)
        motion = simulation.run()
        start, _ = simulation.engine.joints.jump_spans[0]
        profile = clearance_profile(motion, start, direction, distances)
        best = int(np.argmax(np.where(np.isfinite(profile), profile, -np.inf)))
        length, apex = jump_size(motion, 0)
        for name, value in (("clearance", profile[best]), ("takeoff", distances[best]), ("length", length),
                            ("apex", apex), ("gather_distance", simulation.engine.joints.timings[0].gather_distance)):
            measured[name].append(value)
    return JumpTable(flight=FLIGHTS.copy(), **{name: np.array(values) for name, values in measured.items()})


def jump_key(flight, alpha=1.0, speed=None) -> dict:
    """A jump key's request, its flight known: ``flight`` s in the air at ``alpha``, at ``speed``
    m/s over the ground (None: the approach's)."""
    jump = {"flight": float(flight), "alpha": float(alpha)}
    if speed is not None:
        jump["speed"] = float(speed)
    return jump
