"""Grasp bookkeeping of the cloth: which particles each grasp holds, and their targets.

Pure numpy. A grasp that closes (open → closed) holds the particles chosen by
:func:`~drake_fold.sim.cloth.core.select_held` (the nearest within the radius plus the
particles of other stacked layers under/over it); each is pinned to the grasp point plus its
offset at the moment of closing, so closing causes no jump. Opening releases everything.
"""

from __future__ import annotations

import dataclasses

import numpy as np

from drake_fold.sim.cloth.core import Attachments, select_held
from drake_fold.sim.cloth.geometry import ClothGrid


@dataclasses.dataclass
class GraspMemory:
    """What the cloth remembers of the grasp inputs from its previous update.

    Attributes:
        points: (K, 3) grasp points at the previous update [m] (0 where invalid).
        valid: (K,) the previous point was finite.
        closed: (K,) the grasp was closed (and valid).
    """

    points: np.ndarray
    valid: np.ndarray
    closed: np.ndarray

    @staticmethod
    def initial(k: int) -> GraspMemory:
        return GraspMemory(np.zeros((k, 3)), np.zeros(k, bool), np.zeros(k, bool))

    def pack(self) -> np.ndarray:
        """Flat vector [points (3K), valid (K), closed (K)] for a discrete state group."""
        return np.concatenate([self.points.ravel(), self.valid.astype(float),
                               self.closed.astype(float)])

    @staticmethod
    def unpack(vec: np.ndarray, k: int) -> GraspMemory:
        v = np.asarray(vec, float)
        return GraspMemory(v[:3 * k].reshape(k, 3), v[3 * k:4 * k] > 0.5, v[4 * k:5 * k] > 0.5)


def update_held(grid: ClothGrid, x: np.ndarray, g: np.ndarray, closed: np.ndarray,
                closed_prev: np.ndarray, held: np.ndarray, offsets: np.ndarray,
                radius: float, layers: int) -> tuple[np.ndarray, np.ndarray]:
    """New held particles and offsets after the grasp inputs of this update.

    Args:
        grid: cloth grid; x: (N, 3) particle positions [m].
        g: (K, 3) grasp points [m]; closed: (K,) closed now; closed_prev: (K,) closed before.
        held: (K, L) held particle indices (−1 = none); offsets: (K, L, 3) [m].
        radius: grasp reach [m]; layers: L.

    Returns:
        (held, offsets) as new arrays.
    """
    held = np.array(held, int, copy=True)
    offsets = np.array(offsets, float, copy=True)
    for k in range(len(closed)):
        if not closed[k]:
            held[k] = -1
            offsets[k] = 0.0
        elif not closed_prev[k]:
            chosen = select_held(grid, x, g[k], radius, layers)
            held[k] = -1
            offsets[k] = 0.0
            held[k, :len(chosen)] = chosen
            offsets[k, :len(chosen)] = x[chosen] - g[k]
    return held, offsets


def attachments_for_step(held: np.ndarray, offsets: np.ndarray, g: np.ndarray,
                         g_vel: np.ndarray) -> Attachments:
    """Attachments of all grasps for one solver step with grasp points ``g`` (K, 3) [m] moving
    at ``g_vel`` (K, 3) [m/s]."""
    k_idx, slot = np.nonzero(held >= 0)
    if len(k_idx) == 0:
        return Attachments.empty()
    return Attachments(held[k_idx, slot], g[k_idx] + offsets[k_idx, slot], g_vel[k_idx],
                       k_idx)


def slip_offsets(held: np.ndarray, offsets: np.ndarray, x: np.ndarray, g: np.ndarray,
                 stiffness: float, max_force: float) -> np.ndarray:
    """Offsets after the pinch slips where a held particle pulls harder than ``max_force``.

    A held particle whose attachment spring force ``stiffness × |x_i − (g + offset)|``
    exceeds ``max_force`` [N] slides in the pinch: its offset moves towards it until the force
    is ``max_force`` (like a pinch's friction limit). Returns new (K, L, 3) offsets.
    """
    out = np.array(offsets, float, copy=True)
    k_idx, slot = np.nonzero(held >= 0)
    if len(k_idx) == 0:
        return out
    target = g[k_idx] + out[k_idx, slot]
    d = x[held[k_idx, slot]] - target
    dist = np.linalg.norm(d, axis=1)
    limit = max_force / stiffness
    over = dist > limit
    if np.any(over):
        move = d[over] * (1.0 - limit / dist[over])[:, None]
        out[k_idx[over], slot[over]] += move
    return out
