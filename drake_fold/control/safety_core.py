"""Pure core of the SafetySupervisor: the only place limits are enforced.

Every tick :meth:`SafetyCore.step` checks each cause below against the preset
(:class:`~drake_fold.control.presets.SafetyPreset`) and produces the joint command that goes to
the robot:

=================  ===============================================================================
cause              condition
=================  ===============================================================================
``nan``            any input not finite
``joint_position`` ``q_command`` outside ``Q_MIN + margin … Q_MAX − margin``, or ``q_measured``
                   outside ``Q_MIN … Q_MAX``
``joint_velocity`` ``|v_estimated| > velocity_fraction · V_MAX`` on any joint
``joint_step``     ``|q_command − last output| > velocity_fraction · V_MAX · h`` (while passing)
``ee_speed``       grasp-point speed, measured (``J(q) v``) or commanded (step / h), over the limit
``tracking_error`` on some joint, ``|last output − q_measured| > tracking_error_deg +
                   |last output velocity| · arm_lag`` and ``q_measured`` is farther than
                   ``tracking_error_deg`` from the span of the outputs of the last ``arm_lag``:
                   the arm is not following its command (robot link lost, arm blocked;
                   ``arm_lag`` is the delay the cell declares between a command and the motion,
                   during which a moving arm trails it, and an arm that has just braked is still
                   on the way its commands took); while it lasts the output re-joins
                   ``q_measured`` instead of braking, so that the arm is not pulled to a stale
                   command when the link comes back
``workspace``      commanded grasp point outside the box and moving further out
``tension``        ``|force_W| > tension_limit``
``ft_overload``    any ``|f_i| > force_overload`` or ``|τ_i| > torque_overload`` (sensor frame)
``kinect_stale``   in a vision phase, ``t − kinect_timestamp > kinect_timeout`` (after the grace)
``ft_stale``       ``t − ft_timestamp > ft_timeout`` (after the grace)
``operator_lost``  in a vision phase, ``tracking_lost`` set
``arm_stale``      ``arm_status_stale`` set: the station's arm status is older than its expiry,
                   or the arm driver reports a link fault (hardware: ``DRIVER_STATUS``; the sim
                   station's port is always 0); when it clears, the output restarts at rest
                   from the fresh ``q_measured`` (where the arm held itself meanwhile)
=================  ===============================================================================

Reaction: status 0 (ok) passes ``q_command`` through. Any cause → status 1 (hold): the output
brakes from its current velocity to rest at ``hold_deceleration`` (never a jump) and stays
there. A hold longer than ``abort_timeout``, or a cause in ``abort_causes``, → status 2 (abort,
latched: the output stays held); so does a task that has stopped for good (``task_phase`` in
``stop_phases``: Abort), whose output then brakes to rest and stays, every joint. When every
cause has been clear for ``resume_delay`` the output re-joins ``q_command`` at
``resume_speed_fraction · V_MAX`` (acceleration-limited) and then passes again. Each cause's
onset, clearing, the abort and the resume are logged as ``(t, cause, detail)``.
"""

from __future__ import annotations

import dataclasses
import math

import numpy as np

from drake_fold import kinematics as kin
from drake_fold.control.diff_ik_core import grasp_kinematics_view
from drake_fold.numerics import vec

STATUS_OK, STATUS_HOLD, STATUS_ABORT = 0, 1, 2
CAUSES = ("nan", "joint_position", "joint_velocity", "joint_step", "ee_speed", "workspace",
          "tension", "ft_overload", "kinect_stale", "ft_stale", "operator_lost", "tracking_error", "arm_stale")
#: Events kept in the state (oldest dropped first).
MAX_EVENTS = 2000


@dataclasses.dataclass(frozen=True)
class SafetyInputs:
    """One tick's inputs (None = port not connected, that check is skipped)."""

    q_command: np.ndarray | None
    q_measured: np.ndarray | None
    v_estimated: np.ndarray | None = None
    wrench_measured: np.ndarray | None = None
    force_W: np.ndarray | None = None
    kinect_timestamp: float | None = None
    ft_timestamp: float | None = None
    tracking_lost: float | None = None
    task_phase: float | None = None
    arm_status_stale: float | None = None


@dataclasses.dataclass(frozen=True)
class SafetyState:
    """Supervisor state: last output (q, v), status, active causes, timers, event log."""

    started: bool = False
    q_out: np.ndarray = dataclasses.field(default_factory=lambda: np.zeros(7))
    v_out: np.ndarray = dataclasses.field(default_factory=lambda: np.zeros(7))
    status: int = STATUS_HOLD
    active: frozenset = frozenset()
    hold_since: float = math.nan
    clear_since: float = math.nan
    events: tuple = ()
    #: the outputs of the ticks before ``q_out`` over the declared arm lag, oldest first [rad]
    recent: tuple = ()

    def __deepcopy__(self, memo) -> SafetyState:
        # Immutable by contract (every update makes a new state with dataclasses.replace and
        # no array in it is written in place), so Drake's copy of the Context's abstract
        # state need not duplicate it: a deep copy at every tick cost most of the run time.
        return self


#: The inputs in :class:`SafetyInputs` order (the order of the ``nan`` detail).
_INPUT_NAMES = ("q_command", "q_measured", "v_estimated", "wrench_measured", "force_W",
                "kinect_timestamp", "ft_timestamp", "tracking_lost", "task_phase",
                "arm_status_stale")


def _finite(v) -> bool:
    """A scalar or array has only finite values (:func:`drake_fold.numerics.vec.all_finite`)."""
    return vec.all_finite(v)


def _as_list(v) -> list:
    """The entries of a vector input as Python floats (same values, for per-joint loops)."""
    return (v if type(v) is np.ndarray else np.asarray(v, dtype=float)).tolist()


def _beyond(values: list, lo: list, hi: list) -> bool:
    """Any ``values[i] < lo[i]`` or ``values[i] > hi[i]`` (same lengths required)."""
    return any([a < a_lo or a > a_hi for a, a_lo, a_hi in zip(values, lo, hi, strict=True)])


def _over(values: list, limits: list) -> bool:
    """Any ``|values[i]| > limits[i]`` (same lengths required)."""
    return any([abs(a) > limit for a, limit in zip(values, limits, strict=True)])


def following_recent(q_measured: np.ndarray, q_out: np.ndarray, recent: tuple,
                     limit: float) -> bool:
    """Every joint of ``q_measured`` [rad] lies within ``limit`` [rad] of the span (per-joint
    min…max) of the current output ``q_out`` and the earlier outputs ``recent`` [rad]: the arm
    is somewhere on the way its commands took over the declared lag."""
    span = np.vstack((*recent, q_out)) if recent else q_out[None, :]
    beyond = np.maximum(span.min(axis=0) - q_measured, q_measured - span.max(axis=0))
    return bool(np.all(beyond <= limit))


def new_state(started: bool, q_out: np.ndarray, v_out: np.ndarray, status: int,
              active: frozenset, hold_since: float, clear_since: float,
              events: tuple, recent: tuple = ()) -> SafetyState:
    """``SafetyState(...)`` with every field given, without the frozen ``__init__``'s cost."""
    new = object.__new__(SafetyState)
    new.__dict__.update(started=started, q_out=q_out, v_out=v_out, status=status, active=active,
                        hold_since=hold_since, clear_since=clear_since, events=events,
                        recent=recent)
    return new


class SafetyCore:
    """Checks and reactions of the supervisor.

    Args:
        preset: :class:`~drake_fold.control.presets.SafetyPreset`.
        period: tick ``h`` [s].
        arm_lag: the cell's declared delay from a command to the arm's motion beyond one tick
            [s] (``arm.command_latency``): a joint moving at ``v`` trails its command by
            ``|v|·arm_lag`` more, which the tracking check allows; an arm whose command has
            just slowed is still on the path of the commands of the last ``arm_lag``, which it
            allows too.
        arm: the arm (its joint limits and kinematics; default the LWR IV+).
    """

    def __init__(self, preset, period: float, arm_lag: float = 0.0,
                 arm: kin.ArmSpec = kin.LWR4) -> None:
        if not (math.isfinite(arm_lag) and arm_lag >= 0.0):
            raise ValueError(f"arm_lag must be finite and >= 0 [s], got {arm_lag}")
        self.preset = p = preset
        self.h = float(period)
        self.arm_lag = float(arm_lag)
        #: outputs kept before ``q_out`` for the tracking check's command span
        self.lag_ticks = math.ceil(self.arm_lag / self.h - 1e-9)
        self.arm = arm
        margin = math.radians(p.joint_margin_deg)
        self.q_min, self.q_max = arm.q_min + margin, arm.q_max - margin
        self.v_max = arm.v_max * p.velocity_fraction
        self.decel = math.radians(p.hold_deceleration_deg)
        self.box_lo = np.array(p.workspace_min, dtype=float)
        self.box_hi = np.array(p.workspace_max, dtype=float)
        self.vision_phases = {int(x) for x in p.vision_phases}
        self.stop_phases = {int(x) for x in p.stop_phases}
        self.tracking_limit = math.radians(p.tracking_error_deg)
        # The limits as Python floats for the per-joint loops of violations (same values).
        self._q_min_l, self._q_max_l = self.q_min.tolist(), self.q_max.tolist()
        self._joint_min_l, self._joint_max_l = arm.q_min.tolist(), arm.q_max.tolist()
        self._v_max_l = self.v_max.tolist()
        self._step_max_l = (self.v_max * self.h * (1.0 + 1e-6)).tolist()
        self._box_lo_l, self._box_hi_l = self.box_lo.tolist(), self.box_hi.tolist()
        # Pure memo of _grasp_position (results depend only on q; not state).
        self._positions: dict[bytes, tuple[np.ndarray, float]] = {}

    def _outside(self, x: float, y: float, z: float) -> float:
        """How far the finite point (x, y, z) [m] is outside the workspace box [m] (0 inside):
        ``max(0, max(box_lo − p, p − box_hi))`` in scalar math."""
        (lo_x, lo_y, lo_z), (hi_x, hi_y, hi_z) = self._box_lo_l, self._box_hi_l
        return max(0.0, lo_x - x, lo_y - y, lo_z - z, x - hi_x, y - hi_y, z - hi_z)

    def _grasp_position(self, q: np.ndarray) -> tuple[np.ndarray, float]:
        """Grasp-point position [m] of joints q and its distance outside the box [m]
        (:meth:`_outside`); memoised for the last few q (the previous tick's command comes
        back as this tick's ``q_out``). The position is ``grasp_kinematics(q)[1]`` (the same
        expression) without the rotation and Jacobian."""
        key = q.tobytes()
        hit = self._positions.get(key)
        if hit is None:
            p = kin.grasp_kinematics_arrays(q, self.arm)[1]  # (compiled: the grasp point of the scalar chain)
            gx, gy, gz = p.tolist()
            hit = (p, self._outside(gx, gy, gz))
            if len(self._positions) >= 4:
                self._positions.pop(next(iter(self._positions)))
            self._positions[key] = hit
        return hit

    def violations(self, t: float, x: SafetyInputs, state: SafetyState) -> dict[str, str]:
        """Active causes at time ``t`` [s] → one-line detail each."""
        p, h, found = self.preset, self.h, {}
        given = (x.q_command, x.q_measured, x.v_estimated, x.wrench_measured, x.force_W,
                 x.kinect_timestamp, x.ft_timestamp, x.tracking_lost, x.task_phase,
                 x.arm_status_stale)
        bad = [k for k, v in zip(_INPUT_NAMES, given, strict=True) if v is not None and not _finite(v)]
        if x.q_command is None or x.q_measured is None:
            bad += [k for k, v in zip(_INPUT_NAMES[:2], given[:2], strict=True) if v is None]
        if bad:
            found["nan"] = "not finite: " + ", ".join(bad)
            # from here on a non-finite input counts as not connected (its checks skipped)
            given = tuple(None if k in bad else v for k, v in zip(_INPUT_NAMES, given, strict=True))
        qc, qm, ve, w, force, kinect_t, ft_t, lost, task_phase, arm_stale = given
        qc_l = None if qc is None else _as_list(qc)
        qm_l = None if qm is None else _as_list(qm)
        ve_l = None if ve is None else _as_list(ve)
        if qc_l is not None and _beyond(qc_l, self._q_min_l, self._q_max_l):
            j = int(np.argmax(np.maximum(self.q_min - qc, qc - self.q_max)))
            found["joint_position"] = f"q_command[{j}] = {qc[j]:.4f} rad beyond its limit"
        if qm_l is not None and _beyond(qm_l, self._joint_min_l, self._joint_max_l):
            found.setdefault("joint_position", "q_measured beyond a joint limit")
        q_out_l = state.q_out.tolist() if qm_l is not None or qc_l is not None else None
        if qm_l is not None and state.started:
            # hysteresis: once raised, it clears below half the limit
            limit = self.tracking_limit * (0.5 if "tracking_error" in state.active else 1.0)
            lag = self.arm_lag
            if any([abs(a - b) > limit + abs(v) * lag
                    for a, b, v in zip(q_out_l, qm_l, state.v_out.tolist(), strict=True)]) \
                    and not following_recent(qm, state.q_out, state.recent, limit):
                err = np.abs(state.q_out - qm)
                j = int(np.argmax(err))
                found["tracking_error"] = f"|q_sent - q_measured|[{j}] = {err[j]:.4f} rad"
        if ve_l is not None and _over(ve_l, self._v_max_l):
            j = int(np.argmax(np.abs(ve) / self.v_max))
            found["joint_velocity"] = f"v[{j}] = {ve[j]:.3f} rad/s"
        if qc_l is not None and state.status == STATUS_OK and any(
                [abs(a - b) > limit for a, b, limit in
                 zip(qc_l, q_out_l, self._step_max_l, strict=True)]):
            step = np.abs(qc - state.q_out)
            j = int(np.argmax(step / self.v_max))
            found["joint_step"] = f"step[{j}] = {step[j]:.4f} rad in one tick"
        if qm_l is not None and ve_l is not None:
            _, _, J = grasp_kinematics_view(qm, self.arm)
            speed = vec.norm(J[3:] @ ve)
            if speed > p.ee_speed_limit:
                found["ee_speed"] = f"measured {speed:.3f} m/s"
        if qc_l is not None:
            pos_cmd, out_cmd = self._grasp_position(np.asarray(qc, dtype=float))
            pos_prev, out_prev = self._grasp_position(np.asarray(state.q_out, dtype=float))
            if state.status == STATUS_OK:
                speed = vec.norm(pos_cmd - pos_prev) / h
                if speed > p.ee_speed_limit:
                    found.setdefault("ee_speed", f"commanded {speed:.3f} m/s")
            if out_cmd > 0.0 and out_cmd > out_prev + 1e-9:
                found["workspace"] = f"grasp point {np.round(pos_cmd, 3).tolist()} outside box"
        if force is not None:
            f = vec.norm(force)
            if f > p.tension_limit:
                found["tension"] = f"|force_W| = {f:.1f} N"
        if w is not None:
            w_l = _as_list(w)
            if (any([abs(a) > p.force_overload for a in w_l[:3]])
                    or any([abs(a) > p.torque_overload for a in w_l[3:]])):
                found["ft_overload"] = f"wrench {np.round(w, 2).tolist()}"
        vision = task_phase is not None and int(round(float(task_phase))) in self.vision_phases
        if t >= p.startup_grace:
            if vision and kinect_t is not None and t - kinect_t > p.kinect_timeout:
                found["kinect_stale"] = f"last body frame {t - kinect_t:.3f} s ago"
            if ft_t is not None and t - ft_t > p.ft_timeout:
                found["ft_stale"] = f"last F/T sample {t - ft_t:.3f} s ago"
        if vision and lost is not None and lost > 0.5:
            found["operator_lost"] = "hand tracking lost during a vision phase"
        if arm_stale is not None and arm_stale > 0.5:
            found["arm_stale"] = "arm status stale or the arm driver reports a link fault"
        return found

    def start(self, q: np.ndarray) -> SafetyState:
        """Initial state holding at joints ``q`` [rad] (status ok)."""
        q = np.clip(np.asarray(q, dtype=float), self.arm.q_min, self.arm.q_max)
        return SafetyState(True, q, np.zeros(7), STATUS_OK)

    def _brake(self, state: SafetyState) -> tuple[np.ndarray, np.ndarray]:
        a_h = self.decel * self.h
        v = state.v_out - np.clip(state.v_out, -a_h, a_h)
        q = np.clip(state.q_out + 0.5 * self.h * (state.v_out + v), self.arm.q_min,
                    self.arm.q_max)
        return q, v

    def _rejoin(self, state: SafetyState, q_cmd: np.ndarray) -> tuple[np.ndarray, np.ndarray]:
        err = q_cmd - state.q_out
        v_res = self.arm.v_max * self.preset.resume_speed_fraction
        v_des = np.clip(np.sign(err) * np.minimum(np.abs(err) / self.h,
                                                  np.sqrt(2.0 * self.decel * np.abs(err))),
                        -v_res, v_res)
        a_h = self.decel * self.h
        v = state.v_out + np.clip(v_des - state.v_out, -a_h, a_h)
        return state.q_out + self.h * v, v

    def step(self, state: SafetyState, t: float, x: SafetyInputs) -> SafetyState:
        """One tick at time ``t`` [s]; returns the new state (``q_out`` is the command)."""
        if not state.started:
            q0 = x.q_measured if x.q_measured is not None and np.all(
                np.isfinite(x.q_measured)) else None
            if q0 is None:
                return state
            state = dataclasses.replace(self.start(q0), events=state.events)
        found = self.violations(t, x, state)
        events = []
        if found or state.active:
            for cause in sorted(set(found) - state.active):
                events.append((t, cause, found[cause]))
            for cause in sorted(state.active - set(found)):
                events.append((t, f"{cause}_cleared", ""))
        status, hold_since, clear_since = state.status, state.hold_since, state.clear_since
        if "arm_stale" in state.active and "arm_stale" not in found and vec.all_finite(
                x.q_measured):
            # The arm's status is fresh again: while it was stale the arm held the last command
            # it received, so the output starts from where the arm is now, not from a state
            # built on the stale readings (sent at once, that difference is a jump).
            state = dataclasses.replace(state, q_out=np.array(x.q_measured, dtype=float),
                                        v_out=np.zeros(7), recent=())
        if found:
            clear_since = math.nan
            if status == STATUS_OK:
                status, hold_since = STATUS_HOLD, t
            if status == STATUS_HOLD and (any(c in self.preset.abort_causes for c in found)
                                          or t - hold_since > self.preset.abort_timeout):
                status = STATUS_ABORT
                events.append((t, "abort", ", ".join(sorted(found))))
        elif status == STATUS_HOLD and math.isnan(clear_since):
            clear_since = t
        if status != STATUS_ABORT and x.task_phase is not None and math.isfinite(
                x.task_phase) and int(round(x.task_phase)) in self.stop_phases:
            # The task has stopped for good: hold the arm where it brakes to, every joint
            # (a diff-IK holding the grasp pose would still drift along the arm's redundancy).
            status = STATUS_ABORT
            events.append((t, "abort", "the task stopped"))
        if status == STATUS_OK:
            q, v = np.array(x.q_command, dtype=float), (x.q_command - state.q_out) / self.h
        elif status == STATUS_HOLD and not found and t - clear_since >= self.preset.resume_delay:
            q, v = self._rejoin(state, x.q_command)
            if np.all(np.abs(x.q_command - q) <= self.v_max * self.h) and np.all(
                    np.abs(v) <= self.v_max):
                status, hold_since, clear_since = STATUS_OK, math.nan, math.nan
                events.append((t, "resume", ""))
        elif "tracking_error" in found:
            q, v = self._rejoin(state, x.q_measured)
        else:
            q, v = self._brake(state)
        log = (state.events + tuple(events))[-MAX_EVENTS:] if events else state.events
        n = self.lag_ticks
        recent = (state.recent + (state.q_out,))[-n:] if n else ()
        return new_state(True, q, v, status, frozenset(found), hold_since, clear_since, log,
                         recent)
