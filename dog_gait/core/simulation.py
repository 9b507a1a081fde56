"""A course run as motion: joint angles, body placement, leg IK and the world pose (no bpy).

``Simulation(course)`` makes one vectorised pass over the whole course: the joint angles, the
body's placement and the leg IK at every frame (its checkpoints). The world pose of a frame is
then computed on demand in fixed blocks of frames and cached, so a frame is the same whether it
is computed in order, in reverse or alone, and a cached one is a lookup.
"""

from __future__ import annotations

from dataclasses import dataclass
from functools import partial

import numpy as np

from .contact import LANDING_TIME, LegIK, ballistic, curvature, paw_speed, place_body, runs, smoothstep
from .course import Course
from .planner import plan
from .motion import JointTrack
from .skeleton import Skeleton, matrix_to_quaternion

BLOCK = 32           # frames per cached block of world poses
_BODY_CHUNK = 4096   # frames per FK and IK chunk, to bound memory
_FLIGHT_PASSES = 8
_LIFT_PASSES = 3
_LIFT_MARGIN = 2e-4     # m above the ground for a lifted leg
SPINE = ("spine.001", "spine.002", "spine.003")   # the joints that bend into a turn
SPINE_MARGIN = 0.9     # of their side-bend limits
_FLIGHT_TOLERANCE = 1e-5   # m


@dataclass
class Pose:
    """One frame, world metres."""

    rotations: np.ndarray   # (J, 4) local bone rotations, quaternions (w, x, y, z)
    root: np.ndarray        # (4, 4) the pelvis's world matrix
    points: np.ndarray      # (P, 3)
    paws: np.ndarray        # (4, 3)
    contact: np.ndarray     # (4,) bool
    com: np.ndarray         # (3,)


class Simulation:
    """``legs=False`` places the body and stops there (no leg IK): enough to measure strides."""

    def __init__(self, course: Course, legs: bool = True):
        if course.hurdles and not course.planned:
            course = plan(course)
        self.course = course
        self.rig = course.rig
        self.skeleton = Skeleton(self.rig)
        self.track = JointTrack(self.rig, course.gaits)
        self.compose = partial(self.track.compose, self.skeleton)
        self.fps = course.fps
        self.frame_count = course.frame_count
        gait, alpha, self.period, self.turn, jumps = course.controls()
        self.time = np.arange(self.frame_count) / self.fps
        self.ik = LegIK(self.skeleton, self.compose)
        # The body frame: the rest pose's centre of mass above its origin, the dog facing -Y.
        rest_world = self.skeleton.rest_pose()
        origin = self.skeleton.centre_of_mass(rest_world)[0] * np.array([1.0, 1.0, 0.0])
        self.body_root = self.skeleton.rest_root()
        self.body_root[:3, 3] -= origin
        if jumps:
            running = self.track.evaluate(gait, alpha, self.period, self.turn, self.fps)
            jumps = [(frame, flight, jump_alpha, self._speed_at(running, frame))
                     for frame, flight, jump_alpha in jumps]
        self.joints = self.track.evaluate(gait, alpha, self.period, self.turn, self.fps, jumps=jumps)
        self.alpha = self.joints.alpha

        untwisted = np.zeros_like(self.joints.yaw)
        dt = 1.0 / self.fps
        self.curve = curvature(self._body_frame(self.joints.angles, untwisted)["paws"], self.joints.stance,
                               self.joints.yaw, self.period, dt)
        self.base_angles = self._bend_spine(self.joints.angles, self.curve)
        straight = self._body_frame(self.base_angles, untwisted)
        posed = self._body_frame(self.base_angles, self.joints.yaw)
        self.placement = place_body(straight["paws"], posed["paws"], posed["com"], posed["hips"], self.ik.reach,
                                    self.joints.stance, self.joints.progress, self.joints.yaw, self.period,
                                    self.fps, course.start_position, np.radians(course.start_heading),
                                    self.curve, posed["girdle_turn"])
        self.root = self.placement.matrix() @ self.body_root
        self.angles = self.base_angles
        if legs:
            self.angles = self._solve_legs()
            self._keep_flights_ballistic()
        self._blocks: dict[int, dict[str, np.ndarray]] = {}

    def _speed_at(self, joints, frame) -> float:
        """How fast the planted paws slide back under the body over the stride before ``frame``."""
        frames = np.arange(max(0, frame - int(np.ceil(self.period[frame] * self.fps))), frame + 1)
        world = self.skeleton.forward(self.compose(joints.angles[frames], np.zeros((len(frames), 4))),
                                      np.broadcast_to(self.body_root, (len(frames), 4, 4)))
        speed = paw_speed(self.skeleton.paws(world), joints.stance[frames], 1.0 / self.fps)
        return float(np.median(speed[1:]))

    def _bend_spine(self, angles, curve):
        """Bend the spine sideways into the turn, so that hips and shoulders both sit on the
        path's arc, the whole bend the curvature times the hips-to-shoulders distance, shared
        equally by the spine joints, inside their limits."""
        rig = self.rig
        spine = np.array([rig.index(name) for name in SPINE])
        hips = rig.head[self.ik.roots[2:]].mean(axis=0)
        shoulders = rig.head[self.ik.roots[:2]].mean(axis=0)
        span = np.linalg.norm((shoulders - hips)[:2])
        # Which way a positive side bend about the first spine joint's z axis swings the shoulders:
        # towards the left (+X) is into a left turn.
        axis = self.skeleton.rest[spine[0], :3, 2]
        sign = np.sign(np.cross(axis, shoulders - rig.head[spine[0]])[0])
        bent = angles.copy()
        share = sign * curve * span / len(spine)
        low, high = rig.limits[spine, 2, 0], rig.limits[spine, 2, 1]
        bent[:, spine, 2] = np.clip(bent[:, spine, 2] + share[:, None], SPINE_MARGIN * low, SPINE_MARGIN * high)
        return bent

    def _body_frame(self, angles, yaw):
        """Paws, centre of mass, the legs' roots and how far the spine turns each leg's girdle, in
        the body frame."""
        F = self.frame_count
        out = dict(paws=np.empty((F, 4, 3)), com=np.empty((F, 3)), hips=np.empty((F, 4, 3)),
                   girdle_turn=np.empty((F, 4)))
        parents = self.rig.parent[self.ik.roots]
        rest = self.skeleton.rest[parents, :3, :3]
        for start in range(0, F, _BODY_CHUNK):
            frames = slice(start, min(F, start + _BODY_CHUNK))
            n = frames.stop - start
            world = self.skeleton.forward(self.compose(angles[frames], yaw[frames]),
                                          np.broadcast_to(self.body_root, (n, 4, 4)))
            out["paws"][frames] = self.skeleton.paws(world)
            out["com"][frames] = self.skeleton.centre_of_mass(world)
            out["hips"][frames] = world[:, self.ik.roots][..., :3, 3]
            turned = world[:, parents][..., :3, :3] @ np.swapaxes(rest, -1, -2)[None]
            out["girdle_turn"][frames] = np.arctan2(turned[..., 1, 0], turned[..., 0, 0])
        return out

    def _solve_legs(self):
        angles = np.empty_like(self.joints.angles)
        for start in range(0, self.frame_count, _BODY_CHUNK):
            frames = np.arange(start, min(self.frame_count, start + _BODY_CHUNK))
            angles[frames] = self._solve(frames, self.base_angles[frames])
        return angles

    def _solve(self, frames, angles):
        """Leg IK onto the placement's targets, planted digits kept from tipping back; then a
        swinging leg that the IK left with its paw or any joint below the ground is lifted by
        that much, its path given up."""
        p, yaw, root = self.placement, self.joints.yaw[frames], self.root[frames]
        angles = self.ik.solve(angles, yaw, root, p.targets[frames], p.pinned[frames], p.contact[frames])
        swinging = ~p.contact[frames]
        for _ in range(_LIFT_PASSES):
            world = self.skeleton.forward(self.compose(angles, yaw), root)
            paws = self.skeleton.paws(world)
            joints = world[:, self.ik.chain_bones][..., 2, 3].reshape(len(paws), 4, -1)
            lowest = np.minimum(paws[..., 2], joints.min(axis=2))
            sunk = swinging & (lowest < 0.0)
            if not sunk.any():
                break
            rows = np.flatnonzero(sunk.any(axis=1))
            lift = np.zeros((len(rows), 4, 3), dtype=bool)
            lift[..., 2] = sunk[rows]
            targets = paws[rows].copy()
            targets[..., 2] -= np.where(sunk[rows], lowest[rows] - _LIFT_MARGIN, 0.0)
            angles[rows] = self.ik.solve(angles[rows], yaw[rows], root[rows], targets, lift)
        return angles

    def _keep_flights_ballistic(self):
        """The leg IK moves the limbs and so, a little, the centre of mass: shift each flight's
        body so that the centre of mass, measured after the IK, follows the take-off parabola,
        and let the shift fade out over the landing, before the next take-off so that flights
        stay independent. The IK after a shift moves the limbs again, so this repeats, for all
        flights at once, until the shift is negligible."""
        dt = 1.0 / self.fps
        fade = max(2, int(np.ceil(10 * LANDING_TIME / dt)))
        flights = [(start, end) for start, end in runs(self.placement.flight) if start >= 2]
        if not flights:
            return
        starts, ends = np.array(flights).T
        next_takeoff = np.r_[starts[1:] - 1, self.frame_count]
        landing = np.clip(np.minimum(fade, next_takeoff - 1 - ends), 0, self.frame_count - ends)
        # Per moved frame: its flight, its time since take-off, and its share of the landing fade.
        counts = ends - starts + landing
        flight_of = np.repeat(np.arange(len(flights)), counts)
        moved = np.concatenate([np.arange(a, e + n) for a, e, n in zip(starts, ends, landing)])
        airborne = moved < ends[flight_of]
        tau = (moved - (starts[flight_of] - 1)) * dt
        into_landing = moved - ends[flight_of] + 1
        weight = np.where(airborne, 1.0, 1.0 - smoothstep(into_landing / fade))
        last_air = np.concatenate([[0], np.cumsum(counts)[:-1]]) + ends - starts - 1   # index in `moved`
        takeoff = np.stack([starts - 2, starts - 1], axis=1)
        best, kept = np.inf, None
        for n in range(_FLIGHT_PASSES + 1):
            com_takeoff = self._com(takeoff.ravel()).reshape(-1, 2, 3)
            velocity = (com_takeoff[:, 1] - com_takeoff[:, 0]) / dt
            parabola = ballistic(com_takeoff[flight_of, 1], velocity[flight_of], tau)
            shift = np.where(airborne[:, None], parabola - self._com(moved), 0.0)
            off = np.abs(shift).max()
            if off < best:   # the legs' lifts can make the passes wander: keep the closest
                best, kept = off, self._flight_state(moved)
            if off < _FLIGHT_TOLERANCE or n == _FLIGHT_PASSES:
                break
            shift = np.where(airborne[:, None], shift, shift[last_air][flight_of]) * weight[:, None]
            self._shift(moved, shift)
        self._flight_state(moved, kept)

    def _flight_state(self, moved, state=None):
        """The body's and legs' state at frames ``moved``; with ``state``, put it back."""
        p = self.placement
        arrays = (self.root, p.translation, p.targets, p.pinned, self.angles)
        if state is None:
            return [array[moved].copy() for array in arrays]
        for array, values in zip(arrays, state):
            array[moved] = values

    def _shift(self, moved, shift):
        """Move the body at frames ``moved`` by ``shift`` and solve the legs again: planted paws
        stay pinned where they touched down; swinging paws move with the body and stay above the
        ground."""
        self.root[moved, :3, 3] += shift
        self.placement.translation[moved] += shift
        targets, pinned = self.placement.targets, self.placement.pinned
        swing = ~self.placement.contact[moved]
        targets[moved] += np.where(swing[..., None], shift[:, None, :], 0.0)
        below = swing & (targets[moved, :, 2] < 0.0)
        targets[moved, :, 2] = np.where(below, 0.0, targets[moved, :, 2])
        pinned[moved, :, :2] &= ~below[..., None]
        pinned[moved, :, 2] |= below
        self.angles[moved] = self._solve(moved, self.angles[moved])

    def _com(self, frames):
        local = self.compose(self.angles[frames], self.joints.yaw[frames])
        return self.skeleton.centre_of_mass(self.skeleton.forward(local, self.root[frames]))

    def _block(self, index: int) -> dict[str, np.ndarray]:
        block = self._blocks.get(index)
        if block is None:
            frames = slice(index * BLOCK, min(self.frame_count, (index + 1) * BLOCK))
            local = self.compose(self.angles[frames], self.joints.yaw[frames])
            world = self.skeleton.forward(local, self.root[frames])
            block = dict(rotations=matrix_to_quaternion(local), points=self.skeleton.points(world),
                         paws=self.skeleton.paws(world), com=self.skeleton.centre_of_mass(world))
            self._blocks[index] = block
        return block

    def _hurdles(self) -> np.ndarray:
        """(H, 5): each bar's centre x, y, height, crossing direction (degrees) and width."""
        heading = self.course.start_heading
        direction = np.array([np.sin(np.radians(heading)), -np.cos(np.radians(heading))])
        start = np.asarray(self.course.start_position, dtype=float)
        return np.array([[*(start + h["distance"] * direction), h["height"], heading, h["width"]]
                         for h in self.course.hurdles]).reshape(-1, 5)

    def _events(self) -> np.ndarray:
        """(H, 2): each hurdle's take-off frame (the last one on the ground) and landing frame."""
        airborne = self.placement.flight
        out = []
        for start, end in self.joints.jumps[:len(self.course.hurdles)]:
            inside = np.flatnonzero(airborne[start:end])
            out.append([start + inside[0] - 1, start + inside[-1] + 1] if inside.size else [-1, -1])
        return np.array(out, dtype=np.int64).reshape(-1, 2)

    def pose(self, frame: int) -> Pose:
        if not 0 <= frame < self.frame_count:
            raise IndexError(f"frame {frame} is outside the course's 0..{self.frame_count - 1}")
        block = self._block(frame // BLOCK)
        i = frame % BLOCK
        return Pose(rotations=block["rotations"][i], root=self.root[frame], points=block["points"][i],
                    paws=block["paws"][i], contact=self.placement.contact[frame], com=block["com"][i])

    def run(self, progress=None) -> dict[str, np.ndarray]:
        """Every frame, as the motion file's arrays."""
        blocks = range((self.frame_count + BLOCK - 1) // BLOCK)
        for n in blocks:
            self._block(n)
            if progress is not None:
                progress(min(self.frame_count, (n + 1) * BLOCK), self.frame_count)
        joined = {key: np.concatenate([self._blocks[n][key] for n in blocks]) for key in self._blocks[0]}
        return dict(
            fps=np.float64(self.fps), time=self.time,
            point_names=np.array(self.skeleton.point_names), points=joined["points"],
            radii=self.skeleton.point_radii, paws=joined["paws"], contact=self.placement.contact,
            com=joined["com"], root=self.root, heading=np.degrees(self.placement.heading),
            phase=self.joints.phase, gait=np.array(self.joints.gait, dtype=str),
            alpha=self.alpha, period=self.period, turn=self.turn,
            hurdles=self._hurdles(), events=self._events(),
            bone_names=np.array(self.rig.names), rotations=joined["rotations"],
            rig=np.array(self.rig.name))
