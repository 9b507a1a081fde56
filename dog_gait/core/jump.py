"""A jump: when it happens and how fast it flies (no bpy)."""

from __future__ import annotations

from dataclasses import dataclass


@dataclass(frozen=True)
class JumpTiming:
    """When a jump happens and how fast it flies, as the joint motion planned it."""

    first: int             # its first frame
    end: int               # the frame after its last
    takeoff: float         # s, the instant its last push ends (between frames)
    touchdown: float       # s, the instant its first paws land
    speed: float           # m/s over the ground in the air
    landing_height: float  # m, the centre of mass above the ground when the first paws land
