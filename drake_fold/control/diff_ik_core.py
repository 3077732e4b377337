"""Pure numeric core of the QP differential inverse kinematics of the grasp point.

One QP per tick over the joint velocities ``v`` (7) held for one period ``h``::

    min  ‖W^½ (J v − V)‖² + λ(σ) ‖v‖² + w_n ‖N (v − v_posture)‖²
    s.t. lo ≤ v ≤ hi                       (box: joint speed, acceleration, braking to limits)
         d_i · (J_v v) ≤ r   for 14 d_i    (optional Cartesian speed cap, inner polytope)

``J`` is the grasp-point Jacobian (rows [ω; v], world frame), ``V`` the desired twist
(feed-forward plus pose feedback), ``W = diag(w_o I₃, w_p I₃)``, ``N = I − J⁺J`` the nullspace
projector and ``v_posture = k (q_nom − q)``. The damping ``λ(σ)`` grows from 0 to ``damping``
as the smallest singular value of ``W^½ J`` drops below ``singular_threshold``, so away from
singularities a feasible twist is reproduced exactly and near them velocities stay bounded.

The box makes every command sequence respect the limits by construction: with the previous
velocity ``v⁻`` and acceleration bound ``a``, ``v ∈ [v⁻ − a h, v⁻ + a h]``, ``|v| ≤ v_max`` and
``v ≤ a(−1.5h + √(2.25h² + 2d/a))`` toward a limit at distance ``d`` (so the joint can always
brake to rest before the limit; the bound is invariant, hence the box is never empty). The solver
result is clipped to the box, so tolerances never leak a limit.

Kinematics come from the DH table in :mod:`drake_fold.kinematics`, evaluated with scalar math
(~10× faster than the 4×4 numpy chain for one configuration; tested equal).
"""

from __future__ import annotations

import functools
import math

import numpy as np
import osqp
import scipy.sparse as sp

from drake_fold import kinematics as kin
from drake_fold.control import diff_ik_kernels as ik_kernels
from drake_fold.numerics import vec
from drake_fold.numerics.compiled import as_f64

#: A turn about the tool axis must leave joint 7 this far inside its (margined) limits [rad].
WRIST_TURN_MARGIN = math.radians(7.0)

#: Status codes of a diff-IK tick.
STATUS_OK, STATUS_INACCURATE, STATUS_SOLVER_FAILED, STATUS_BAD_INPUT = 0, 1, 2, 3

#: Unit directions of the Cartesian speed polytope (faces of a cube and an octahedron).
_SPEED_DIRECTIONS = np.vstack([
    np.vstack([np.eye(3), -np.eye(3)]),
    np.array([[sx, sy, sz] for sx in (1, -1) for sy in (1, -1) for sz in (1, -1)]) / math.sqrt(3),
])
#: Largest |x| over {x : d_i·x ≤ 1}: vertices like (1, (√3−1)/2, (√3−1)/2) … (1, √3−1, 0).
_SPEED_POLYTOPE_OUTER = math.sqrt(1.0 + (math.sqrt(3.0) - 1.0) ** 2)


#: The last few (R, p, J) of :func:`grasp_kinematics` per arm, by joint bytes: one control
#: period asks for the kinematics of the same two or three joint vectors (measured, commanded)
#: from several systems (IK, safety, the pose output); a memo of a pure function, not state.
_KINEMATICS_MEMO: dict[str, tuple[dict[bytes, tuple], object]] = {}
_KINEMATICS_MEMO_SIZE = 4


def grasp_kinematics(q: np.ndarray, arm: kin.ArmSpec = kin.LWR4
                     ) -> tuple[np.ndarray, np.ndarray, np.ndarray]:
    """Grasp-point pose and Jacobian by the DH table with scalar math.

    The results for the last few joint vectors are remembered (returned as fresh copies), so
    the systems of one control period that ask about the same joints compute them once.

    Args:
        q: joint angles (7) [rad].
        arm: the arm (default the LWR IV+).

    Returns:
        ``(R_WG (3×3), p_WG (3) [m], J (6×7) rows [ω; v] in W)``; equal to
        :func:`drake_fold.kinematics.grasp_point_pose` / ``grasp_point_jacobian``.
    """
    R, p, J = grasp_kinematics_view(q, arm)
    return R.copy(), p.copy(), J.copy()


def grasp_kinematics_view(q: np.ndarray, arm: kin.ArmSpec = kin.LWR4
                          ) -> tuple[np.ndarray, np.ndarray, np.ndarray]:
    """:func:`grasp_kinematics`'s remembered arrays themselves, read-only (no copies: for the
    per-tick callers that only read them; writing into one raises ``ValueError``)."""
    entry = _KINEMATICS_MEMO.get(arm.name)
    if entry is None:  # once per arm: its memo and its uncached kinematics
        entry = _KINEMATICS_MEMO[arm.name] = ({}, functools.partial(_grasp_kinematics, arm=arm))
    return kin.memoized(entry[0], _KINEMATICS_MEMO_SIZE, q, entry[1])


def _grasp_kinematics(q: np.ndarray, arm: kin.ArmSpec = kin.LWR4
                      ) -> tuple[np.ndarray, np.ndarray, np.ndarray]:
    """:func:`grasp_kinematics` without the memo (compiled: the scalar DH chain of
    :func:`drake_fold.kinematics.grasp_kinematics_arrays`, the same floats)."""
    R, p, J = kin.grasp_kinematics_arrays(q, arm)
    for a in (R, p, J):  # remembered and shared: never written (grasp_kinematics_view)
        a.flags.writeable = False
    return R, p, J


def quaternion_to_rotation(quat_wxyz: np.ndarray) -> np.ndarray:
    """Rotation matrix of a (not necessarily unit) quaternion [w, x, y, z] (the IK kernel's).

    Raises:
        ValueError: the quaternion has no direction (norm ≤ 1e-9).
    """
    R = np.empty((3, 3))
    if not ik_kernels.quaternion_rotation_into(as_f64(np.ravel(quat_wxyz)), R):
        raise ValueError(f"quaternion has no direction: {quat_wxyz}")
    return R


def rotation_error(R_target: np.ndarray, R: np.ndarray) -> np.ndarray:
    """Rotation vector (3) [rad] of ``R_target Rᵀ`` (world frame), angle in [0, π] (the IK
    kernel's)."""
    out = np.empty(3)
    ik_kernels.rotation_error_into(as_f64(R_target), as_f64(R), out)
    return out


def braking_velocity_bound(distance: np.ndarray, accel: np.ndarray, h: float) -> np.ndarray:
    """Largest velocity toward a limit ``distance`` away that can still brake in time [rad/s].

    With steps of length ``h`` and deceleration ``accel``, the distance covered from velocity
    ``v`` until rest is at most ``h v + v²/(2a) + h v/2``; solving for ``v`` gives the bound.
    """
    d = np.maximum(distance, 0.0)
    return accel * (-1.5 * h + np.sqrt(2.25 * h * h + 2.0 * d / accel))


#: osqp's infinity (bounds beyond it are treated as absent).
OSQP_INF = 1e30
SOLVED = int(osqp.SolverStatus.OSQP_SOLVED)
INACCURATE = int(osqp.SolverStatus.OSQP_SOLVED_INACCURATE)
MAX_ITER = int(osqp.SolverStatus.OSQP_MAX_ITER_REACHED)
#: osqp caught a Ctrl-C during the solve (it installs its own SIGINT handler meanwhile).
SIGINT = int(osqp.SolverStatus.OSQP_SIGINT)


def _redeliver_interrupt() -> None:
    """Hand a Ctrl-C that osqp swallowed during a solve back to Python's handler (the run's
    interrupt handling, or KeyboardInterrupt), so the run stops instead of going on."""
    import signal

    signal.raise_signal(signal.SIGINT)


class OsqpWorkspace:
    """An osqp problem set up once; each :meth:`solve` updates data in place and warm-starts.

    Uses osqp's compiled solver object directly when available (the Python wrapper's
    ``update`` bookkeeping for derivatives costs more than the solve of a small QP), else the
    public API. Bounds must already be within ±:data:`OSQP_INF`.
    """

    def __init__(self, P: sp.csc_matrix, q: np.ndarray, A: sp.csc_matrix, lower: np.ndarray,
                 upper: np.ndarray, **settings) -> None:
        base = dict(verbose=False, polishing=False, warm_starting=True, adaptive_rho=True,
                    check_termination=5)
        base.update(settings)
        self.solver = osqp.OSQP()
        self.solver.setup(sp.triu(P, format="csc"), q, A, lower, upper, **base)
        self._raw = getattr(self.solver, "_solver", None)

    def solve(self, *, q=None, lower=None, upper=None, Px=None, Ax=None, x0=None,
              y0=None) -> tuple[np.ndarray | None, int]:
        """Update the given data, warm-start from ``x0``/``y0``, solve; ``(x, status_val)``."""
        raw = self._raw
        if raw is None:
            kwargs = {k: v for k, v in (("q", q), ("l", lower), ("u", upper), ("Px", Px),
                                        ("Ax", Ax)) if v is not None}
            self.solver.update(**kwargs)
            if x0 is not None or y0 is not None:
                self.solver.warm_start(x=x0, y=y0)
            res = self.solver.solve(raise_error=False)
            if int(res.info.status_val) == SIGINT:
                _redeliver_interrupt()
            return res.x, int(res.info.status_val)
        if q is not None or lower is not None or upper is not None:
            raw.update_data_vec(q=q, l=lower, u=upper)
        if Px is not None or Ax is not None:
            raw.update_data_mat(P_x=Px, P_i=None, A_x=Ax, A_i=None)
        if x0 is not None or y0 is not None:
            raw.warm_start(x0, y0)
        raw.solve()
        status = int(raw.info.status_val)
        if status == SIGINT:
            _redeliver_interrupt()
        return np.array(raw.solution.x), status

    @property
    def iterations(self) -> int:
        """Iterations of the last solve."""
        return int(self._raw.info.iter) if self._raw is not None else -1


class DiffIkCore:
    """Warm-started, set-up-once osqp QP for grasp-point differential IK.

    Args:
        preset: a :class:`~drake_fold.control.presets.DiffIkPreset`.
        period: tick ``h`` [s] over which each velocity is held.
        arm: the arm (its DH table and joint limits; default the LWR IV+).

    The per-tick numerics are compiled (:mod:`~drake_fold.control.diff_ik_kernels`); the QP is
    osqp's. ``joint_aware_wrist`` (default True): :meth:`step` turns joint 7 the free way
    (:mod:`drake_fold.control.wrist_yaw`); False takes the shortest turn.
    """

    joint_aware_wrist: bool = True

    def __init__(self, preset, period: float, arm: kin.ArmSpec = kin.LWR4) -> None:
        if not period > 0.0:
            raise ValueError(f"period must be > 0, got {period}")
        self.preset = preset
        self.h = float(period)
        self.arm = arm
        self.q_min = arm.q_min + np.deg2rad(preset.joint_margin_deg)
        self.q_max = arm.q_max - np.deg2rad(preset.joint_margin_deg)
        self.v_max = arm.v_max * preset.velocity_fraction
        self.a_max = np.asarray(preset.acceleration_limit, dtype=float)
        self._a_h = self.a_max * self.h  # velocity change per tick [rad/s]
        self.q_nominal = np.asarray(preset.nominal_q, dtype=float)
        w = np.r_[[preset.orientation_weight] * 3, [preset.position_weight] * 3]
        self.w = w
        self.w_sqrt = np.sqrt(w)
        self.use_speed_cap = preset.cartesian_speed_limit > 0.0
        self.speed_rhs = preset.cartesian_speed_limit / _SPEED_POLYTOPE_OUTER
        n_rows = 7 + (len(_SPEED_DIRECTIONS) if self.use_speed_cap else 0)
        P0 = sp.csc_matrix(np.triu(np.ones((7, 7))))
        A_dense = np.ones((n_rows, 7))
        A_dense[:7] = np.eye(7) + 0.0
        A_pattern = sp.csc_matrix(np.where(A_dense != 0.0, 1.0, 0.0))
        # Pattern order of A's data (csc, column-major), to write values in place.
        rows, cols = A_pattern.nonzero()
        order = np.lexsort((rows, cols))
        self._A_rows, self._A_cols = rows[order], cols[order]
        P_rows, P_cols = P0.nonzero()
        order = np.lexsort((P_rows, P_cols))
        self._P_rows, self._P_cols = P_rows[order], P_cols[order]
        self._l = np.full(n_rows, -OSQP_INF)
        self._u = np.full(n_rows, OSQP_INF)
        if self.use_speed_cap:
            self._u[7:] = self.speed_rhs
        self._A_full = np.zeros((n_rows, 7))
        self._A_full[:7] = np.eye(7)
        # The same orders as flat (row-major) indices: one np.take per update.
        self._P_flat = self._P_rows * 7 + self._P_cols
        self._A_flat = self._A_rows * 7 + self._A_cols
        self.qp = OsqpWorkspace(P0, np.zeros(7), A_pattern, -np.ones(n_rows), np.ones(n_rows),
                                eps_abs=1e-7, eps_rel=1e-7, max_iter=400)
        # The compiled kernels' parameters and buffers (see diff_ik_kernels' docstring).
        self._limits = np.ascontiguousarray(np.vstack([
            self.q_min, self.q_max, self.v_max, self.a_max, self._a_h, self.q_nominal]),
            dtype=float)
        self._twist_params = np.array([
            preset.orientation_gain, preset.position_gain, preset.angular_speed_limit,
            preset.cartesian_speed_limit, self.q_min[6], self.q_max[6], WRIST_TURN_MARGIN],
            dtype=float)
        self._qp_params = np.array([self.h, preset.damping, preset.singular_threshold,
                                    preset.posture_weight, preset.posture_gain], dtype=float)
        self._speed_dirs = np.ascontiguousarray(_SPEED_DIRECTIONS, dtype=float)
        self._P_flat_i = np.ascontiguousarray(self._P_flat, dtype=np.int64)
        self._A_flat_i = np.ascontiguousarray(self._A_flat, dtype=np.int64)
        self._Px = np.zeros(len(self._P_flat))
        self._Ax = np.zeros(len(self._A_flat))
        self._qvec = np.zeros(7)
        self._x0 = np.zeros(7)
        self._J = np.zeros((6, 7))
        self._no_target = np.zeros(7)

    def velocity_box(self, q: np.ndarray, v_prev: np.ndarray) -> tuple[np.ndarray, np.ndarray]:
        """Joint velocity bounds ``lo, hi`` (7 each) [rad/s] for the next tick.

        Per joint, in float math (the values of the array expressions, NaN included):
        ``hi = min(v_max, v⁻ + a h, brake(q_max − q))``, ``lo = max(−v_max, v⁻ − a h,
        −brake(q − q_min))`` with :func:`braking_velocity_bound`'s ``brake``. Where a state
        outside the invariant (e.g. a measured start beyond a margin) makes ``lo > hi``, the
        box shrinks to the previous velocity clipped to ``±v_max`` (position limits first).
        Compiled: :func:`~.diff_ik_kernels.velocity_box_into`.
        """
        lo, hi = np.empty(7), np.empty(7)
        ik_kernels.velocity_box_into(as_f64(q), as_f64(v_prev), self._limits, self.h, lo, hi)
        return lo, hi

    def desired_twist(self, R: np.ndarray, p: np.ndarray, target: np.ndarray | None,
                      twist_ff: np.ndarray, q_last: float | None = None) -> np.ndarray:
        """Desired grasp-point twist [ω; v] (6) [rad/s, m/s]: feed-forward + pose feedback.

        With ``q_last`` (joint 7 [rad]) the orientation error's turn about the tool axis goes
        the way that keeps joint 7 inside its limits (:mod:`drake_fold.control.wrist_yaw`).
        The angular part is capped at ``angular_speed_limit``, the linear part at
        ``cartesian_speed_limit``. Compiled: :func:`~.diff_ik_kernels.desired_twist_into`.

        Raises:
            ValueError: the target's quaternion has no direction.
        """
        V = np.empty(6)
        has_target = target is not None
        status = ik_kernels.desired_twist_into(
            as_f64(R), as_f64(p), as_f64(target) if has_target else self._no_target,
            has_target, as_f64(twist_ff), 0.0 if q_last is None else float(q_last),
            q_last is not None, self._twist_params, V)
        if status == ik_kernels.KERNEL_BAD_QUATERNION:
            raise ValueError(f"quaternion has no direction: {target[3:7]}")
        return V

    def solve_velocity(self, q: np.ndarray, v_prev: np.ndarray, J: np.ndarray,
                       V: np.ndarray) -> tuple[np.ndarray, int]:
        """Joint velocities (7) [rad/s] that best realise twist ``V``; and a status code."""
        ik_kernels.qp_data_into(
            as_f64(q), as_f64(v_prev), as_f64(J), as_f64(V), self.w_sqrt, self._limits,
            self._qp_params, self._speed_dirs, self.use_speed_cap, self._P_flat_i,
            self._A_flat_i, self._A_full, self._Px, self._qvec, self._l, self._u, self._x0,
            self._Ax)
        return self._solve_qp(q, v_prev, J)

    def _solve_qp(self, q: np.ndarray, v_prev: np.ndarray, J: np.ndarray
                  ) -> tuple[np.ndarray, int]:
        """Solve the QP whose data the kernels wrote; clip to the box; brake on failure."""
        lo, hi = self._l[:7], self._u[:7]
        x, status_val = self.qp.solve(
            q=self._qvec, lower=self._l, upper=self._u, Px=self._Px,
            Ax=self._Ax if self.use_speed_cap else None, x0=self._x0)
        if status_val == SOLVED and vec.all_finite(x):
            return np.minimum(np.maximum(x, lo), hi), STATUS_OK
        if x is not None and vec.all_finite(x) and status_val in (INACCURATE, MAX_ITER):
            v = np.minimum(np.maximum(x, lo), hi)
            if not self.use_speed_cap or (_SPEED_DIRECTIONS @ (J[3:] @ v)).max() <= (
                    self.speed_rhs * 1.001):
                return v, STATUS_INACCURATE
        return self.braking_velocity(q, v_prev), STATUS_SOLVER_FAILED

    def braking_velocity(self, q: np.ndarray, v_prev: np.ndarray) -> np.ndarray:
        """Decelerate toward rest within the box (the reaction to a failed solve or bad input)."""
        lo, hi = self.velocity_box(q, v_prev)
        return np.clip(np.zeros(7), lo, hi)

    def step(self, q: np.ndarray, v_prev: np.ndarray, target: np.ndarray | None,
             twist_ff: np.ndarray) -> tuple[np.ndarray, np.ndarray, int]:
        """One tick: the next commanded joints.

        Args:
            q: current commanded joints (7) [rad].
            v_prev: previous commanded joint velocity (7) [rad/s].
            target: grasp-point target [x, y, z, qw, qx, qy, qz] in W [m] or None (velocity only).
            twist_ff: feed-forward grasp-point twist [ω; v] in W (6) [rad/s, m/s].

        Returns:
            ``(q_next (7) [rad], v (7) [rad/s], status)``; on bad input or a failed solve the
            joints brake to rest (status ``STATUS_BAD_INPUT`` / ``STATUS_SOLVER_FAILED``).
        """
        q = np.asarray(q, dtype=float)
        v_prev = np.asarray(v_prev, dtype=float)
        ok = vec.all_finite(twist_ff) and (target is None or vec.all_finite(target))
        if ok and target is not None:
            ok = float(np.dot(target[3:7], target[3:7])) > 1e-12
        if not ok:
            v = self.braking_velocity(q, v_prev)
            return q + self.h * v, v, STATUS_BAD_INPUT
        has_target = target is not None
        status = ik_kernels.tick_data_into(
            as_f64(q), self.arm.dh_rows, kin.GRASP_OFFSET, as_f64(v_prev), as_f64(target) if has_target else self._no_target,
            has_target, as_f64(twist_ff), self.joint_aware_wrist, self.w_sqrt, self._limits,
            self._twist_params, self._qp_params, self._speed_dirs, self.use_speed_cap,
            self._P_flat_i, self._A_flat_i, self._A_full, self._Px, self._qvec, self._l,
            self._u, self._x0, self._Ax, self._J)
        if status == ik_kernels.KERNEL_BAD_QUATERNION:
            raise ValueError(f"quaternion has no direction: {target[3:7]}")
        v, status = self._solve_qp(q, v_prev, self._J)
        return q + self.h * v, v, status
