"""The body placed in the world from its joint angles (no bpy).

The joint angles give the body's shape; this module gives its place, the paper's way: a planted
paw stays where it touched down and the body is placed from it. Unlike the paper, any number of
paws may be planted at once and the period may change at any time:

- heading: each planted leg's untwist turns the body about the vertical (the mean over the
  planted legs); in flight the body keeps the turning rate it took off with. The straight-ahead
  paw paths are bent around the turn's centre, so that all planted paws slide along arcs about
  it at one rate (the spine, bent by the caller, puts hips and shoulders on the arc);
- height: a weighted least-squares fit that puts the planted paws on the ground. A paw's weight
  eases in after touchdown and out before lift-off, so the fit has no jumps when the set of
  planted paws changes; it never stands so high that a planted leg cannot reach the ground. The
  trunk stays level: its pitch and roll are the spine's joint angles;
- ground track: the body moves so that the planted paws, on average, do not move (exact no-slip
  increments, summed);
- flight (no paw planted): the body pushes off, in the last frames before take-off, with the
  vertical speed whose free fall meets the supported height at the scheduled touchdown; the
  centre of mass then falls freely from its take-off position and velocity, and the body turns
  about it at its take-off rate; the touchdown ends it, and the difference in vertical speed is
  absorbed before the next take-off;
- leg IK, last: each planted paw is pinned exactly to where it touched down, a swinging paw is
  kept above the ground, and the correction a leg carried at lift-off fades out early in its swing.

Everything is vectorised over frames; the only loops run over flights and free spans.
"""

from __future__ import annotations

from dataclasses import dataclass

import numpy as np

from .gait import G
from .skeleton import Skeleton

WEIGHT_RAMP = 0.2          # fraction of a stance over which a paw's weight eases in and out
LANDING_TIME = 0.03        # s; a landing is absorbed within ten of these, or before the next take-off
LIFTOFF_FADE = 0.3         # fraction of a swing over which the stance correction fades out
HEIGHT_PRIOR = 1e-2        # weight pulling the fit towards the course's running height
IK_ITERATIONS = 16
IK_TOLERANCE = 1e-7        # m
IK_DAMPING = 1e-3          # m
REACH = 0.88                # of a leg's straight length, as far as the IK is asked to reach
FOLD = 0.62                 # of a leg's straight length, as close as a landing may fold it [EST]
CEILING_RATE = 0.3         # m/s, how fast the body lowers to let a leg reach
CEILING_RANGE = 0.1        # m, the largest such lowering eased in
_MIN_SPEED = 0.05          # m/s; slower than this a turn has no usable centre
# (bone, axis, weight) per leg: the sagittal chain, one abduction, and the digits, which roll
# (heel-off) only when the rest of the leg cannot reach.
LEG_JOINTS = {
    "F": (("scapula", 2, 1.0), ("scapula", 0, 1.0), ("humerus", 0, 1.0), ("radius", 0, 1.0),
          ("metacarpus", 0, 1.0), ("fore_digits", 0, 0.05)),
    "H": (("femur", 2, 1.0), ("femur", 0, 1.0), ("tibia", 0, 1.0), ("metatarsus", 0, 1.0),
          ("hind_digits", 0, 0.05)),
}


@dataclass(frozen=True)
class JumpTiming:
    """When a jump happens and how fast it flies, as the joint motion planned it."""

    first: int             # its first frame
    end: int               # the frame after its last
    takeoff: float         # s, the instant its last push ends (between frames)
    touchdown: float       # s, the instant its first paws land
    speed: float           # m/s over the ground in the air
    landing_height: float  # m, the centre of mass above the ground when the first paws land


@dataclass
class Placement:
    """Where the body frame is at each frame, and what the leg IK must reach."""

    heading: np.ndarray        # (F,) radians, 0 faces -Y
    translation: np.ndarray    # (F, 3) the body frame's origin in the world
    contact: np.ndarray        # (F, 4) bool
    flight: np.ndarray         # (F,) bool, no paw planted
    targets: np.ndarray        # (F, 4, 3) world targets for the paws
    pinned: np.ndarray         # (F, 4, 3) bool, the IK must bring this paw's coordinate to its target

    def matrix(self) -> np.ndarray:
        m = np.zeros((len(self.heading), 4, 4))
        m[:, :3, :3] = rotation(self.heading)
        m[:, :3, 3] = self.translation
        m[:, 3, 3] = 1.0
        return m


def rotation(heading: np.ndarray) -> np.ndarray:
    """(F, 3, 3) rotations about the world's vertical."""
    c, s = np.cos(heading), np.sin(heading)
    zero, one = np.zeros_like(heading), np.ones_like(heading)
    return np.stack([
        np.stack([c, -s, zero], -1),
        np.stack([s, c, zero], -1),
        np.stack([zero, zero, one], -1),
    ], -2)


def turn(R: np.ndarray, points: np.ndarray) -> np.ndarray:
    """``points`` (F, K, 3) turned by the rotations about the vertical ``R`` (F, 3, 3) of
    :func:`rotation`: only their horizontal parts mix."""
    c, s = R[:, 0, 0, None], R[:, 1, 0, None]
    out = points.copy()
    out[..., 0] = c * points[..., 0] - s * points[..., 1]
    out[..., 1] = s * points[..., 0] + c * points[..., 1]
    return out


def smoothstep(u: np.ndarray) -> np.ndarray:
    u = np.clip(u, 0.0, 1.0)
    return u * u * (3.0 - 2.0 * u)


def last_index(mask: np.ndarray) -> np.ndarray:
    """For each frame, the index of the latest frame at or before it where ``mask`` holds (-1 if none)."""
    index = np.where(mask, np.arange(len(mask)).reshape((-1,) + (1,) * (mask.ndim - 1)), -1)
    return np.maximum.accumulate(index, axis=0)


def before(mask: np.ndarray) -> np.ndarray:
    """The mask one frame earlier: ``before(m)[n] = m[n - 1]``, False at frame 0."""
    out = np.roll(mask, 1, axis=0)
    out[0] = False
    return out


def ballistic(position: np.ndarray, velocity: np.ndarray, tau: np.ndarray) -> np.ndarray:
    """(M, 3) free-fall positions ``tau`` (M,) seconds after leaving ``position`` at ``velocity``."""
    tau = np.asarray(tau)[:, None]
    return position + velocity * tau - 0.5 * np.array([0.0, 0.0, G]) * tau * tau


def runs(mask: np.ndarray) -> list[tuple[int, int]]:
    """[start, end) of each run of True in a 1-D mask."""
    edges = np.diff(np.r_[0, mask.astype(np.int8), 0])
    return list(zip(np.flatnonzero(edges == 1), np.flatnonzero(edges == -1)))


def support_weights(stance: np.ndarray, progress: np.ndarray) -> np.ndarray:
    """(F, 4) each planted paw's weight in the body fit, scaled so the heaviest is 1."""
    ramp = smoothstep(np.minimum(progress, 1.0 - progress) / WEIGHT_RAMP)
    weight = np.where(stance, ramp, 0.0)
    top = weight.max(axis=1, keepdims=True)
    return np.divide(weight, top, out=np.where(stance, 1.0, 0.0), where=top > 1e-9)


def place_body(paws: np.ndarray, posed: np.ndarray, com: np.ndarray, hips: np.ndarray, reach: np.ndarray,
               stance: np.ndarray, progress: np.ndarray, yaw: np.ndarray, period: np.ndarray, fps: float,
               start_xy, start_heading: float, curve: np.ndarray, girdle_turn: np.ndarray,
               jumps: tuple = ()) -> Placement:
    """Place the body frame at every frame.

    In the body frame (the pose's own shape, pelvis level and facing -Y): ``paws`` (F, 4, 3) are
    the paws as the joint angles put them without the legs' turning twist, ``posed`` with it,
    and ``com`` (F, 3) the centre of mass; ``hips`` (F, 4, 3) are where the legs hang from,
    ``reach`` (4,) how far each leg reaches from there, and ``girdle_turn`` (F, 4) how far the
    spine turns each girdle. ``stance``/``progress`` are the paws' schedule, ``yaw`` (F, 4) the
    legs' twists and ``curve`` (F,) the path's curvature. ``jumps`` are the jumps' timings
    (:class:`JumpTiming`).
    """
    F = len(paws)
    dt = 1.0 / fps
    weights = support_weights(stance, progress)
    flight = ~stance.any(axis=1)

    # The twist turns the path; the pelvis, behind the centre of mass, points along the path there.
    hip_lead = com[:, 1] - hips[:, 2:, 1].mean(axis=1)
    heading = start_heading + np.cumsum(heading_steps(stance, yaw)) + curve * hip_lead
    paws = _bend(paws, hips, girdle_turn, curve)
    R = rotation(heading)
    translation = np.zeros((F, 3))
    translation[:, :2] = _ground_track(R, paws, com, stance, weights, period, dt, start_xy, jumps)
    # The ground track does not depend on the height, so the reach is measured to where each
    # planted paw is pinned, not to where the joint angles alone would put it.
    on_ground = turn(R, paws)[..., :2] + translation[:, None, :2]
    pinned_at = on_ground[np.maximum(last_index(stance & ~before(stance)), 0), np.arange(4)[None, :]]
    hips_at = turn(R, hips)[..., :2] + translation[:, None, :2]
    across = np.linalg.norm(pinned_at - hips_at, axis=2)
    translation[:, 2] = _height(paws, com, weights, stance, flight, period, dt,
                                _reachable_height(across, hips, reach, stance, dt),
                                _foldable_height(across, hips, reach * FOLD / REACH, stance), jumps)

    world = turn(R, paws) + translation[:, None, :]
    reached = turn(R, posed) + translation[:, None, :]
    targets, pinned = _paw_targets(world, reached, stance, progress)
    return Placement(heading=heading, translation=translation, contact=stance.copy(),
                     flight=flight, targets=targets, pinned=pinned)


def _bend(paws, girdles, girdle_turn, curve):
    """The straight-ahead paw paths bent around the turn's centre.

    On a path of curvature k the ground turns about a centre 1 / k to the side, so planted paws,
    which in the straight gait slide back along lines, must slide along arcs about that centre,
    all at the same rate, or no body placement keeps more than one of them still. Each paw's
    path is bent about its own girdle (``girdles`` (F, 4, 3), which the spine already turns by
    ``girdle_turn`` (F, 4) onto the arc): a point s ahead of the girdle moves to the angle k s
    around the centre. With no turn this is the identity."""
    c, s = np.cos(girdle_turn), np.sin(girdle_turn)
    dx, dy = paws[..., 0] - girdles[..., 0], paws[..., 1] - girdles[..., 1]
    side, ahead = c * dx + s * dy, s * dx - c * dy             # in the girdle's own heading
    angle = curve[:, None] * ahead
    side_bent = side * np.cos(angle) + ahead * 0.5 * angle * np.sinc(angle / (2 * np.pi)) ** 2
    ahead_bent = ahead * np.sinc(angle / np.pi) - side * np.sin(angle)
    bent = paws.copy()
    bent[..., 0] = girdles[..., 0] + c * side_bent + s * ahead_bent
    bent[..., 1] = girdles[..., 1] + s * side_bent - c * ahead_bent
    return bent


def heading_steps(stance, yaw):
    """(F,) heading change into each frame: a planted leg twisting by d relative to the body turns
    the body by -d over the paw (the mean over the planted legs); unsupported frames keep the rate
    the body had when it left the ground."""
    planted = stance & before(stance)
    dyaw = np.diff(yaw, axis=0, prepend=yaw[:1])
    count = planted.sum(axis=1)
    step = _hold_last(np.where(count > 0, -(planted * dyaw).sum(axis=1) / np.maximum(count, 1), np.nan))
    step[0] = 0.0
    return step


def paw_speed(paws, stance, dt):
    """(F,) how fast the planted paws slide back under the body (the body's speed), m/s."""
    planted = stance & before(stance)
    count = planted.sum(axis=1)
    back = np.diff(paws[..., 1], axis=0, prepend=paws[:1, :, 1]) / dt      # paws slide towards +Y
    return _hold_last(np.where(count > 0, (planted * back).sum(axis=1) / np.maximum(count, 1), np.nan))


def _hold_last(values):
    """``values`` (F,) with each NaN replaced by the latest value before it (0 before any)."""
    known = last_index(~np.isnan(values))
    return np.where(known >= 0, values[np.maximum(known, 0)], 0.0)


def _stride_average(values, period, dt):
    """Centred moving average of ``values`` (F,) over one stride around each frame."""
    F = len(values)
    half = np.maximum(1, np.round(0.5 * period / dt)).astype(np.int64)
    lo = np.clip(np.arange(F) - half, 0, F)
    hi = np.clip(np.arange(F) + half + 1, 0, F)
    sums = np.r_[0.0, np.cumsum(values)]
    return (sums[hi] - sums[lo]) / (hi - lo)


def curvature(paws, stance, yaw, period, dt):
    """(F,) curvature of the path, 1/m, positive turning left: heading rate over speed, averaged
    over a stride. ``paws`` are the straight-ahead paws in the body frame."""
    speed = paw_speed(paws, stance, dt)
    rate = heading_steps(stance, yaw) / dt
    raw = np.where(speed > _MIN_SPEED, rate / np.maximum(speed, _MIN_SPEED), 0.0)
    return _stride_average(raw, period, dt)


def _running_height(paws, stance, period, dt):
    """The planted paws' mean depth below the body, averaged over a stride around each frame."""
    depth = _stride_average(-(np.where(stance, paws[..., 2], 0.0)).sum(axis=1), period, dt)
    count = _stride_average(stance.sum(axis=1).astype(float), period, dt)
    return np.where(count > 0, depth / np.maximum(count, 1e-12), -paws[..., 2].min(axis=1))


def _reachable_height(across, hips, reach, stance, dt):
    """(F,) the highest body origin from which every planted leg still reaches the ground, its
    paw ``across`` (F, 4) from the hip horizontally; the body starts lowering early, at most
    ``CEILING_RATE``, rather than drop at a touchdown."""
    drop = np.sqrt(np.maximum(reach[None, :] ** 2 - across ** 2, 0.0))
    ceiling = np.where(stance, drop - hips[..., 2], np.inf).min(axis=1)
    step = CEILING_RATE * dt
    eased = ceiling.copy()
    for shift in range(1, int(np.ceil(CEILING_RANGE / step)) + 1):
        eased[:-shift] = np.minimum(eased[:-shift], ceiling[shift:] + shift * step)
        eased[shift:] = np.minimum(eased[shift:], ceiling[:-shift] + shift * step)
    return eased


def _foldable_height(across, hips, fold, stance):
    """(F,) the lowest body origin at which no planted leg folds shorter than ``fold`` (4,)."""
    rise = np.sqrt(np.maximum(fold[None, :] ** 2 - across ** 2, 0.0))
    return np.where(stance, rise - hips[..., 2], -np.inf).max(axis=1)


def _height(paws, com, weights, stance, flight, period, dt, ceiling, floor, jumps):
    """Height of the body origin: the weighted fit that puts the planted paws on the ground, no
    higher than ``ceiling``, and free fall of the centre of mass while none is planted. A jump's
    fall brings its first landing paws to the ground at its touchdown instant, not at the
    frame after it, so that its height grows smoothly with its flight rather than a frame at a
    time; its landing is absorbed no lower than ``floor``.

    The flights are independent (each one's launch and landing lie between it and the next)
    and are made all at once, except a flight that takes off on the frame its previous one
    lands, which leaves from that one's fall: those follow one by one."""
    reference = _running_height(paws, stance, period, dt)
    height = ((weights * -paws[..., 2]).sum(axis=1) + HEIGHT_PRIOR * reference) / (weights.sum(axis=1) + HEIGHT_PRIOR)
    height = np.minimum(height, ceiling)
    F = len(height)
    com_z = com[:, 2]
    spans = np.array(runs(flight), dtype=np.int64).reshape(-1, 2)
    since = np.r_[0, spans[:-1, 1]]                        # the previous flight's end
    settled = np.r_[spans[1:, 0] - 2, F - 1]               # a landing's last frame
    flown = spans[:, 0] >= 2                               # a course cannot start in the air
    start, end, since, settled = spans[flown, 0], spans[flown, 1], since[flown], settled[flown]
    takeoff = start - 1
    original = height.copy()
    lift = height[takeoff] + com_z[takeoff]
    climb = (lift - height[takeoff - 1] - com_z[takeoff - 1]) / dt
    # Push off so that the free fall meets the supported height at the touchdown; a jump's
    # first paws to land reach the ground at its touchdown instant.
    launch = end < F
    down = np.minimum(end, F - 1)
    airtime, touchdown = (end - takeoff) * dt, height[down] + com_z[down]
    matched = ~launch
    for jump in jumps:
        hit = ~matched & (takeoff * dt - 1e-9 < jump.takeoff) & (jump.takeoff <= start * dt + 1e-9)
        airtime[hit], touchdown[hit] = jump.touchdown - takeoff[hit] * dt, jump.landing_height
        matched |= hit
    first = np.maximum(since, takeoff - int(np.ceil(10 * LANDING_TIME / dt)))
    following = (since == takeoff) & (np.flatnonzero(flown) > 0)
    launched = launch & ~following
    needed = (touchdown - lift) / airtime + 0.5 * G * airtime
    bend, bent = _launch_bends(needed - climb, takeoff, first, launched, dt)
    pushed = np.where(launched, takeoff - 1, 0)
    before = height[pushed] + np.where(launched, bend[np.searchsorted(bent, pushed)] if bent.size else 0.0, 0.0)
    climb = np.where(launched, (lift - before - com_z[pushed]) / dt, climb)
    air_end, air_step = np.zeros(len(start)), np.zeros(len(start))
    free = ~following
    _fall(height, com_z, lift[free], climb[free], start[free], end[free], takeoff[free], dt,
          air_end, air_step, np.flatnonzero(free))
    for n in np.flatnonzero(following):
        # Down for one frame only, straight after a flight: that frame itself is the push,
        # placed so that its step launches the flight to the touchdown.
        t = takeoff[n]
        lift_n = height[t] + com_z[t]
        climb_n = (lift_n - height[t - 1] - com_z[t - 1]) / dt
        if launch[n]:
            base = lift_n - climb_n * dt
            push = ((touchdown[n] - base) / airtime[n] + 0.5 * G * airtime[n]) / (1.0 + dt / airtime[n])
            height[t] += base + push * dt - lift_n
            lift_n = base + push * dt
            climb_n = (lift_n - height[t - 1] - com_z[t - 1]) / dt
        _fall(height, com_z, np.array([lift_n]), np.array([climb_n]), start[n:n + 1], end[n:n + 1],
              takeoff[n:n + 1], dt, air_end, air_step, np.array([n]))
    landed = end < F - 1
    _absorb_landings(height, original, air_end[landed], air_step[landed], end[landed], settled[landed], dt, floor)
    if bent.size:
        height[bent] += bend
    return height


def _laid_out(count):
    """Items laid out run after run, ``count`` (K,) of them to each run: each item's run and its
    place in that run, both (count.sum(),)."""
    run = np.repeat(np.arange(len(count)), count)
    return run, np.arange(count.sum()) - np.repeat(np.cumsum(count) - count, count)


def _fall(height, com_z, lift, climb, start, end, takeoff, dt, air_end, air_step, places):
    """The flights' free falls into ``height`` (the centre of mass leaving at ``lift`` with
    vertical speed ``climb``); their value at the touchdown frame and their last step into it
    into ``air_end`` and ``air_step`` at ``places``."""
    F = len(height)
    stop = np.minimum(end + 1, F)       # the touchdown frame too, to measure the landing's offset
    count = stop - start
    flight, step = _laid_out(count)
    frames = start[flight] + step
    tau = (frames - takeoff[flight]) * dt
    air = lift[flight] + climb[flight] * tau - 0.5 * G * tau * tau - com_z[frames]
    inside = frames < end[flight]
    height[frames[inside]] = air[inside]
    last = np.cumsum(count) - 1
    air_end[places] = air[last]
    air_step[places] = air[last] - np.where(count > 1, air[last - 1], height[takeoff])


def _launch_bends(change, takeoff, first, chosen, dt):
    """The supported curve's bends over frames ``first``..``takeoff`` of the ``chosen`` flights
    (cubic Hermite, zero value and rate at the start, zero value at take-off) that make their
    take-off rates, the backward differences at ``takeoff``, grow by ``change``: (values,
    frames), the frames increasing."""
    length = np.where(chosen, takeoff - first, 0)
    single = length == 1
    many = np.flatnonzero(length >= 2)
    count = length[many] + 1
    run, step = _laid_out(count)
    flight = many[run]
    u = step / length[flight]
    amplitude = change[flight] * length[flight] * dt / (1.0 - 1.0 / length[flight]) ** 2
    frames = np.r_[first[flight] + step, takeoff[single] - 1]
    values = np.r_[amplitude * (u ** 3 - u ** 2), -(change[single] * dt)]
    order = np.argsort(frames, kind="stable")
    return values[order], frames[order]


def _absorb_landings(curve, original, air_value, air_step, touchdown, settled, dt, floor):
    """Carry each flight's value and rate at touchdown into the supported ``curve`` and let the
    difference die away (cubic Hermite), so neither position nor velocity jumps. It is gone, with
    zero rate, by frame ``settled``, so the next take-off leaves with the gait's own velocity and
    one landing's error does not feed the next flight; and sooner, a harder landing, where a
    longer one would fold a planted leg below ``floor``. Measured on the ``original`` curve."""
    length = np.minimum(settled, touchdown + int(np.ceil(10 * LANDING_TIME / dt))) - touchdown
    keep = length >= 1
    air_value, air_step, touchdown, length = air_value[keep], air_step[keep], touchdown[keep], length[keep]
    offset = air_value - original[touchdown]
    rate = (air_step - (original[touchdown + 1] - original[touchdown])) / dt
    pending = np.ones(len(touchdown), dtype=bool)
    while True:
        # Each landing at its current length: kept if short, or if no planted leg folds too far.
        count = length + 1
        landing, step = _laid_out(count)
        u = step / length[landing]
        change = (offset[landing] * (2 * u ** 3 - 3 * u ** 2 + 1)
                  + rate[landing] * length[landing] * dt * (u ** 3 - 2 * u ** 2 + u))
        frames = touchdown[landing] + step
        low = original[frames] + change < np.minimum(floor[frames], original[frames] + offset[landing])
        folds = np.zeros(len(touchdown), dtype=bool)
        np.logical_or.at(folds, landing, low)
        shorten = pending & folds & (length > 2)
        if not shorten.any():
            break
        pending &= shorten
        length = np.where(shorten, length - 1, length)
    curve[frames] += change


def _ground_track(R, paws, com, stance, weights, period, dt, start_xy, jumps):
    """Horizontal position of the body origin: no-slip steps while paws are planted, the take-off
    velocity of the centre of mass while none is. Through a jump the centre of mass's speed over
    the ground runs evenly from the approach's (its mean over the stride before) to the jump's
    own by the take-off, holds in the air, and runs back to the approach's by the jump's end; the
    planted legs follow by IK, so that neither the push nor the landing jolts the body."""
    planted = stance & before(stance)
    w = np.where(planted, np.maximum(weights, 1e-3), 0.0)
    world_paws = turn(R, paws)[..., :2]
    paw_step = np.diff(world_paws, axis=0, prepend=world_paws[:1])
    total = w.sum(axis=1)
    step = -(w[..., None] * paw_step).sum(axis=1) / np.maximum(total, 1e-12)[:, None]
    world_com = np.einsum("fab,fb->fa", R, com)[:, :2]
    com_step = np.diff(world_com, axis=0, prepend=world_com[:1])
    free = total <= 0.0
    free[0] = False
    for jump in jumps:
        first, end, air = jump.first, jump.end, jump.speed
        approach = np.arange(max(1, first - int(np.ceil(period[first] / dt))), first)
        approach = approach[~free[approach]]            # the suspensions' steps are not known yet
        mean = (step[approach] + com_step[approach]).mean(axis=0) / dt
        speed = np.linalg.norm(mean)
        # Full speed from the last frame on the ground, whose step is the take-off velocity, to
        # the first frame down again.
        last, down = int(np.ceil(jump.takeoff / dt - 1e-9)) - 1, int(np.ceil(jump.touchdown / dt - 1e-9))
        f = np.arange(first, end)
        rise = np.clip((f - first + 1) / max(last - first + 1, 1), 0.0, 1.0)
        fall = np.clip((f - down) / max(end - down, 1), 0.0, 1.0)
        along = np.where(f < down, speed + (air - speed) * rise, air + (speed - air) * fall)
        step[first:end] = along[:, None] * mean / max(speed, 1e-9) * dt - com_step[first:end]
        free[first:end] = False
    # In the air the centre of mass keeps its step at take-off (each run's frame before it is
    # on the ground, so the runs are independent).
    spans = np.array(runs(free), dtype=np.int64).reshape(-1, 2)
    count = spans[:, 1] - spans[:, 0]
    run, place = _laid_out(count)
    frames = spans[run, 0] + place
    takeoff = spans[run, 0] - 1
    step[frames] = (step[takeoff] + com_step[takeoff]) - com_step[frames]
    step[0] = 0.0
    return np.asarray(start_xy, dtype=float) + np.cumsum(step, axis=0)


def _paw_targets(world, reached, stance, progress):
    """Targets for the leg IK: planted paws where they touched down, on the ground; swinging paws
    where the body puts them (``world``; the joint angles put them at ``reached``), above the
    ground, with the lift-off correction fading out."""
    touchdown = stance & ~before(stance)
    since = last_index(touchdown)                                  # (F, 4)
    anchors = world[np.maximum(since, 0), np.arange(4)[None, :]]
    anchors[..., 2] = 0.0
    targets = np.where(stance[..., None], anchors, world)
    pinned = np.repeat(stance[..., None], 3, axis=2)

    liftoff = ~stance & before(stance)
    left = last_index(liftoff)
    has = (~stance) & (left >= 0)
    last_stance = np.maximum(left - 1, 0)
    carried = targets[last_stance, np.arange(4)[None, :]] - world[last_stance, np.arange(4)[None, :]]
    fade = np.where(has, 1.0 - smoothstep(progress / LIFTOFF_FADE), 0.0)
    swing = ~stance
    targets = np.where(swing[..., None], world + fade[..., None] * carried, targets)
    below = swing & (targets[..., 2] < 0.0)
    targets[..., 2] = np.where(below, 0.0, targets[..., 2])
    moved = np.abs(targets - reached).max(axis=2) > IK_TOLERANCE
    # A paw kept off the ground is only lifted: where it is off its path gives way to that.
    pinned |= (swing & moved & ~below)[..., None]
    pinned[..., 2] |= below
    return targets, pinned


class LegIK:
    """Damped least-squares IK on each leg's sagittal joints and one abduction, inside the rig's
    joint limits: each leg on its own, vectorised over the frames where it has a target."""

    def __init__(self, skeleton: Skeleton, compose):
        self.skeleton = skeleton
        self.compose = compose       # (bones' angles, yaw, bones) -> their local rotations
        rig = skeleton.rig
        self.joints, weights = [], []
        for k, paw in enumerate(("LF", "RF", "LH", "RH")):
            side = "L" if paw[0] == "L" else "R"
            self.joints.append([(rig.index(f"{bone}.{side}"), axis) for bone, axis, _ in LEG_JOINTS[paw[1]]])
            weights.append(np.array([weight for _, _, weight in LEG_JOINTS[paw[1]]]))
        self.roots = np.array([joints[0][0] for joints in self.joints])
        # Every bone of each leg: its root and whatever hangs from it (a wolf's toes), padded to
        # one length per leg: (4 * n,). These must stay above the ground.
        limbs = [skeleton.descendants(root).tolist() for root in self.roots]
        longest = max(len(limb) for limb in limbs)
        self.limb_bones = np.array([limb + [limb[0]] * (longest - len(limb)) for limb in limbs]).ravel()
        self.leg_bones = np.array(sorted(set().union(*limbs)))
        self.legs = [_Leg(skeleton, k, self.joints[k], weights[k], limb, self.leg_bones)
                     for k, limb in enumerate(limbs)]
        # The body bones the legs hang from: the IK poses the legs from these alone.
        self.anchor_bones = np.array(sorted(set(rig.parent[self.leg_bones]) - set(self.leg_bones)))
        # How far each leg reaches from its root: the bones from its paw up to it and the pad,
        # short of straight.
        self.reach = np.empty(4)
        for k, bone in enumerate(rig.paw_bone):
            length = np.linalg.norm(rig.paw_offset[k])
            while True:
                length += rig.length[bone]
                if bone == self.roots[k]:
                    break
                bone = rig.parent[bone]
            self.reach[k] = REACH * length

    def solve(self, angles, yaw, anchors, targets, pinned, flat=None):
        """Angles (F, J, 3) with each pinned paw coordinate moved onto its target, and their
        world matrices (F, J, 4, 4), of the legs and the anchors only (the rest is NaN: the IK
        never moves it). ``anchors`` (F, A, 4, 4) are the world matrices of
        :attr:`anchor_bones`. Where ``flat`` (F, 4) holds, the leg's digits may roll onto their
        toes (heel-off) but not tip back past lying flat, which would put the joint behind them
        below the ground."""
        angles = angles.copy()
        flat = np.zeros(pinned.shape[:2], dtype=bool) if flat is None else flat
        legs = self.leg_bones
        posed = np.full(angles.shape[:2] + (4, 4), np.nan)
        posed[:, self.anchor_bones] = anchors
        posed[:, legs, 3] = (0.0, 0.0, 0.0, 1.0)
        local = self.skeleton.local(self.compose(angles[:, legs], yaw, legs), legs)
        self.skeleton.place(posed, local, legs)
        # The legs hang from a body that the IK does not move: each one is solved on its own,
        # on the frames where anything is pinned, as if all four were solved at once.
        anywhere = pinned.any(axis=(1, 2))
        for k, leg in enumerate(self.legs):
            rows = np.flatnonzero(pinned[:, k].any(axis=1) | (flat[:, k] & anywhere))
            if rows.size:
                self._solve_leg(leg, angles, local, posed, rows, targets[:, k], pinned[:, k], flat[:, k])
        return angles, posed

    def _solve_leg(self, leg, angles, local, posed, rows, targets, pinned, flat):
        """One leg's IK at frames ``rows``, from the legs' transforms ``local`` (F, L, 3, 4) at
        ``angles``: ``angles`` and ``posed`` updated in place."""
        world = posed[rows[:, None], leg.chain.columns]                          # (F, 1 + n, 4, 4)
        for iteration in range(IK_ITERATIONS + 1):
            if not rows.size:
                break
            if iteration:
                leg.chain.pose(world, leg.local(turns, own))
            if iteration == IK_ITERATIONS:
                posed[rows[:, None], leg.chain.bones] = world[:, 1:]
                angles[rows[:, None], leg.joint_bones, leg.joint_axes] = own[:, leg.joint_positions, leg.joint_axes]
                break
            paw = world[:, leg.paw]
            paws = paw[:, :3, :3] @ leg.paw_local + paw[:, :3, 3]
            digits = paw[:, :3, 1]
            tipped = np.where(flat[rows], np.maximum(digits[:, 2] - leg.digits_rest_z, 0.0), 0.0)
            error = np.concatenate([np.where(pinned[rows], targets[rows] - paws, 0.0),
                                    (-tipped * leg.digits_length)[:, None]], axis=1)      # (F, 4)
            live = np.abs(error).max(axis=1) >= IK_TOLERANCE
            # Rows already on target drop out, so the hard ones can take more iterations cheaply.
            if not iteration:
                rows, world, paws, digits, error = rows[live], world[live], paws[live], digits[live], error[live]
                own = angles[rows[:, None], leg.chain.bones]                      # (F, n, 3)
                turns = leg.turns(local[rows[:, None], leg.among_legs], own)
            elif not live.all():
                done = rows[~live]
                posed[done[:, None], leg.chain.bones] = world[~live, 1:]
                angles[done[:, None], leg.joint_bones, leg.joint_axes] = own[~live][:, leg.joint_positions, leg.joint_axes]
                rows, own, world, paws, digits, error = rows[live], own[live], world[live], paws[live], digits[live], error[live]
                turns = [turns[0][live], turns[1][:, live], turns[2][live], turns[3][live]]
            # The root's Euler z axis sits outside its x and y turns: world @ R^T @ e_z, R's last row.
            x, y = own[:, 0, 0], own[:, 0, 1]
            last_row = np.stack([-np.sin(y), np.sin(x) * np.cos(y), np.cos(x) * np.cos(y)], axis=-1)
            direction = world[..., :3, 0][:, leg.joint_entries]                      # (F, n, 3)
            direction[:, 0] = np.einsum("fab,fb->fa", world[:, leg.joint_entries[0], :3, :3], last_row)
            moved = _cross(direction, paws[:, None] - world[..., :3, 3][:, leg.joint_entries])
            turned = _cross(direction, np.broadcast_to(digits[:, None], direction.shape))[..., 2]
            jac = np.concatenate([np.swapaxes(moved, -1, -2), (turned * leg.digits_length)[:, None]], axis=1)
            current = own[:, leg.joint_positions, leg.joint_axes]                    # (F, n)
            weights = np.broadcast_to(leg.weights, current.shape).copy()
            for _ in range(2):
                # A joint held at its limit that the step would push further sits this step out.
                delta = self._step(jac, weights, error)
                stuck = ((current >= leg.high - 1e-12) & (delta > 0)) | ((current <= leg.low + 1e-12) & (delta < 0))
                if not stuck.any():
                    break
                weights[stuck] = 0.0
            own[:, leg.joint_positions, leg.joint_axes] = np.clip(current + delta, leg.low, leg.high)

    @staticmethod
    def _step(jac, weights, error):
        """Damped least-squares joint steps (..., n) for errors (..., m), joints weighted."""
        weighted = jac * weights[..., None, :]
        jj = weighted @ np.swapaxes(jac, -1, -2) + IK_DAMPING ** 2 * np.eye(jac.shape[-2])
        return np.einsum("...an,...a->...n", weighted, np.linalg.solve(jj, error[..., None])[..., 0])


class _Leg:
    """One leg as the IK solves it: its bones as a chain below the body bone it hangs from, its
    IK joints (the root's z axis, then x axes) and its paw."""

    def __init__(self, skeleton: Skeleton, k: int, joints, weights, bones, legs):
        rig = skeleton.rig
        if joints[0][1] != 2 or any(axis != 0 for _, axis in joints[1:]):
            raise ValueError("a leg's IK joints must be its root's z axis, then x axes")
        self.chain = skeleton.chain(bones)
        self.among_legs = np.searchsorted(legs, self.chain.bones)     # the chain's bones among all the legs'
        self.root = joints[0][0]
        if self.chain.bones[0] != self.root:
            raise ValueError("a leg's root must come first among its bones")
        self.joint_bones = np.array([bone for bone, _ in joints])
        self.joint_axes = np.array([axis for _, axis in joints])
        self.joint_entries = np.array([self.chain.entry[bone] for bone, _ in joints])
        self.joint_positions = self.joint_entries - 1                    # among the chain's bones
        # Below the root, the bones that the IK bends about their x axes (a slice when they
        # follow one another, as in a chain, for views rather than copies).
        bending = np.unique(self.joint_positions[self.joint_positions > 0])
        contiguous = bending.size and np.array_equal(bending, np.arange(bending[0], bending[-1] + 1))
        self.bending = slice(int(bending[0]), int(bending[-1]) + 1) if contiguous else bending
        self.weights = weights
        self.low = rig.limits[self.joint_bones, self.joint_axes, 0]
        self.high = rig.limits[self.joint_bones, self.joint_axes, 1]
        self.paw = self.chain.entry[int(rig.paw_bone[k])]
        self.paw_local = skeleton.paw_local[k]
        self.digits_length = rig.length[rig.paw_bone[k]]
        self.digits_rest_z = skeleton.rest[rig.paw_bone[k], 2, 1]

    def turns(self, local, angles):
        """What of the chain's transforms relative to their parents, ``local`` (F, n, 3, 4) at
        its bones' ``angles`` (F, n, 3), the IK leaves alone: a bone's rotation is its rest
        turn, its twist and Rz Ry Rx, and the IK turns the root about z and x and the bones
        below about x. ``[the root's rest turn and twist (F, 3, 3), its cos y and sin y (2, F),
        the bending bones' rest turns, twists and Rz Ry (F, m, 3, 3), local]``: the columns
        mixed back by those turns."""
        cx, sx = np.cos(angles[..., 0, None]), np.sin(angles[..., 0, None])
        # L = A Rx(x), so A = L Rx(x)^T: columns 1 and 2 mixed back.
        unbent = local[..., :3].copy()
        unbent[..., 1] = cx * local[..., 1] - sx * local[..., 2]
        unbent[..., 2] = sx * local[..., 1] + cx * local[..., 2]
        # And the root's M = B Rz Ry, back through Ry, then Rz.
        cy, sy = np.cos(angles[:, 0, 1, None]), np.sin(angles[:, 0, 1, None])
        cz, sz = np.cos(angles[:, 0, 2, None]), np.sin(angles[:, 0, 2, None])
        m = unbent[:, 0]
        m0, m2 = cy * m[..., 0] + sy * m[..., 2], cy * m[..., 2] - sy * m[..., 0]
        root = np.empty_like(m)
        root[..., 0], root[..., 1], root[..., 2] = cz * m0 - sz * m[..., 1], sz * m0 + cz * m[..., 1], m2
        return [root, np.stack([cy[:, 0], sy[:, 0]]), unbent[:, self.bending], local]

    def local(self, turns, angles):
        """The chain's transforms relative to their parents (F, n, 3, 4) at ``angles``, from
        :meth:`turns`: only the IK's own turns are made, each a mix of two columns."""
        root, (cy, sy), bending, local = turns
        x, z = angles[:, 0, 0, None], angles[:, 0, 2, None]
        cx, sx, cz, sz = np.cos(x), np.sin(x), np.cos(z), np.sin(z)
        b0, b1 = root[..., 0], root[..., 1]
        m0, m1, m2 = cz * b0 + sz * b1, cz * b1 - sz * b0, root[..., 2]                 # @ Rz
        n0, n2 = cy[:, None] * m0 - sy[:, None] * m2, sy[:, None] * m0 + cy[:, None] * m2   # @ Ry
        out = local[:, 0]
        out[..., 0], out[..., 1], out[..., 2] = n0, cx * m1 + sx * n2, cx * n2 - sx * m1    # @ Rx
        x = angles[:, self.bending, 0, None]
        c, s = np.cos(x), np.sin(x)
        # (Column 0 is A's own: Rx leaves it.) Written through the columns-first view, so that
        # the column and an array of bending bones index side by side and keep their place.
        columns = np.moveaxis(local, -1, 1)
        columns[:, 1, self.bending] = c * bending[..., 1] + s * bending[..., 2]
        columns[:, 2, self.bending] = c * bending[..., 2] - s * bending[..., 1]
        return local


def _cross(a, b):
    """Cross products of (..., 3) rows: np.cross's axis handling costs more than the product here."""
    out = np.empty_like(a)
    out[..., 0] = a[..., 1] * b[..., 2] - a[..., 2] * b[..., 1]
    out[..., 1] = a[..., 2] * b[..., 0] - a[..., 0] * b[..., 2]
    out[..., 2] = a[..., 0] * b[..., 1] - a[..., 1] * b[..., 0]
    return out
