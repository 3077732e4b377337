"""The collaborative MPC's QP (osqp, sparse, set up once) over the grasp-point position.

The robot's corner follows the operator's corner so that the held edge stays straight and is
never over-stretched. Over a horizon of ``N`` steps of length ``h`` the QP chooses knot velocities
``v_1..v_N`` (3 each; ``v_0`` is the current command velocity) and positions ``p_1..p_N``::

    min  Σ_k (p_k − r_k)ᵀ W (p_k − r_k) + w_v ‖v_k − ṙ_k‖² + w_a ‖v_k − v_{k−1}‖² + w_s s_k²
    s.t. p_{k+1} = p_k + h (v_k + v_{k+1})/2        (velocity piecewise linear in time)
         |v_k − v_{k−1}| ≤ a h per axis,  v_k,xy in the inner S-gon of the speed disc,
         |v_k,z| ≤ v_z,  box_lo ≤ p_k ≤ box_hi (z ≥ table + min height),
         n_kᵀ (p_k − c_k) ≤ L + s_k,  s_k ≥ 0        (edge length, linearised about the last plan)

The reference is ``r_k = c_k + e + δ``: ``c_k`` the operator's corner predicted from the hand
tracker (latency compensated by linear extrapolation), ``e`` the held edge from the operator's
corner to the robot's (at most ``L`` long), ``δ`` the admittance offset. ``n_k`` is the unit
direction of ``p_k − c_k`` in the previous plan; the matrix is rewritten (one refactorisation)
only when a direction turned by more than :data:`NORMAL_UPDATE_ANGLE`, so most ticks only
update vectors. Speeds hold along the whole piecewise-linear velocity since the constraint sets
are convex.

The follower's state and the fold geometry around it are in :mod:`~.mpc_core`.
"""

from __future__ import annotations

import math

import numpy as np
import scipy.sparse as sp

from drake_fold.control import follower_kernels
from drake_fold.control.diff_ik_core import INACCURATE, MAX_ITER, OSQP_INF, SOLVED, OsqpWorkspace
from drake_fold.numerics import vec
from drake_fold.numerics.compiled import as_f64, fmax, fmin

#: Edge-constraint directions are refreshed when one turned by more than this [rad].
NORMAL_UPDATE_ANGLE = math.radians(2.0)

#: mpc_status codes.
MPC_OK, MPC_INACCURATE, MPC_NO_PLAN, MPC_BAD_INPUT, MPC_SOLVER_FAILED = 0, 1, 2, 3, 4


def stopping_box(p0: list[float], v0: list[float], box_lo: list[float], box_hi: list[float],
                 two_a: float) -> tuple[list[float], list[float]]:
    """The workspace box ``(lo, hi)`` [m] widened, per axis, by the stopping distance
    ``v²/(2a)`` [m] of a command at ``p0`` [m] moving at ``v0`` [m/s] outward (``two_a`` is 2a
    [m/s²]): a command already outside or heading out is never asked to stop faster than it can.
    """
    lo, hi = [], []
    for p, v, bl, bh in zip(p0, v0, box_lo, box_hi, strict=True):
        d_stop = v * v / two_a
        lo.append(fmin(bl, p - (d_stop if v < 0.0 else 0.0)))
        hi.append(fmax(bh, p + (d_stop if v > 0.0 else 0.0)))
    return lo, hi


class CollaborativeMpcCore:
    """The sparse osqp MPC, set up once; :meth:`solve` updates vectors and warm-starts.

    Args:
        preset: :class:`~drake_fold.control.presets.MpcPreset`.
        table_top_height: table top above the robot base [m] (for the minimum height).
    """

    def __init__(self, preset, table_top_height: float = 0.20) -> None:
        self.preset = pr = preset
        N, h = pr.horizon, pr.step
        self.N, self.h = N, h
        S = pr.speed_polygon_sides
        self.box_lo = np.array(pr.workspace_min, dtype=float)
        self.box_lo[2] = max(self.box_lo[2], table_top_height + pr.min_height_over_table)
        self.box_hi = np.array(pr.workspace_max, dtype=float)
        if not (self.box_lo < self.box_hi).all():
            raise ValueError("workspace box is empty above the table's minimum height")
        self._box_lo_l, self._box_hi_l = self.box_lo.tolist(), self.box_hi.tolist()
        vxy = math.sqrt(pr.max_speed ** 2 - pr.max_vertical_speed ** 2)
        ang = (np.arange(S) + 0.5) * 2.0 * math.pi / S
        self.sides = np.c_[np.cos(ang), np.sin(ang)]
        self.side_rhs = vxy * math.cos(math.pi / S)  # vertices on the disc of radius vxy
        nv, npos = 3 * N, 3 * N
        self.iv, self.ip, self.isl = 0, nv, nv + npos
        n = nv + npos + N
        self.n = n
        # ---- cost (constant) ------------------------------------------------------------
        Wp = np.array([pr.position_weight, pr.position_weight, pr.vertical_weight])
        wpos = np.tile(Wp, N)
        wpos[-3:] *= 1.0 + pr.terminal_weight
        self.wpos = wpos
        Pv = 2.0 * pr.velocity_weight * sp.eye(nv)
        Dd = sp.eye(N) - sp.eye(N, k=-1)  # v_k − v_{k−1} (v_0 enters the linear term)
        Pv = Pv + 2.0 * pr.acceleration_weight * sp.kron(Dd.T @ Dd, sp.eye(3))
        P = sp.block_diag([Pv, sp.diags(2.0 * wpos), 2.0 * pr.edge_slack_weight * sp.eye(N)])
        # ---- constraints -------------------------------------------------------------------
        blocks, self.row = [], {}
        r = 0

        def add(name, M):
            nonlocal r
            blocks.append(sp.csc_matrix(M))
            self.row[name] = (r, r + M.shape[0])
            r += M.shape[0]

        Ivv = sp.eye(nv)
        Zv = sp.csc_matrix((nv, nv))
        # dynamics: p_k − p_{k−1} − h/2 (v_{k−1} + v_k) = 0  (p_0, v_0 in the bounds)
        Dp = sp.kron(sp.eye(N) - sp.eye(N, k=-1), sp.eye(3))
        Sv = sp.kron(sp.eye(N) + sp.eye(N, k=-1), sp.eye(3))
        add("dyn", sp.hstack([-0.5 * h * Sv, Dp, sp.csc_matrix((nv, N))]))
        add("speed_xy", sp.hstack([sp.kron(sp.eye(N), np.c_[self.sides, np.zeros(S)]),
                                   sp.csc_matrix((S * N, npos + N))]))
        add("speed_z", sp.hstack([sp.kron(sp.eye(N), np.array([[0.0, 0.0, 1.0]])),
                                  sp.csc_matrix((N, npos + N))]))
        add("accel", sp.hstack([sp.kron(Dd, sp.eye(3)), sp.csc_matrix((nv, npos + N))]))
        add("box", sp.hstack([Zv, Ivv, sp.csc_matrix((npos, N))]))
        ones_pattern = sp.kron(sp.eye(N), np.ones((1, 3)))
        add("edge", sp.hstack([sp.csc_matrix((N, nv)), ones_pattern, -sp.eye(N)]))
        add("slack", sp.hstack([sp.csc_matrix((N, nv + npos)), sp.eye(N)]))
        A = sp.vstack(blocks, format="csc")
        A.sort_indices()
        self.m = A.shape[0]
        self.A = A
        # Where the edge normals live in A.data (csc: column-major, rows sorted).
        e0, _ = self.row["edge"]
        self._edge_data_idx = np.empty((N, 3), dtype=int)
        for k in range(N):
            for j in range(3):
                col = self.ip + 3 * k + j
                start, end = A.indptr[col], A.indptr[col + 1]
                rows = A.indices[start:end]
                self._edge_data_idx[k, j] = start + int(np.nonzero(rows == e0 + k)[0][0])
        self.normals = np.tile([1.0, 0.0, 0.0], (N, 1))
        A.data[self._edge_data_idx.reshape(-1)] = self.normals.reshape(-1)
        self.lower = np.zeros(self.m)
        self.upper = np.zeros(self.m)
        self._fill_constant_bounds()
        # shift(): knot k takes knot k + 1's values, the last knot repeats (one gather).
        nxt = np.minimum(np.arange(N) + 1, N - 1)
        knots3 = (3 * nxt[:, None] + np.arange(3)).reshape(-1)
        self._shift_index = np.concatenate([knots3, self.ip + knots3, self.isl + nxt])
        self._cos_update = math.cos(NORMAL_UPDATE_ANGLE)
        # Rows of the blocks solve() rewrites, and its constant cost factors.
        self._dyn_row, self._accel_row = self.row["dyn"][0], self.row["accel"][0]
        self._box_rows, self._edge_rows = self.row["box"], self.row["edge"]
        self._q_template = np.zeros(n)
        self._q_template[self.isl:] = 0.1 * pr.edge_slack_weight
        self._q_velocity = -2.0 * pr.velocity_weight
        self._q_accel = -2.0 * pr.acceleration_weight
        self._q_position = -2.0 * self.wpos
        # The compiled kernel's index and scalar vectors (follower_kernels' docstring).
        self._rows = np.array([self._dyn_row, self._accel_row, *self._box_rows, *self._edge_rows,
                               self.ip, self.isl], dtype=np.int64)
        self._params = np.array([h, pr.max_acceleration * h, 2.0 * pr.max_acceleration, 0.0,
                                 self._cos_update, OSQP_INF, self._q_velocity, self._q_accel])
        self._q = np.zeros(n)  # the linear cost, rewritten each tick (osqp copies it)
        self._last_x: np.ndarray | None = None
        self._no_base = np.zeros(n)
        self.normals = np.ascontiguousarray(self.normals, dtype=float)
        self.qp = OsqpWorkspace(P, np.zeros(n), A, self.lower, self.upper,
                                eps_abs=pr.solver_tolerance, eps_rel=pr.solver_tolerance,
                                max_iter=pr.max_iterations)
        self.refactorisations = 0

    def _fill_constant_bounds(self) -> None:
        pr, h = self.preset, self.h
        a, b = self.row["dyn"]
        self.lower[a + 3:b], self.upper[a + 3:b] = 0.0, 0.0
        a, b = self.row["speed_xy"]
        self.lower[a:b], self.upper[a:b] = -OSQP_INF, self.side_rhs
        a, b = self.row["speed_z"]
        self.lower[a:b], self.upper[a:b] = -pr.max_vertical_speed, pr.max_vertical_speed
        a, b = self.row["accel"]
        self.lower[a:b], self.upper[a:b] = -pr.max_acceleration * h, pr.max_acceleration * h
        a, b = self.row["slack"]
        self.lower[a:b], self.upper[a:b] = 0.0, OSQP_INF
        a, b = self.row["edge"]
        self.lower[a:b] = -OSQP_INF

    def solve(self, p0: np.ndarray, v0: np.ndarray, ref_pos: np.ndarray, ref_vel: np.ndarray,
              corner_pos: np.ndarray, edge_limit: float, warm: np.ndarray | None = None,
              linearize_at: np.ndarray | None = None) -> tuple[np.ndarray, np.ndarray, int]:
        """Plan the horizon.

        Args:
            p0, v0: current commanded grasp-point position [m] and velocity [m/s] (3 each).
            ref_pos, ref_vel: (N, 3) reference positions [m] and velocities [m/s].
            corner_pos: (N, 3) predicted operator corner [m].
            edge_limit: maximum corner distance ``L`` [m] (≤ 0 disables the constraint).
            warm: previous solution (n) to warm-start from (shifted by the caller), or None.
            linearize_at: solution (n) whose positions set the edge-constraint normals
                (default ``warm``; the caller passes the one-step-shifted plan when it
                warm-starts from the unshifted one).

        Returns:
            ``(v (N, 3) knot velocities, p (N, 3) positions, status)`` with status
            :data:`MPC_OK`, :data:`MPC_INACCURATE` or :data:`MPC_SOLVER_FAILED` (then v, p are
            zeros and the caller must hold).
        """
        base = linearize_at if linearize_at is not None else warm
        self._params[3] = edge_limit
        q = self._q
        if follower_kernels.qp_vectors_into(
                as_f64(p0), as_f64(v0), as_f64(ref_pos), as_f64(ref_vel), as_f64(corner_pos),
                as_f64(base) if base is not None else self._no_base, base is not None,
                self.normals, self.box_lo, self.box_hi, self._rows, self._params,
                self._q_template, self._q_position, self.lower, self.upper, q):
            self.A.data[self._edge_data_idx.reshape(-1)] = self.normals.reshape(-1)
            Ax = self.A.data
            self.refactorisations += 1
        else:
            Ax = None
        x, status_val = self.qp.solve(q=q, lower=self.lower, upper=self.upper, Ax=Ax, x0=warm)
        self._last_x = x  # (a copy of osqp's solution, never written: shared by last_solution)
        result = self._accept(x, status_val, v0)
        if result is not None:
            return result
        return np.zeros((self.N, 3)), np.zeros((self.N, 3)), MPC_SOLVER_FAILED

    def _accept(self, x: np.ndarray | None, status_val: int, v0: np.ndarray
                ) -> tuple[np.ndarray, np.ndarray, int] | None:
        """``(v, p, status)`` of a usable solution (solved, or inaccurate but feasible), else
        None."""
        if x is None or not vec.all_finite(x) or status_val not in (SOLVED, INACCURATE,
                                                                         MAX_ITER):
            return None
        N = self.N
        v = x[:3 * N].reshape(N, 3)
        p = x[self.ip:self.isl].reshape(N, 3)
        if status_val == SOLVED:
            return v, p, MPC_OK
        if self._feasible(v, v0):
            return v, p, MPC_INACCURATE
        return None

    def _feasible(self, v: np.ndarray, v0: np.ndarray, tol: float = 1e-3) -> bool:
        """Speed and acceleration constraints hold (for an inaccurate solution)."""
        pr = self.preset
        if (v[:, :2] @ self.sides.T).max() > self.side_rhs + tol:
            return False
        if np.abs(v[:, 2]).max() > pr.max_vertical_speed + tol:
            return False
        dv = np.diff(np.vstack([v0, v]), axis=0)
        return bool(np.abs(dv).max() <= pr.max_acceleration * self.h + tol)

    def shift(self, x: np.ndarray) -> np.ndarray:
        """A solution shifted one horizon step (for warm starts; last step repeated)."""
        return x[self._shift_index]

    def last_solution(self) -> np.ndarray | None:
        """The raw primal solution of the last solve (n; None before the first). Read only by
        contract: it is the array :meth:`solve` got from osqp, shared, never written."""
        return self._last_x
