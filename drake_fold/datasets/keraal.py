"""Readers for the KERAAL Kinect v2 + Vicon recordings and their registration.

The recordings (``../shared/data/kinect_vicon_keraal``, BSD-2-Clause, Nguyen et al. IJCNN 2024)
hold one trial recorded at once by a Kinect v2 and a Vicon system:

* Kinect files: one row per frame (≈30 Hz, no timestamps), 25 joints × 7 values
  ``x y z qx qy qz qw``; positions in metres, Kinect camera space.
* Vicon files: one row per frame (≈2× the Kinect rows), 17 targets × 7 values
  ``x y z qx qy qz qw``; positions in millimetres, Vicon world frame. Target 9 is the
  right hand, 10 the left hand.

:func:`register_kinect_to_vicon` finds the rigid transform ``(R, t)`` with
``p_vicon ≈ R · p_kinect + t``, the time offset and the Vicon rate, so that the two streams can
be compared sample by sample.
"""

from __future__ import annotations

import dataclasses
from pathlib import Path

import numpy as np
from scipy.optimize import minimize

KINECT_JOINTS = 25
VICON_TARGETS = 17
VICON_RIGHT_HAND = 9
VICON_LEFT_HAND = 10
#: Vicon target names in file order.
VICON_TARGET_NAMES = (
    "RightForearm", "LeftForearm", "RightArm", "LeftArm", "Chest", "RightThigh", "LeftThigh",
    "RightShoulder", "LeftShoulder", "RightHand", "LeftHand", "RightFoot", "LeftFoot", "Hips",
    "Head", "RightTibia", "LeftTibia",
)


def _load_rows(path: str | Path, n_items: int, what: str) -> np.ndarray:
    p = Path(path)
    if not p.is_file():
        raise FileNotFoundError(f"{what} file not found: {p}")
    try:
        data = np.loadtxt(p, ndmin=2)
    except ValueError as e:
        raise ValueError(f"{p}: not a table of numbers ({e})") from None
    if data.shape[1] != 7 * n_items:
        raise ValueError(
            f"{p}: expected {7 * n_items} columns ({n_items} × 7), got {data.shape[1]}")
    if not np.all(np.isfinite(data)):
        raise ValueError(f"{p}: contains NaN or inf")
    return data.reshape(len(data), n_items, 7)[:, :, :3].copy()


def load_kinect(path: str | Path) -> np.ndarray:
    """Joint positions of a KERAAL Kinect file.

    Args:
        path: a ``G3-Kinect-*.txt`` file.

    Returns:
        (N, 25, 3) joint positions [m] in the Kinect camera frame, joints in Kinect v2 order.

    Raises:
        FileNotFoundError: the file does not exist.
        ValueError: the file is not a table of 175 finite numbers per row.
    """
    return _load_rows(path, KINECT_JOINTS, "Kinect")


def load_vicon(path: str | Path) -> np.ndarray:
    """Target positions of a KERAAL Vicon file.

    Args:
        path: a ``G3-Vicon-*.txt`` file.

    Returns:
        (M, 17, 3) target positions [m] (converted from mm) in the Vicon frame; target 9 is the
        right hand, 10 the left hand.

    Raises:
        FileNotFoundError: the file does not exist.
        ValueError: the file is not a table of 119 finite numbers per row.
    """
    return _load_rows(path, VICON_TARGETS, "Vicon") / 1000.0


def kabsch(A: np.ndarray, B: np.ndarray) -> tuple[np.ndarray, np.ndarray]:
    """Least-squares rigid transform with ``B ≈ R A + t`` (proper rotation, det R = +1).

    Args:
        A, B: (n, 3) paired points.

    Returns:
        R (3, 3), t (3,).
    """
    A = np.asarray(A, float).reshape(-1, 3)
    B = np.asarray(B, float).reshape(-1, 3)
    ca, cb = A.mean(axis=0), B.mean(axis=0)
    H = (A - ca).T @ (B - cb)
    U, _, Vt = np.linalg.svd(H)
    d = np.sign(np.linalg.det(Vt.T @ U.T)) or 1.0
    R = Vt.T @ np.diag([1.0, 1.0, d]) @ U.T
    return R, cb - R @ ca


@dataclasses.dataclass
class Registration:
    """Kinect → Vicon registration of one recording.

    Attributes:
        R: (3, 3) rotation, Kinect frame → Vicon frame.
        t: (3,) translation [m]; ``p_vicon = R @ p_kinect + t``.
        time_offset: Vicon time minus Kinect time of the same instant [s]; Kinect frame ``i`` is
            at ``i / kinect_rate`` and matches Vicon time ``i / kinect_rate + time_offset``
            (Vicon row ``j`` is at ``j / vicon_rate``).
        vicon_rate: estimated Vicon sample rate [Hz].
        kinect_rate: the assumed Kinect rate [Hz].
        kinect_times: (n,) times [s] of the Kinect frames that overlap the Vicon recording.
        kinect_in_vicon: (n, 3) (or (n, J, 3)) those Kinect positions mapped into the Vicon
            frame [m].
        vicon_at_kinect: (n, 3) (or (n, J, 3)) Vicon positions linearly resampled at those
            times [m].
        kinect_index: (n,) indices of those frames in the Kinect input.
        rms: RMS distance between the two paired arrays, over all pairs [m].
        inliers: mask shaped like ``kinect_in_vicon`` without its last axis: the pairs the
            trimmed fit used (all True for ``keep_fraction = 1``).
        fit_rms: RMS distance over the inliers [m].
    """

    R: np.ndarray
    t: np.ndarray
    time_offset: float
    vicon_rate: float
    kinect_rate: float
    kinect_times: np.ndarray
    kinect_in_vicon: np.ndarray
    vicon_at_kinect: np.ndarray
    kinect_index: np.ndarray
    rms: float
    inliers: np.ndarray
    fit_rms: float

    @property
    def residual(self) -> np.ndarray:
        """Kinect minus Vicon in the Vicon frame [m], shaped like ``kinect_in_vicon``."""
        return self.kinect_in_vicon - self.vicon_at_kinect


def _pair(K: np.ndarray, V: np.ndarray, kinect_rate: float, vicon_rate: float, offset: float,
          min_overlap: int):
    """Kinect frames overlapping the Vicon record and the Vicon points resampled at them."""
    n, m = len(K), len(V)
    t_k = np.arange(n) / kinect_rate
    idx = (t_k + offset) * vicon_rate
    ok = (idx >= 0.0) & (idx <= m - 1)
    if ok.sum() < min_overlap:
        return None
    x = idx[ok]
    j0 = np.minimum(np.floor(x).astype(int), m - 2)
    w = (x - j0)[:, None, None]
    Vi = (1.0 - w) * V[j0] + w * V[j0 + 1]
    return np.flatnonzero(ok), t_k[ok], Vi


def _robust_fit(A: np.ndarray, B: np.ndarray, keep: float, iterations: int = 3):
    """Kabsch on the ``keep`` fraction of pairs with the smallest residuals (trimmed LS).

    Returns:
        R, t, the inlier mask and the RMS residual over the inliers [m].
    """
    inl = np.ones(len(A), bool)
    R, t = kabsch(A, B)
    if keep < 1.0:
        for _ in range(iterations):
            r = np.linalg.norm(B - (A @ R.T + t), axis=1)
            inl = r <= np.quantile(r, keep)
            R, t = kabsch(A[inl], B[inl])
    r = B - (A @ R.T + t)
    return R, t, inl, float(np.sqrt(np.mean(np.sum(r[inl] ** 2, axis=1))))


def _cost(K, V, kinect_rate, vicon_rate, offset, min_overlap, keep) -> float:
    paired = _pair(K, V, kinect_rate, vicon_rate, offset, min_overlap)
    if paired is None:
        return np.inf
    ok, _, Vi = paired
    return _robust_fit(K[ok].reshape(-1, 3), Vi.reshape(-1, 3), keep)[3]


def register_kinect_to_vicon(
    kinect_xyz: np.ndarray,
    vicon_xyz: np.ndarray,
    kinect_rate: float = 30.0,
    *,
    max_offset: float = 1.0,
    rate_range: tuple[float, float] = (0.85, 1.15),
    min_overlap_fraction: float = 0.6,
    keep_fraction: float = 1.0,
) -> Registration:
    """Register a Kinect trajectory to the simultaneous Vicon trajectory of the same point.

    The Vicon rate is searched around ``kinect_rate · M / N`` (the recordings cover the same
    interval) and the time offset in ``±max_offset``; for every candidate the Vicon track is
    resampled at the Kinect times and a Kabsch fit gives the rigid transform; the candidate with
    the lowest RMS residual wins (coarse grid, then a Nelder–Mead refinement).

    Args:
        kinect_xyz: (N, 3) Kinect positions [m] (camera frame), one per frame at kinect_rate;
            or (N, J, 3) for J paired body points fitted together (a better-conditioned
            rotation when one point hardly moves).
        vicon_xyz: (M, 3) Vicon positions [m] of the same body point, or (M, J, 3).
        kinect_rate: Kinect frame rate [Hz].
        max_offset: largest |time offset| searched [s].
        rate_range: Vicon rate search range as factors of the nominal ``kinect_rate · M / N``.
        min_overlap_fraction: fewest Kinect frames that must overlap, as a fraction of N.
        keep_fraction: fraction of the point pairs the fit uses (least trimmed squares: the
            pairs with the largest residuals are left out, re-chosen 3 times); 1 = plain least
            squares. Below 1 a Kinect tracking failure lasting many frames (ELK: the hand
            jumps by 0.9 m for 1.3 s) cannot drag the transform. ``rms`` is still over *all*
            pairs.

    Returns:
        The :class:`Registration`.

    Raises:
        ValueError: bad shapes, non-finite values, too few samples, or no overlap found.
    """
    K = np.asarray(kinect_xyz, float)
    V = np.asarray(vicon_xyz, float)
    single = K.ndim == 2
    if single:
        K, V = K[:, None, :], V[:, None, :] if V.ndim == 2 else V
    if (K.ndim != 3 or V.ndim != 3 or K.shape[2] != 3 or V.shape[2] != 3
            or K.shape[1] != V.shape[1]):
        raise ValueError(f"expected (N, 3) and (M, 3) (or (N, J, 3) and (M, J, 3)) arrays, got "
                         f"{np.shape(kinect_xyz)} and {np.shape(vicon_xyz)}")
    if len(K) < 10 or len(V) < 10:
        raise ValueError(f"need at least 10 samples each, got {len(K)} and {len(V)}")
    if not (np.all(np.isfinite(K)) and np.all(np.isfinite(V))):
        raise ValueError("kinect_xyz and vicon_xyz must be finite")
    if not kinect_rate > 0:
        raise ValueError(f"kinect_rate must be > 0, got {kinect_rate}")
    if not 0.5 <= keep_fraction <= 1.0:
        raise ValueError(f"keep_fraction must be in [0.5, 1], got {keep_fraction}")
    n, m = len(K), len(V)
    min_overlap = max(10, int(np.ceil(min_overlap_fraction * n)))
    nominal = kinect_rate * m / n
    rates = np.linspace(rate_range[0] * nominal, rate_range[1] * nominal, 31)
    offsets = np.arange(-max_offset, max_offset + 1e-9, 0.5 / kinect_rate)
    best = (np.inf, nominal, 0.0)
    for rate in rates:
        for off in offsets:
            c = _cost(K, V, kinect_rate, rate, off, min_overlap, keep_fraction)
            if c < best[0]:
                best = (c, rate, off)
    if not np.isfinite(best[0]):
        raise ValueError("no rate/offset gives enough overlap between the recordings")
    res = minimize(lambda x: _cost(K, V, kinect_rate, x[0], x[1], min_overlap, keep_fraction),
                   x0=[best[1], best[2]], method="Nelder-Mead",
                   options={"xatol": 1e-4, "fatol": 1e-7,
                            "initial_simplex": [[best[1], best[2]],
                                                [best[1] + 0.3, best[2]],
                                                [best[1], best[2] + 0.3 / kinect_rate]]})
    rate, off = (res.x if res.fun < best[0] else (best[1], best[2]))
    ok, t_k, Vi = _pair(K, V, kinect_rate, float(rate), float(off), min_overlap)
    R, t, inl, fit_rms = _robust_fit(K[ok].reshape(-1, 3), Vi.reshape(-1, 3), keep_fraction)
    Kv = K[ok] @ R.T + t
    rms = float(np.sqrt(np.mean(np.sum((Kv - Vi) ** 2, axis=-1))))
    inl = inl.reshape(Kv.shape[:2])
    if single:
        Kv, Vi, inl = Kv[:, 0], Vi[:, 0], inl[:, 0]
    return Registration(R=R, t=t, time_offset=float(off), vicon_rate=float(rate),
                        kinect_rate=float(kinect_rate), kinect_times=t_k, kinect_in_vicon=Kv,
                        vicon_at_kinect=Vi, kinect_index=ok, rms=rms, inliers=inl,
                        fit_rms=fit_rms)
