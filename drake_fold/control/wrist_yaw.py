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
from numba import njit

from drake_fold.numerics.compiled import JIT, as_f64


@njit("f8(f8, f8, f8, f8, f8)", **JIT)
def tool_axis_turn(error_about_axis: float, q_last: float, q_min: float, q_max: float,
                   margin: float) -> float:
    """The turn [rad] of the last joint that achieves a rotation of ``error_about_axis`` about its
    axis while ending inside ``[q_min + margin, q_max − margin]`` (compiled: the IK's kernel
    calls it too).

    Args:
        error_about_axis: the shortest turn about the tool axis [rad], in [−π, π].
        q_last: joint 7's position now [rad].
        q_min, q_max: joint 7's limits [rad].
        margin: keep this far inside the limits [rad].

    Returns:
        One of ``e``, ``e − 2π``, ``e + 2π``: the smallest that ends inside the margin; if none
        does (the target yaw lies in the joint's dead band), the one ending closest to the
        allowed range (the arm stops at the limit, nearest the target). Ties go to the earlier
        of ``e``, ``e − 2π``, ``e + 2π``.
    """
    lo, hi = q_min + margin, q_max - margin
    best, best_violation = error_about_axis, 0.0
    inside, found_inside = error_about_axis, False
    for k in range(3):
        c = error_about_axis + (0.0 if k == 0 else (-1.0 if k == 1 else 1.0)) * 2.0 * math.pi
        end = q_last + c
        violation = max(lo - end, end - hi, 0.0)
        if violation == 0.0 and (not found_inside or abs(c) < abs(inside)):
            inside, found_inside = c, True
        if k == 0 or violation < best_violation or (violation == best_violation
                                                    and abs(c) < abs(best)):
            best, best_violation = c, violation
    return inside if found_inside else best


@njit(**JIT)
def joint_aware_rotation_error_into(error_W, tool_axis_W, q_last, q_min, q_max, margin):
    """:func:`joint_aware_rotation_error` in place on ``error_W`` (3) (for the IK's kernel)."""
    zx, zy, zz = tool_axis_W[0], tool_axis_W[1], tool_axis_W[2]
    about = error_W[0] * zx + error_W[1] * zy + error_W[2] * zz
    turn = tool_axis_turn(about, q_last, q_min, q_max, margin)
    if turn != about:
        d = turn - about
        error_W[0], error_W[1], error_W[2] = error_W[0] + d * zx, error_W[1] + d * zy, \
            error_W[2] + d * zz


def joint_aware_rotation_error(error_W: np.ndarray, tool_axis_W: np.ndarray, q_last: float,
                               q_min: float, q_max: float, margin: float) -> np.ndarray:
    """Rotation error (3) [rad] in W whose part about the tool axis turns joint 7 the free way.

    Args:
        error_W: the shortest rotation vector from the gripper to its target (W) [rad].
        tool_axis_W: unit tool z axis = joint 7's axis (W); a turn of joint 7 by δ rotates the
            gripper by δ about it.
        q_last, q_min, q_max, margin: joint 7's position, limits and margin [rad].
    """
    e = np.array(error_W, dtype=float)
    joint_aware_rotation_error_into(e, as_f64(tool_axis_W), float(q_last), float(q_min),
                                    float(q_max), float(margin))
    return e
