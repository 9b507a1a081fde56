"""Quality figures of a motion file (no bpy): skate, penetration, flight, stride and footfall; how
smooth it is in time (the centre of mass's vertical acceleration, the bones' angular speed), the
lowest skin, paws that skim the ground; and how far two motion files of one course differ at the
instants they share."""

from __future__ import annotations

import math
import zipfile
from pathlib import Path

import numpy as np

from .flight import ballistic, ballistic_fit
from .timeline import before, in_flights, runs, stances
from .course import MAX_FRAMES
from .files import MB, check_file, write_atomically
from .names import PAW_ORDER, TRUNK_LINE
from .path import PATH_GAP, make_path
from .skeleton import line_pitch

MOTION_FIELDS = ("fps", "time", "point_names", "points", "radii", "paws", "contact", "com", "root", "heading",
                 "phase", "gait", "alpha", "period", "turn", "hurdles", "events", "jumps")


MOTION_BYTES = 256 * MB     # a motion file's arrays, uncompressed: a course's at most (course.MAX_FRAMES)
FPS_BOUNDS = (1.0, 1000.0)
# Each field's shape: F frames, P points, H hurdles, N jumps; () a scalar. All are real numbers
# (or bools) but the names, which are text.
_SHAPES = {"fps": (), "time": ("F",), "point_names": ("P",), "points": ("F", "P", 3), "radii": ("P",),
           "paws": ("F", 4, 3), "contact": ("F", 4), "com": ("F", 3), "root": ("F", 4, 4), "heading": ("F",),
           "phase": ("F",), "gait": ("F",), "alpha": ("F",), "period": ("F",), "turn": ("F",),
           "hurdles": ("H", 5), "events": ("H", 2), "jumps": ("N", 2)}
# Fields a motion file may leave out, which files written before them do not have: "airborne",
# frames in free fall (no paw down over the frame's whole step; without it, the frames with no paw
# planted), and "steps", each time a paw stands (its index, its first and last planted instants,
# and where: x, y; files written before that have the first three only); "path", the points of
# the path the course follows (a course without one has none); "start_stop", the last frame a
# standing start stands still on and the first a finish is at rest on (-1 for none).
_OPTIONAL_SHAPES = {"airborne": ("F",), "steps": ("S", 5), "path": ("K", 2), "start_stop": (2,)}
_OLDER_STEPS = ("S", 3)
_TEXT = ("point_names", "gait", "bone_names", "rig")
_FLAGS = ("contact", "airborne")           # bools
_COUNTS = ("events", "start_stop")          # frame numbers
_EXTENT = 1.0e7                             # no number of a motion is larger (m, s, degrees)


NEAR_GROUND = 0.002     # m: a paw's contact point this close to the ground is on it, planted or not
PUSH_WINDOW = 0.4       # s before a jump's take-off instant that its push is measured over
LANDING_WINDOW = 0.4    # s after its touchdown instant that its landing is
_SHARED = 1e-6          # s: two frames closer in time than this are the same instant


class MotionError(ValueError):
    """A file that is not a motion file this module can read; one line naming it."""


def save_motion(path: str | Path, motion: dict) -> None:
    """The motion's arrays, compressed, written whole or not at all, under exactly ``path``."""
    write_atomically(path, lambda handle: np.savez_compressed(handle, **motion))


def _array_headers(archive: zipfile.ZipFile) -> dict:
    """Each member's (shape, dtype), from its header alone, so that nothing is read that the
    motion file could not hold."""
    headers = {}
    for entry in archive.infolist():
        if not entry.filename.endswith(".npy"):
            raise ValueError(f"'{entry.filename[:60]}' is not an array")
        with archive.open(entry) as member:
            version = np.lib.format.read_magic(member)
            read = {(1, 0): np.lib.format.read_array_header_1_0,
                    (2, 0): np.lib.format.read_array_header_2_0}.get(version)
            if read is None:
                raise ValueError(f"'{entry.filename[:60]}' is an array of format {version}, not 1.0 or 2.0")
            shape, _, dtype = read(member)
        headers[entry.filename[:-4]] = (shape, dtype)
    return headers


def load_motion(path: str | Path) -> dict:
    """A motion file's arrays, each checked against the shape and kind the motion file has,
    without reading more than a motion file holds."""
    path = Path(path)
    check_file(path, "motion file")

    def refuse(problem):
        raise MotionError(f"{path}: not a dog_gait motion file: {problem}")

    try:
        with zipfile.ZipFile(path) as archive:
            headers = _array_headers(archive)
        size = sum(math.prod(shape) * dtype.itemsize for shape, dtype in headers.values())
        if size > MOTION_BYTES:
            raise MotionError(f"{path}: cannot read motion file: its arrays take {size / MB:.0f} MB; "
                              f"a motion file's take at most {MOTION_BYTES // MB} MB")
        for key, (shape, dtype) in headers.items():
            kinds, what = (("U", "text") if key in _TEXT else ("b", "bools") if key in _FLAGS else
                           ("iu", "whole numbers") if key in _COUNTS else ("iuf", "real numbers"))
            if dtype.kind not in kinds:
                refuse(f"'{key}' holds {dtype}, not {what}")
        with np.load(path, allow_pickle=False) as data:
            motion = {key: data[key] for key in data.files}
    except (zipfile.BadZipFile, EOFError, OSError, ValueError, KeyError, RuntimeError, NotImplementedError) as exc:
        # (RuntimeError: an encrypted member; NotImplementedError: a compression zipfile has not.)
        if isinstance(exc, MotionError):
            raise
        detail = str(exc).splitlines()[0][:120] if str(exc) else type(exc).__name__
        raise MotionError(f"{path}: cannot read motion file ({detail})") from None
    missing = [key for key in MOTION_FIELDS if key not in motion]
    if missing:
        raise MotionError(f"{path}: not a dog_gait motion file (missing {', '.join(missing)})")
    sizes = {}
    optional = {k: v for k, v in _OPTIONAL_SHAPES.items() if k in motion}
    if "steps" in motion and motion["steps"].ndim == 2 and motion["steps"].shape[1] == _OLDER_STEPS[1]:
        optional["steps"] = _OLDER_STEPS
    for key, shape in {**_SHAPES, **optional}.items():
        array = motion[key]
        fits = array.ndim == len(shape) and all(
            sizes.setdefault(d, n) == n if isinstance(d, str) else d == n for d, n in zip(shape, array.shape))
        if not fits:
            wanted = "(" + ", ".join(str(d) for d in shape) + ")"
            refuse(f"'{key}' has shape {array.shape}, not {wanted} as the other fields have")
        if array.dtype.kind in "iuf" and key not in _COUNTS:
            array = motion[key] = array.astype(float)       # float64 whatever it was stored as
            if not np.isfinite(array).all() or np.abs(array).max(initial=0.0) > _EXTENT:
                refuse(f"'{key}' has values that are not finite numbers within {_EXTENT:g}")
    if sizes["F"] < 1 or sizes["P"] < 1:
        refuse("it has no frames or no points")
    if sizes["F"] > MAX_FRAMES:
        refuse(f"it has {sizes['F']} frames; a course has at most {MAX_FRAMES}")
    if not FPS_BOUNDS[0] <= float(motion["fps"]) <= FPS_BOUNDS[1]:
        refuse(f"'fps' is {float(motion['fps']):g}, not within [{FPS_BOUNDS[0]:g}, {FPS_BOUNDS[1]:g}]")
    if "path" in motion and (len(motion["path"]) < 2
                             or (np.linalg.norm(np.diff(motion["path"], axis=0), axis=1) < PATH_GAP).any()):
        refuse(f"'path' must be 2 or more points, each at least {PATH_GAP * 100:g} cm from the one before")
    if "start_stop" in motion and not ((motion["start_stop"] >= -1) & (motion["start_stop"] < sizes["F"])).all():
        refuse(f"'start_stop' must be frames (0-{sizes['F'] - 1}) or -1")
    if "steps" in motion:
        steps, time = motion["steps"], motion["time"]
        if not (np.isin(steps[:, 0], np.arange(4)).all() and (steps[:, 1] <= steps[:, 2]).all()
                and (steps[:, 1:3] >= time[0] - 1e-9).all() and (steps[:, 1:3] <= time[-1] + 1e-9).all()):
            refuse("'steps' must each be a paw (0-3) and its first and last planted instants, in that order, "
                   "within 'time'")
    return motion


def _touchdowns(contact: np.ndarray) -> list[np.ndarray]:
    starts = contact & ~before(contact)
    return [np.flatnonzero(starts[:, k]) for k in range(contact.shape[1])]


def airborne(motion: dict) -> np.ndarray:
    """(F,) the frames the body is in free fall: the motion's ``airborne``, or without it (an
    older file) the frames with no paw planted."""
    if "airborne" in motion:
        return motion["airborne"].astype(bool)
    return ~motion["contact"].astype(bool).any(axis=1)


def flight_error(com: np.ndarray, flying: np.ndarray, fps: float) -> tuple[float, int]:
    """Largest distance (m) of the centre of mass, over each run of ``flying`` frames (F,), from
    the free fall that fits that run best (:func:`ballistic_fit`); and how many flights were
    measured. The take-off and the touchdown fall between frames, so the frames either side,
    partly supported, are not the flight's; and a flight of fewer than three frames fits any fall
    (its position and velocity are six numbers), so it is not measured: a trot's suspensions are
    two frames at 30 fps, five at 60."""
    worst, measured = 0.0, 0
    for start, end in runs(flying):
        if start < 1 or end - start < 3:
            continue
        position, velocity = ballistic_fit(com[start:end], 1.0 / fps)
        expected = ballistic(position, velocity, np.arange(end - start) / fps)
        worst = max(worst, float(np.linalg.norm(com[start:end] - expected, axis=1).max()))
        measured += 1
    return worst, measured


def steps_of(motion: dict) -> np.ndarray:
    """(N, 5) each time a paw stands, its first and last planted instants and where: the motion's
    ``steps`` (the same at any frame rate), or without them (an older file) its runs of planted
    frames (where is NaN for an older file's steps, which do not say)."""
    if "steps" not in motion:
        return stances(motion["contact"].astype(bool), motion["time"], motion["paws"])
    steps = motion["steps"]
    return steps if steps.shape[1] == 5 else np.c_[steps, np.full((len(steps), 2), np.nan)]


def duty_in_time(steps: np.ndarray, time: np.ndarray) -> dict:
    """Per paw, the share of the course's duration (its ``time``) it stands still, from ``steps``."""
    duration = max(float(time[-1] - time[0]), 1e-9)
    return {paw: float((steps[:, 2] - steps[:, 1])[steps[:, 0] == k].sum() / duration)
            for k, paw in enumerate(PAW_ORDER)}


def metrics(motion: dict) -> dict:
    fps = float(motion["fps"])
    paws, contact, com = motion["paws"], motion["contact"].astype(bool), motion["com"]
    F = len(paws)
    held = contact[1:] & contact[:-1]
    drift = np.linalg.norm(paws[1:, :, :2] - paws[:-1, :, :2], axis=2)
    skate = {}
    for k, paw in enumerate(PAW_ORDER):
        drifts = drift[held[:, k], k] * 1e3
        skate[paw] = {"max_mm": float(drifts.max(initial=0.0)), "mean_mm": float(drifts.mean()) if drifts.size else 0.0}
    lowest = min(float(motion["points"][..., 2].min()), float(paws[..., 2].min()))
    planted_height = np.abs(np.where(contact, paws[..., 2], 0.0)).max() * 1e3

    fitted = flight_error(com, airborne(motion), fps)
    steps = steps_of(motion)
    touchdowns = _touchdowns(contact)
    reference = touchdowns[PAW_ORDER.index("LH")]
    strides = np.diff(reference)
    result = {
        "frames": F, "fps": fps, "duration_s": (F - 1) / fps,
        "skate": skate,
        "planted_height_mm": float(planted_height),
        "penetration_mm": float(max(0.0, -lowest) * 1e3),
        "flight_com_error_mm": fitted[0] * 1e3, "flights_measured": fitted[1],
        # Along the ground track, so that a dog on a circle has its running speed.
        "speed_m_s": float(np.linalg.norm(np.diff(com[:, :2], axis=0), axis=1).sum() / max((F - 1) / fps, 1e-9)),
        "duty": {paw: float(contact[:, k].mean()) for k, paw in enumerate(PAW_ORDER)},
        "duty_in_time": duty_in_time(steps, motion["time"]),
    }
    if len(reference) >= 2:
        # In time, between frames as the motion has them: each LH step, where it stands and when
        # it starts (a step too short for the frames to show is a step all the same).
        lh_steps = steps[steps[:, 0] == PAW_ORDER.index("LH")]
        lh = lh_steps[:, 3:5]
        if len(lh) < 2 or not np.isfinite(lh).all():
            lh = paws[reference, PAW_ORDER.index("LH"), :2]          # an older file's steps say not where
        result["stride_m"] = float(np.linalg.norm(np.diff(lh, axis=0), axis=1).mean())
        lh_starts = lh_steps[:, 1]
        result["stride_s"] = float(np.diff(lh_starts).mean()) if len(lh_starts) >= 2 else float(strides.mean() / fps)
        heading = motion["heading"][reference]
        result["heading_per_stride_deg"] = float(np.diff(heading).mean())
        phases = {}
        for k, paw in enumerate(PAW_ORDER):
            values = []
            for a, b in zip(reference[:-1], reference[1:]):
                inside = touchdowns[k][(touchdowns[k] >= a) & (touchdowns[k] < b)]
                values.extend((inside - a) / (b - a))
            phases[paw] = float(np.mean(values)) if values else None
        result["phase"] = phases
    else:
        result.update(stride_m=None, stride_s=None, heading_per_stride_deg=None, phase=None)
    result.update(smoothness(motion))
    result["path_deviation"] = path_deviation(motion)
    return result


def path_deviation(motion: dict) -> dict | None:
    """How far the centre of mass's ground track strays from the course's path, outside jumps'
    flights (a jump flies straight on): the largest and the RMS offset (mm), and where along the
    path the largest is (m); None for a course without a path."""
    if "path" not in motion:
        return None
    path = make_path(motion["path"])
    along, offset = path.project(motion["com"][:, :2])
    supported = ~in_flights(motion["time"], motion["jumps"])
    worst = int(np.argmax(np.where(supported, np.abs(offset), -1.0)))
    return {"max_mm": float(abs(offset[worst]) * 1e3), "rms_mm": float(np.sqrt(np.mean(offset[supported] ** 2)) * 1e3),
            "at_m": float(along[worst])}


def smoothness(motion: dict) -> dict:
    """How the motion moves from frame to frame, as second and first differences in time:

    - ``com_vertical_acceleration``: per gait, the largest vertical acceleration of the centre of
      mass (m/s^2) on frames with a paw down, outside jumps, the frames on either side too;
    - ``bone_angular_speed``: the fastest any bone turns relative to its parent (degrees a second),
      which bone and when (None without the bones' rotations);
    - ``lowest_skin``: the lowest any point's skin reaches (its height less its radius), which
      point and when;
    - ``paw_speed_near_ground``: the fastest a paw's contact point moves along the ground while
      it is within ``NEAR_GROUND`` of it at both ends of a frame step (m/s), which paw and when;
    - ``supported_acceleration``: the largest vertical acceleration of the centre of mass on any
      frame whose neighbours also have a paw down, jumps included (m/s^2), and when;
    - ``jumps``: for each planned jump, the largest vertical acceleration on a frame with a paw
      down over its push (the ``PUSH_WINDOW`` before its take-off instant) and its landing (the
      ``LANDING_WINDOW`` after its touchdown instant), and the trunk's pitch (the line of ``names.TRUNK_LINE``, degrees,
      nose-up positive) at its take-off, at the apex of its centre of mass and at its touchdown."""
    fps, time = float(motion["fps"]), motion["time"]
    com_z, contact, gait = motion["com"][:, 2], motion["contact"].astype(bool), motion["gait"]
    acceleration, overall, jumps = {}, None, []
    if len(com_z) >= 3:
        second = np.abs(com_z[2:] - 2.0 * com_z[1:-1] + com_z[:-2]) * fps * fps
        down = contact.any(axis=1)
        supported = down & (gait != "jump")
        inside = supported[:-2] & supported[1:-1] & supported[2:]
        for name in sorted(set(gait[1:-1][inside])):
            acceleration[name] = float(second[inside & (gait[1:-1] == name)].max())
        # Every frame with its neighbours down, jumps included (frames 1 .. F - 2).
        held = np.r_[False, down[:-2] & down[1:-1] & down[2:], False]
        bent = np.where(held, np.r_[0.0, second, 0.0], 0.0)
        if held.any():
            worst = int(np.argmax(bent))
            overall = {"m_s2": float(bent[worst]), "time_s": float(time[worst])}
        jumps = _jump_figures(motion, np.where(down, np.r_[0.0, second, 0.0], 0.0))
    turning = None
    if "rotations" in motion and len(motion["rotations"]) >= 2:
        q = motion["rotations"] / np.linalg.norm(motion["rotations"], axis=-1, keepdims=True)
        cosine = np.clip(np.abs((q[1:] * q[:-1]).sum(axis=-1)), 0.0, 1.0)
        speed = np.degrees(2.0 * np.arccos(cosine)) * fps                     # (F - 1, J)
        step, bone = np.unravel_index(int(np.argmax(speed)), speed.shape)
        names = motion.get("bone_names", np.arange(speed.shape[1]).astype(str))
        turning = {"deg_s": float(speed[step, bone]), "bone": str(names[bone]), "time_s": float(time[step + 1])}
    skin = motion["points"][..., 2] - motion["radii"][None, :]
    frame, point = np.unravel_index(int(np.argmin(skin)), skin.shape)
    lowest = {"mm": float(skin[frame, point] * 1e3), "point": str(motion["point_names"][point]),
              "time_s": float(time[frame])}
    paws = motion["paws"]
    near = (paws[1:, :, 2] <= NEAR_GROUND) & (paws[:-1, :, 2] <= NEAR_GROUND)
    along = np.where(near, np.linalg.norm(np.diff(paws[..., :2], axis=0), axis=2) * fps, 0.0)
    skim = None
    if near.any():
        step, paw = np.unravel_index(int(np.argmax(along)), along.shape)
        skim = {"m_s": float(along[step, paw]), "paw": PAW_ORDER[paw], "time_s": float(time[step + 1])}
    return {"com_vertical_acceleration": acceleration, "bone_angular_speed": turning, "lowest_skin": lowest,
            "paw_speed_near_ground": skim, "supported_acceleration": overall, "jumps": jumps}


def trunk_pitch(motion: dict) -> np.ndarray | None:
    """(F,) the trunk's pitch (the line of ``names.TRUNK_LINE``), degrees, nose-up positive; None
    if the motion's points do not have it."""
    names = list(motion["point_names"])
    if not all(name in names for name in TRUNK_LINE):
        return None
    back, front = (motion["points"][:, names.index(name)] for name in TRUNK_LINE)
    return np.degrees(line_pitch(front - back))


def _jump_figures(motion: dict, bent: np.ndarray) -> list[dict]:
    """Each planned jump's push and landing peaks (of ``bent`` (F,), the vertical acceleration on
    frames with a paw down, zero elsewhere) and its trunk's pitch, as :func:`smoothness` gives
    them."""
    time, com_z = motion["time"], motion["com"][:, 2]
    pitch = trunk_pitch(motion)
    jumps = np.asarray(motion.get("jumps", ()), dtype=float).reshape(-1, 2)
    # Each window stops at the jump before or after, so that no frame is two jumps'.
    since, until = np.r_[-np.inf, jumps[:-1, 1]], np.r_[jumps[1:, 0], np.inf]
    out = []
    for (takeoff, touchdown), earliest, latest in zip(jumps, since, until):
        push = (time >= max(takeoff - PUSH_WINDOW, earliest)) & (time <= takeoff)
        landing = (time >= touchdown) & (time <= min(touchdown + LANDING_WINDOW, latest))
        figures = {"takeoff_s": float(takeoff), "touchdown_s": float(touchdown),
                   "push_m_s2": float(bent[push].max(initial=0.0)),
                   "landing_m_s2": float(bent[landing].max(initial=0.0))}
        air = np.flatnonzero((time >= takeoff) & (time <= touchdown))
        if pitch is not None and air.size:
            apex = air[np.argmax(com_z[air])]
            figures["pitch_deg"] = {"takeoff": float(np.interp(takeoff, time, pitch)), "apex": float(pitch[apex]),
                                    "touchdown": float(np.interp(touchdown, time, pitch))}
        out.append(figures)
    return out


def difference(motion: dict, other: dict, figures: dict | None = None) -> dict:
    """How far two motion files of one course, sampled at two frame rates, are apart at the instants
    both have a frame at: the largest distance between a point and its counterpart (mm, which and
    when), and the relative differences of their strides, stride times, speeds and duty factors.
    ``figures``: ``motion``'s :func:`metrics`, if the caller has them already."""
    if list(motion["point_names"]) != list(other["point_names"]):
        raise MotionError("the two motion files have different points: they are not of one rig")
    keys = [np.round(np.asarray(m["time"]) / _SHARED).astype(np.int64) for m in (motion, other)]
    _, mine, theirs = np.intersect1d(keys[0], keys[1], return_indices=True)
    if not mine.size:
        raise MotionError("the two motion files share no instant")
    gap = np.linalg.norm(motion["points"][mine] - other["points"][theirs], axis=2)
    shared, point = np.unravel_index(int(np.argmax(gap)), gap.shape)
    figures = [metrics(motion) if figures is None else figures, metrics(other)]

    def relative(a, b):
        return None if a is None or b is None else float(abs(a - b) / max(abs(b), 1e-12))

    return {"shared_instants": int(mine.size),
            "largest_point_mm": float(gap[shared, point] * 1e3), "point": str(motion["point_names"][point]),
            "time_s": float(motion["time"][mine[shared]]),
            "stride_m": relative(figures[0]["stride_m"], figures[1]["stride_m"]),
            "stride_s": relative(figures[0]["stride_s"], figures[1]["stride_s"]),
            "speed_m_s": relative(figures[0]["speed_m_s"], figures[1]["speed_m_s"]),
            "duty": max(relative(figures[0]["duty"][paw], figures[1]["duty"][paw]) for paw in PAW_ORDER),
            "duty_in_time": max(relative(figures[0]["duty_in_time"][paw], figures[1]["duty_in_time"][paw])
                                for paw in PAW_ORDER)}


def format_metrics(figures: dict) -> str:
    lines = [f"frames {figures['frames']} at {figures['fps']:g} fps ({figures['duration_s']:.2f} s)",
             "skate (mm/frame):   " + "  ".join(f"{paw} max {v['max_mm']:.4f} mean {v['mean_mm']:.4f}"
                                              for paw, v in figures["skate"].items()),
             f"planted paw height: {figures['planted_height_mm']:.4f} mm",
             f"penetration:        {figures['penetration_mm']:.4f} mm",
             f"flight COM error:   {figures['flight_com_error_mm']:.4f} mm "
             f"(over {figures['flights_measured']} flights of three frames or more)",
             f"speed:              {figures['speed_m_s']:.3f} m/s"]
    if figures["stride_m"] is not None:
        lines += [f"stride:             {figures['stride_m']:.3f} m in {figures['stride_s']:.3f} s",
                  f"heading per stride: {figures['heading_per_stride_deg']:.2f} deg"]
        lines.append("footfall:           " + "  ".join(
            f"{paw} phase {figures['phase'][paw]:.3f} duty {figures['duty'][paw]:.3f}"
            if figures["phase"][paw] is not None else f"{paw} duty {figures['duty'][paw]:.3f}"
            for paw in PAW_ORDER))
    lines.append("standing in time:   " + "  ".join(f"{paw} {figures['duty_in_time'][paw]:.3f}" for paw in PAW_ORDER)
                 + " (share of the course each paw holds still, first to last planted instant)")
    if figures["com_vertical_acceleration"]:
        lines.append("COM vertical acc.:  " + "  ".join(
            f"{gait} {value:.1f} m/s^2" for gait, value in figures["com_vertical_acceleration"].items())
            + " (most, a paw down, outside jumps)")
    if figures["bone_angular_speed"] is not None:
        turning = figures["bone_angular_speed"]
        lines.append(f"bone turning:       {turning['deg_s']:.0f} deg/s at most ({turning['bone']}, "
                     f"{turning['time_s']:.3f} s)")
    lowest = figures["lowest_skin"]
    lines.append(f"lowest skin:        {lowest['mm']:.1f} mm ({lowest['point']}, {lowest['time_s']:.3f} s)")
    skim = figures["paw_speed_near_ground"]
    if skim is not None:
        lines.append(f"paw near ground:    {skim['m_s']:.3f} m/s at most within {NEAR_GROUND * 1e3:g} mm of it "
                     f"({skim['paw']}, {skim['time_s']:.3f} s)")
    overall = figures["supported_acceleration"]
    if overall is not None:
        lines.append(f"COM vertical acc.:  {overall['m_s2']:.1f} m/s^2 at most on frames whose neighbours have a paw "
                     f"down, jumps included ({overall['time_s']:.3f} s)")
    deviation = figures.get("path_deviation")
    if deviation is not None:
        lines.append(f"off the path:       {deviation['max_mm']:.1f} mm at most ({deviation['at_m']:.1f} m along it), "
                     f"{deviation['rms_mm']:.1f} mm RMS (the centre of mass, outside jumps' flights)")
    for n, jump in enumerate(figures["jumps"]):
        line = (f"jump {n + 1}:{' ' * max(1, 13 - len(str(n + 1)))}take-off {jump['takeoff_s']:.3f} s, touchdown "
                f"{jump['touchdown_s']:.3f} s; push {jump['push_m_s2']:.1f} m/s^2, "
                f"landing {jump['landing_m_s2']:.1f} m/s^2")
        if "pitch_deg" in jump:
            pitch = jump["pitch_deg"]
            line += (f"; trunk pitch {pitch['takeoff']:+.1f} at take-off, {pitch['apex']:+.1f} at the apex, "
                     f"{pitch['touchdown']:+.1f} deg at touchdown")
        lines.append(line)
    return "\n".join(lines)


def format_difference(figures: dict) -> str:
    def percent(value):
        return "-" if value is None else f"{value * 100:.2f} %"

    return "\n".join([
        f"against:            {figures['shared_instants']} shared instants; points at most "
        f"{figures['largest_point_mm']:.1f} mm apart ({figures['point']}, {figures['time_s']:.3f} s)",
        f"                    stride {percent(figures['stride_m'])}, stride time {percent(figures['stride_s'])}, "
        f"speed {percent(figures['speed_m_s'])}, duty {percent(figures['duty'])} "
        f"({percent(figures['duty_in_time'])} in time) apart"])
