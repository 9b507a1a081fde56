"""BVH motion files (no bpy): a small reader for the command line and a writer for the engine's
motion.

A BVH skeleton's rest pose has every joint's frame aligned with the file's axes; a joint's
rotation channels turn it relative to its parent, in the order its CHANNELS line lists them. The
reader returns each joint's position and its rotation away from rest in the world, Z up and in
metres (the file's up axis and units detected, or given).
"""

from __future__ import annotations

import math
import re
import warnings
from dataclasses import dataclass
from pathlib import Path

import numpy as np

from .files import BVH_BYTES, FileError, read_text, write_atomically
from .skeleton import axis_angle_matrix

_AXES = {"X": 0, "Y": 1, "Z": 2}
# From the file's axes to Z up: Y up (the usual BVH) turns +Y to +Z and +Z to -Y.
_TO_Z_UP = {"y": np.array([[1.0, 0.0, 0.0], [0.0, 0.0, -1.0], [0.0, 1.0, 0.0]]), "z": np.eye(3)}
_UNITS = {"m": 1.0, "cm": 0.01, "mm": 0.001}
_HEADER_BYTES = 4 << 20      # a HIERARCHY of a thousand joints is a few hundred kB
_MAX_JOINTS = 4096
_SPARE_LINES = 1000          # blank lines a clip's MOTION may have beyond one a frame
JOINT_FRAMES = 1_000_000     # joints x frames a clip may have: 20,000 frames of 50 joints, arrays of ~100 MB
FRAME_TIME_RANGE = (1e-3, 1.0)   # s: 1 to 1000 frames a second
_VALUE_LIMIT = 1e7           # no position (cm, m, mm) or angle (degrees) of a clip is larger
_NUMBER = re.compile(r"[+-]?(?:\d+\.?\d*|\.\d+)(?:[eE][+-]?\d+)?|[+-]?(?:inf|nan|infinity)", re.IGNORECASE | re.ASCII)


class BvhError(ValueError):
    """A BVH file that cannot be read; the message names the file and the line."""


@dataclass(frozen=True)
class BvhClip:
    """A BVH clip in Z up and metres: joints (End Sites as ``<joint>.end``) in file order."""

    path: Path
    fps: float
    names: tuple[str, ...]
    parent: np.ndarray       # (J,)
    offset: np.ndarray       # (J, 3) rest offset from the parent (from the origin for the root)
    positions: np.ndarray    # (F, J, 3)
    rotations: np.ndarray    # (F, J, 3, 3) each joint's rotation away from rest, world axes
    up: str                  # the file's up axis, "y" or "z"
    units: str               # the file's units, "m", "cm" or "mm"


def read_bvh(path, units: str = "auto", up: str = "auto") -> BvhClip:
    path = Path(path)
    try:
        text = read_text(path, BVH_BYTES, "BVH file")
    except FileError as exc:
        raise BvhError(str(exc)) from None
    text = text.removeprefix("\ufeff").replace("\r\n", "\n").replace("\r", "\n")
    # The HIERARCHY is read word by word; the MOTION's numbers, nearly all of the file, at once.
    split = re.search(r"^\s*MOTION\b", text, flags=re.MULTILINE)
    header_end = split.start() if split else len(text)
    if header_end > _HEADER_BYTES:
        raise BvhError(f"{path}: not a BVH file: its HIERARCHY is more than {_HEADER_BYTES >> 20} MB")
    tokens = [(n + 1, word) for n, line in enumerate(text[:header_end].splitlines()) for word in line.split()]
    names, parent, offset, channels = [], [], [], []
    stack, at, current = [], 0, -1

    def fail(problem, line=None):
        if line is None:
            line = tokens[min(at, len(tokens)) - 1][0] if tokens and at else 1
        raise BvhError(f"{path}: line {line}: {problem}")

    def take():
        nonlocal at
        if at >= len(tokens):
            fail("the HIERARCHY ends before it is complete" if split else "unexpected end of file (no MOTION)")
        at += 1
        return tokens[at - 1][1]

    def number(word, what, kind=float, line=None):
        try:
            value = kind(word)
        except ValueError:
            fail(f"{what} must be a number, got '{word[:20]}'", line)
        if not math.isfinite(value):
            fail(f"{what} must be finite, got '{word[:20]}'", line)
        return value

    def pending():
        return len(names) > len(parent)       # a joint named, its '{' not yet read

    if not tokens or take() != "HIERARCHY":
        fail("not a BVH file (it must begin with HIERARCHY)")
    while True:
        word = take()
        if pending() and word != "{":
            fail(f"'{names[-1][:40]}' must be followed by '{{'")
        if word in ("ROOT", "JOINT"):
            if word == "ROOT" and names:
                fail("a second ROOT (one skeleton per file)")
            if (word == "ROOT") != (current < 0):
                fail("the HIERARCHY must begin with ROOT" if word == "JOINT" else "ROOT inside a joint")
            if len(names) >= _MAX_JOINTS:
                fail(f"more than {_MAX_JOINTS} joints")
            name = take()
            if name in ("{", "}"):
                fail(f"{word} needs a name")
            names.append(name)
        elif word == "End":
            if current < 0:
                fail("'End Site' must be inside a joint")
            if take() != "Site":
                fail("'End' must be followed by 'Site'")
            names.append(f"{names[current]}.end")
        elif word == "{":
            if not pending():
                fail("'{' must follow a ROOT, JOINT or End Site")
            parent.append(current)
            channels.append([])
            offset.append(None)
            current = len(names) - 1
            stack.append(current)
        elif word == "}":
            if not stack:
                fail("a '}' with no '{' before it")
            if offset[current] is None:
                fail(f"'{names[current][:40]}' has no OFFSET")
            stack.pop()
            current = parent[current]
            if not stack:
                break
        elif word in ("OFFSET", "CHANNELS") and current < 0:
            fail(f"{word} outside a joint")
        elif word == "OFFSET":
            words = [word for _, word in tokens[at:at + 3]]
            at += 3
            if len(words) < 3 or not all(_NUMBER.fullmatch(word) for word in words):
                fail("OFFSET needs three numbers")
            offset[current] = [float(word) for word in words]
            if not all(abs(value) <= _VALUE_LIMIT for value in offset[current]):
                fail(f"OFFSET needs three finite numbers within {_VALUE_LIMIT:g}")
        elif word == "CHANNELS":
            count = number(take(), "the CHANNELS count", int)
            if not 0 <= count <= 6:
                fail(f"CHANNELS count {count}: a joint has 0 to 6")
            channels[current] = [take() for _ in range(count)]
            for channel in channels[current]:
                if not re.fullmatch(r"[XYZ](position|rotation)", channel):
                    fail(f"unknown channel '{channel[:20]}' (allowed: Xposition ... Zrotation)")
        else:
            fail(f"unexpected '{word[:20]}' in the HIERARCHY")
    if at != len(tokens):
        fail(f"unexpected '{tokens[at][1][:20]}' after the HIERARCHY", tokens[at][0])
    if not split:
        fail("MOTION must follow the HIERARCHY")
    first = text[:split.end()].count("\n") + 1                  # the MOTION line's number
    after, *lines = text[split.end():].split("\n", 3)
    if after.strip():
        fail(f"unexpected '{after.split()[0][:20]}' after MOTION", first)
    head = [line.split() for line in lines[:2]] + [[], []]
    if head[0][:1] != ["Frames:"] or len(head[0]) != 2:
        fail("'Frames: N' must follow MOTION", first + 1)
    if head[1][:2] != ["Frame", "Time:"] or len(head[1]) != 3:
        fail("'Frame Time: seconds' must follow 'Frames:'", first + 2)
    frames = number(head[0][1], "Frames", int, first + 1)
    frame_time = number(head[1][2], "Frame Time", float, first + 2)
    if frames < 1:
        fail(f"Frames: {frames}: a clip needs at least one frame", first + 1)
    if not FRAME_TIME_RANGE[0] <= frame_time <= FRAME_TIME_RANGE[1]:
        fail(f"Frame Time {frame_time:g} s is out of range [{FRAME_TIME_RANGE[0]:g}, {FRAME_TIME_RANGE[1]:g}] "
             f"(1 to 1000 frames a second)", first + 2)
    width = sum(len(c) for c in channels)
    if width == 0:
        fail("no joint has CHANNELS: nothing in the clip moves")
    if frames * len(names) > JOINT_FRAMES:
        fail(f"Frames: {frames} frames of {len(names)} joints; a clip has at most {JOINT_FRAMES:,} joint-frames "
             f"(20,000 frames of 50 joints)", first + 1)
    data = lines[2] if len(lines) > 2 else ""
    if data.count("\n") > frames + _SPARE_LINES:      # counted before anything is made of them
        fail(f"Frames: {frames}, but the MOTION has {data.count(chr(10)) + 1} lines: one frame a line", first + 1)
    lines = ["", "", ""] + data.split("\n")      # (numbered as the file: MOTION, Frames, Frame Time, then the frames)
    # One frame a line, every number read strictly ('1.5e' is not 1.5).
    try:
        with warnings.catch_warnings():
            warnings.simplefilter("ignore")           # numpy's note on a MOTION without numbers
            values = np.loadtxt(lines[3:], dtype=float, ndmin=2, comments=None)
    except ValueError:
        bad = _first_bad_number(lines[3:])
        if bad:
            fail(f"'{bad[1][:20]}' is not a number", first + 3 + bad[0])
        counts = [len(line.split()) for line in lines[3:] if line.strip()]
        row = next((n for n, count in enumerate(counts) if count != counts[0]), None)
        if row is None:
            fail("the MOTION's numbers cannot be read: one frame a line, numbers only", first + 3)
        fail(f"frame {row} has {counts[row]} numbers, the frames before it {counts[0]}: one frame a line",
             first + 3 + row)
    if values.size != frames * width:
        fail(f"{frames} frames of {width} channels need {frames * width} numbers, the file has {values.size}")
    if not np.isfinite(values).all():
        row = int(np.flatnonzero(~np.isfinite(values).all(axis=1))[0])
        fail(f"frame {row} has a value that is not finite", first + 3 + row)
    if np.abs(values).max() > _VALUE_LIMIT:
        row = int(np.flatnonzero(np.abs(values).max(axis=1) > _VALUE_LIMIT)[0])
        fail(f"frame {row} has a value beyond {_VALUE_LIMIT:g}", first + 3 + row)
    values = values.reshape(frames, width)

    offset = np.array(offset, dtype=float)
    parent = np.array(parent, dtype=np.int64)
    up = _up_axis(offset, parent) if up == "auto" else up
    units = _units(offset, parent, up) if units == "auto" else units
    if up not in _TO_Z_UP or units not in _UNITS:
        raise BvhError(f"{path}: up must be y or z and units m, cm or mm (got {up}, {units})")
    turn, scale = _TO_Z_UP[up], _UNITS[units]
    positions, rotations = _forward(values, channels, offset, parent)
    positions = positions @ turn.T * scale
    rotations = turn[None, None] @ rotations @ turn.T[None, None]
    return BvhClip(path=path, fps=1.0 / frame_time, names=tuple(names), parent=parent, offset=offset @ turn.T * scale,
                  positions=positions, rotations=rotations, up=up, units=units)


def _first_bad_number(lines):
    """(line index, word) of the first word among ``lines`` that is not a number as a BVH
    writes one (digits, a point, an exponent: not '1_0'), or None."""
    for n, line in enumerate(lines):
        for word in line.split():
            if not _NUMBER.fullmatch(word):
                return n, word
    return None


def _forward(values, channels, offset, parent):
    F, J = len(values), len(offset)
    positions, rotations = np.empty((F, J, 3)), np.empty((F, J, 3, 3))
    column = 0
    for j in range(J):     # parents come first in a BVH
        local_r = np.broadcast_to(np.eye(3), (F, 3, 3)).copy()
        local_t = np.broadcast_to(offset[j], (F, 3)).copy()
        for channel in channels[j]:
            axis, kind = _AXES[channel[0]], channel[1:]
            if kind == "position":
                local_t[:, axis] = values[:, column]
            else:
                unit = np.zeros(3)
                unit[axis] = 1.0
                local_r = local_r @ axis_angle_matrix(unit, np.radians(values[:, column]))
            column += 1
        p = parent[j]
        if p < 0:
            positions[:, j], rotations[:, j] = local_t, local_r
        else:
            positions[:, j] = positions[:, p] + np.einsum("fab,fb->fa", rotations[:, p], local_t)
            rotations[:, j] = rotations[:, p] @ local_r
    return positions, rotations


def rest_positions(offset, parent) -> np.ndarray:
    """(J, 3) the joints' rest positions from their offsets from their parents (parents first)."""
    rest = np.zeros_like(offset)
    for j in range(len(offset)):
        rest[j] = offset[j] + (rest[parent[j]] if parent[j] >= 0 else 0.0)
    return rest


def _up_axis(offset, parent) -> str:
    """The axis along which the skeleton's ends lie furthest below its root: its legs."""
    rest = rest_positions(offset, parent)
    ends = rest[[j for j in range(len(offset)) if j not in parent]] - rest[0]
    below = [-(ends[:, axis]).min() * (ends[:, axis] < 0).mean() for axis in range(3)]
    return "z" if int(np.argmax(below)) == 2 else "y"


def _units(offset, parent, up) -> str:
    """Centimetres if the skeleton stands taller than 10 units (no dog is 10 m tall)."""
    height = np.ptp(rest_positions(offset, parent)[:, 1 if up == "y" else 2])
    return "cm" if height > 10.0 else "m"


def write_bvh(path, names, parent, rest, positions, rotations, fps: float, units: str = "cm") -> None:
    """Write joints ``names`` (parents first; a name ending ``.end`` is an End Site) standing at
    ``rest`` positions (J, 3, Z up, metres), moving through ``positions`` of the root (F, 3)
    and ``rotations`` away from rest in world axes (F, J, 3, 3), Y up in ``units``."""
    to_y = _TO_Z_UP["y"].T
    scale = 1.0 / _UNITS[units]
    rest = rest @ to_y.T * scale
    world = to_y[None, None] @ rotations @ to_y.T[None, None]
    lines, children = ["HIERARCHY"], {j: [c for c in range(len(names)) if parent[c] == j] for j in range(len(names))}
    joints = []    # in the file's order, which its channels follow

    def joint(j, depth):
        pad = "  " * depth
        offset = rest[j] - (rest[parent[j]] if parent[j] >= 0 else 0.0)
        if names[j].endswith(".end"):
            lines.extend([f"{pad}End Site", f"{pad}{{", f"{pad}  OFFSET {_numbers(offset)}", f"{pad}}}"])
            return
        joints.append(j)
        lines.append(f"{pad}{'ROOT' if parent[j] < 0 else 'JOINT'} {names[j]}")
        lines.append(f"{pad}{{")
        lines.append(f"{pad}  OFFSET {_numbers(offset)}")
        position = "Xposition Yposition Zposition " if parent[j] < 0 else ""
        lines.append(f"{pad}  CHANNELS {6 if parent[j] < 0 else 3} {position}Zrotation Xrotation Yrotation")
        for child in children[j]:
            joint(child, depth + 1)
        lines.append(f"{pad}}}")

    joint(0, 0)
    local = np.empty((len(world), len(joints), 3))
    for n, j in enumerate(joints):
        relative = world[:, j] if parent[j] < 0 else np.swapaxes(world[:, parent[j]], -1, -2) @ world[:, j]
        local[:, n] = np.degrees(_zxy_angles(relative))
    root = positions @ to_y.T * scale
    lines += ["MOTION", f"Frames: {len(world)}", f"Frame Time: {1.0 / fps:.12f}"]
    lines += [" ".join([_numbers(root[f])] + [_numbers(local[f, n]) for n in range(len(joints))])
              for f in range(len(world))]
    text = ("\n".join(lines) + "\n").encode()
    write_atomically(path, lambda handle: handle.write(text))


def _zxy_angles(m):
    """(F, 3) angles (z, x, y) with m = Rz @ Rx @ Ry."""
    x = np.arcsin(np.clip(m[:, 2, 1], -1.0, 1.0))
    z = np.arctan2(-m[:, 0, 1], m[:, 1, 1])
    y = np.arctan2(-m[:, 2, 0], m[:, 2, 2])
    return np.stack([z, x, y], axis=1)


def _numbers(values) -> str:
    return " ".join(f"{v:.6f}" for v in values)


def write_simulation(path, simulation, units: str = "cm") -> None:
    """The simulation's motion as BVH: one joint per bone at its head, an End Site at each leaf's
    tip (a paw's at its contact point in the rest pose: fixed to the digits, it stays the pad's
    lowest point while they lie as at rest), rotations as the bones turn from rest."""
    rig, skeleton = simulation.rig, simulation.skeleton
    leaves = skeleton.leaves.tolist()
    names = list(rig.names) + [f"{rig.names[j]}.end" for j in leaves]
    parent = np.r_[rig.parent, leaves]
    ends = rig.tail[leaves].copy()
    for k, bone in enumerate(rig.paw_bone):
        if bone in leaves:
            ends[leaves.index(bone)] += rig.paw_offset[k]
    rest = np.r_[rig.head, ends]
    world = skeleton.forward(simulation.local_rotations(), simulation.roots())
    turned = world[..., :3, :3] @ np.swapaxes(skeleton.rest[:, :3, :3], -1, -2)[None]
    rotations = np.concatenate([turned, turned[:, leaves]], axis=1)
    write_bvh(path, names, parent, rest, world[:, 0, :3, 3], rotations, simulation.fps, units=units)
