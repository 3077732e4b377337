"""Which way to turn the last joint: a rotation error that respects joint 7's travel.

The differential IK drives the gripper's orientation along the shortest rotation to the target.
For a turn about the tool axis (the gripper's z axis, which is joint 7's axis) of close to 180°
— e.g. the gripper pointing down and the next grasp's yaw half a turn away — the shortest way can
run joint 7 into its limit while the other way round is free: the arm then contorts its other
joints against their limits and never arrives. :func:`joint_aware_rotation_error` returns the
rotation error with its component about the tool axis replaced by the turn (the shortest, or
the shortest ± 2π) that keeps joint 7 inside its limits, so the arm turns the long way when it
must. Nothing else of the error changes.
"""

from __future__ import annotations

import math

import numpy as np


def tool_axis_turn(error_about_axis: float, q_last: float, q_min: float, q_max: float,
                   margin: float) -> float:
    """The turn [rad] of the last joint that achieves a rotation of ``error_about_axis`` about its
    axis while ending inside ``[q_min + margin, q_max − margin]``.

    Args:
        error_about_axis: the shortest turn about the tool axis [rad], in [−π, π].
        q_last: joint 7's position now [rad].
        q_min, q_max: joint 7's limits [rad].
        margin: keep this far inside the limits [rad].

    Returns:
        One of ``e``, ``e − 2π``, ``e + 2π``: the smallest that ends inside the margin; if none
        does (the target yaw lies in the joint's dead band), the one ending closest to the
        allowed range (the arm stops at the limit, nearest the target).
    """
    lo, hi = q_min + margin, q_max - margin
    candidates = [error_about_axis + k * 2.0 * math.pi for k in (0, -1, 1)]

    def violation(turn: float) -> float:
        end = q_last + turn
        return max(lo - end, end - hi, 0.0)

    inside = [c for c in candidates if violation(c) == 0.0]
    if inside:
        return min(inside, key=abs)
    return min(candidates, key=lambda c: (violation(c), abs(c)))


def joint_aware_rotation_error(error_W: np.ndarray, tool_axis_W: np.ndarray, q_last: float,
                               q_min: float, q_max: float, margin: float) -> np.ndarray:
    """Rotation error (3) [rad] in W whose part about the tool axis turns joint 7 the free way.

    Args:
        error_W: the shortest rotation vector from the gripper to its target (W) [rad].
        tool_axis_W: unit tool z axis = joint 7's axis (W); a turn of joint 7 by δ rotates the
            gripper by δ about it.
        q_last, q_min, q_max, margin: joint 7's position, limits and margin [rad].
    """
    e = np.asarray(error_W, dtype=float)
    z = np.asarray(tool_axis_W, dtype=float)
    about = float(e @ z)
    turn = tool_axis_turn(about, q_last, q_min, q_max, margin)
    if turn == about:
        return e
    return e + (turn - about) * z
