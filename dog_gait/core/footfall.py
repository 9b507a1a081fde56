"""A Hildebrand-style footfall diagram of a motion, as an RGBA image (no bpy).

One row per paw, LF, RF, LH, RH from the top; time runs left to right at ``scale`` pixels per
frame from the left margin; a bar where the paw is on the ground, shaded columns where a jump
is in the air. Ticks under the rows mark every second.
"""

from __future__ import annotations

import numpy as np

ROW = 22            # px per paw row
GAP = 8             # px between rows
MARGIN = 12         # px around the diagram
PAW_COLOURS = ((0.80, 0.30, 0.20), (0.95, 0.60, 0.25), (0.20, 0.40, 0.80), (0.35, 0.70, 0.90))  # LF RF LH RH
JUMP_SHADE = (0.88, 0.88, 0.80)
TICK = (0.3, 0.3, 0.3)


def diagram_size(frames: int, scale: int) -> tuple[int, int]:
    """(height, width) in pixels."""
    return 2 * MARGIN + 4 * ROW + 3 * GAP + 8, 2 * MARGIN + frames * scale


def row_span(paw: int) -> tuple[int, int]:
    """First and last pixel row (from the top) of a paw's bar."""
    top = MARGIN + paw * (ROW + GAP)
    return top, top + ROW - 1


def column_of(frame: int, scale: int) -> int:
    """The first pixel column of ``frame``."""
    return MARGIN + frame * scale


def footfall_diagram(contact: np.ndarray, fps: float, jumps=(), scale: int = 3) -> np.ndarray:
    """(H, W, 4) float RGBA, row 0 at the top: the diagram of ``contact`` (F, 4); ``jumps`` are
    (take-off, touchdown) instants in seconds, shaded."""
    contact = np.asarray(contact, dtype=bool)
    frames = len(contact)
    height, width = diagram_size(frames, scale)
    image = np.ones((height, width, 4))
    columns = np.arange(frames * scale) // scale                      # the frame of each column
    time = columns / fps
    air = np.zeros(frames * scale, dtype=bool)
    for takeoff, touchdown in jumps:
        air |= (time > takeoff) & (time < touchdown)
    image[MARGIN:height - MARGIN, MARGIN:MARGIN + frames * scale][:, air, :3] = JUMP_SHADE
    for paw in range(4):
        top, bottom = row_span(paw)
        on = contact[columns, paw]
        image[top:bottom + 1, MARGIN:MARGIN + frames * scale][:, on, :3] = PAW_COLOURS[paw]
    ticks = np.flatnonzero(np.diff(np.floor(time), prepend=-1.0) > 0)
    base = row_span(3)[1] + 3
    image[base:base + 5, MARGIN + ticks, :3] = TICK
    return image
