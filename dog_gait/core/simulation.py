"""A course run as motion: joint angles, body placement, leg IK and the world pose (no bpy).

``Simulation(course)`` makes one vectorised pass over the whole course: the joint angles, the
body's placement and the leg IK at every frame (its checkpoints), keeping the legs' points as the
IK left them. The world pose of a frame (its bones' rotations, the trunk's points carried with
the body, the legs') is then made on demand in fixed blocks of frames and cached, so a frame is
the same whether it is computed in order, in reverse or alone, and a cached one is a lookup.
"""

from __future__ import annotations

from dataclasses import dataclass, replace
from functools import cached_property, partial

import numpy as np

from .flight import LANDING_TIME
from .leg_ik import IK_TOLERANCE, LegIK
from .placement import BodyShape, PawSchedule, curvature, paw_speed, place_body
from .timeline import runs, smoothstep
from .course import Course
from .joints import JointTrack
from .names import SPINE_BONES
from .skeleton import Skeleton

BLOCK = 32           # frames per cached block of world poses
_BODY_CHUNK = 1024   # frames per FK and IK chunk, to bound memory
_FLIGHT_PASSES = 8
_LIFT_PASSES = 3
_LIFT_MARGIN = 2e-4     # m above the ground for a lifted leg
SPINE_MARGIN = 0.9     # of their side-bend limits
_FLIGHT_TOLERANCE = 1e-5   # m
_FLIGHT_GAIN = (0.5, 1.5)  # the range trusted of a body shift's effect on the centre of mass
_WARM_PASSES = 4
_WARM_TOLERANCE = 1e-4     # m off target that makes the IK try again from the frame before
_REACH_PASSES = 3
_REACH_TOLERANCE = 1e-5    # m a planted paw may be left short of where it touched down
_REACH_EASE = 0.1          # s over which a body moved into a planted leg's reach eases in and out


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
    """A resolved course (:func:`.prepare.prepare`) run as motion. ``legs=False`` places the body
    and stops there (no leg IK): enough to measure strides."""

    def __init__(self, course: Course, legs: bool = True):
        if not course.resolved:
            raise ValueError(f"{course.source}: the course asks for a target, hurdles or sized jumps: "
                             "prepare.prepare(course) resolves them before it is simulated")
        self.course = course
        self.rig = course.rig
        self.skeleton = Skeleton(self.rig)
        self.track = JointTrack(self.rig, course.gaits)
        self.compose = partial(self.track.compose, self.skeleton)
        self.compose_bones = partial(self.track.compose_bones, self.skeleton)
        self.fps = course.fps
        self.frame_count = course.frame_count
        gait, alpha, self.period, self.turn, jumps = course.controls()
        self.time = np.arange(self.frame_count) / self.fps
        self.ik = LegIK(self.skeleton, self.compose_bones)
        # The body frame: the rest pose's centre of mass above its origin, the dog facing -Y.
        rest_world = self.skeleton.rest_pose()
        origin = self.skeleton.centre_of_mass(rest_world)[0] * np.array([1.0, 1.0, 0.0])
        self.body_root = self.skeleton.rest_root()
        self.body_root[:3, 3] -= origin
        if jumps:
            # Each jump's approach speed, measured on the course run without its jumps.
            running = self.track.evaluate(gait, alpha, self.period, self.turn, self.fps)
            approach = [self._speed_at(running, request.frame) for request in jumps]
            jumps = [replace(request, approach=speed, air=request.speed or speed)
                     for request, speed in zip(jumps, approach)]
        self.joints = self.track.evaluate(gait, alpha, self.period, self.turn, self.fps, jumps=jumps)
        self.alpha = self.joints.alpha

        dt = 1.0 / self.fps
        # The spine's bend into a turn moves the legs' anchors, not the legs below them.
        hanging = self._legs_in_anchors(self.joints.angles, self.joints.yaw)
        (unbent, _), _ = self._body_frame(self.joints.angles, hanging, extras=False)
        self.curve = curvature(unbent, self.joints.stance, self.joints.yaw, self.period, dt)
        self.base_angles = self._bend_spine(self.joints.angles, self.curve)
        (straight, twisted), posed = self._body_frame(self.base_angles, hanging)
        shape = BodyShape(paws=straight, posed=twisted, com=posed["com"], hips=posed["hips"],
                          girdle_turn=posed["girdle_turn"], reach=self.ik.reach)
        schedule = PawSchedule(stance=self.joints.stance, progress=self.joints.progress, yaw=self.joints.yaw,
                               period=self.period, curve=self.curve, fps=self.fps, jumps=self.joints.timings)
        self.placement = place_body(shape, schedule, course.start_position, np.radians(course.start_heading))
        placement = self.placement.matrix()
        self.root = placement @ self.body_root
        self.angles = self.base_angles.copy()
        # The IK never moves the body above the legs: it is kept relative to the root.
        self._anchors, self._trunk, self._trunk_points = posed["anchors"], posed["trunk"], posed["trunk_points"]
        self.solved = legs
        if legs:
            # As last solved: how far each planted paw is left short of where it touched down,
            # the centre of mass, and how far the IK ended off its targets (inf: not yet solved).
            self._short = np.zeros((self.frame_count, 4, 3))
            self._com = np.empty((self.frame_count, 3))
            self._error = np.full(self.frame_count, np.inf)
            # And the lowest point of the legs, whether a leg had to be lifted, and the legs' points
            # and paws, so that a run need not pose the legs again.
            self._lowest = np.full(self.frame_count, -np.inf)
            self._lifted = np.zeros(self.frame_count, dtype=bool)
            self._leg_points = np.empty((self.frame_count, len(self._leg_points_of), 3))
            self._paws = np.empty((self.frame_count, 4, 3))
            frames = np.arange(self.frame_count)
            flights, planned = self._flight_frames(), None
            if flights is None:
                self._solve_frames(frames)
            else:
                moved = flights[0]
                core = moved[flights[1] >= 1.0]
                # The flights first, so that the frames easing into and out of them have their
                # share of the flights' shifts before they are solved at all.
                self._solve_frames(core)
                # Where the placement put the centre of mass, before the leg IK moved the limbs.
                planned = np.einsum("fab,fb->fa", placement[moved, :3, :3], posed["com"][moved])
                planned += placement[moved, :3, 3]
                self._keep_flights_ballistic(flights, planned, solve_eased=False)
                self._solve_frames(np.setdiff1d(frames, core))
            self._keep_planted_paws_in_reach(flights, planned)
        # The world poses, made a block of frames at a time as they are asked for.
        self._posed: dict[str, np.ndarray] = {}
        self._posed_blocks = np.zeros((self.frame_count + BLOCK - 1) // BLOCK, dtype=bool)

    def _speed_at(self, joints, frame) -> float:
        """How fast the planted paws slide back under the body over the stride before ``frame``
        (or the course's first, for a jump asked for within it)."""
        cycle = int(np.ceil(self.period[frame] * self.fps))
        first = max(0, frame - cycle)
        frames = np.arange(first, min(max(frame, first + cycle), self.frame_count - 1) + 1)
        world = self.skeleton.forward(self.compose(joints.angles[frames], np.zeros((len(frames), 4))),
                                      np.broadcast_to(self.body_root, (len(frames), 4, 4)))
        speed = paw_speed(self.skeleton.paws(world), joints.stance[frames], 1.0 / self.fps)
        return float(np.median(speed[1:]))

    def _bend_spine(self, angles, curve):
        """Bend the spine sideways into the turn, so that hips and shoulders both sit on the
        path's arc, the whole bend the curvature times the hips-to-shoulders distance, shared
        equally by the spine joints, inside their limits."""
        rig = self.rig
        spine = np.array([rig.index(name) for name in SPINE_BONES])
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

    def _legs_in_anchors(self, angles, yaw):
        """The legs posed in the frames of the body bones they hang from, untwisted and twisted
        by ``yaw`` (F, 4): ``(paws, roots, moments)``, the paws (F, 4, 3) for each, the legs'
        roots (F, 4, 3) and, twisted, each leg's mass-weighted sum of its segments' midpoints
        (F, 4, 3). A twist turns the leg below its bone about that bone's head, so the legs
        are posed once, untwisted."""
        F, J = self.frame_count, self.rig.bone_count
        legs, anchors = self.ik.leg_bones, self.ik.anchor_bones
        twisting = self.track.twist_bones
        paws, head = np.empty((F, 4, 3)), np.empty((F, 4, 3))
        pivot, frame = np.empty((F, 4, 3)), np.empty((F, 4, 3, 3))
        moments = np.empty((2, F, 4, 3))
        # Each leg's bones' masses, as (bones, legs) matrices: those the twist turns, and the rest.
        mass = np.zeros((2, len(legs), 4))
        for k, leg in enumerate(self.ik.legs):
            below = np.isin(leg.chain.bones, self.skeleton.descendants(twisting[k]))
            mass[0, np.searchsorted(legs, leg.chain.bones[below]), k] = self.rig.mass[leg.chain.bones[below]]
            mass[1, np.searchsorted(legs, leg.chain.bones[~below]), k] = self.rig.mass[leg.chain.bones[~below]]
        # A twist comes before its bone's own turn: about its rest frame below its parent.
        rest = self.skeleton.relative_rest[twisting, :3, :3]
        for start in range(0, F, _BODY_CHUNK):
            frames = slice(start, min(F, start + _BODY_CHUNK))
            world = np.zeros((frames.stop - start, J, 4, 4))
            world[:, anchors] = np.eye(4)
            world[:, legs, 3, 3] = 1.0
            self.skeleton.refresh(world, self.compose(angles[frames], np.zeros((frames.stop - start, 4)), legs), legs)
            paws[frames] = self.skeleton.paws(world)
            head[frames] = world[:, self.ik.roots][..., :3, 3]
            pivot[frames] = world[:, twisting][..., :3, 3]
            frame[frames] = world[:, self.rig.parent[twisting]][..., :3, :3] @ rest
            mid = self.skeleton.midpoints(world, legs)
            moments[:, frames] = np.swapaxes(mass, -1, -2)[:, None] @ mid[None]
        # (Not quite orthonormal: Blender's rest frames of bones close to -Y are not.)
        twist = frame @ self.compose_bones(np.zeros((F, 4, 3)), yaw, twisting) @ np.linalg.inv(frame)
        twisted = np.einsum("fkab,fkb->fka", twist, paws - pivot) + pivot
        turned = mass[0].sum(axis=0)[:, None] * pivot
        moment = np.einsum("fkab,fkb->fka", twist, moments[0] - turned) + turned + moments[1]
        return (paws, twisted), head, moment

    def _body_frame(self, angles, legs, extras=True):
        """In the body frame, the paws (F, 4, 3) for each twist of ``legs``, the legs as
        :meth:`_legs_in_anchors` posed them, placed below the body that ``angles`` pose.
        With ``extras``, also the centre of mass, the legs' roots, how far the spine turns each
        leg's girdle and, relative to the root, the legs' anchors (F, A, 4, 4) and the
        mass-weighted sum of the trunk's segment midpoints (F, 3), everything but the legs (all
        with the last twist); without, only the bones between the root and the anchors are
        posed."""
        F, J = self.frame_count, self.rig.bone_count
        leg_paws, leg_roots, leg_moments = legs
        paws = [np.empty((F, 4, 3)) for _ in leg_paws]
        anchors = self.ik.anchor_bones
        trunk_points = self._trunk_points_of
        out = dict(com=np.empty((F, 3)), hips=np.empty((F, 4, 3)), girdle_turn=np.empty((F, 4)),
                   anchors=np.empty((F, len(anchors), 4, 4)), trunk=np.empty((F, 3)),
                   trunk_points=np.empty((F, len(trunk_points), 3))) if extras else {}
        parents = self.rig.parent[self.ik.roots]
        rest = self.skeleton.rest[parents, :3, :3]
        trunk = self._trunk_bones
        unroot = np.linalg.inv(self.body_root)
        bones = trunk[1:] if extras else self._anchor_path
        for start in range(0, F, _BODY_CHUNK):
            frames = slice(start, min(F, start + _BODY_CHUNK))
            world = np.zeros((frames.stop - start, J, 4, 4))
            world[..., 3, 3] = 1.0
            world[:, 0] = self.body_root
            if bones.size:
                self.skeleton.refresh(world, self.compose(angles[frames], self.joints.yaw[frames], bones), bones)
            girdles = world[:, parents]                                                 # each leg's anchor
            turn, shift = girdles[..., :3, :3], girdles[..., :3, 3]
            for paw, leg_paw in zip(paws, leg_paws):
                paw[frames] = np.einsum("fkab,fkb->fka", turn, leg_paw[frames]) + shift
            if extras:
                out["hips"][frames] = np.einsum("fkab,fkb->fka", turn, leg_roots[frames]) + shift
                girdle = turn @ np.swapaxes(rest, -1, -2)[None]
                out["girdle_turn"][frames] = np.arctan2(girdle[..., 1, 0], girdle[..., 0, 0])
                out["anchors"][frames] = unroot @ world[:, anchors]
                out["trunk_points"][frames] = self.skeleton.points(world, trunk_points) @ unroot[:3, :3].T + unroot[:3, 3]
                mid = self.skeleton.midpoints(world, trunk)
                moment = np.einsum("fja,j->fa", mid, self.rig.mass[trunk])
                out["trunk"][frames] = moment @ unroot[:3, :3].T + unroot[:3, 3] * self.rig.mass[trunk].sum()
                moment += np.einsum("fkab,fkb->fa", turn, leg_moments[frames])
                moment += np.einsum("k,fka->fa", self._leg_masses, shift)
                out["com"][frames] = moment / self.rig.mass.sum()
        return paws, out

    @cached_property
    def _trunk_bones(self) -> np.ndarray:
        """Every bone but the legs', the root first."""
        return np.setdiff1d(np.arange(self.rig.bone_count), self.ik.leg_bones)

    @cached_property
    def _trunk_points_of(self) -> np.ndarray:
        """Which of the skeleton's points (:attr:`Skeleton.point_names`) the trunk's bones make."""
        return np.setdiff1d(np.arange(len(self.skeleton.point_names)), self._leg_points_of)

    @cached_property
    def _leg_points_of(self) -> np.ndarray:
        """Which of the skeleton's points the legs' bones make."""
        owner = np.r_[np.arange(self.rig.bone_count), self.skeleton.leaves]
        return np.flatnonzero(np.isin(owner, self.ik.leg_bones))

    @cached_property
    def _leg_masses(self) -> np.ndarray:
        """(4,) each leg's mass."""
        return np.array([self.rig.mass[leg.chain.bones].sum() for leg in self.ik.legs])

    @cached_property
    def _anchor_path(self) -> np.ndarray:
        """The bones between the root and the legs' anchors."""
        path = set()
        for bone in self.ik.anchor_bones:
            while bone > 0:
                path.add(int(bone))
                bone = self.rig.parent[bone]
        return np.array(sorted(path), dtype=np.int64)

    def _anchored(self, frames):
        """The world matrices of the legs' anchors at ``frames``: (F, A, 4, 4)."""
        return self.root[frames, None] @ self._anchors[frames]

    def _centre_of_mass(self, frames, world):
        """(F, 3) the centre of mass at ``frames`` from the legs in ``world`` (as the IK left it)
        and the trunk, which moves with the root."""
        legs = self.ik.leg_bones
        mid = self.skeleton.midpoints(world, legs)
        root = self.root[frames]
        moment = (np.einsum("fja,j->fa", mid, self.rig.mass[legs])
                  + np.einsum("fab,fb->fa", root[:, :3, :3], self._trunk[frames])
                  + root[:, :3, 3] * (self.rig.mass.sum() - self.rig.mass[legs].sum()))
        return moment / self.rig.mass.sum()

    def _solve_frames(self, frames):
        """:meth:`_solve` in chunks (numpy is fastest on arrays that stay in the cache): the
        legs' angles at ``frames`` solved again from where they are."""
        for start in range(0, len(frames), _BODY_CHUNK):
            chunk = frames[start:start + _BODY_CHUNK]
            self.angles[chunk] = self._solve(chunk, self.angles[chunk])

    def _solve(self, frames, angles):
        """Leg IK onto the placement's targets, planted digits kept from tipping back; then a
        swinging leg that the IK left with its paw or any joint below the ground is lifted by
        that much, its path given up. The angles; the centre of mass they give and the planted
        paws' shortfalls are kept."""
        p, yaw, anchors = self.placement, self.joints.yaw[frames], self._anchored(frames)
        angles, world = self.ik.solve(angles, yaw, anchors, p.targets[frames], p.pinned[frames], p.contact[frames])
        angles = self._warm_retry(frames, angles, world)
        swinging = ~p.contact[frames]
        lifted = np.zeros(len(frames), dtype=bool)
        for _ in range(_LIFT_PASSES):
            paws = self.skeleton.paws(world)
            limbs = self.ik.limb_bones
            heads = world[:, limbs, 2, 3]
            tails = heads + world[:, limbs, 2, 1] * self.rig.length[limbs]
            lowest = np.minimum(paws[..., 2], np.minimum(heads, tails).reshape(len(paws), 4, -1).min(axis=2))
            sunk = swinging & (lowest < 0.0)
            if not sunk.any():
                break
            rows = np.flatnonzero(sunk.any(axis=1))
            lifted[rows] = True
            lift = np.zeros((len(rows), 4, 3), dtype=bool)
            lift[..., 2] = sunk[rows]
            targets = paws[rows].copy()
            targets[..., 2] -= np.where(sunk[rows], lowest[rows] - _LIFT_MARGIN, 0.0)
            angles[rows], world[rows] = self.ik.solve(angles[rows], yaw[rows], anchors[rows], targets, lift)
        # The lifts move swinging legs only: the planted paws are where ``paws`` has them.
        planted = p.contact[frames][..., None] & p.pinned[frames]
        self._short[frames] = np.where(planted, p.targets[frames] - paws, 0.0)
        self._com[frames] = self._centre_of_mass(frames, world)
        self._lowest[frames], self._lifted[frames] = lowest.min(axis=1), lifted
        self._leg_points[frames] = self.skeleton.points(world, self._leg_points_of)
        self._paws[frames] = self.skeleton.paws(world)
        return angles

    def _keep_planted_paws_in_reach(self, flights, planned):
        """Where the placement puts the body out of a planted leg's reach (a joint at its limit),
        the IK leaves the paw short of where it touched down, and it would slide: move the body
        over the ground by the planted paws' shortfall there, eased in and out over the frames
        around, and solve the legs again. A flight's take-off and time in the air move together,
        and its planned parabola (``planned``, at ``flights``' frames) with them, kept to again."""
        F = self.frame_count
        ease = max(2, int(round(_REACH_EASE * self.fps)))
        number = np.zeros(F, dtype=int)                  # each frame's flight, from 1
        place = np.full(F, -1)                           # and its place in ``planned``
        if flights is not None:
            core = np.flatnonzero(flights[1] >= 1.0)
            place[flights[0][core]] = core
            for n, (start, end) in enumerate(runs(place >= 0)):
                number[start:end] = n + 1
        frames = np.arange(F)
        for _ in range(_REACH_PASSES):
            off = np.abs(self._short).max(axis=2) > _REACH_TOLERANCE             # (F, 4)
            short = np.flatnonzero(off.any(axis=1))
            if not short.size:
                return
            weight, step = np.zeros(F), np.zeros((F, 3))
            # The frames furthest short first: a flight moves as a whole, by the most that any of
            # its frames is short, and a frame eased towards two takes the nearer one's step.
            shortfalls = [self._short[frame][off[frame]].mean(axis=0) * (1.0, 1.0, 0.0) for frame in short]
            for n in np.argsort([-np.linalg.norm(shortfall) for shortfall in shortfalls], kind="stable"):
                frame, shortfall = short[n], shortfalls[n]
                span = np.flatnonzero(number == number[frame]) if number[frame] else np.array([frame])
                distance = np.maximum(span[0] - frames, frames - span[-1]).clip(0)
                eased = np.where((number > 0) & (number != number[frame]), 0.0,
                                 1.0 - smoothstep(distance / (ease + 1)))
                nearer = eased > weight
                weight[nearer], step[nearer] = eased[nearer], eased[nearer, None] * shortfall
            moved = np.flatnonzero(weight > 0.0)
            self._shift(moved, step[moved])
            carried = moved[place[moved] >= 0]
            if carried.size:
                planned[place[carried]] += step[carried]
                # Those flights, with the frames that ease into and out of them, kept to again.
                entries = np.isin(number[flights[0][flights[2]]], number[carried])
                renumbered = np.cumsum(entries) - 1
                self._keep_flights_ballistic(
                    (flights[0][entries], flights[1][entries], renumbered[flights[2][entries]]), planned[entries])

    def _flight_frames(self):
        """The frames each flight's correction moves: ``(frames, weights, sources)``. The two
        take-off frames and the flight move in full; the run-up before them eases in and the
        landing after them eases out (gone before the next take-off, so that flights stay
        independent), each by the shift of the nearest full frame, its source. None without
        flights."""
        fade = max(2, int(np.ceil(10 * LANDING_TIME * self.fps)))
        flights = np.array([(start, end) for start, end in runs(self.placement.flight) if start >= 3])
        if not flights.size:
            return None
        takeoff, end = flights[:, 0] - 2, flights[:, 1]
        landing = np.clip(np.r_[takeoff[1:], self.frame_count] - end, 0, fade)     # frames after each
        lead = np.minimum(np.maximum(np.r_[0, end[:-1] + landing[:-1]], takeoff - fade), takeoff)
        # Each flight's frames run from its lead's first to its landing's last.
        length = end + landing - lead
        first = np.r_[0, np.cumsum(length)[:-1]]                  # each flight's place in the lists
        flight = np.repeat(np.arange(len(flights)), length)
        frames = lead[flight] + np.arange(length.sum()) - first[flight]
        before, after = frames < takeoff[flight], frames >= end[flight]
        weights = np.where(before, smoothstep((frames - lead[flight] + 1) / (takeoff - lead + 1)[flight]), 1.0)
        weights = np.where(after, 1.0 - smoothstep((frames - end[flight] + 1) / fade), weights)
        sources = np.where(before, (first + takeoff - lead)[flight],
                           np.where(after, (first + end - 1 - lead)[flight], np.arange(len(frames))))
        return frames, weights, sources

    def _warm_retry(self, frames, angles, world):
        """Where the IK, started from the data's posture, ends off target (far from the data a
        leg can fold the wrong way into its limits), solve that frame again from the legs of the
        frame before it, if that one is on target, and keep the better; repeated, so that a run
        of such frames is recovered one by one. The frame before may be among ``frames`` or
        solved already. ``world``, the pose of ``angles``, is kept up to date."""
        p = self.placement
        legs = tuple(np.array(indices) for indices in zip(*[pair for joints in self.ik.joints for pair in joints]))
        error = self._ik_error(frames, world)
        inside = np.r_[False, np.diff(frames) == 1]
        before = np.maximum(frames - 1, 0)
        for _ in range(_WARM_PASSES):
            # The frame before's error: from this call, or as solved before (inf before frame 0).
            previous = np.where(inside, np.r_[np.inf, error[:-1]], np.where(frames > 0, self._error[before], np.inf))
            retry = np.flatnonzero((error > _WARM_TOLERANCE) & (previous <= _WARM_TOLERANCE))
            if not retry.size:
                break
            start = angles[retry].copy()
            previous_angles = np.where(inside[retry, None, None], angles[retry - 1], self.angles[before[retry]])
            start[:, legs[0], legs[1]] = previous_angles[:, legs[0], legs[1]]
            rows = frames[retry]
            again, again_world = self.ik.solve(start, self.joints.yaw[rows], self._anchored(rows), p.targets[rows],
                                               p.pinned[rows], p.contact[rows])
            again_error = self._ik_error(rows, again_world)
            better = again_error < error[retry]
            kept = retry[better]
            angles[kept], world[kept], error[kept] = again[better], again_world[better], again_error[better]
            if not better.any():
                break
        self._error[frames] = error
        return angles

    def _ik_error(self, frames, world):
        """(N,) the largest distance (m) of a pinned paw coordinate from its target."""
        off = np.abs(self.skeleton.paws(world) - self.placement.targets[frames])
        return np.where(self.placement.pinned[frames], off, 0.0).max(axis=(1, 2))

    def _keep_flights_ballistic(self, flights, planned, solve_eased=True):
        """The leg IK moves the limbs and so, a little, the centre of mass: shift the body so that
        the centre of mass, as last solved, is where the plan puts it (``planned``) at
        the two take-off frames and through the flight; so it leaves with the planned velocity
        and flies the planned parabola to the planned touchdown. The IK after a shift moves the
        limbs again (a planted leg keeps part of its mass back), so this repeats, for all flights
        at once, each frame's shift scaled by how far the last one moved its centre of mass,
        until the shift is negligible. The frames that ease in and out take their share of
        their flight's whole shift once, at the end: nothing is measured on them (and without
        ``solve_eased`` they are only moved, to be solved later)."""
        moved, weight, source = flights
        full = weight >= 1.0
        core, planned = moved[full], planned[full]
        com = self._com[core]
        total = np.zeros((len(core), 3))     # the body's shift so far at each of the core frames
        best, kept = np.inf, None
        gain = np.ones((len(core), 3))
        for n in range(_FLIGHT_PASSES + 1):
            shift = planned - com
            off = np.abs(shift).max()
            if off < best:   # the legs' lifts can make the passes wander: keep the closest
                best, kept = off, (self._flight_state(core), total.copy())
            if off < _FLIGHT_TOLERANCE or n == _FLIGHT_PASSES:
                break
            step = shift / gain
            # Frames already where they belong need no new IK.
            needed = np.flatnonzero(np.abs(step).max(axis=1) > 0.1 * _FLIGHT_TOLERANCE)
            before = com[needed]
            com[needed] = self._shift(core[needed], step[needed])
            total[needed] += step[needed]
            measured = np.abs(step[needed]) > _FLIGHT_TOLERANCE
            response = np.divide(com[needed] - before, step[needed], out=np.ones_like(before), where=measured)
            gain[needed] = np.where(measured, np.clip(response, *_FLIGHT_GAIN), gain[needed])
        state, total = kept
        self._flight_state(core, state)
        # Each easing frame's source is a core frame: its place among them.
        eased = ~full
        step = total[(np.cumsum(full) - 1)[source[eased]]] * weight[eased, None]
        needed = np.abs(step).max(axis=1) > 0.1 * _FLIGHT_TOLERANCE
        if needed.any():
            self._shift(moved[eased][needed], step[needed], solve=solve_eased)

    def _flight_state(self, moved, state=None):
        """The body's and legs' state at frames ``moved``; with ``state``, put it back."""
        p = self.placement
        arrays = (self.root, p.translation, p.targets, p.pinned, self.angles, self._com, self._short, self._error,
                  self._lowest, self._lifted, self._leg_points, self._paws)
        if state is None:
            return [array[moved] for array in arrays]      # (indexing by an array copies)
        for array, values in zip(arrays, state):
            array[moved] = values

    def _shift(self, moved, shift, solve=True):
        """Move the body at frames ``moved`` by ``shift`` and (with ``solve``) solve the legs
        again: planted paws stay pinned where they touched down; swinging paws move with the body
        and stay above the ground. The centre of mass at ``moved`` after it."""
        self.root[moved, :3, 3] += shift
        self.placement.translation[moved] += shift
        targets, pinned = self.placement.targets, self.placement.pinned
        swing = ~self.placement.contact[moved]
        targets[moved] += np.where(swing[..., None], shift[:, None, :], 0.0)
        below = swing & (targets[moved, :, 2] < 0.0)
        targets[moved, :, 2] = np.where(below, 0.0, targets[moved, :, 2])
        pinned[moved, :, :2] &= ~below[..., None]
        pinned[moved, :, 2] |= below
        if solve:
            # A body in the air, its legs solved and clear of the ground before and after, moves
            # as a whole: the IK would give its legs again as they are.
            rigid = (swing.all(axis=1) & ~below.any(axis=1) & ~self._lifted[moved]
                     & (self._error[moved] < IK_TOLERANCE) & (self._lowest[moved] + shift[:, 2] >= 0.0))
            self._com[moved[rigid]] += shift[rigid]
            self._leg_points[moved[rigid]] += shift[rigid, None]
            self._paws[moved[rigid]] += shift[rigid, None]
            self._solve_frames(moved[~rigid])
            return self._com[moved]

    def _pose_blocks(self, indices: range) -> None:
        """Pose consecutive blocks at once (numpy works best on the longer arrays)."""
        frames = slice(indices[0] * BLOCK, min(self.frame_count, indices[-1] * BLOCK + BLOCK))
        angles, yaw = self.angles[frames], self.joints.yaw[frames]
        trunk, root = self._trunk_points_of, self.root[frames]
        points = np.empty((len(angles), len(self.skeleton.point_names), 3))
        if self.solved:
            # The legs as their IK left them.
            points[:, self._leg_points_of] = self._leg_points[frames]
            paws, com = self._paws[frames], self._com[frames]
        else:
            # The legs as the joint angles pose them, hung from the trunk.
            legs = self.ik.leg_bones
            world = np.zeros((len(angles), self.rig.bone_count, 4, 4))
            world[:, self.ik.anchor_bones] = self._anchored(frames)
            world[:, legs, 3, 3] = 1.0
            self.skeleton.refresh(world, self.compose(angles, yaw, legs), legs)
            points[:, self._leg_points_of] = self.skeleton.points(world, self._leg_points_of)
            paws, com = self.skeleton.paws(world), self._centre_of_mass(frames, world)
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
        heading = self.course.start_heading
        direction = np.array([np.sin(np.radians(heading)), -np.cos(np.radians(heading))])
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
        for first in range(0, len(blocks), _BODY_CHUNK // BLOCK):
            span = blocks[first:first + _BODY_CHUNK // BLOCK]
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
