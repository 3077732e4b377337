"""Pure functions behind the fault injectors (no Drake systems; each is tested on its own).

Times in seconds, positions in metres, forces in newtons. A fault's window is
``[t0 + start, t0 + start + duration)`` (see :mod:`drake_fold.config.faults`); ``t0`` is NaN
until the fault's trigger has fired.
"""

from __future__ import annotations

import dataclasses
import math

import numpy as np

from drake_fold.kinect_bodies import (
    NUM_JOINTS,
    Body,
    BodyFrame,
    HandState,
    JointType,
    TrackingState,
)

#: Right-hand joints moved together by a tracker spike (the Kinect's spikes move the hand).
HAND_JOINTS = (int(JointType.WristRight), int(JointType.HandRight), int(JointType.HandTipRight),
               int(JointType.ThumbRight))
#: ``body_id`` of the injected bystander (the simulated Kinect uses 0..2).
WALKER_ID = 5


def window(t0: float, start: float, duration: float) -> tuple[float, float]:
    """The fault window [begin, end) [s] (NaN, NaN before the trigger)."""
    if not math.isfinite(t0):
        return math.nan, math.nan
    return t0 + start, t0 + start + duration


def in_window(t: float, t0: float, start: float, duration: float) -> bool:
    """True when time ``t`` [s] lies in the fault window."""
    begin, end = window(t0, start, duration)
    return bool(math.isfinite(begin) and begin <= t < end)


def frame_rng(seed: int, timestamp: float) -> np.random.Generator:
    """Random stream of one body frame: the same frame always draws the same numbers."""
    return np.random.default_rng([int(seed), int(round(float(timestamp) * 1e6)) & 0x7FFFFFFF])


def corrupt_joints(values: np.ndarray, t: float, begin: float, end: float,
                   inf_only: bool = False) -> np.ndarray:
    """Joint vector read during a ``joint_nan`` window: NaN for the first half, then ±inf
    (alternating by joint); ``inf_only``: ±inf for the whole window.

    Outside ``[begin, end)`` the values pass unchanged.
    """
    v = np.asarray(values, dtype=float)
    if not (math.isfinite(begin) and begin <= t < end):
        return v.copy()
    if not inf_only and t < 0.5 * (begin + end):
        return np.full_like(v, np.nan)
    return np.where(np.arange(v.size) % 2 == 0, np.inf, -np.inf).astype(float)


def ft_spike(wrench: np.ndarray, active: bool, force: float, axis: int = 2) -> np.ndarray:
    """Wrench with ``force`` [N or N·m] added on sensor ``axis`` (default z) while ``active``."""
    w = np.asarray(wrench, dtype=float).copy()
    if active:
        w[axis] += force
    return w


def ft_level(wrench: np.ndarray, active: bool, value: float, axis: int) -> np.ndarray:
    """Wrench whose ``axis`` reads ``value`` [N or N·m] while ``active`` (others unchanged)."""
    w = np.asarray(wrench, dtype=float).copy()
    if active:
        w[axis] = value
    return w


def nth_lift_update(t0: float, count: float, holding_since: float, released_since: float,
                    t: float, holding: bool, nth: int, settle: float = 0.5
                    ) -> tuple[float, float, float, float]:
    """One update of the fold-``nth`` trigger: (t0, lifts counted, holding since, released
    since) [s].

    A lift counts when the robot starts holding its corner lifted after at least ``settle``
    [s] without since its last release, or for the first time (so a grasp that flickers within
    a fold counts once); ``t0`` is the time of the ``nth`` lift (NaN before). A trigger that
    starts mid-run (a branch run's, :mod:`drake_fold.branching`) counts the next lift as one
    from t = 0 would.
    """
    if math.isfinite(t0):
        return t0, count, holding_since, released_since
    if holding:
        if not math.isfinite(holding_since):
            holding_since = t
            if not math.isfinite(released_since) or t - released_since >= settle:
                count += 1
                if count >= nth:
                    t0 = t
        released_since = math.nan
    else:
        if math.isfinite(holding_since):
            released_since = t
        holding_since = math.nan
    return t0, count, holding_since, released_since


def drift_bias(t: float, begin: float, end: float, rate: float) -> float:
    """Bias [N] of a sensor drifting at ``rate`` [N/s] from ``begin``; it keeps its last value
    after ``end`` (a drifted sensor does not heal by itself)."""
    if not (math.isfinite(begin) and t >= begin):
        return 0.0
    return rate * (min(t, end) - begin)


def ft_drift(wrench: np.ndarray, bias_x: float) -> np.ndarray:
    """Wrench with ``bias_x`` [N] added along sensor x."""
    w = np.asarray(wrench, dtype=float).copy()
    w[0] += bias_x
    return w


def slip_latch(latched: bool, fired: bool, t: float, begin: float, end: float,
               gripper_closed: bool) -> tuple[bool, bool]:
    """Gripper-slip latch: (latched, fired) after one update.

    The slip fires once, at the first update in the window; from then the grasp holds nothing
    until the controller opens the gripper (``gripper_closed`` false), which ends the slip.
    """
    if not fired and math.isfinite(begin) and begin <= t < end:
        return True, True
    if latched and not gripper_closed:
        return False, fired
    return latched, fired


def spike_frame(frame: BodyFrame, magnitude: float, rate: float, seed: int,
                skip_ids: tuple = (WALKER_ID,)) -> BodyFrame:
    """The frame with every body's right hand jumped by ``magnitude`` [m] (camera frame), on
    this frame with probability ``rate``; a random direction per frame."""
    rng = frame_rng(seed, frame.timestamp)
    if rng.random() >= rate:
        return frame
    d = rng.normal(size=3)
    d *= magnitude / max(float(np.linalg.norm(d)), 1e-12)
    bodies = []
    for b in frame.bodies:
        if b.body_id in skip_ids:
            bodies.append(b)
            continue
        p = b.positions.copy()
        p[list(HAND_JOINTS)] += d
        bodies.append(dataclasses.replace(b, positions=p))
    return BodyFrame(timestamp=frame.timestamp, bodies=bodies)


def drop_hand_frame(frame: BodyFrame, rate: float, seed: int,
                    skip_ids: tuple = (WALKER_ID,)) -> BodyFrame:
    """The frame with every body's right hand untracked (NaN, NotTracked) on exactly the frames
    :func:`spike_frame` with this ``rate`` and ``seed`` would jump: the spike's frames carrying
    no hand measurement, which is what a perfect outlier rejector makes of them."""
    if frame_rng(seed, frame.timestamp).random() >= rate:
        return frame
    bodies = []
    for b in frame.bodies:
        if b.body_id in skip_ids:
            bodies.append(b)
            continue
        p, tracking = b.positions.copy(), b.tracking.copy()
        p[list(HAND_JOINTS)] = np.nan
        tracking[list(HAND_JOINTS)] = int(TrackingState.NotTracked)
        bodies.append(dataclasses.replace(b, positions=p, tracking=tracking))
    return BodyFrame(timestamp=frame.timestamp, bodies=bodies)


def flip_state(state: int) -> int:
    """Open ↔ Closed (other states unchanged)."""
    if state == HandState.Open:
        return int(HandState.Closed)
    if state == HandState.Closed:
        return int(HandState.Open)
    return int(state)


def flip_frame(frame: BodyFrame, rate: float, seed: int) -> BodyFrame:
    """The frame with each body's right hand state flipped with probability ``rate``."""
    rng = frame_rng(seed, frame.timestamp)
    bodies = []
    for b in frame.bodies:
        if rng.random() < rate:
            b = dataclasses.replace(b, hand_right=flip_state(b.hand_right))
        bodies.append(b)
    return BodyFrame(timestamp=frame.timestamp, bodies=bodies)


def walker_feet_W(t: float, begin: float, speed: float, start_W: np.ndarray,
                  goal_W: np.ndarray) -> np.ndarray:
    """Feet of a bystander walking from ``start_W`` to ``goal_W`` at ``speed`` [m/s] from
    ``begin`` [s], then standing there."""
    start_W, goal_W = np.asarray(start_W, float), np.asarray(goal_W, float)
    d = goal_W - start_W
    length = float(np.linalg.norm(d))
    s = min(1.0, max(0.0, (t - begin) * speed / max(length, 1e-9)))
    return start_W + s * d


def add_walker(frame: BodyFrame, p_C: np.ndarray) -> BodyFrame:
    """The frame with the bystander's joints ``p_C`` (25×3, camera frame) as the FIRST body
    (the worst case for a tracker that takes the first body), tracked, hands open."""
    walker = Body(body_id=WALKER_ID, positions=np.asarray(p_C, float).reshape(NUM_JOINTS, 3),
                  tracking=np.full(NUM_JOINTS, 2), hand_left=int(HandState.Open),
                  hand_right=int(HandState.Open))
    others = [b for b in frame.bodies if b.body_id != WALKER_ID]
    return BodyFrame(timestamp=frame.timestamp, bodies=[walker, *others])


@dataclasses.dataclass(frozen=True)
class DeliveryState:
    """Frames of a delivery fault (dropout, reorder): what is on the port and what is due.

    Attributes:
        out: the frame on the output port (None before the first frame).
        queue: frames to put on the port at the next updates, one per update.
        held: a frame held back to be delivered after its successor (a swap).
        previous: the last incoming frame (for duplicates).
        last_in: timestamp of the last incoming frame [s].
    """

    out: BodyFrame | None = None
    queue: tuple = ()
    held: BodyFrame | None = None
    previous: BodyFrame | None = None
    last_in: float = -math.inf

    def __deepcopy__(self, memo) -> DeliveryState:  # immutable: replaced, never mutated
        return self


def delivery_update(s: DeliveryState, incoming: BodyFrame, kind: str, active: bool,
                    u: float, rate: float) -> DeliveryState:
    """One update of a delivery fault (``kind`` ``kinect_dropout`` or ``kinect_reorder``).

    Args:
        s: state before the update.
        incoming: the sensor's newest frame.
        active: the fault window is open.
        u: a uniform draw in [0, 1) for this incoming frame.
        rate: probability that a frame is reordered (half swaps, half duplicates).

    Outside the window every new frame is delivered at the next update. In a dropout window
    new frames are discarded (the last one stays on the port, as an LCM subscriber keeps its
    last message). In a reorder window a frame is, with probability ``rate / 2``, held back and
    delivered after its successor (the timestamps go backwards), or, with ``rate / 2``,
    delivered followed by the previous frame again (a duplicate of an older frame).
    """
    queue, held, previous = list(s.queue), s.held, s.previous
    new = incoming is not None and incoming.timestamp != s.last_in
    if new:
        if active and kind == "kinect_dropout":
            pass
        elif active and kind == "kinect_reorder" and u < rate:
            if u < 0.5 * rate and held is None:
                held = incoming
            elif held is None:
                queue += [incoming] if previous is None else [incoming, previous]
            else:
                queue += [incoming, held]
                held = None
        else:
            queue.append(incoming)
            if held is not None:
                queue.append(held)
                held = None
        previous = incoming
    if not active and held is not None:
        queue.append(held)
        held = None
    out = s.out
    if queue:
        out = queue.pop(0)
    return DeliveryState(out=out, queue=tuple(queue), held=held, previous=previous,
                         last_in=incoming.timestamp if new else s.last_in)
