"""Gait functions from motion capture (no bpy): the paper's measuring step, for the user's clips.

A clip's paws touch down and lift off where they are low and still; its strides run from one left
hind touchdown to the next; strides much longer, shorter, faster or slower than the median are
dropped; the rest are time-normalised, their joint angles (in the rig's own convention) averaged
and resampled to N points per stride, and each paw's phase and duty factor measured. The result is
a gait file like the built-in ones, with where it came from.
"""

from __future__ import annotations

import math
import re
from dataclasses import dataclass, replace
from pathlib import Path

import numpy as np

from .bvh import BvhClip, rest_positions
from .placement import rotation
from .files import read_toml
from .gait import DEFAULT_PERIOD_RANGE, GAIT_NAME, MIN_SAMPLES, PERIOD_BOUNDS, SPEED_BOUNDS
from .names import PAW_ORDER, leg_bone_names
from .retarget import missing
from .rigspec import Rig
from .skeleton import Skeleton

SAMPLES = 24            # per stride, as the built-in gaits
SAMPLES_RANGE = (MIN_SAMPLES, 240)   # more than 240 points per stride say nothing a clip can tell
_MIN_FRAMES = 3
OUTLIER = 0.25          # a stride this far from the median duration or speed is dropped
_GLITCH = 2             # frames: a contact or swing this short is a glitch, if the clip's are 3 times longer
_LOW = 0.06             # of a paw's lift above its ground: below this it may be down
_STILL = 0.08           # of the body's speed: slower than this a paw may be down
_SPIKE = 0.005          # m: a point that jumps this much further than its neighbours apart is a glitch


class ExtractError(ValueError):
    """A clip or map that gives no gait; the message is one line."""


@dataclass(frozen=True)
class Clip:
    """Motion to measure, Z up, metres: each joint's position, its tip (where its bone ends), and
    its rotation away from its rest pose in world axes, at every frame."""

    source: str
    fps: float
    names: tuple[str, ...]
    rest: np.ndarray          # (J, 3) joint positions at rest
    positions: np.ndarray     # (F, J, 3)
    tips: np.ndarray          # (F, J, 3)
    rotations: np.ndarray     # (F, J, 3, 3)
    first_frame: int = 0      # the clip's number of its first frame


@dataclass(frozen=True)
class Extraction:
    text: str                 # the gait file
    report: str
    period: float
    stride: float
    speed: float
    phase: dict               # paw -> phase of its touchdown in the stride
    duty: dict
    samples: dict             # channel "<bone>.<axis>" -> (N,) degrees
    contact: np.ndarray       # (F, 4) the detected contacts
    strides: list             # [(first, end)] frames used
    rejected: list            # [(first, end, why)]


def read_map(path) -> dict:
    """A map file: ``[map]`` with one ``"<joint>" = "<clip joint>"`` per canonical joint."""
    path = Path(path)
    _, data = read_toml(path, "map file", ExtractError)
    bone_map = data.get("map")
    if not isinstance(bone_map, dict) or not all(isinstance(v, str) for v in bone_map.values()):
        raise ExtractError(f"{path}: [map] must give each joint's clip joint as a string")
    return bone_map


def detect_contacts(paws: np.ndarray, body_speed: float, fps: float) -> np.ndarray:
    """(F, 4) bool: each paw down where it is near its lowest and nearly still, with a contact or
    a swing of one frame taken for a glitch, or of two where the clip's last three times longer."""
    paws = _without_spikes(paws)
    height = paws[..., 2]
    ground = np.percentile(height, 2, axis=0)
    lift = np.percentile(height, 98, axis=0) - ground
    # Speed over a 120th of a second, or a frame where frames are further apart, along the ground
    # or down: a paw that comes down softly, nearly still over the ground, is not down until it
    # lands, while a planted paw that rolls onto its toes rises. A paw that lands or lifts moves
    # on one side of the frame only.
    k = int(np.clip(round(fps / 120.0), 1, len(paws) - 1))
    moved = paws[k:] - paws[:-k]
    moved[..., 2] = np.minimum(moved[..., 2], 0.0)
    step = np.linalg.norm(moved, axis=2) * fps / k
    speed = np.minimum(np.r_[np.repeat(step[:1], k, 0), step], np.r_[step, np.repeat(step[-1:], k, 0)])
    down = (height - ground < _LOW * lift + 2e-3) & (speed < _STILL * body_speed)
    typical = np.median([b - a for k in range(down.shape[1]) for a, b in _runs(down[:, k])] or [0])
    shortest = _GLITCH + 1 if typical >= 3 * _GLITCH else 2
    return np.stack([_without_glitches(down[:, k], shortest) for k in range(down.shape[1])], axis=1)


def _without_spikes(points: np.ndarray) -> np.ndarray:
    """(F, N, 3) with each one-frame spike (a point far from both neighbours, which are near
    each other) put back between its neighbours."""
    points = points.copy()
    before, here, after = points[:-2], points[1:-1], points[2:]
    off = np.minimum(np.linalg.norm(here - before, axis=-1), np.linalg.norm(here - after, axis=-1))
    spike = off > 2.0 * np.linalg.norm(after - before, axis=-1) + _SPIKE
    here[spike] = 0.5 * (before[spike] + after[spike])
    return points


def _runs(mask):
    bounds = np.r_[0, np.flatnonzero(np.diff(mask.astype(np.int8))) + 1, len(mask)]
    return list(zip(bounds[:-1], bounds[1:]))


def _without_glitches(mask: np.ndarray, shortest: int) -> np.ndarray:
    mask = mask.copy()
    for _ in range(3):
        short = [(a, b) for a, b in _runs(mask) if b - a < shortest and a > 0 and b < len(mask)]
        if not short:
            break
        for a, b in short:
            mask[a:b] = not mask[a]
    return mask


def extract(clip: Clip, base: Rig, bone_map: dict, name: str, samples: int = SAMPLES) -> Extraction:
    """The gait ``name`` measured from ``clip`` through ``bone_map`` (canonical joint -> clip
    joint), in the convention of ``base``'s bones."""
    where = f"{clip.source}"
    if not SAMPLES_RANGE[0] <= samples <= SAMPLES_RANGE[1]:
        raise ExtractError(f"{where}: samples: {samples} per stride; the sampling-theorem curves take "
                           f"{SAMPLES_RANGE[0]} to {SAMPLES_RANGE[1]}")
    if not re.fullmatch(GAIT_NAME, name):
        raise ExtractError(f"{where}: gait name {name[:40]!r}: 1 to 32 letters, digits, '_' or '-', beginning "
                           "with a letter")
    if len(clip.positions) < _MIN_FRAMES:
        raise ExtractError(f"{where}: no usable strides: the clip has {len(clip.positions)} frame(s)")
    unknown = sorted(set(bone_map) - set(base.names))
    if unknown:
        raise ExtractError(f"{where}: map: '{unknown[0]}' is not a joint of rig '{base.name}'")
    absent = sorted(joint for joint, bone in bone_map.items() if bone not in clip.names)
    if absent:
        raise ExtractError(f"{where}: map: joint '{absent[0]}' names '{bone_map[absent[0]]}', which the clip does "
                           "not have")
    lacking = missing(bone_map)
    if lacking:
        raise ExtractError(f"{where}: map: required joints not mapped: {', '.join(lacking)}")
    index = {joint: clip.names.index(bone) for joint, bone in bone_map.items()}
    turn = _facing(clip, index)
    rotations = turn[None, None] @ clip.rotations @ turn.T[None, None]
    positions = clip.positions @ turn.T
    paws = np.stack([clip.tips[:, index[_paw_joint(paw, bone_map)]] for paw in PAW_ORDER], axis=1) @ turn.T

    F, fps = len(positions), clip.fps
    body = positions[:, index["pelvis"], :2]
    body_speed = float(np.median(np.linalg.norm(np.diff(body, axis=0), axis=1))) * fps
    if body_speed < 0.05:
        raise ExtractError(f"{where}: no usable strides: the dog does not travel (speed {body_speed:.2f} m/s)")
    contact = detect_contacts(paws, body_speed, fps)
    # Touch-downs and lift-offs between frames: half a frame before the first frame down or up.
    touchdowns = [np.flatnonzero(contact[1:, k] & ~contact[:-1, k]) + 0.5 for k in range(4)]
    reference = touchdowns[PAW_ORDER.index("LH")]
    if len(reference) < 2:
        raise ExtractError(f"{where}: no usable strides: the left hind paw touches down {len(reference)} time(s), "
                           "a stride needs two")
    spans = list(zip(reference[:-1], reference[1:]))
    durations = np.array([(b - a) / fps for a, b in spans])
    speeds = np.array([np.linalg.norm(body[int(round(b))] - body[int(round(a))]) / ((b - a) / fps) for a, b in spans])
    typical_duration, typical_speed = np.median(durations), np.median(speeds)
    used, used_speeds, rejected = [], [], []
    for (a, b), duration, speed in zip(spans, durations, speeds):
        why = []
        if abs(duration - typical_duration) > OUTLIER * typical_duration:
            why.append(f"duration {duration:.3f} s vs median {typical_duration:.3f} s")
        if abs(speed - typical_speed) > OUTLIER * typical_speed:
            why.append(f"speed {speed:.2f} m/s vs median {typical_speed:.2f} m/s")
        if why:
            rejected.append((a, b, "; ".join(why)))
        else:
            used.append((a, b))
            used_speeds.append(speed)
    if not used:
        raise ExtractError(f"{where}: no usable strides: all {len(spans)} are off the median by more than 25 %")

    angles = _joint_angles(base, bone_map, index, rotations)          # channel -> (F,) radians
    phases = np.arange(samples) / samples
    times = [a + phases * (b - a) for a, b in used]             # each used stride's sample frames
    curves, spread = {}, {}
    for channel, values in angles.items():
        per_stride = np.array([np.interp(t, np.arange(F), values) for t in times])
        curves[channel] = np.degrees(per_stride.mean(axis=0))
        spread[channel] = float(np.degrees(np.sqrt(((per_stride - per_stride.mean(axis=0)) ** 2).mean())))

    phase, duty = {}, {}
    for k, paw in enumerate(PAW_ORDER):
        offsets, fractions = [], []
        for a, b in used:
            inside = touchdowns[k][(touchdowns[k] >= a) & (touchdowns[k] < b)]
            offsets += list((inside - a) / (b - a))
            fractions.append(contact[int(math.ceil(a)):int(math.ceil(b)), k].mean())
        if not offsets:
            raise ExtractError(f"{where}: no usable strides: the {paw} paw never touches down within them")
        angle = 2 * np.pi * np.array(offsets)
        phase[paw] = float(np.arctan2(np.sin(angle).mean(), np.cos(angle).mean()) / (2 * np.pi)) % 1.0
        duty[paw] = float(np.mean(fractions))
    phase["LH"] = 0.0
    lh = paws[:, PAW_ORDER.index("LH"), :2]
    stride = float(np.mean([np.linalg.norm(lh[int(math.ceil(b))] - lh[int(math.ceil(a))]) for a, b in used]))
    period = float(np.mean([(b - a) / fps for a, b in used]))
    speed = float(np.mean(used_speeds))
    # What a gait file may hold (gait.load_gait): a clip outside it has the wrong frame time or units.
    shortest, longest = PERIOD_BOUNDS[0] / DEFAULT_PERIOD_RANGE[0], PERIOD_BOUNDS[1] / DEFAULT_PERIOD_RANGE[1]
    if not shortest <= period <= longest:
        raise ExtractError(f"{where}: its strides last {period:.3f} s; a gait's last {shortest:.2f}-{longest:.2f} s "
                           "(is the clip's Frame Time right?)")
    if speed > SPEED_BOUNDS[1]:
        raise ExtractError(f"{where}: it travels {speed:.1f} m/s; a gait runs at most {SPEED_BOUNDS[1]:g} m/s "
                           "(are the clip's units right? --units)")

    clamped = _clamp(base, curves)
    frame = clip.first_frame
    strides = [(int(math.ceil(a)) + frame, int(math.ceil(b)) + frame) for a, b in used]
    dropped = [(int(math.ceil(a)) + frame, int(math.ceil(b)) + frame, why) for a, b, why in rejected]
    measured = Extraction(text="", report="", period=period, stride=stride, speed=speed, phase=phase, duty=duty,
                          samples=curves, contact=contact, strides=strides, rejected=dropped)
    return replace(measured, text=_gait_file(name, clip, measured),
                   report=_report(clip, measured, len(spans), spread, clamped))


def _paw_joint(paw: str, bone_map: dict) -> str:
    """The deepest mapped joint of a leg: its paw."""
    return next(bone for bone in reversed(leg_bone_names(paw)) if bone in bone_map)


def _facing(clip: Clip, index: dict) -> np.ndarray:
    """The turn about Z that makes the clip's rest pose face -Y, as the rigs do."""
    forward = clip.rest[index["spine.003"], :2] - clip.rest[index["pelvis"], :2]
    return rotation(np.float64(-math.pi / 2 - math.atan2(forward[1], forward[0])))


def _joint_angles(base: Rig, bone_map: dict, index: dict, rotations: np.ndarray) -> dict:
    """Each mapped joint's rotation relative to its nearest mapped parent, as the rig's bone would
    turn from its rest: R = Rest^-1 Q_parent^-1 Q Rest, in Euler XYZ, unwrapped over time."""
    rest = Skeleton(base).rest[:, :3, :3]
    out = {}
    for joint in base.names:
        j = base.index(joint)
        if joint not in bone_map or base.parent[j] < 0:
            continue
        p = base.parent[j]
        while base.names[p] not in bone_map:
            p = base.parent[p]
        relative = np.swapaxes(rotations[:, index[base.names[p]]], -1, -2) @ rotations[:, index[joint]]
        local = rest[j].T @ relative @ rest[j]
        for axis, values in zip("xyz", _euler_xyz(local).T):
            out[f"{joint}.{axis}"] = np.unwrap(values)
    return out


def _euler_xyz(m: np.ndarray) -> np.ndarray:
    """(F, 3) Blender 'XYZ' Euler angles of rotations m = Rz @ Ry @ Rx."""
    y = np.arcsin(np.clip(-m[:, 2, 0], -1.0, 1.0))
    x = np.arctan2(m[:, 2, 1], m[:, 2, 2])
    z = np.arctan2(m[:, 1, 0], m[:, 0, 0])
    return np.stack([x, y, z], axis=1)


def _clamp(base: Rig, curves: dict) -> list:
    """Keep each channel inside the rig's limits; the channels that needed it."""
    clamped = []
    for channel, values in curves.items():
        joint, axis = channel.rsplit(".", 1)
        low, high = np.degrees(base.limits[base.index(joint), "xyz".index(axis)])
        inside = np.clip(values, low, high)
        if np.abs(inside - values).max() > 1e-9:
            clamped.append(f"{channel} ({values.min():.1f}..{values.max():.1f} into [{low:.0f}, {high:.0f}])")
        curves[channel] = inside
    return clamped


def _gait_file(name: str, clip: Clip, measured: Extraction) -> str:
    period, samples = measured.period, len(next(iter(measured.samples.values())))
    low, high = (round(period * f, 3) for f in DEFAULT_PERIOD_RANGE)
    lines = [f"# Extracted by dog_gait from {clip.source}: {len(measured.strides)} strides averaged, resampled to",
             f"# {samples} points per stride. Angle convention as the built-in gait files.", "",
             "[gait]", f'name = "{name}"', 'kind = "cyclic"', f"period = {period:.4f}  # s at alpha = 1",
             f"period_range = [{low}, {high}]", f"speed = {measured.speed:.4f}  # m/s at alpha = 1",
             f"stride = {measured.stride:.4f}  # m, the left hind paw's",
             "froude = [0.0, 0.0]  # never chosen automatically", "",
             "[source]", f'clip = "{clip.source}"',
             f"frames = [{clip.first_frame}, {clip.first_frame + len(clip.positions) - 1}]",
             f"strides = {[list(s) for s in measured.strides]}",
             f"rejected = {[[a, b] for a, b, _ in measured.rejected]}", "", "[footfall]"]
    lines += [f"{paw} = {{ phase = {measured.phase[paw]:.4f}, duty = {measured.duty[paw]:.4f} }}" for paw in PAW_ORDER]
    lines += ["", f"[joints]  # {samples} samples per stride, degrees"]
    lines += [f'"{channel}" = [{", ".join(f"{v:.3f}" for v in values)}]' for channel, values in measured.samples.items()
              if np.ptp(values) > 0.05 or np.abs(values).max() > 0.05]
    return "\n".join(lines) + "\n"


def _report(clip: Clip, measured: Extraction, found: int, spread: dict, clamped: list) -> str:
    """What the extraction found in ``found`` strides: the ones it used and rejected, the footfall,
    the spread of each channel between strides (RMS degrees) and the channels clamped to the rig."""
    m = measured
    lines = [f"{clip.source}: {found} strides found, {len(m.strides)} used, {len(m.rejected)} rejected",
             f"  period {m.period:.3f} s, stride {m.stride:.3f} m, speed {m.speed:.2f} m/s"]
    lines += [f"  used     frames {a}-{b}" for a, b in m.strides]
    lines += [f"  rejected frames {a}-{b}: {why}" for a, b, why in m.rejected]
    footfall = (f"{paw} phase {m.phase[paw]:.3f} duty {m.duty[paw]:.3f}" for paw in PAW_ORDER)
    lines.append("  footfall: " + "  ".join(footfall))
    worst = sorted(spread.items(), key=lambda item: -item[1])[:6]
    lines.append("  spread between strides (RMS deg), largest: " + ", ".join(f"{c} {v:.2f}" for c, v in worst))
    if clamped:
        lines.append("  clamped to the rig's limits: " + "; ".join(clamped))
    return "\n".join(lines)


def clip_from_bvh(bvh: BvhClip, first_frame: int = 0) -> Clip:
    """The clip of a BVH file: each joint's tip is its first child's position (its End Site)."""
    children = {j: [c for c in range(len(bvh.names)) if bvh.parent[c] == j] for j in range(len(bvh.names))}
    tips = np.stack([bvh.positions[:, children[j][0]] if children[j] else bvh.positions[:, j]
                     for j in range(len(bvh.names))], axis=1)
    return Clip(source=str(bvh.path), fps=bvh.fps, names=bvh.names,
                rest=rest_positions(bvh.offset, bvh.parent), positions=bvh.positions,
                tips=tips, rotations=bvh.rotations, first_frame=first_frame)
