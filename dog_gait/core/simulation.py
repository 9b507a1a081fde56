"""A course run as motion: joint angles, body placement, leg IK and the world pose (no bpy).

``Simulation(course)`` is a resolved course's (:mod:`.prepare`) motion at its frames: the engine
(:class:`EngineRun`) runs the course at its ``engine_rate`` samples a second (30 unless it says),
whatever its frame rate, and the frames sample that motion in time (:mod:`.sampling`).

``EngineRun`` makes one vectorised pass over the course at the engine's rate: the
joint angles (:mod:`.joints`), the body's shape in its own frame (:mod:`.body_frame`), its
placement in the world (:mod:`.placement`), the leg IK at every sample (:mod:`.legs`) and the
corrections after it (:mod:`.corrections`), keeping the legs' points as the IK left them. The
world pose of a frame (its bones' rotations, the trunk's points carried with the body, the legs')
is then made on demand in fixed blocks of frames and cached, so a frame is the same whether it
is computed in order, in reverse or alone, and a cached one is a lookup.
"""

from __future__ import annotations

from dataclasses import dataclass, replace
from functools import cached_property, partial

import numpy as np

from .body_frame import BodyFrame
from .corrections import flight_frames, keep_flights_ballistic, keep_on_curve, keep_planted_paws_in_reach
from .course import Course
from .flight import Fall, ballistic_fit
from .joints import joint_track
from .leg_ik import LegIK
from .legs import LegSolve, LegSolveEach
from .path import make_path
from .placement import (BodyShape, PawSchedule, Placement, curvature, jumping_samples, on_footprint, paw_holds,
                        paw_speed, place_body)
from .sampling import sampling, spline_tangents
from .skeleton import skeleton_of
from .standing import engagement, still_frames
from .timeline import runs, stances

BLOCK = 32           # frames per cached block of world poses
_RUN_CHUNK = 1024    # frames per chunk a run poses at once, to bound memory
BETWEEN_BLOCKS = 8  # blocks posed together for a frame between samples, whose legs are solved
                     # again: the IK's cost is mostly numpy's per-call overhead on so few frames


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
    engine's run of it (``engine``, an :class:`EngineRun` at the course's ``engine_rate``). A
    frame on one of the engine's samples is that sample. A frame between two is posed at its own
    time: the body where the samples around it carry it (:mod:`.sampling`), the joint angles
    between theirs, and the legs solved again, so that a paw planted at both samples stays
    exactly where it is and the bones and points agree. ``legs=False`` places the body and stops
    there (no leg IK, and frames between samples in the air are not put back on the flight's
    parabola): enough to measure strides."""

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
        self.rate = course.engine_rate
        self.sampling = sampling(self.frame_count, self.fps, self.rate, self.engine.frame_count)
        on, engine = self.sampling, self.engine
        self._same = self.fps == self.rate and engine.frame_count == self.frame_count   # frames = samples
        # The controls in effect, each frame's contacts and the body's place in the world.
        self.alpha, self.period, self.turn = on.states(engine.alpha), on.states(engine.period), on.states(engine.turn)
        self.contact = on.throughout(engine.placement.contact)
        self.airborne = on.throughout(engine.placement.flight)     # in free fall over the frame's step
        self.root = on.transforms(engine.root)
        if engine.solved:
            self._fly_ballistic()
        self.yaw = on.values(engine.joints.yaw)
        self._posed: dict[str, np.ndarray] = {}
        self._posed_blocks = np.zeros((self.frame_count + BLOCK - 1) // BLOCK, dtype=bool)

    def _fly_ballistic(self) -> None:
        """Carry the body of each frame between two samples so that its centre of mass is on the
        free fall through each flight's samples (from the one it leaves the ground at) between its
        first and last samples in the air, and lands from there without a kink: elsewhere it is
        on the cubic spline through the samples (:func:`.sampling.spline_tangents`) whose tangent
        at a flight's last sample is the fall's velocity. With Catmull-Rom's tangent there, the
        centre of mass's speed broke at every landing, and the landing's deceleration grew with
        the frame rate; with Catmull-Rom's at the other samples its acceleration stepped at each
        of them, and a push sharpened as the frames got finer (a trot jump's from 21 m/s^2 at
        30 fps to 44 at 240, against 41 with the spline). A
        planned jump's touchdown instant falls inside that last step, so its frames there begin
        to slow the fall a fraction of a frame early. The centre of mass's offset from the root
        (the swinging legs) follows the samples' cubic, and where the legs, solved again at the
        frame's own time, carry their mass otherwise, :meth:`_between` moves the body back onto
        the curve (``_curve``)."""
        engine, on = self.engine, self.sampling
        frames = np.flatnonzero(on.weight > 0.0)
        self._curve = np.full((self.frame_count, 3), np.nan)
        if not frames.size:
            return
        com, dt, count = engine.legs.com, 1.0 / self.rate, engine.frame_count
        fixed, given = np.zeros(count, dtype=bool), np.zeros_like(com)
        falls = []
        for first, last in runs(engine.placement.flight):
            leaves, ends = max(first - 1, 0), last - 1
            if last - leaves < 2:
                continue                       # a course that starts in the air for one sample
            fall = Fall(leaves * dt, *ballistic_fit(com[leaves:last], dt))
            falls.append((fall, first * dt, ends * dt))
            if last < count:
                fixed[ends] = True
                given[ends] = fall.velocity(ends * dt) * dt
        tangents = spline_tangents(com, fixed, given)
        time, between = self.time[frames], on[frames]
        curve = between.hermite(com, tangents)
        for fall, begins, ends in falls:
            inside = (time > begins) & (time < ends)
            curve[inside] = fall.position(time[inside])
        self.root[frames, :3, 3] = curve - between.values(com - engine.root[:, :3, 3])
        self._curve[frames] = curve

    def local_rotations(self, frames=slice(None)) -> np.ndarray:
        """(F, J, 3, 3) each bone's rotation from its rest, relative to its parent, at ``frames``
        (all of them by default): what a rig or a BVH writer poses its bones by."""
        if self._same:
            return self.engine.local_rotations(frames)
        rows = np.arange(self.frame_count)[frames]
        self._pose_frames(rows)
        return self.engine.body.compose(self._posed["angles"][rows], self.yaw[rows])

    def roots(self, frames=slice(None)) -> np.ndarray:
        """(F, 4, 4) the root's transform at ``frames`` (all of them by default), which a rig or a
        BVH writer places the body by. A frame between samples is posed first: posing it moves the
        body (:meth:`_between`), so ``root`` holds a frame's own only once it is posed."""
        if self._same:
            return self.engine.roots(frames)
        rows = np.arange(self.frame_count)[frames]
        self._pose_frames(rows)
        return self.root[rows]

    def hurdles(self) -> np.ndarray:
        """(H, 5): each bar's centre x, y, height, crossing direction (degrees) and width."""
        return self.engine.hurdles()

    def _frames_of(self, samples: np.ndarray) -> np.ndarray:
        """The frames of (N, 2) take-off and landing samples (the last on the ground, the first on
        it again): the last frame at or before the take-off, the first at or after the landing
        (-1, none, stays -1)."""
        scale = self.fps / self.rate
        out = np.stack([np.floor(samples[:, 0] * scale + 1e-9), np.ceil(samples[:, 1] * scale - 1e-9)], axis=1)
        return np.where(samples < 0, -1, out).astype(np.int64).reshape(-1, 2)

    def events(self) -> np.ndarray:
        """(H, 2): each hurdle's take-off frame (the last one on the ground) and landing frame."""
        return self._frames_of(self.engine.events())

    def _pose_frames(self, rows: np.ndarray) -> None:
        """Pose the blocks that ``rows`` fall in, and those around them in the same run of
        ``BETWEEN_BLOCKS``, those not posed yet, runs of them at once. Each frame is posed on its
        own, so a frame is the same whatever is posed with it."""
        first = np.unique(np.asarray(rows) // BLOCK // BETWEEN_BLOCKS) * BETWEEN_BLOCKS
        wanted = np.zeros(len(self._posed_blocks), dtype=bool)
        wanted[np.minimum((first[:, None] + np.arange(BETWEEN_BLOCKS)).ravel(), len(wanted) - 1)] = True
        _pose_missing(self._posed_blocks, wanted, self._pose_blocks)

    def _pose_blocks(self, indices: range) -> None:
        frames = np.arange(indices[0] * BLOCK, min(self.frame_count, indices[-1] * BLOCK + BLOCK))
        on = self.sampling[frames]
        between = on.weight > 0.0
        if not between.all():
            _store(self._posed, frames[~between], self.engine.posed(on.low[~between]), self.frame_count)
        if between.any():
            _store(self._posed, frames[between], self._between(frames[between]), self.frame_count)
        self._posed_blocks[indices[0]:indices[-1] + 1] = True

    def _between(self, frames: np.ndarray) -> dict[str, np.ndarray]:
        """The world poses of ``frames``, each between two of the engine's samples, at its own
        time: the joint angles and the legs' twists on the cubic through the samples' (the legs
        as they were solved), the body with them, and the legs solved again onto the paws that
        are planted at both samples (where the samples have them)."""
        engine, on = self.engine, self.sampling[frames]
        around = on.around()
        angles = on.cubic(engine.angles[around])
        yaw = self.yaw[frames]
        body = engine.body
        _, posed = body.pose(angles, yaw, None)            # the trunk: the IK poses the legs
        p, root = engine.placement, self.root[frames]
        contact = self.contact[frames]
        after = np.minimum(on.low + 1, on.count - 1)
        contact_on, targets_on, jumping, path = self._paw_samples
        dt = 1.0 / self.rate
        held, coming, lands_at = paw_holds(contact_on, jumping, on.low, self.time[frames], dt)
        targets, pinned = p.targets[on.low], p.pinned[on.low] & p.pinned[after] & contact[..., None]
        if engine.solved:
            # Through the step a paw lifts off in, a frame's paw follows the cubic through the
            # samples' paws (lifted by the legs alone, it would flick its digits). Coming down
            # (outside jumps), it is as far onto its footprint as its own time's share says, from
            # the cubic through where the samples' paths had it before their own share moved it.
            lifting = contact_on[on.low] & ~contact_on[after]
            onto, coming_down = on_footprint(on.values(path), held, coming, targets_on[lands_at, np.arange(4)[None, :]])
            landing = (~contact_on[on.low] & contact_on[after] & ~jumping[after][:, None])[..., None] | coming_down
            landing[..., 2] = False                          # (its height the legs', lifted to ``held``)
            targets = np.where(landing, onto, np.where(lifting[..., None], on.values(engine.legs.paws), targets))
            pinned = pinned | landing | lifting[..., None]
        # (Only the shifts of the corrections, which frames between samples do not take, move the
        # placement's heading and translation: the root carries the body.)
        placement = Placement(heading=on.values(p.heading), translation=on.values(p.translation), contact=contact,
                              flight=self.airborne[frames], targets=targets, pinned=pinned, held_above=held,
                              on_footprint=np.zeros(targets.shape))     # (no corrections shift these frames)
        legs = LegSolveEach(body, placement, root, angles, yaw, posed["anchors"], posed["trunk"])
        if engine.solved:
            legs.solve_frames(np.arange(len(frames)))
            # A millimetre off the curve between two samples is an acceleration that grows with
            # the frame rate (a 0.6 s trot jump's landing reached 56 m/s^2 at 240 fps against 28
            # at 30). The root moves with it: :meth:`roots` poses a frame before it is read.
            keep_on_curve(legs, self._curve[frames])
            self.root[frames] = legs.root
        return world_poses(engine, legs, posed["trunk_points"], slice(None))

    @cached_property
    def _paw_samples(self):
        """What frames between samples hold their paws by, the same for every frame, made once:
        the samples' contacts and targets with those placed past the end, which of them are in a
        jump, and (S, 4, 3) where each sample's path had its paw before its share of the
        footprint it comes down on moved it (:func:`.placement.paw_holds`; None with no legs
        solved)."""
        engine = self.engine
        p, dt = engine.placement, 1.0 / self.rate
        contact_on = np.concatenate([p.contact, p.run_on.contact])
        targets_on = np.concatenate([p.targets, p.run_on.targets])
        jumping = jumping_samples(engine.joints.timings, len(contact_on))
        if not engine.solved:
            return contact_on, targets_on, jumping, None
        count = engine.frame_count
        _, coming, lands_at = paw_holds(contact_on, jumping, np.arange(count), np.arange(count) * dt, dt)
        share = np.where(contact_on[:count, :, None], 0.0, coming)
        solved, footprints = engine.legs.paws, targets_on[lands_at, np.arange(4)[None, :]]
        path = np.where(share > 0.0, (solved - share * footprints) / np.maximum(1.0 - share, 1e-9), solved)
        return contact_on, targets_on, jumping, path

    def pose(self, frame: int) -> Pose:
        _check_frame(frame, self.frame_count)
        if self._same:
            return self.engine.pose(frame)
        if not self._posed_blocks[frame // BLOCK]:
            self._pose_frames(np.array([frame]))
        return _pose_at(self._posed, frame, self.root, self.contact)

    def run(self, progress=None) -> dict[str, np.ndarray]:
        """Every frame, as the motion file's arrays."""
        if self._same:
            return self.engine.run(progress)
        _pose_all(self._posed_blocks, self._pose_blocks, self.frame_count, progress)
        engine, on = self.engine, self.sampling
        steps = engine.steps()
        steps = steps[steps[:, 1] <= self.time[-1] + 1e-9]           # (the engine runs to the sample
        steps[:, 2] = np.minimum(steps[:, 2], self.time[-1])        # at or after the last frame)
        return engine.motion(
            self._posed, fps=np.float64(self.fps), time=self.time, contact=self.contact, airborne=self.airborne,
            steps=steps, root=self.root, heading=on.values(np.degrees(engine.placement.heading)),
            phase=on.clock(engine.joints.phase), gait=on.states(np.array(engine.joints.gait, dtype=str)),
            alpha=self.alpha, period=self.period, turn=self.turn, events=self.events())


def _check_frame(frame: int, frame_count: int) -> None:
    if not 0 <= frame < frame_count:
        raise IndexError(f"frame {frame} is outside the course's 0..{frame_count - 1}")


def _pose_at(posed: dict, frame: int, root: np.ndarray, contact: np.ndarray) -> Pose:
    return Pose(rotations=posed["rotations"][frame], root=root[frame], points=posed["points"][frame],
                paws=posed["paws"][frame], contact=contact[frame], com=posed["com"][frame])


def _pose_missing(posed_blocks: np.ndarray, wanted: np.ndarray, pose_blocks) -> None:
    """Pose the blocks ``wanted`` (a mask) that ``posed_blocks`` has not, a run of them at a time
    (numpy works best on the longer arrays)."""
    for first, last in runs(wanted & ~posed_blocks):
        pose_blocks(range(first, last))


def _pose_all(posed_blocks: np.ndarray, pose_blocks, frame_count: int, progress) -> None:
    """Pose every block not posed yet, ``_RUN_CHUNK`` frames at most at once (to bound memory),
    telling ``progress`` (frames done, of ``frame_count``)."""
    chunk = _RUN_CHUNK // BLOCK
    for first in range(0, len(posed_blocks), chunk):
        wanted = np.zeros(len(posed_blocks), dtype=bool)
        wanted[first:first + chunk] = True
        _pose_missing(posed_blocks, wanted, pose_blocks)
        if progress is not None:
            progress(min(frame_count, (first + chunk) * BLOCK), frame_count)


def _store(posed: dict, rows, values: dict, frame_count: int) -> None:
    """Keep the world poses ``values`` of ``rows`` (frames, or a slice of them) in ``posed``."""
    for key, array in values.items():
        if key not in posed:
            posed[key] = np.empty((frame_count,) + array.shape[1:])
        posed[key][rows] = array


def world_poses(run, legs: LegSolve, trunk_points: np.ndarray, frames) -> dict[str, np.ndarray]:
    """The world poses at ``frames`` of ``legs`` (a :class:`~.legs.LegSolve` over them, solved
    unless ``run.solved`` is false) and the trunk's points (relative to the root): each bone's
    local rotation (quaternions), every point, the paws, the centre of mass and the joint angles."""
    body, skeleton = run.body, run.skeleton
    angles, yaw, root = legs.angles[frames], legs.yaw[frames], legs.root[frames]
    points = np.empty((len(angles), len(skeleton.point_names), 3))
    if run.solved:
        # The legs as their IK left them.
        points[:, body.leg_points_of] = legs.leg_points[frames]
        paws, com = legs.paws[frames], legs.com[frames]
    else:
        # The legs as the joint angles pose them, hung from the trunk.
        ik = body.ik
        world = np.zeros((len(angles), run.rig.bone_count, 4, 4))
        world[:, ik.anchor_bones] = legs.anchored(frames)
        world[:, ik.leg_bones, 3, 3] = 1.0
        skeleton.refresh(world, body.compose(angles, yaw, ik.leg_bones), ik.leg_bones)
        points[:, body.leg_points_of] = skeleton.points(world, body.leg_points_of)
        paws, com = skeleton.paws(world), legs.centre_of_mass(frames, world)
    # The trunk is as the body frame had it.
    trunk = body.trunk_points_of
    points[:, trunk] = trunk_points[frames] @ np.swapaxes(root[:, :3, :3], -1, -2)
    points[:, trunk] += root[:, None, :3, 3]
    return dict(rotations=run.track.compose_quaternions(skeleton, angles, yaw), points=points, paws=paws, com=com,
                angles=angles)


class EngineRun:
    """A resolved course run by the engine at the course's own rate (``Simulation`` hands it the
    course at its ``engine_rate``). ``legs=False`` places the body and stops there (no leg IK)."""

    def __init__(self, course: Course, legs: bool = True):
        self.course = course
        self.rig = course.rig
        self.skeleton = skeleton_of(self.rig)
        self.track = joint_track(self.rig, course.gaits)
        self.fps = course.fps
        self.frame_count = course.frame_count
        gait, alpha, self.period, self.turn, jumps = course.controls()
        self.time = np.arange(self.frame_count) / self.fps
        engaged = engagement(self.time, self.period, course.standing, course.stop)
        self.ik = LegIK(self.skeleton, partial(self.track.compose_bones, self.skeleton))
        self.body = BodyFrame(self.skeleton, self.track, self.ik)
        if jumps:
            # Each jump's approach speed, measured on the course run without its jumps.
            running = self.track.evaluate(gait, alpha, self.period, self.turn, self.fps, engaged=engaged)
            approach = [self._speed_at(running, request.frame) for request in jumps]
            jumps = [replace(request, approach=speed, air=request.speed or speed)
                     for request, speed in zip(jumps, approach)]
        self.joints = self.track.evaluate(gait, alpha, self.period, self.turn, self.fps, jumps=jumps, engaged=engaged)
        self.alpha = self.joints.alpha

        dt = 1.0 / self.fps
        body, yaw = self.body, self.joints.yaw
        # The spine's bend into a turn moves the legs' anchors, not the legs below them.
        hanging = body.legs_in_anchors(self.joints.angles, yaw)
        pitch = self.joints.pitch
        (unbent, _), _ = body.pose(self.joints.angles, yaw, hanging, extras=False, pitch=pitch)
        self.curve = curvature(unbent, self.joints.stance, yaw, self.period, dt)
        self.angles = body.bend_spine(self.joints.angles, self.curve)     # the leg IK then changes the legs'
        (straight, twisted), posed = body.pose(self.angles, yaw, hanging, pitch=pitch)
        shape = BodyShape(paws=straight, posed=twisted, com=posed["com"], hips=posed["hips"],
                          girdle_turn=posed["girdle_turn"], reach=self.ik.reach)
        schedule = PawSchedule(stance=self.joints.stance, progress=self.joints.progress, yaw=yaw,
                               period=self.period, curve=self.curve, fps=self.fps, jumps=self.joints.timings)
        self.placement = place_body(shape, schedule, course.start_position, np.radians(course.start_heading))
        placement = self.placement.matrix()
        self.root = placement @ body.pitched(pitch) @ body.root
        self._trunk_points = posed["trunk_points"]
        self.legs = LegSolve(body, self.placement, self.root, self.angles, yaw, posed["anchors"], posed["trunk"])
        self.solved = legs
        if legs:
            frames = np.arange(self.frame_count)
            flights, planned = flight_frames(self.placement, self.fps), None
            if flights is None:
                self.legs.solve_frames(frames)
            else:
                moved = flights.frames
                core = moved[flights.full]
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

    def roots(self, frames=slice(None)) -> np.ndarray:
        """(F, 4, 4) the root's transform at ``frames`` (all of them by default)."""
        return self.root[frames]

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
        _store(self._posed, frames, world_poses(self, self.legs, self._trunk_points, frames), self.frame_count)
        self._posed_blocks[indices[0]:indices[-1] + 1] = True

    def posed(self, frames: np.ndarray) -> dict[str, np.ndarray]:
        """The world poses at ``frames``, as :func:`world_poses` gives them, posed where not yet
        (runs of blocks at once)."""
        wanted = np.zeros(len(self._posed_blocks), dtype=bool)
        wanted[np.asarray(frames) // BLOCK] = True
        _pose_missing(self._posed_blocks, wanted, self._pose_blocks)
        return {key: values[frames] for key, values in self._posed.items()}

    def hurdles(self) -> np.ndarray:
        """(H, 5): each bar's centre x, y, height, crossing direction (degrees) and width: across
        the course's path at the hurdle's distance along it, or across its straight line."""
        distances = np.array([h["distance"] for h in self.course.hurdles])
        if not len(distances):
            return np.zeros((0, 5))
        if self.course.path is None:
            centres = np.asarray(self.course.start_position, dtype=float) + distances[:, None] * self.course.direction
            headings = np.full(len(distances), self.course.start_heading)
        else:
            centres, headings = make_path(self.course.path).at(distances)
            headings = np.degrees(headings)
        return np.array([[*centre, h["height"], heading, h["width"]]
                         for centre, heading, h in zip(centres, headings, self.course.hurdles)]).reshape(-1, 5)

    def events(self) -> np.ndarray:
        """(H, 2): each hurdle's take-off frame (the last one on the ground) and landing frame."""
        airborne = self.placement.flight
        out = []
        for start, end in self.joints.jump_spans[:len(self.course.hurdles)]:
            inside = np.flatnonzero(airborne[start:end])
            out.append([start + inside[0] - 1, start + inside[-1] + 1] if inside.size else [-1, -1])
        return np.array(out, dtype=np.int64).reshape(-1, 2)

    def steps(self) -> np.ndarray:
        """(N, 5) each time a paw stands: the paw (its place in ``PAW_ORDER``), the first and last
        instants (s) it is planted, in order of the first, and where (x, y, m). The paw holds still
        there between them at any frame rate; before and after it is moving."""
        return stances(self.placement.contact, self.time, self.placement.targets)

    def pose(self, frame: int) -> Pose:
        _check_frame(frame, self.frame_count)
        if not self._posed_blocks[frame // BLOCK]:
            self._pose_blocks(range(frame // BLOCK, frame // BLOCK + 1))
        return _pose_at(self._posed, frame, self.root, self.placement.contact)

    def run(self, progress=None) -> dict[str, np.ndarray]:
        """Every sample, as the motion file's arrays."""
        _pose_all(self._posed_blocks, self._pose_blocks, self.frame_count, progress)
        return self.motion(
            self._posed, fps=np.float64(self.fps), time=self.time, contact=self.placement.contact,
            airborne=self.placement.flight, steps=self.steps(), root=self.root,
            heading=np.degrees(self.placement.heading), phase=self.joints.phase,
            gait=np.array(self.joints.gait, dtype=str), alpha=self.alpha, period=self.period, turn=self.turn,
            events=self.events())

    def motion(self, posed: dict, **frames) -> dict[str, np.ndarray]:
        """The motion file's arrays: the world poses ``posed`` (points, paws, centre of mass,
        rotations) and the fields given per frame in ``frames`` (of the engine's samples, or of
        a course's frames sampled from them); the rest is the course's own (its ``path``, the
        points it gives, if it has one) or read off them (``start_stop``, from the gait track)."""
        path = {} if self.course.path is None else {"path": np.array(self.course.path, dtype=float)}
        start_stop = still_frames(frames["gait"], self.course.standing, self.course.stop is not None)
        return dict(
            frames, start_stop=start_stop, **path, point_names=np.array(self.skeleton.point_names),
            points=posed["points"].copy(),
            radii=self.skeleton.point_radii.copy(), paws=posed["paws"].copy(), com=posed["com"].copy(),
            hurdles=self.hurdles(),
            jumps=np.array([[j.takeoff, j.touchdown] for j in self.joints.timings]).reshape(-1, 2),
            bone_names=np.array(self.rig.names), rotations=posed["rotations"].copy(), rig=np.array(self.rig.name))
