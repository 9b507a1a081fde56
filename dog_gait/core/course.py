"""Course files: what a dog does over time (no bpy).

A course is JSON::

    {"rig": "labrador", "fps": 30, "engine_rate": 30, "duration": 12.0,
     "gait": "trot", "alpha": 1.0, "period": 0.5, "turn": 0.0,
     "start": {"position": [0.0, 0.0], "heading": 0.0},
     "keys": [{"time": 4.0, "turn": 15.0}, {"time": 8.0, "gait": "walk"}]}

``"target": {"stride": m, "speed": m/s}`` (either or both) asks for the starting alpha and period
that give them; ``"hurdles"`` asks for jumps over bars; a jump may ask for a ``height`` or a
``length``. This module only records what is asked: turning those into controls, keys and
flights is :mod:`dog_gait.core.prepare`'s (a course is then :attr:`Course.resolved`).
``"gaits": [path, ...]`` adds gait files (``python -m dog_gait extract`` makes them from motion
capture) to the rig's own, replacing a gait of the same name; relative paths are from the course
file. ``"engine_rate"`` (samples a second, 20-240, default 30) is the rate the engine runs the
course at, whatever its ``fps``: the motion is one function of time and the frames sample it; a
higher rate resolves touchdowns and lift-offs finer, at a cost that grows with it.
``"path": [[x, y], ...]`` (m, at least two points) is a track for the dog to follow: it starts at
the first point facing along it and steers along it with the turn control (:mod:`.steering`), so
such a course gives no turn; past the last point it runs straight on.

Heading 0 faces -Y; positive headings and turns are counter-clockwise seen from above. A key
changes the listed controls from its time on; a key that changes the gait without a period
resets the period to the new gait's own. Every problem is a :class:`CourseError` whose message is
one line naming the file, the field and the allowed range.
"""

from __future__ import annotations

import json
import math
from dataclasses import dataclass, field, replace
from pathlib import Path

import numpy as np

from .files import COURSE_BYTES, FileError, exists, read_text
from .gait import Gait, GaitError, choose_gait, gaits_dir, load_gait, load_gaits
from .path import MAX_LENGTH, PATH_GAP, direction_of, make_path
from .names import HIND, PAW_ORDER, leg_bone_names, paws_of
from .rigspec import Rig, RigError, check_drivable, load_rig
from .standing import start_end

ALPHA_RANGE = (0.5, 1.5)
JUMP_ALPHA_RANGE = (0.8, 1.2)    # outside it some landings do not hold their paws yet
JUMP_APPROACH = ("trot", "gallop")
TURN_RANGE = (-45.0, 45.0)       # degrees of heading per stride
FPS_RANGE = (1.0, 240.0)
DURATION_RANGE = (0.1, 3600.0)   # s
MAX_FRAMES = 18_001              # 10 min at 30 fps: a run stays within a few hundred MB (about 250 MB,
                                 # 350 MB with hurdles)
ENGINE_RATE = 30.0               # samples a second the engine runs a course at, whatever its fps,
                                 # unless the course sets its "engine_rate" (sampling.py)
ENGINE_RATE_RANGE = (20.0, 240.0)  # a jump's push and landing are a few samples each, and fewer than
                                 # 20 a second do not hold the paws; at most the highest frame rate
MAX_ENGINE_SAMPLES = 18_001      # the engine's samples of a course: 10 min at 30 a second
START_RANGE = 1.0e4              # m, either way along x and y

_FIELDS = {"rig", "fps", "engine_rate", "duration", "gait", "alpha", "period", "turn", "start", "keys", "hurdles",
           "target", "gaits", "path", "finish"}
_KEY_FIELDS = {"time", "gait", "alpha", "period", "turn", "jump"}
_JUMP_FIELDS = {"flight", "length", "height", "alpha", "speed"}
JUMP_SPEED_RANGE = (0.5, 6.0)   # m/s over the ground in the air
JUMP_FLIGHT_RANGE = (0.2, 0.75)  # s in the air: enough for a bar of about 0.7 m
JUMP_SPAN = 0.30 + 0.40          # s a jump's push and landing take at most, around its flight
_START_FIELDS = {"position", "heading", "standing"}
FINISHES = ("stand",)
AUTO = "auto"                    # the course's gait chosen from its target speed (gait.choose_gait)
_TARGET_FIELDS = {"stride", "speed"}
_HURDLE_FIELDS = {"distance", "height", "width"}
HURDLE_COUNT = (1, 20)
HURDLE_SPACING = 3.6             # m, the agility minimum between hurdles
HURDLE_HEIGHT = (0.0, 1.0)       # m; the planner refuses what this dog cannot clear
HURDLE_WIDTH = (0.3, 3.0)        # m
HURDLE_BEND = (1.5, 5.0)         # m: within the first of a bar, a path bends no tighter than the second
PATH_POINTS = (2, 1000)
PATH_START = (0.001, 0.5)        # m and degrees: how far a start given with a path may be from its own


@dataclass(frozen=True)
class JumpRequest:
    """A jump the course asks for: from ``frame`` on (it takes off from the next hind step),
    ``flight`` seconds in the air, its postures at ``alpha``, flown at ``speed`` m/s over the
    ground (None: the approach's). ``approach`` and ``air`` are the approach's and the air's
    speeds over the ground, m/s, once the simulation has measured the approach."""

    frame: int
    flight: float
    alpha: float
    speed: float | None = None
    approach: float | None = None
    air: float | None = None


class CourseError(ValueError):
    """A course that cannot be run; one line naming the file and the field."""


def _object(value, where, allowed, shape, fail):
    """Refuse ``value`` unless it is an object whose fields are all in ``allowed``."""
    if not isinstance(value, dict):
        fail(where, f"must be an object {shape}")
    unknown = sorted(set(value) - allowed)
    if unknown:
        fail(f"{where}.{unknown[0]}" if where != "course" else unknown[0],
             f"unknown field (allowed: {', '.join(sorted(allowed))})")


@dataclass(frozen=True, eq=False)
class Course:
    source: str                  # file name, or "<course>" for a dict
    rig: Rig
    gaits: dict[str, Gait]
    fps: float
    duration: float
    gait: str
    alpha: float
    period: float
    turn: float                  # degrees per stride
    start_position: tuple[float, float]
    start_heading: float         # degrees
    keys: tuple[dict, ...] = ()
    hurdles: tuple[dict, ...] = ()     # {"distance", "height", "width"}, m, in distance order
    target: dict | None = None         # {"stride": m or None, "speed": m/s or None}, not yet resolved
    tracks: dict = field(default_factory=dict)   # alpha, period, turn given per frame (F,), see with_tracks
    sample_tracks: dict = field(default_factory=dict)   # the same given at the engine's samples, see with_tracks
    data: dict = field(default_factory=dict)
    engine_rate: float = ENGINE_RATE   # samples a second the engine runs the course at
    path: tuple | None = None          # ((x, y), ...) m: the points the dog's track runs through (path.py)
    standing: bool = False             # the dog starts standing square (standing.py)
    finish: str | None = None          # "stand": the dog comes to rest at the path's end, or at the end
    stop: float | None = None          # s: the instant it is at rest, once resolved (prepare.py)

    @property
    def frame_count(self) -> int:
        return int(math.floor(self.duration * self.fps + 1e-9)) + 1

    @property
    def engine_sample_count(self) -> int:
        """How many samples the engine runs the course at, at its ``engine_rate``: to the last
        frame's instant or just past it, so that every frame falls between two samples."""
        return engine_samples(self.duration, self.engine_rate)

    def at_engine_rate(self) -> Course:
        """The course as the engine runs it: at its ``engine_rate``, to the first sample at or after
        its end, its tracks resampled in time (its keys and hurdles are in seconds and metres
        already)."""
        count = self.engine_sample_count
        if self.fps == self.engine_rate and count == self.frame_count:
            if not self.sample_tracks:
                return self
            return replace(self, tracks={**self.tracks, **self.sample_tracks}, sample_tracks={})
        frames, samples = np.arange(self.frame_count) / self.fps, np.arange(count) / self.engine_rate
        tracks = {name: np.interp(samples, frames, values) for name, values in self.tracks.items()}
        return replace(self, fps=self.engine_rate, duration=(count - 1) / self.engine_rate,
                       tracks={**tracks, **self.sample_tracks}, sample_tracks={})

    @property
    def direction(self) -> np.ndarray:
        """(2,) the unit vector along which the course starts out (heading 0 faces -Y)."""
        return direction_of(np.radians(self.start_heading))

    @property
    def resolved(self) -> bool:
        """Whether the course is all controls, keys and flights, ready to simulate: no target,
        every jump's flight known (and the speed of one whose length sets it), its hurdles (if
        any) planned into keys (a hurdle course has no keys of its own), and a path's turn given
        over time (steering.py), and a finish's stop known."""
        jumps = [key["jump"] for key in self.keys if "jump" in key]
        return (self.target is None and all(j["flight"] is not None and j.get("speed", 0.0) is not None for j in jumps)
                and not (self.hurdles and not self.keys) and (self.path is None or self.steered)
                and (self.finish is None or self.stop is not None))

    @property
    def steered(self) -> bool:
        """Whether the course's turn is given over time (steering.py sets it for a path)."""
        return "turn" in self.tracks or "turn" in self.sample_tracks

    def bare(self, **kept) -> Course:
        """The course's rig, gaits and rates running straight on from the origin at steady
        controls, with nothing else: no keys, hurdles, target, tracks, path, standing start or
        finish, but what ``kept`` gives back (its controls, a jump key, a duration). What a
        lookup table is measured on, whatever course it is measured for."""
        return replace(self, **{**dict(turn=0.0, start_position=(0.0, 0.0), start_heading=0.0, keys=(), hurdles=(),
                                       target=None, tracks={}, sample_tracks={}, path=None, standing=False,
                                       finish=None, stop=None), **kept})

    def jump_approaches(self):
        """For each jump key, (its index among the keys, the course's gait and controls in effect
        when it is asked for, as a course of its own without keys)."""
        current = {"gait": self.gait, "alpha": self.alpha, "period": self.period}
        out = []
        for n, key in enumerate(self.keys):
            if "jump" in key:
                out.append((n, self.bare(**current)))
                continue
            current.update((name, key[name]) for name in ("gait", "alpha", "period") if name in key)
        return out

    def controls(self):
        """Per-frame controls: gait names (F,) and alpha, period, turn (F,) in effect at each frame,
        and the jumps asked for (:class:`JumpRequest`, their approach and air speeds not yet known)."""
        F = self.frame_count
        time = np.arange(F) / self.fps
        gait = np.full(F, self.gait, dtype=object)
        alpha = np.full(F, self.alpha)
        period = np.full(F, self.period)
        turn = np.full(F, self.turn)
        jumps = []
        for key in self.keys:
            frames = time >= key["time"] - 1e-9
            if "jump" in key:
                if frames.any():      # (a jump after the last frame is never asked for)
                    jump = key["jump"]
                    jumps.append(JumpRequest(frame=int(np.argmax(frames)), flight=jump["flight"], alpha=jump["alpha"],
                                             speed=jump.get("speed")))
                continue
            if "gait" in key:
                gait[frames] = key["gait"]
            for name, values in (("alpha", alpha), ("period", period), ("turn", turn)):
                if name in key:
                    values[frames] = key[name]
        for name, values in (("alpha", alpha), ("period", period), ("turn", turn)):
            if name in self.tracks:
                values[:] = self.tracks[name]
        return gait, alpha, period, turn, jumps


def hip_height(rig: Rig) -> float:
    """m: how high the rig's hips stand at rest (the heads of its hind legs' first bones), the
    height a gait's Froude number is reckoned by."""
    return float(np.mean([rig.head[rig.index(leg_bone_names(PAW_ORDER[k])[0]), 2] for k in paws_of(HIND)]))


def engine_samples(duration: float, rate: float) -> int:
    """How many samples at ``rate`` a second run from 0 to ``duration`` s or just past it."""
    return int(math.ceil(duration * rate - 1e-9)) + 1


def with_tracks(course: Course, at_samples: bool = False, **tracks) -> Course:
    """The course with ``alpha``, ``period`` (s) or ``turn`` (degrees per stride) given per frame,
    arrays of ``course.frame_count`` values that replace the course's own, as a Blender property
    animated by keyframes gives them; ``at_samples``: at each of the engine's ``engine_sample_count``
    samples instead, as an F-curve evaluated between frames gives them, which the engine takes as
    they are. A value out of range is refused naming the first frame (or sample)."""
    count, unit = (course.engine_sample_count, "sample") if at_samples else (course.frame_count, "frame")
    gait = (course.at_engine_rate() if at_samples else course).controls()[0]
    for name, values in tracks.items():
        values = np.asarray(values, dtype=float)
        if name not in ("alpha", "period", "turn") or values.shape != (count,):
            raise CourseError(f"{course.source}: {name}: a track needs one value per {unit} "
                              f"({count}) of alpha, period or turn")
        if name == "period":
            low = np.array([course.gaits[g].period_range[0] for g in gait])
            high = np.array([course.gaits[g].period_range[1] for g in gait])
        else:
            low, high = np.full(len(values), 0.0), np.full(len(values), 0.0)
            low[:], high[:] = ALPHA_RANGE if name == "alpha" else TURN_RANGE
        bad = np.flatnonzero(~np.isfinite(values) | (values < low - 1e-9) | (values > high + 1e-9))
        if bad.size:
            f = int(bad[0])
            raise CourseError(f"{course.source}: {name}: {values[f]:g} at {unit} {f} is out of range "
                              f"[{low[f]:g}, {high[f]:g}]")
        tracks[name] = values
    if "turn" in tracks and course.path is not None:
        raise CourseError(f"{course.source}: turn: a course with a path steers along it; its turn may not be given")
    if tracks and course.hurdles:
        raise CourseError(f"{course.source}: hurdles: a hurdle course runs with steady controls; "
                          f"{', '.join(sorted(tracks))} may not change over it")
    # A control given again replaces what was given before, per frame or per sample.
    others = {name: values for name, values in (course.tracks if at_samples else course.sample_tracks).items()
              if name not in tracks}
    if at_samples:
        return replace(course, tracks=others, sample_tracks={**course.sample_tracks, **tracks})
    return replace(course, tracks={**course.tracks, **tracks}, sample_tracks=others)


class _RepeatedField(ValueError):
    pass


def _fields(pairs):
    """A JSON object's fields, refused if one is given twice (JSON would silently keep the last)."""
    out = {}
    for name, value in pairs:
        if name in out:
            raise _RepeatedField(name)
        out[name] = value
    return out


def _integer(text: str):
    """A JSON integer; one too long for Python to read as one is read as a float (infinite, then
    refused by its field)."""
    return int(text) if len(text) <= 4000 else float(text)


def load_course(path: str | Path) -> Course:
    path = Path(path)
    try:
        text = read_text(path, COURSE_BYTES, "course file")
    except FileError as exc:
        raise CourseError(str(exc)) from None
    try:
        data = json.loads(text, object_pairs_hook=_fields, parse_int=_integer)
    except json.JSONDecodeError as exc:
        raise CourseError(f"{path}: not valid JSON ({exc})") from None
    except RecursionError:
        raise CourseError(f"{path}: not a course: its JSON is nested too deeply") from None
    except _RepeatedField as exc:
        raise CourseError(f"{path}: field '{exc}' is given twice in one object") from None
    return parse_course(data, source=str(path), base=path.parent)


def _shown(value) -> str:
    """A number for a message."""
    if isinstance(value, int) and abs(value) >= 10 ** 20:
        return f"a {len(str(abs(value)))}-digit number"
    if math.isinf(value):
        return "an infinite number"
    return f"{value:g}"


def _json(value, limit: int = 40) -> str:
    """A value for a message, as JSON, cut short."""
    try:
        text = json.dumps(value)
    except (ValueError, TypeError, RecursionError):
        text = type(value).__name__
    return text if len(text) <= limit else text[:limit - 3] + "..."


def parse_course(data, source: str = "<course>", base: Path | None = None, rig: Rig | None = None) -> Course:
    """The course ``data`` describes; on ``rig`` (a rig made from an armature, see retarget.py)
    rather than the one it names."""
    def fail(where, problem):
        raise CourseError(f"{source}: {where}: {problem}")

    def number(where, value, low, high):
        if isinstance(value, bool) or not isinstance(value, (int, float)) or value != value:
            fail(where, f"must be a number in [{low:g}, {high:g}], got {_json(value)}")
        if not low <= value <= high:            # exact for any integer and for infinities
            fail(where, f"{_shown(value)} is out of range [{low:g}, {high:g}]")
        return float(value)

    _object(data, "course", _FIELDS, "{...}", fail)

    rig_name = data.get("rig", "labrador")
    if not isinstance(rig_name, str) or not rig_name:
        fail("rig", "must be a rig name under rigs/ or a path to a rig file")
    rig_path = Path(rig_name)
    if base is not None and rig_path.suffix == ".toml" and not rig_path.is_absolute() and exists(base / rig_path):
        rig_name = str(base / rig_path)
    try:
        rig = rig or load_rig(rig_name)
        check_drivable(rig)
        gaits = load_gaits(rig)
    except (RigError, GaitError) as exc:
        fail("rig", f"cannot load '{data.get('rig', 'labrador')}': {exc}")
    extra = data.get("gaits", [])
    if not isinstance(extra, list) or not all(isinstance(path, str) for path in extra):
        fail("gaits", "must be a list of gait file paths")
    for n, gait_path in enumerate(extra):
        gait_path = Path(gait_path) if base is None or Path(gait_path).is_absolute() else base / gait_path
        try:
            own = load_gait(gait_path, rig)
        except GaitError as exc:
            fail(f"gaits[{n}]", str(exc))
        gaits = {**gaits, own.name: own}
    cyclic = sorted(name for name, g in gaits.items() if g.kind == "cyclic")
    if not cyclic:
        fail("rig", f"'{rig.name}' has no gait files to run (they belong in {gaits_dir(rig)})")

    def gait_name(where, value, also=()):
        if value not in cyclic:
            fail(where, f"unknown gait {_json(value)} (allowed: {', '.join([*cyclic, *also])})")
        return value

    def period_of(where, value, gait):
        low, high = gaits[gait].period_range
        return number(where, value, low, high)

    fps = number("fps", data.get("fps", 30), *FPS_RANGE)
    duration = number("duration", data.get("duration", 10.0), *DURATION_RANGE)
    frames = math.floor(duration * fps + 1e-9) + 1
    if frames > MAX_FRAMES:
        fail("duration", f"{duration:g} s at {fps:g} fps is {frames} frames; a course has at most {MAX_FRAMES} "
                         f"({(MAX_FRAMES - 1) / 30 / 60:g} min at 30 fps): shorten it or lower the fps")
    engine_rate = number("engine_rate", data.get("engine_rate", ENGINE_RATE), *ENGINE_RATE_RANGE)
    if engine_samples(duration, engine_rate) > MAX_ENGINE_SAMPLES:
        fail("duration", f"{duration:g} s is more than a course runs at an engine rate of {engine_rate:g}: at most "
                         f"{(MAX_ENGINE_SAMPLES - 1) / engine_rate:g} s")
    target = _parse_target(data, fail, number) if "target" in data else None
    if data.get("gait") == AUTO:
        if target is None or target["speed"] is None:
            fail("gait", f'"{AUTO}" chooses the gait from the speed: give "target": {{"speed": m/s}}')
        approach = JUMP_APPROACH if data.get("hurdles") else cyclic
        gait = choose_gait(target["speed"], hip_height(rig), {name: gaits[name] for name in approach})
    else:
        gait = gait_name("gait", data.get("gait", "trot"), also=(AUTO,))
    alpha = number("alpha", data.get("alpha", 1.0), *ALPHA_RANGE)
    period = period_of("period", data.get("period", gaits[gait].period), gait)
    turn = number("turn", data.get("turn", 0.0), *TURN_RANGE)
    path = _parse_path(data, fail, number) if "path" in data else None
    if path is not None and "turn" in data:
        fail("turn", "a course with a path steers along it; give no turn")

    start = data.get("start", {})
    _object(start, "start", _START_FIELDS, '{"position": [x, y], "heading": degrees, "standing": true}', fail)
    standing = start.get("standing", False)
    if not isinstance(standing, bool):
        fail("start.standing", f"must be true or false, got {_json(standing)}")
    finish = data.get("finish")
    if finish is not None and finish not in FINISHES:
        fail("finish", f"unknown finish {_json(finish)} (allowed: {', '.join(FINISHES)})")
    position = start.get("position", [0.0, 0.0] if path is None else list(path[0]))
    if not isinstance(position, list) or len(position) != 2:
        fail("start.position", "must be [x, y] in metres")
    position = tuple(number(f"start.position[{i}]", v, -START_RANGE, START_RANGE) for i, v in enumerate(position))
    heading = number("start.heading", start.get("heading", 0.0), -360.0, 360.0)
    if path is not None:
        position, heading = _path_start(path, position, heading if "heading" in start else None, fail)

    keys_in = data.get("keys", [])
    if not isinstance(keys_in, list):
        fail("keys", 'must be a list of {"time": s, ...}')
    keys = []
    current = {"gait": gait, "alpha": alpha, "period": period}
    previous_time = -math.inf
    for i, key in enumerate(keys_in):
        where = f"keys[{i}]"
        _object(key, where, _KEY_FIELDS, '{"time": s, ...}', fail)
        if "time" not in key:
            fail(f"{where}.time", f"missing (seconds in [0, {duration:g}])")
        time = number(f"{where}.time", key["time"], 0.0, duration)
        if time <= previous_time:
            fail(f"{where}.time",
                 f"{time:g} is not after the previous key's {previous_time:g}: keys must be in time order")
        previous_time = time
        if len(key) == 1:
            fail(where, "changes nothing: give alpha, period, turn, gait or jump")
        if "jump" in key:
            if current["gait"] not in JUMP_APPROACH:
                fail(f"{where}.jump", f"a jump needs a {' or '.join(JUMP_APPROACH)} approach, not a {current['gait']}")
            keys.append({"time": time, "jump": _parse_jump(key, where, gaits, fail, number)})
            continue
        out = {"time": time}
        if "gait" in key:
            current["gait"] = out["gait"] = gait_name(f"{where}.gait", key["gait"])
            if "period" not in key:
                out["period"] = gaits[current["gait"]].period
        if "alpha" in key:
            out["alpha"] = number(f"{where}.alpha", key["alpha"], *ALPHA_RANGE)
        if "period" in key:
            out["period"] = period_of(f"{where}.period", key["period"], current["gait"])
        if "turn" in key:
            if path is not None:
                fail(f"{where}.turn", "a course with a path steers along it; a key may not turn")
            out["turn"] = number(f"{where}.turn", key["turn"], *TURN_RANGE)
        current.update((name, out[name]) for name in ("alpha", "period") if name in out)
        keys.append(out)

    hurdles = _parse_hurdles(data, gait, fail, number)
    if hurdles and path is not None:
        _check_hurdles_on(make_path(path), hurdles, fail)

    course = Course(source=source, rig=rig, gaits=gaits, fps=fps, duration=duration, gait=gait, alpha=alpha,
                    period=period, turn=turn, start_position=position, start_heading=heading, keys=tuple(keys),
                    hurdles=hurdles, target=target, data=data, engine_rate=engine_rate, path=path,
                    standing=standing, finish=finish)
    check_jumps(course)
    return course


def jump_end(course: Course, key: dict) -> float | None:
    """The latest a jump key's jump may last until, s (None while its flight is not known): it
    may wait up to a stride for a hind step, then takes its push, flight and landing."""
    flight = key["jump"]["flight"]
    if flight is None:
        return None
    longest = max(g.period_range[1] for g in course.gaits.values() if g.kind == "cyclic")
    return key["time"] + longest + flight + JUMP_SPAN


def check_jumps(course: Course) -> None:
    """Refuse a jump whose flight is known that may last past the course's end, or a key that
    falls inside it (a jump sized by its height or length is checked once its flight is known),
    or a jump or a change of gait asked for while a standing start is still engaging the gait (a
    change of gait would blend the standing posture into another's). A course whose ``target``
    is not resolved yet is checked for the start once it is, at the period it sets."""
    last_end = -math.inf
    moving = -math.inf
    if course.standing and course.target is None:
        gait, _, period, _, _ = course.controls()
        time = np.arange(course.frame_count) / course.fps
        moving = start_end(time, period)
        running = gait[min(int(np.searchsorted(time, moving)), len(gait) - 1)]
    for n, key in enumerate(course.keys):
        where = f"{course.source}: keys[{n}]"
        if ("jump" in key or "gait" in key) and key["time"] < moving - 1e-9:
            what = "a jump" if "jump" in key else "a change of gait"
            raise CourseError(f"{where}.time: {key['time']:g} s is within the standing start, which runs into the "
                              f"{running} until {moving:.2f} s: {what} must come after it")
        if key["time"] < last_end - 1e-9:
            raise CourseError(f"{where}.time: {key['time']:g} falls inside the jump that ends at {last_end:g} s")
        end = jump_end(course, key) if "jump" in key else None
        if end is not None:
            last_end = end
            if end > course.duration + 1e-9:
                raise CourseError(f"{where}.jump: may last until {end:g} s, after the course's {course.duration:g} s")


def _parse_path(data, fail, number) -> tuple:
    """``"path": [[x, y], ...]``: at least two points, metres, none repeating the one before."""
    points = data["path"]
    shape = f"a list of {PATH_POINTS[0]} to {PATH_POINTS[1]} points [x, y] in metres"
    if not isinstance(points, list) or not PATH_POINTS[0] <= len(points) <= PATH_POINTS[1]:
        fail("path", f"must be {shape}" + (f", got {len(points)}" if isinstance(points, list) else ""))
    out = []
    for i, point in enumerate(points):
        if not isinstance(point, list) or len(point) != 2:
            fail(f"path[{i}]", f"must be [x, y] in metres, got {_json(point)}")
        out.append(tuple(number(f"path[{i}][{j}]", v, -START_RANGE, START_RANGE) for j, v in enumerate(point)))
        if i and math.dist(out[-1], out[-2]) < PATH_GAP:
            fail(f"path[{i}]", f"{_json(point)} repeats the point before it (points must be at least "
                               f"{PATH_GAP * 100:g} cm apart)")
    length = sum(math.dist(a, b) for a, b in zip(out, out[1:]))
    if length > MAX_LENGTH:
        fail("path", f"{length / 1000:.1f} km from point to point; a course runs at most {MAX_LENGTH / 1000:g} km")
    return tuple(out)


def _path_start(path: tuple, position: tuple, heading: float | None, fail) -> tuple[tuple, float]:
    """Where and facing which way a course with ``path`` starts: at its first point, along it. A
    start the course gives as well must be that one."""
    first = make_path(path)
    along = math.degrees(float(first.heading[0]))
    if math.dist(position, path[0]) > PATH_START[0]:
        fail("start.position", f"[{position[0]:g}, {position[1]:g}] is not the path's first point "
                               f"[{path[0][0]:g}, {path[0][1]:g}]: a course with a path starts there")
    if heading is not None and abs((heading - along + 180.0) % 360.0 - 180.0) > PATH_START[1]:
        fail("start.heading", f"{heading:g} is not the path's own heading at its start ({along:.2f}): "
                              f"a course with a path starts along it")
    return tuple(path[0]), along


def _check_hurdles_on(path, hurdles, fail) -> None:
    """Refuse a hurdle past the path's end, or where the path bends tighter than a dog can jump
    squarely across it."""
    for i, hurdle in enumerate(hurdles):
        distance = hurdle["distance"]
        if distance > path.length:
            fail(f"hurdles[{i}].distance", f"{distance:g} m is beyond the path's end ({path.length:.2f} m along it)")
        near = (path.s >= distance - HURDLE_BEND[0]) & (path.s <= distance + HURDLE_BEND[0])
        bend = float(np.abs(path.curvature[near]).max(initial=0.0))
        if bend * HURDLE_BEND[1] > 1.0:
            fail(f"hurdles[{i}].distance", f"{distance:g} m stands where the path bends to a radius of "
                                          f"{1.0 / bend:.2f} m; within {HURDLE_BEND[0]:g} m of a bar it bends no "
                                          f"tighter than {HURDLE_BEND[1]:g} m")


def _parse_target(data, fail, number) -> dict:
    """``{"stride": m, "speed": m/s}``, one or both: what the starting alpha and period are to
    give (a stride sets alpha, a speed the period; :func:`prepare.resolve_target`)."""
    target = data["target"]
    _object(target, "target", _TARGET_FIELDS, '{"stride": m, "speed": m/s} with one or both', fail)
    if not target:
        fail("target", 'must be an object {"stride": m, "speed": m/s} with one or both')
    for wanted, control in (("stride", "alpha"), ("speed", "period")):
        if wanted in target and control in data:
            fail(f"target.{wanted}", f"sets the {control}, so the course must not give '{control}' too")
    return {"stride": number("target.stride", target["stride"], 0.01, 20.0) if "stride" in target else None,
            "speed": number("target.speed", target["speed"], 0.01, 30.0) if "speed" in target else None}


def _parse_jump(key, where, gaits, fail, number):
    """``{"time": s, "jump": {...}}``: a jump from the next hind step after ``time``. Its size:
    ``flight`` (s in the air) or ``height`` (m, the top of the centre of mass's parabola above
    the ground), and ``length`` (m the centre of mass travels in the air) or ``speed`` (m/s over
    the ground in the air; the approach's if neither is given). A length alone sets the flight
    at that speed; with a flight or a height it sets the speed. What a height or a length sets
    (the flight, or the speed) is left None here, for :mod:`.prepare` to fit."""
    if len(key) != 2:
        fail(where, "a jump key takes only 'time' and 'jump'")
    spec = key["jump"]
    _object(spec, f"{where}.jump", _JUMP_FIELDS,
            '{"flight": s | "height": m, "length": m | "speed": m/s, "alpha": a}', fail)
    for pair in (("flight", "height"), ("length", "speed")):
        if all(name in spec for name in pair):
            fail(f"{where}.jump.{pair[1]}", f"give {pair[0]} or {pair[1]}, not both: each sets the other")
    if not any(g.kind == "jump" for g in gaits.values()):
        fail(f"{where}.jump", "this rig has no jump gait file")
    alpha = number(f"{where}.jump.alpha", spec.get("alpha", 1.0), *JUMP_ALPHA_RANGE)
    speed = number(f"{where}.jump.speed", spec["speed"], *JUMP_SPEED_RANGE) if "speed" in spec else None
    length = number(f"{where}.jump.length", spec["length"], 0.05, 10.0) if "length" in spec else None
    height = number(f"{where}.jump.height", spec["height"], 0.0, 10.0) if "height" in spec else None
    flight = None
    if height is None and ("flight" in spec or length is None):
        flight = number(f"{where}.jump.flight", spec.get("flight", 0.45), *JUMP_FLIGHT_RANGE)
    out = {"flight": flight, "alpha": alpha}
    out.update((name, value) for name, value in (("speed", speed), ("length", length), ("height", height))
               if value is not None)
    if length is not None:
        out["length_sets"] = "speed" if "flight" in spec or height is not None else "flight"
        if out["length_sets"] == "speed":
            out["speed"] = None           # fitted to the length once the flight is known
            if flight is not None:
                length_speed(length, flight, f"{where}.jump.length", fail)
    return out


def length_speed(length: float, flight: float, where: str, fail) -> float:
    """The speed in the air a jump of ``length`` in ``flight`` seconds needs, refused outside
    the jumps' speeds."""
    speed = length / flight
    if not JUMP_SPEED_RANGE[0] <= speed <= JUMP_SPEED_RANGE[1]:
        fail(where, f"{length:g} m in {flight:.3f} s needs {speed:.2f} m/s in the air; "
                    f"a jump flies at {JUMP_SPEED_RANGE[0]:g}-{JUMP_SPEED_RANGE[1]:g} m/s")
    return speed


def _parse_hurdles(data, gait, fail, number):
    """``"hurdles": [{"distance": m along the path, "height": m, "width": m}, ...]``."""
    hurdles = data.get("hurdles", [])
    if not isinstance(hurdles, list):
        fail("hurdles", "must be a list of {\"distance\": m, \"height\": m, \"width\": m}")
    if not hurdles:
        return ()
    if not HURDLE_COUNT[0] <= len(hurdles) <= HURDLE_COUNT[1]:
        fail("hurdles", f"{len(hurdles)} hurdles; a course takes {HURDLE_COUNT[0]} to {HURDLE_COUNT[1]}")
    if data.get("keys") or data.get("turn", 0.0):
        fail("hurdles", "a hurdle course runs straight on, without keys or a turn")
    out, previous = [], None
    for i, hurdle in enumerate(hurdles):
        where = f"hurdles[{i}]"
        _object(hurdle, where, _HURDLE_FIELDS, '{"distance": m, "height": m, "width": m}', fail)
        for name in ("distance", "height"):
            if name not in hurdle:
                fail(f"{where}.{name}", "missing")
        distance = number(f"{where}.distance", hurdle["distance"], 0.0, 1.0e4)
        height = number(f"{where}.height", hurdle["height"], *HURDLE_HEIGHT)
        width = number(f"{where}.width", hurdle.get("width", 1.2), *HURDLE_WIDTH)
        if previous is not None and distance < previous + HURDLE_SPACING - 1e-9:
            fail(f"{where}.distance", f"{distance:g} m is {distance - previous:.2f} m after the previous hurdle; "
                                      f"hurdles stand at least {HURDLE_SPACING:g} m apart, in distance order")
        previous = distance
        out.append({"distance": distance, "height": height, "width": width})
    return tuple(out)
