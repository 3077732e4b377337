"""Task phases, control modes, the transition log entry and the task manager's input sample."""

from __future__ import annotations

import dataclasses
import math
from enum import IntEnum
from typing import NamedTuple

import numpy as np

from drake_fold.kinect_bodies import HandState


class Phase(IntEnum):
    """Task phases (the value is the ``phase`` output code)."""

    Setup = 0  #: waiting for valid cloth corners (fold 2: the folded cloth's corners)
    WaitForOperator = 1  #: waiting for the operator to hold a corner (closed, near, still)
    Decide = 2  #: fold plan from the grabbed corner and the hand line
    RobotApproach = 3  #: travel to the pre-grasp pose above the robot's corner
    Grasp = 4  #: the four-step corner grasp
    Collaborate = 5  #: fold together (the collaborative controller follows the hand)
    Release = 6  #: place the corner at its end, open, retreat
    Done = 7  #: all folds finished (terminal)
    Hold = 8  #: stopped; resumes the interrupted phase when conditions are good again
    Abort = 9  #: stopped for good (terminal)


class ControlMode(IntEnum):
    """What the downstream controller should do (the ``control_mode`` output code)."""

    HOLD = 0  #: hold the current pose (ee_target_W is the pose where the hold began)
    POSE = 1  #: track ee_target_W (approach, grasp, release)
    COLLABORATE = 2  #: follow the operator's hand (collaborative MPC)
    DONE = 3  #: task finished; hold


class SafetyStatus(IntEnum):
    """The safety supervisor's ``safety_status`` input."""

    OK = 0
    HOLD = 1
    ABORT = 2


class TaskEvent(NamedTuple):
    """One logged phase transition."""

    t: float
    phase_from: Phase
    phase_to: Phase
    reason: str


@dataclasses.dataclass(frozen=True)
class TaskInputs:
    """One sample of the task manager's inputs (all in W, SI units).

    Attributes:
        t: time [s].
        cloth_corners_W: (4, 3) cloth corners [BR, BL, TL, TR] [m] (re-labelled internally).
        hand_tip_W: hand tip [m]; hand_line_W: wrist → hand vector [m].
        hand_state: HandState code (2 open, 3 closed, 0 unknown).
        tracking_lost: the hand is not tracked.
        ee_position_W: gripper grasp point [m].
        force_W: compensated F/T force [N].
        contact_force_step: force step from the wrench filter [N].
        gripper_state: measured [f1, f2, f3, preshape1, preshape2] [rad].
        safety_status: 0 ok, 1 hold, 2 abort (anything else is read as hold).
        ee_yaw_W: yaw of the gripper now [rad] (NaN: unknown); a hold or an abort keeps it.
        gripper_contact: [f1, f2, f3] tactile contact flags (1.0 contact; NaN: not reported).
    """

    t: float
    cloth_corners_W: np.ndarray
    hand_tip_W: np.ndarray
    hand_line_W: np.ndarray
    hand_state: int
    tracking_lost: bool
    ee_position_W: np.ndarray
    force_W: np.ndarray
    contact_force_step: float
    gripper_state: np.ndarray
    safety_status: int
    ee_yaw_W: float = math.nan
    gripper_contact: np.ndarray = dataclasses.field(default_factory=lambda: np.full(3, np.nan))

    @staticmethod
    def from_vectors(t: float, cloth_corners_W, hand_tip_W, hand_line_W, hand_state,
                     tracking_lost, ee_position_W, force_W, contact_force_step, gripper_state,
                     safety_status, ee_yaw_W=math.nan,
                     gripper_contact=(math.nan, math.nan, math.nan)) -> TaskInputs:
        """Build from the raw port vectors, mapping bad values to safe readings.

        A non-finite hand tip counts as lost tracking; a non-finite hand state as Unknown; a
        non-finite or unknown safety code as HOLD.
        """
        tip = _vector(hand_tip_W, 3)
        hs = _first(hand_state)
        lost = _first(tracking_lost)
        safety = _first(safety_status)
        safety_code = int(round(safety)) if math.isfinite(safety) else int(SafetyStatus.HOLD)
        if safety_code not in (0, 1, 2):
            safety_code = int(SafetyStatus.HOLD)
        step = _first(contact_force_step)
        tip_x, tip_y, tip_z = tip.tolist()
        tip_finite = math.isfinite(tip_x) and math.isfinite(tip_y) and math.isfinite(tip_z)
        # Every field given: skip the frozen dataclass's field-by-field __init__.
        u = object.__new__(TaskInputs)
        u.__dict__.update(
            t=float(t),
            cloth_corners_W=np.asarray(cloth_corners_W, dtype=float).reshape(-1, 3),
            hand_tip_W=tip,
            hand_line_W=_vector(hand_line_W, 3),
            hand_state=int(round(hs)) if math.isfinite(hs) else int(HandState.Unknown),
            tracking_lost=bool(not math.isfinite(lost) or lost > 0.5 or not tip_finite),
            ee_position_W=_vector(ee_position_W, 3),
            force_W=_vector(force_W, 3),
            contact_force_step=step,
            gripper_state=_vector(gripper_state, 5),
            safety_status=safety_code,
            ee_yaw_W=_first(ee_yaw_W),
            gripper_contact=_vector(gripper_contact, 3),
        )
        return u


_F64 = np.dtype(float)


def _vector(x, n: int) -> np.ndarray:
    """``np.asarray(x, dtype=float).reshape(n)``: a port's float vector as it is (no view)."""
    if type(x) is np.ndarray and x.shape == (n,) and x.dtype is _F64:
        return x
    return np.asarray(x, dtype=float).reshape(n)


def _first(x) -> float:
    """``float(np.asarray(x, dtype=float).reshape(-1)[0])``, without the conversions for a
    port's float vector."""
    if type(x) is np.ndarray and x.ndim == 1 and x.dtype is _F64 and x.size:
        return float(x[0])
    return float(np.asarray(x, dtype=float).reshape(-1)[0])
