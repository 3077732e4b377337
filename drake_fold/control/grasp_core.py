"""The paper's corner grasp as a pure step function (no Drake systems).

Geometry (top view): the gripper meets the corner along the corner's bisector (45° to both edges
of a rectangular cloth), the fixed finger (finger 3, the thumb, at −x of the grasp frame) towards
the corner, the rotating fingers 1 and 2 (at +x) over the cloth, their flexing plane along the
45° line (preshape 0). The grasp frame's z points down (−W z); its x axis is the inward bisector.

Steps (:class:`GraspStep`), with the original's finger values (seed-system-facts.md §6.3):

0. PRESHAPE — at the approach height, rotating fingers down (π/2), wait ``settle_time`` and
   average the force as the no-contact baseline;
1. DESCEND — lower at ``descend_speed`` until contact is felt: a force step ≥
   ``contact_force_step`` (the original: 0.6 N) on the ``contact_force_step`` input or as a
   change of the force from the baseline; a floor ``max_overtravel`` below the expected touch
   height bounds the travel (reaching it without contact fails: "no contact within travel");
2. PRESS — hold ``press_depth`` below the contact height: the rotating fingers pin the cloth;
3. LIFT_CORNER — the fixed finger closes (1.85 rad), slides under the corner and lifts it;
4. CENTRE — preshape 0.9 rad: the rotating fingers centre the corner;
5. PINCH — (2.25, 2.25, 2.0) rad;
6. RAISE — up to ``lift_check_height`` above contact;
7. CHECK_LOAD — the mean vertical load change over ``lift_check_time`` must reach
   ``min_lift_force`` (else "corner not lifted"); a gripper that reports tactile contact
   flags decides instead (contact at the end of the check, else "corner not held");
8. DONE, 9. FAILED (``failure`` says why; the task manager retries once).
"""

from __future__ import annotations

import dataclasses
import math
from enum import IntEnum

import numpy as np

from drake_fold.config.task import GraspConfig
from drake_fold.numerics import vec
from drake_fold.numerics.frozen import replace

#: Reflex One presets [f1, f2, f3, preshape1, preshape2] [rad] (the original's shell helpers).
GRIPPER_OPEN = np.zeros(5)
GRIPPER_CLOSE = np.array([3.4, 3.4, 3.4, 0.0, 0.0])
GRIPPER_GRASP = np.array([1.9, 1.9, 1.9, 0.5, 0.5])


class GraspStep(IntEnum):
    """Grasp sequence steps."""

    PRESHAPE = 0
    DESCEND = 1
    PRESS = 2
    LIFT_CORNER = 3
    CENTRE = 4
    PINCH = 5
    RAISE = 6
    CHECK_LOAD = 7
    DONE = 8
    FAILED = 9


def corner_bisector_W(corner_W: np.ndarray, prev_W: np.ndarray, next_W: np.ndarray) -> np.ndarray:
    """Unit vector in the table plane from the corner into the cloth, halving the corner angle."""
    c = np.asarray(corner_W, dtype=float)[:2]
    a = np.asarray(prev_W, dtype=float)[:2] - c
    b = np.asarray(next_W, dtype=float)[:2] - c
    d = a / np.linalg.norm(a) + b / np.linalg.norm(b)
    if np.linalg.norm(d) < 1e-9:
        raise ValueError("straight corner: no inward bisector")
    d = d / np.linalg.norm(d)
    return np.array([d[0], d[1], 0.0])


def grasp_yaw(inward_W: np.ndarray) -> float:
    """Yaw of the grasp frame about W z [rad]: its x axis along the inward bisector."""
    return float(math.atan2(inward_W[1], inward_W[0]))


def down_quaternion_wxyz(yaw: float) -> np.ndarray:
    """Quaternion (w, x, y, z) of R = Rz(yaw)·Rx(π): z down, x at ``yaw`` in the table plane."""
    return np.array([0.0, math.cos(0.5 * yaw), math.sin(0.5 * yaw), 0.0])


def quat_multiply(a, b) -> np.ndarray:
    """Hamilton product a ⊗ b of quaternions (w, x, y, z): rotation b, then a."""
    aw, ax, ay, az = (float(v) for v in a)
    bw, bx, by, bz = (float(v) for v in b)
    return np.array([aw * bw - ax * bx - ay * by - az * bz,
                     aw * bx + ax * bw + ay * bz - az * by,
                     aw * by - ax * bz + ay * bw + az * bx,
                     aw * bz + ax * by - ay * bx + az * bw])


def grasp_point_W(corner_W: np.ndarray, inward_W: np.ndarray, cfg: GraspConfig) -> np.ndarray:
    """Where the grasp point pinches: ``corner_inset`` inside the corner, at the cloth's height."""
    return np.asarray(corner_W, dtype=float) + cfg.corner_inset * np.asarray(inward_W, dtype=float)


def approach_height_W(grasp_W: np.ndarray, cfg: GraspConfig) -> float:
    """Height of the grasp point before the descent [m]."""
    return float(grasp_W[2]) + cfg.touch_height + cfg.approach_height


def travel_height_W(grasp_W: np.ndarray, cfg: GraspConfig) -> float:
    """Height of the grasp point while travelling to a corner [m]: ``travel_clearance`` above
    it (at least the approach height)."""
    return max(float(grasp_W[2]) + cfg.travel_clearance, approach_height_W(grasp_W, cfg))


def approach_waypoints(ee_W: np.ndarray, grasp_W: np.ndarray, cfg: GraspConfig) -> np.ndarray:
    """(3, 3) waypoints to the pre-grasp point: to travel height where the gripper is, over
    the corner at travel height, down to the pre-grasp point.

    The travel height is :func:`travel_height_W` whatever the gripper's height now: a corner at
    the edge of the workspace may be out of reach higher up (the reach check tests this pose).
    """
    travel_z = travel_height_W(grasp_W, cfg)
    return np.array([[ee_W[0], ee_W[1], travel_z],
                     [grasp_W[0], grasp_W[1], travel_z],
                     [grasp_W[0], grasp_W[1], approach_height_W(grasp_W, cfg)]])


def ramp_toward(current: np.ndarray, goal: np.ndarray, max_step: float) -> np.ndarray:
    """Move ``current`` towards ``goal`` by at most ``max_step`` (Euclidean) [m]."""
    current, goal = np.asarray(current, dtype=float), np.asarray(goal, dtype=float)
    d = goal - current
    n = float(np.linalg.norm(d))
    return goal.copy() if n <= max_step else current + d * (max_step / n)


@dataclasses.dataclass(frozen=True)
class GraspState:
    """One grasp attempt (times [s], positions in W [m], forces in W [N])."""

    step: int
    since: float
    grasp_W: tuple[float, float, float]
    target_W: tuple[float, float, float]
    contact_z: float = math.nan
    floor_since: float = math.nan
    force_sum: tuple[float, float, float] = (0.0, 0.0, 0.0)
    force_n: int = 0
    baseline_W: tuple[float, float, float] = (math.nan, math.nan, math.nan)
    load: float = math.nan
    failure: str = ""

    @property
    def finished(self) -> bool:
        return self.step in (GraspStep.DONE, GraspStep.FAILED)


def grasp_begin(t: float, grasp_W: np.ndarray, cfg: GraspConfig) -> GraspState:
    """A new attempt at the pre-grasp point above ``grasp_W`` (see :func:`grasp_point_W`)."""
    g = tuple(float(x) for x in grasp_W)
    target = (g[0], g[1], approach_height_W(np.asarray(g), cfg))
    return GraspState(GraspStep.PRESHAPE, t, g, target)


def _goto(s: GraspState, step: GraspStep, t: float, **kw) -> GraspState:
    return replace(s, step=int(step), since=t, **kw)


def _fail(s: GraspState, t: float, why: str) -> GraspState:
    return _goto(s, GraspStep.FAILED, t, failure=why)


def grasp_update(s: GraspState, t: float, dt: float, ee_W: np.ndarray, force_W: np.ndarray,
                 contact_step: float, cfg: GraspConfig,
                 finger_contact: np.ndarray | None = None) -> GraspState:
    """Advance the grasp by one tick of length dt [s] with the measured ee position and force.

    ``finger_contact`` ([f1, f2, f3] tactile flags, > 0.5 = contact; None or NaN: not
    reported): with ``contact_grasp_check`` and flags reported, the load check's verdict is
    the fingers' — held when any finger touches the corner at the end of the check — since a
    light corner that the person already pulls sideways can lift less than
    ``min_lift_force``; without flags the load decides.
    """
    if s.finished:
        return s
    ee = np.asarray(ee_W, dtype=float)
    f = np.asarray(force_W, dtype=float)
    if not (vec.all_finite(ee) and vec.all_finite(f)):
        return _fail(s, t, "end-effector position or F/T force not finite")
    target = np.asarray(s.target_W)
    reached = float(np.linalg.norm(ee - target)) <= cfg.reach_tolerance
    elapsed = t - s.since
    step = GraspStep(s.step)
    if step == GraspStep.PRESHAPE:
        acc = replace(s, force_sum=tuple(np.add(s.force_sum, f)), force_n=s.force_n + 1)
        if elapsed >= cfg.settle_time and reached:
            base = tuple(np.asarray(acc.force_sum) / acc.force_n)
            return _goto(acc, GraspStep.DESCEND, t, baseline_W=base, force_sum=(0.0, 0.0, 0.0),
                         force_n=0)
        return acc
    if step == GraspStep.DESCEND:
        step_ok = math.isfinite(contact_step) and abs(contact_step) >= cfg.contact_force_step
        change = float(np.linalg.norm(f - np.asarray(s.baseline_W)))
        if step_ok or change >= cfg.contact_force_step:
            cz = float(ee[2])
            return _goto(s, GraspStep.PRESS, t, contact_z=cz,
                         target_W=(target[0], target[1], cz - cfg.press_depth))
        floor = s.grasp_W[2] + cfg.touch_height - cfg.max_overtravel
        z = max(floor, target[2] - cfg.descend_speed * dt)
        floor_since = s.floor_since
        if z <= floor and not math.isfinite(floor_since):
            floor_since = t
        if math.isfinite(floor_since) and t - floor_since >= 1.0:
            return _fail(s, t, f"no contact within travel (down to z = {floor:.3f} m)")
        return replace(s, target_W=(target[0], target[1], z), floor_since=floor_since)
    durations = {GraspStep.PRESS: cfg.press_time, GraspStep.LIFT_CORNER: cfg.lift_time,
                 GraspStep.CENTRE: cfg.centre_time, GraspStep.PINCH: cfg.pinch_time}
    if step in durations:
        return _goto(s, GraspStep(step + 1), t) if elapsed >= durations[step] else s
    if step == GraspStep.RAISE:
        goal = np.array([target[0], target[1], s.contact_z + cfg.lift_check_height])
        new_target = ramp_toward(target, goal, cfg.travel_speed * dt)
        if np.allclose(new_target, goal) and float(np.linalg.norm(ee - goal)) <= cfg.reach_tolerance:
            return _goto(s, GraspStep.CHECK_LOAD, t, target_W=tuple(goal), force_sum=(0.0, 0.0, 0.0),
                         force_n=0)
        if elapsed > cfg.raise_timeout:
            return _fail(s, t, "raise after the pinch not reached")
        return replace(s, target_W=tuple(new_target))
    if step == GraspStep.CHECK_LOAD:
        acc = replace(s, force_sum=tuple(np.add(s.force_sum, f)), force_n=s.force_n + 1)
        if elapsed < cfg.lift_check_time:
            return acc
        load = abs(acc.force_sum[2] / acc.force_n - s.baseline_W[2])
        c = None if finger_contact is None else np.asarray(finger_contact, dtype=float)
        if cfg.contact_grasp_check and c is not None and vec.all_finite(c):
            if not np.any(c > 0.5):
                return _fail(replace(acc, load=load), t,
                             f"corner not held: no finger contact (load {load:.3f} N)")
            return _goto(acc, GraspStep.DONE, t, load=load)
        if cfg.min_lift_force > 0.0 and load < cfg.min_lift_force:
            return _fail(replace(acc, load=load), t,
                         f"corner not lifted: load {load:.3f} N < {cfg.min_lift_force} N")
        return _goto(acc, GraspStep.DONE, t, load=load)
    return s


def grasp_gripper_command(s: GraspState, cfg: GraspConfig) -> np.ndarray:
    """Gripper command [f1, f2, f3, preshape1, preshape2] [rad] for the current step."""
    step = GraspStep(s.step)
    fd, lift, cp = cfg.finger_down, cfg.lift_finger, cfg.centre_preshape
    if step <= GraspStep.PRESS:
        return np.array([fd, fd, 0.0, 0.0, 0.0])
    if step == GraspStep.LIFT_CORNER:
        return np.array([fd, fd, lift, 0.0, 0.0])
    if step == GraspStep.CENTRE:
        return np.array([fd, fd, lift, cp, cp])
    if step == GraspStep.FAILED:
        return GRIPPER_OPEN.copy()
    return pinch_command(cfg)


def pinch_command(cfg: GraspConfig) -> np.ndarray:
    """The held-corner command [rad]: the pinch with the centring preshape."""
    return np.array([*cfg.pinch, cfg.centre_preshape, cfg.centre_preshape], dtype=float)


@dataclasses.dataclass(frozen=True)
class SlipMonitor:
    """Non-overlapping windows of the held load while the held corner is in the air."""

    since: float = math.nan
    load_sum: tuple = (0.0, 0.0, 0.0)  # sum of (f − baseline) samples [N]
    along_sum: float = 0.0  # sum of the load along the pull [N]
    n: int = 0
    armed: bool = False  # a window of this fold carried at least slip_arm_force

    def restart(self) -> SlipMonitor:
        """An empty window (the fold's ``armed`` kept)."""
        return SlipMonitor(armed=self.armed)


def pull_direction_W(toward_W: np.ndarray | None) -> np.ndarray | None:
    """Unit vector along which a held corner pulls the gripper, or None if unknown.

    The held edge runs from the gripper to the person's hand and sags under its weight, so the
    cloth pulls the grasp towards the hand in the table plane and down: the direction halfway
    between the horizontal unit vector ``toward_W`` (gripper → hand) and −W z.
    """
    if toward_W is None:
        return None
    d = np.array([float(toward_W[0]), float(toward_W[1]), 0.0])
    n = float(np.linalg.norm(d))
    if not (math.isfinite(n) and n > 1e-6):
        return None
    u = d / n + np.array([0.0, 0.0, -1.0])
    return u / float(np.linalg.norm(u))


def _window_load(m: SlipMonitor, along: bool) -> float:
    if along:
        return m.along_sum / m.n
    return float(np.linalg.norm(m.load_sum)) / m.n


def update_slip(m: SlipMonitor, t: float, force_W: np.ndarray, baseline_W: np.ndarray,
                height_above_cloth: float, cfg: GraspConfig,
                toward_hand_W: np.ndarray | None = None, fold_progress: float = 0.0
                ) -> tuple[SlipMonitor, bool, float]:
    """One sample of the slip test; returns (monitor, slipped, window mean load [N] or nan).

    Only samples taken ``slip_min_height`` above the cloth count. A window of ``slip_time``
    whose mean load is below ``slip_force`` means the corner slipped out. The load is the
    window mean of ``force_W − baseline_W`` projected on the pull direction
    (:func:`pull_direction_W` of ``toward_hand_W``, the gripper → hand vector): a held corner
    pulls towards the hand and down, while what is left of the tool's inertia and of the
    offsets once the corner is gone points anywhere, with a mean of either sign. Without a
    direction (hand not tracked) the magnitude of the window mean vector is used.

    ``fold_progress`` [-] is how far the hand is on its way to its end corner; beyond
    ``slip_max_progress`` the cloth is being laid down and goes slack, so nothing is tested
    and the window restarts.

    A slip is a held load that vanished: a low window counts only once the grasp's load
    check (downwards) or a window of this fold carried at least ``slip_arm_force``
    (``armed``). A controller whose force reading never shows the held corner's pull (the
    ``original`` preset's slow seed filter reads a constant 0.39 N against the pull) is
    therefore never told its corner fell.
    """
    if not fold_progress <= cfg.slip_max_progress:
        return m.restart(), False, math.nan
    f = np.asarray(force_W, dtype=float)
    u = pull_direction_W(toward_hand_W)
    low = height_above_cloth < cfg.slip_min_height
    if not cfg.slip_test or low or not vec.all_finite(f):
        # A window cut short (the corner dipping under slip_min_height) is not judged: the
        # lay-down, where a short fold's corner comes down, is outside the carry window
        # already, and early in the fold a part window reads the cloth being picked up.
        return m.restart(), False, math.nan
    since = m.since if math.isfinite(m.since) else t
    load = f - np.asarray(baseline_W, dtype=float)
    total = np.add(m.load_sum, load)
    along = m.along_sum + (float(load @ u) if u is not None else 0.0)
    m = SlipMonitor(since, tuple(float(v) for v in total), along, m.n + 1, m.armed)
    if t - since < cfg.slip_time:
        return m, False, math.nan
    mean = _window_load(m, u is not None)
    armed = m.armed or mean >= cfg.slip_arm_force
    return SlipMonitor(armed=armed), m.armed and mean < cfg.slip_force, mean


@dataclasses.dataclass(frozen=True)
class ContactWatch:
    """The fingers' tactile contact over one fold.

    Attributes:
        seen: a finger reported contact in this fold (the watch is armed).
        lost_since: time since when no finger has reported contact [s] (NaN: in contact).
    """

    seen: bool = False
    lost_since: float = math.nan


def watch_contact(w: ContactWatch, t: float, contact: np.ndarray, cfg: GraspConfig
                  ) -> tuple[ContactWatch, bool]:
    """One sample of the tactile slip test; returns (watch, slipped).

    The corner slipped out when, after a finger reported contact in this fold, none has for
    ``contact_slip_time`` [s]. Flags that are not finite (a gripper that reports none) leave the
    watch as it is, so a gripper without tactile sensing never reads as a slip.

    Args:
        w: the watch so far; t: time [s].
        contact: [f1, f2, f3] contact flags (> 0.5 = contact; NaN = not reported).
        cfg: grasp thresholds (``contact_slip_test``, ``contact_slip_time``).
    """
    c = np.asarray(contact, dtype=float).reshape(-1)
    if not cfg.contact_slip_test or not vec.all_finite(c):
        return w, False
    if any(x > 0.5 for x in c.tolist()):  # (finite flags: as np.any(c > 0.5))
        return ContactWatch(seen=True), False
    if not w.seen:
        return w, False
    since = w.lost_since if math.isfinite(w.lost_since) else t
    return ContactWatch(True, since), t - since >= cfg.contact_slip_time
