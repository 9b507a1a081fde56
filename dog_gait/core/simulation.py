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

from .contact import LANDING_TIME, LegIK, ballistic, place_body, runs, smoothstep
from .course import Course
from .motion import JointTrack
from .skeleton import Skeleton, matrix_to_quaternion

BLOCK = 32           # frames per cached block of world poses
_BODY_CHUNK = 4096   # frames per FK and IK chunk, to bound memory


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
    def __init__(self, course: Course):
        self.course = course
        self.rig = course.rig
        self.skeleton = Skeleton(self.rig)
        self.track = JointTrack(self.rig, course.gaits)
        self.compose = partial(self.track.compose, self.skeleton)
        self.fps = course.fps
        self.frame_count = course.frame_count
        self.gait, self.alpha, self.period, self.turn = course.controls()
        self.time = np.arange(self.frame_count) / self.fps
        self.joints = self.track.evaluate(self.gait, self.alpha, self.period, self.turn, self.fps)

        # The body frame: the rest pose's centre of mass above its origin, the dog facing -Y.
        rest_world = self.skeleton.rest_pose()
        origin = self.skeleton.centre_of_mass(rest_world)[0] * np.array([1.0, 1.0, 0.0])
        self.body_root = self.skeleton.rest_root()
        self.body_root[:3, 3] -= origin
        paws, com = self._body_frame()
        self.placement = place_body(paws, com, self.joints.stance, self.joints.progress, self.joints.yaw,
                                    self.period, self.fps, course.start_position,
                                    np.radians(course.start_heading))
        self.ik = LegIK(self.skeleton, self.compose)
        self.root = self.placement.matrix() @ self.body_root
        self.angles = self._solve_legs()
        self._keep_flights_ballistic()
        self._blocks: dict[int, dict[str, np.ndarray]] = {}

    def _body_frame(self):
        F = self.frame_count
        paws, com = np.empty((F, 4, 3)), np.empty((F, 3))
        for start in range(0, F, _BODY_CHUNK):
            frames = slice(start, min(F, start + _BODY_CHUNK))
            local = self.compose(self.joints.angles[frames], self.joints.yaw[frames])
            world = self.skeleton.forward(local, np.broadcast_to(self.body_root, (len(local), 4, 4)))
            paws[frames] = self.skeleton.paws(world)
            com[frames] = self.skeleton.centre_of_mass(world)
        return paws, com

    def _solve_legs(self):
        angles = np.empty_like(self.joints.angles)
        p = self.placement
        for start in range(0, self.frame_count, _BODY_CHUNK):
            frames = slice(start, min(self.frame_count, start + _BODY_CHUNK))
            angles[frames] = self.ik.solve(self.joints.angles[frames], self.joints.yaw[frames], self.root[frames],
                                           p.targets[frames], p.pinned[frames])
        return angles

    def _keep_flights_ballistic(self):
        """The leg IK moves the limbs and so, a little, the centre of mass: shift each flight's
        body so that the centre of mass, measured after the IK, follows the take-off parabola,
        and let the shift fade out over the landing."""
        dt = 1.0 / self.fps
        fade = max(2, int(np.ceil(10 * LANDING_TIME / dt)))
        for start, end in runs(self.placement.flight):
            takeoff = start - 1
            if takeoff < 1:
                continue
            frames = np.arange(takeoff - 1, min(self.frame_count, end + fade))
            com = self._com(frames)
            velocity = (com[1] - com[0]) / dt
            parabola = ballistic(com[1], velocity, (frames[2:] - takeoff) * dt)
            shift = parabola[: end - start] - com[2: 2 + end - start]
            landing = frames[2 + end - start:]
            if len(landing):
                weight = 1.0 - smoothstep((np.arange(len(landing)) + 1) / fade)
                shift = np.vstack([shift, shift[-1] * weight[:, None]])
            self.root[start:start + len(shift), :3, 3] += shift
            self.placement.translation[start:start + len(shift)] += shift
            # The swinging paws move with the body, and stay above the ground.
            air = np.arange(start, end)
            targets, pinned = self.placement.targets, self.placement.pinned
            targets[air] += shift[: end - start, None, :]
            below = targets[air, :, 2] < 0.0
            targets[air, :, 2] = np.where(below, 0.0, targets[air, :, 2])
            pinned[air] |= below
            self.angles[air] = self.ik.solve(self.angles[air], self.joints.yaw[air], self.root[air],
                                             targets[air], pinned[air])
            if len(landing):   # the landing paws stay pinned where they touched down
                self.angles[landing] = self.ik.solve(
                    self.angles[landing], self.joints.yaw[landing], self.root[landing],
                    self.placement.targets[landing], self.placement.pinned[landing])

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
            hurdles=np.zeros((0, 5)), events=np.zeros((0, 2), dtype=np.int64),
            bone_names=np.array(self.rig.names), rotations=joined["rotations"],
            rig=np.array(self.rig.name))
