"""A course run as motion: joint angles, body placement, leg IK and the world pose (no bpy).

``Simulation(course)`` is a resolved course's (:mod:`.prepare`) motion at its frames: the engine
(:class:`EngineRun`) runs the course at ``ENGINE_RATE`` samples a second, whatever its frame rate,
and the frames sample that motion in time (:mod:`.sampling`).

``EngineRun`` makes one vectorised pass over the course at the engine's rate: the
joint angles (:mod:`.joints`), the body's shape in its own frame (:mod:`.body_frame`), its
placement in the world (:mod:`.placement`), the leg IK at every frame (:mod:`.legs`) and the
corrections after it (:mod:`.corrections`), keeping the legs' points as the IK left them. The
world pose of a frame (its bones' rotations, the trunk's points carried with the body, the legs')
is then made on demand in fixed blocks of frames and cached, so a frame is the same whether it
is computed in order, in reverse or alone, and a cached one is a lookup.
"""

from __future__ import annotations

from dataclasses import dataclass, replace
from functools import partial

import numpy as np

from .body_frame import BodyFrame
from .corrections import flight_frames, keep_flights_ballistic, keep_planted_paws_in_reach
from .course import ENGINE_RATE, Course
from .joints import JointTrack
from .leg_ik import LegIK
from .legs import LegSolve
from .placement import BodyShape, PawSchedule, curvature, paw_speed, place_body
from .sampling import sampling
from .skeleton import Skeleton, matrix_to_quaternion, quaternion_matrix

BLOCK = 32           # frames per cached block of world poses
_RUN_CHUNK = 1024    # frames per chunk a run poses at once, to bound memory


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
    """A resolved course's (:func:`.prepare.prepare`) motion, sampled at its frames from the
    engine's run of it (``engine``, an :class:`EngineRun` at ``ENGINE_RATE``). ``legs=False``
    places the body and stops there (no leg IK): enough to measure strides."""

    def __init__(self, course: Course, legs: bool = True):
        if not course.resolved:
            raise ValueError(f"{course.source}: the course asks for a target, hurdles or sized jumps: "
                             "prepare.prepare(course) resolves them before it is simulated")
        self.course = course
        self.engine = EngineRun(course.at_engine_rate(), legs)
        self.rig, self.skeleton, self.track = self.engine.rig, self.engine.skeleton, self.engine.track
        self.fps = course.fps
        self.frame_count = course.frame_count
        self.time = np.arange(self.frame_count) / self.fps
        self.sampling = sampling(self.frame_count, self.fps, ENGINE_RATE, self.engine.frame_count)
        on = self.sampling
        # The controls in effect, each frame's contacts and the body's place in the world.
        self.alpha, self.period, self.turn = (on.states(self.engine.alpha), on.states(self.engine.period),
                                              on.states(self.engine.turn))
        self.contact = on.states(self.engine.placement.contact)
        self.root = on.transforms(self.engine.root)

    def local_rotations(self, frames=slice(None)) -> np.ndarray:
        """(F, J, 3, 3) each bone's rotation from its rest, relative to its parent, at ``frames``
        (all of them by default): what a rig or a BVH writer poses its bones by."""
        on = self.sampling[frames]
        if on.exact:
            return self.engine.local_rotations(on.low)
        around = on.around()
        four = matrix_to_quaternion(self.engine.local_rotations(around.ravel()))
        return quaternion_matrix(on.cubic_quaternions(four.reshape(around.shape + four.shape[1:])))

    def hurdles(self) -> np.ndarray:
        """(H, 5): each bar's centre x, y, height, crossing direction (degrees) and width."""
        return self.engine.hurdles()

    def events(self) -> np.ndarray:
        """(H, 2): each hurdle's take-off frame (the last one on the ground) and landing frame."""
        samples = self.engine.events()
        scale = self.fps / ENGINE_RATE
        out = np.stack([np.floor(samples[:, 0] * scale + 1e-9), np.ceil(samples[:, 1] * scale - 1e-9)], axis=1)
        return np.where(samples < 0, -1, out).astype(np.int64).reshape(-1, 2)

    def pose(self, frame: int) -> Pose:
        if not 0 <= frame < self.frame_count:
            raise IndexError(f"frame {frame} is outside the course's 0..{self.frame_count - 1}")
        on = self.sampling[frame:frame + 1]
        if on.exact:
            return self.engine.pose(int(on.low[0]))
        four = [self.engine.pose(int(sample)) for sample in on.around()[:, 0]]

        def blended(name):
            return on.cubic(np.stack([getattr(pose, name) for pose in four])[:, None])[0]
        return Pose(rotations=on.cubic_quaternions(np.stack([pose.rotations for pose in four])[:, None])[0],
                    root=self.root[frame], points=blended("points"), paws=blended("paws"),
                    contact=self.contact[frame], com=blended("com"))

    def run(self, progress=None) -> dict[str, np.ndarray]:
        """Every frame, as the motion file's arrays."""
        motion = self.engine.run(progress)
        on = self.sampling
        if on.exact and self.fps == ENGINE_RATE:
            return motion
        sampled = {key: on.values(motion[key]) for key in ("points", "paws", "com", "heading")}
        sampled.update({key: on.states(motion[key]) for key in ("contact", "phase", "gait", "alpha", "period", "turn")})
        return {**motion, **sampled, "fps": np.float64(self.fps), "time": self.time, "root": self.root,
                "rotations": on.quaternions(motion["rotations"]), "events": self.events()}


class EngineRun:
    """A resolved course run by the engine at the course's own rate (``Simulation`` hands it the
    course at ``ENGINE_RATE``). ``legs=False`` places the body and stops there (no leg IK)."""

    def __init__(self, course: Course, legs: bool = True):
        self.course = course
        self.rig = course.rig
        self.skeleton = Skeleton(self.rig)
        self.track = JointTrack(self.rig, course.gaits)
        self.fps = course.fps
        self.frame_count = course.frame_count
        gait, alpha, self.period, self.turn, jumps = course.controls()
        self.time = np.arange(self.frame_count) / self.fps
        self.ik = LegIK(self.skeleton, partial(self.track.compose_bones, self.skeleton))
        self.body = BodyFrame(self.skeleton, self.track, self.ik)
        if jumps:
            # Each jump's approach speed, measured on the course run without its jumps.
            running = self.track.evaluate(gait, alpha, self.period, self.turn, self.fps)
            approach = [self._speed_at(running, request.frame) for request in jumps]
            jumps = [replace(request, approach=speed, air=request.speed or speed)
                     for request, speed in zip(jumps, approach)]
        self.joints = self.track.evaluate(gait, alpha, self.period, self.turn, self.fps, jumps=jumps)
        self.alpha = self.joints.alpha

        dt = 1.0 / self.fps
        body, yaw = self.body, self.joints.yaw
        # The spine's bend into a turn moves the legs' anchors, not the legs below them.
        hanging = body.legs_in_anchors(self.joints.angles, yaw)
        (unbent, _), _ = body.pose(self.joints.angles, yaw, hanging, extras=False)
        self.curve = curvature(unbent, self.joints.stance, yaw, self.period, dt)
        self.angles = body.bend_spine(self.joints.angles, self.curve)     # the leg IK then changes the legs'
        (straight, twisted), posed = body.pose(self.angles, yaw, hanging)
        shape = BodyShape(paws=straight, posed=twisted, com=posed["com"], hips=posed["hips"],
                          girdle_turn=posed["girdle_turn"], reach=self.ik.reach)
        schedule = PawSchedule(stance=self.joints.stance, progress=self.joints.progress, yaw=yaw,
                               period=self.period, curve=self.curve, fps=self.fps, jumps=self.joints.timings)
        self.placement = place_body(shape, schedule, course.start_position, np.radians(course.start_heading))
        placement = self.placement.matrix()
        self.root = placement @ body.root
        self._trunk_points = posed["trunk_points"]
        self.legs = LegSolve(body, self.placement, self.root, self.angles, yaw, posed["anchors"], posed["trunk"])
        self.solved = legs
        if legs:
            frames = np.arange(self.frame_count)
            flights, planned = flight_frames(self.placement, self.fps), None
            if flights is None:
                self.legs.solve_frames(frames)
            else:
                moved = flights[0]
                core = moved[flights[1] >= 1.0]
                # The flights first, so that the frames easing into and out of them have their
                # share of the flights' shifts before they are solved at all.
                self.legs.solve_frames(core)
                # Where the placement put the centre of mass, before the leg IK moved the limbs.
                planned = np.einsum("fab,fb->fa", placement[moved, :3, :3], posed["com"][moved])
                planned += placement[moved, :3, 3]
                keep_flights_ballistic(self.legs, flights, planned, solve_eased=False)
                self.legs.solve_frames(np.setdiff1d(frames, core))
            keep_planted_paws_in_reach(self.legs, flights, planned, self.fps)
        # The world poses, made a block of frames at a time as they are asked for.
        self._posed: dict[str, np.ndarray] = {}
        self._posed_blocks = np.zeros((self.frame_count + BLOCK - 1) // BLOCK, dtype=bool)

    def local_rotations(self, frames=slice(None)) -> np.ndarray:
        """(F, J, 3, 3) each bone's rotation from its rest, relative to its parent, at ``frames``
        (all of them by default): what a rig or a BVH writer poses its bones by."""
        return self.body.compose(self.angles[frames], self.joints.yaw[frames])

    def _speed_at(self, joints, frame) -> float:
        """How fast the planted paws slide back under the body over the stride before ``frame``
        (or the course's first, for a jump asked for within it)."""
        cycle = int(np.ceil(self.period[frame] * self.fps))
        first = max(0, frame - cycle)
        frames = np.arange(first, min(max(frame, first + cycle), self.frame_count - 1) + 1)
        world = self.skeleton.forward(self.body.compose(joints.angles[frames], np.zeros((len(frames), 4))),
                                      np.broadcast_to(self.body.root, (len(frames), 4, 4)))
        speed = paw_speed(self.skeleton.paws(world), joints.stance[frames], 1.0 / self.fps)
        return float(np.median(speed[1:]))

    def _pose_blocks(self, indices: range) -> None:
        """Pose consecutive blocks at once (numpy works best on the longer arrays)."""
        frames = slice(indices[0] * BLOCK, min(self.frame_count, indices[-1] * BLOCK + BLOCK))
        angles, yaw = self.angles[frames], self.joints.yaw[frames]
        trunk, root = self.body.trunk_points_of, self.root[frames]
        points = np.empty((len(angles), len(self.skeleton.point_names), 3))
        if self.solved:
            # The legs as their IK left them.
            points[:, self.body.leg_points_of] = self.legs.leg_points[frames]
            paws, com = self.legs.paws[frames], self.legs.com[frames]
        else:
            # The legs as the joint angles pose them, hung from the trunk.
            legs = self.ik.leg_bones
            world = np.zeros((len(angles), self.rig.bone_count, 4, 4))
            world[:, self.ik.anchor_bones] = self.legs.anchored(frames)
            world[:, legs, 3, 3] = 1.0
            self.skeleton.refresh(world, self.body.compose(angles, yaw, legs), legs)
            points[:, self.body.leg_points_of] = self.skeleton.points(world, self.body.leg_points_of)
            paws, com = self.skeleton.paws(world), self.legs.centre_of_mass(frames, world)
        # The trunk is as the body frame had it.
        points[:, trunk] = self._trunk_points[frames] @ np.swapaxes(root[:, :3, :3], -1, -2)
        points[:, trunk] += root[:, None, :3, 3]
        posed = dict(rotations=self.track.compose_quaternions(self.skeleton, angles, yaw), points=points,
                     paws=paws, com=com)
        for key, values in posed.items():
            if key not in self._posed:
                self._posed[key] = np.empty((self.frame_count,) + values.shape[1:])
            self._posed[key][frames] = values
        self._posed_blocks[indices[0]:indices[-1] + 1] = True

    def hurdles(self) -> np.ndarray:
        """(H, 5): each bar's centre x, y, height, crossing direction (degrees) and width."""
        heading, direction = self.course.start_heading, self.course.direction
        start = np.asarray(self.course.start_position, dtype=float)
        return np.array([[*(start + h["distance"] * direction), h["height"], heading, h["width"]]
                         for h in self.course.hurdles]).reshape(-1, 5)

    def events(self) -> np.ndarray:
        """(H, 2): each hurdle's take-off frame (the last one on the ground) and landing frame."""
        airborne = self.placement.flight
        out = []
        for start, end in self.joints.jump_spans[:len(self.course.hurdles)]:
            inside = np.flatnonzero(airborne[start:end])
            out.append([start + inside[0] - 1, start + inside[-1] + 1] if inside.size else [-1, -1])
        return np.array(out, dtype=np.int64).reshape(-1, 2)

    def pose(self, frame: int) -> Pose:
        if not 0 <= frame < self.frame_count:
            raise IndexError(f"frame {frame} is outside the course's 0..{self.frame_count - 1}")
        if not self._posed_blocks[frame // BLOCK]:
            self._pose_blocks(range(frame // BLOCK, frame // BLOCK + 1))
        posed = self._posed
        return Pose(rotations=posed["rotations"][frame], root=self.root[frame], points=posed["points"][frame],
                    paws=posed["paws"][frame], contact=self.placement.contact[frame], com=posed["com"][frame])

    def run(self, progress=None) -> dict[str, np.ndarray]:
        """Every frame, as the motion file's arrays."""
        blocks = range(len(self._posed_blocks))
        for first in range(0, len(blocks), _RUN_CHUNK // BLOCK):
            span = blocks[first:first + _RUN_CHUNK // BLOCK]
            if not self._posed_blocks[span[0]:span[-1] + 1].all():
                self._pose_blocks(span)
            if progress is not None:
                progress(min(self.frame_count, (span[-1] + 1) * BLOCK), self.frame_count)
        joined = {key: values.copy() for key, values in self._posed.items()}
        return dict(
            fps=np.float64(self.fps), time=self.time,
            point_names=np.array(self.skeleton.point_names), points=joined["points"],
            radii=self.skeleton.point_radii, paws=joined["paws"], contact=self.placement.contact,
            com=joined["com"], root=self.root, heading=np.degrees(self.placement.heading),
            phase=self.joints.phase, gait=np.array(self.joints.gait, dtype=str),
            alpha=self.alpha, period=self.period, turn=self.turn,
            hurdles=self.hurdles(), events=self.events(),
            jumps=np.array([[j.takeoff, j.touchdown] for j in self.joints.timings]).reshape(-1, 2),
            bone_names=np.array(self.rig.names), rotations=joined["rotations"],
            rig=np.array(self.rig.name))
