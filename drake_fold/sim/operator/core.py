"""The scripted operator's pure core: fold geometry, minimum-jerk motions and the script.

Fold geometry (the decision model computes the robot's side independently with the same rule):

* An *outline* is the cloth's rectangle as 4 points in cyclic order (for fold 1 the cloth's
  corners ``[BR, BL, TL, TR]``).
* The human grabs corner ``A``. Its two neighbours on the outline are candidates for the robot
  corner ``B``. The *hand line* ``h`` is the horizontal part of ``HandRight − WristRight``; the
  held edge is the edge ``A→n`` with the largest ``cos∠(h, n − A)`` (signed: the hand points
  along the edge toward the robot's corner). So ``B`` = that neighbour.
* The fold carries the held edge ``A–B`` onto the opposite edge: the human's target ``D`` is
  ``A``'s other neighbour, the robot's target ``C`` is ``B``'s other neighbour (diagonally
  opposite ``A``). The fold line joins the mid-points of ``A–D`` and ``B–C``.
* Fold 2 acts on the doubled cloth whose outline after fold 1 is
  ``[D, C, mid(B0, C), mid(A0, D)]`` (``A0, B0`` the pre-fold positions); its held edge is
  perpendicular to fold 1's held edge (the second fold goes the other way).

Time profiles are minimum-jerk: ``s(τ) = 10τ³ − 15τ⁴ + 6τ⁵``.
"""

from __future__ import annotations

import dataclasses
from enum import IntEnum

import numpy as np


class Phase(IntEnum):
    """Operator script phases (``truth[0]``)."""

    WAIT_START = 0
    REACH = 1
    CLOSE = 2  # closing the hand and the human dwell
    WAIT_ROBOT = 3
    LIFT = 4  # the fold motion, first 20 % of the path
    CARRY = 5  # middle of the path (includes hesitation pauses)
    LAY = 6  # last 20 %, descending onto the target
    OPEN = 7
    WITHDRAW = 8
    PAUSE = 9  # between the folds
    DONE = 10
    HOVER = 11  # fault never_grab: the hand hovers over the corner, open, for ever


def min_jerk(tau: float | np.ndarray) -> float | np.ndarray:
    """Minimum-jerk position profile ``s(τ)`` for ``τ ∈ [0, 1]`` (clipped outside)."""
    t = np.clip(tau, 0.0, 1.0)
    return t**3 * (10.0 - 15.0 * t + 6.0 * t * t)


def min_jerk_velocity(tau: float | np.ndarray) -> float | np.ndarray:
    """``ds/dτ`` of :func:`min_jerk` (zero outside [0, 1])."""
    t = np.asarray(tau, float)
    v = 30.0 * t**2 * (1.0 - t) ** 2
    return np.where((t < 0) | (t > 1), 0.0, v)


@dataclasses.dataclass(frozen=True)
class FoldPlan:
    """One fold. Positions in W [m]; indices into the outline used to plan it.

    Attributes:
        outline: (4, 3) the rectangle planned on (cyclic order).
        human: index of A (the human's corner); robot: index of B.
        human_target: index of D; robot_target: index of C.
        hand_line: (3,) unit horizontal hand-line direction (A → B).
    """

    def __deepcopy__(self, memo):  # immutable (replaced, never mutated): share
        return self


    outline: np.ndarray
    human: int
    robot: int
    human_target: int
    robot_target: int
    hand_line: np.ndarray

    @property
    def p_A(self) -> np.ndarray:
        return self.outline[self.human]

    @property
    def p_D(self) -> np.ndarray:
        return self.outline[self.human_target]

    def doubled_outline(self) -> np.ndarray:
        """Outline of the cloth after this fold: ``[D, C, mid(B, C), mid(A, D)]``."""
        o = self.outline
        A, B, C, D = (o[i] for i in (self.human, self.robot, self.robot_target,
                                      self.human_target))
        return np.array([D, C, 0.5 * (B + C), 0.5 * (A + D)])


def neighbours(i: int) -> tuple[int, int]:
    """Indices of the two outline neighbours of corner ``i``."""
    return (i + 1) % 4, (i + 3) % 4


def held_edge_neighbour(outline: np.ndarray, human: int, hand_line: np.ndarray) -> int:
    """The neighbour of ``human`` whose edge is most parallel (signed) to ``hand_line``."""
    h = np.array([hand_line[0], hand_line[1]])
    best, best_cos = -1, -np.inf
    for n in neighbours(human):
        e = outline[n, :2] - outline[human, :2]
        c = float(h @ e) / (np.linalg.norm(h) * np.linalg.norm(e) + 1e-12)
        if c > best_cos:
            best, best_cos = n, c
    return best


def plan_fold(outline: np.ndarray, human: int, robot: int) -> FoldPlan:
    """The fold with the human at ``outline[human]`` and the robot at its neighbour ``robot``."""
    o = np.array(outline, dtype=float).reshape(4, 3)  # a copy: plans must not alias inputs
    if robot not in neighbours(human):
        raise ValueError(f"robot corner {robot} is not a neighbour of {human}")
    d = next(n for n in neighbours(human) if n != robot)
    c = next(n for n in neighbours(robot) if n != human)
    u = o[robot] - o[human]
    u[2] = 0.0
    return FoldPlan(outline=o, human=human, robot=robot, human_target=d, robot_target=c,
                    hand_line=u / np.linalg.norm(u))


def choose_fold(outline: np.ndarray, rng: np.random.Generator, operator_xy: np.ndarray,
                first_corner: int | None = None, direction: str = "random",
                perpendicular_to: np.ndarray | None = None) -> FoldPlan:
    """Choose the human's corner and the held edge.

    Args:
        outline: (4, 3) rectangle in cyclic order.
        rng: seeded generator.
        operator_xy: (2,) where the person stands; a random corner is one of the two nearest.
        first_corner: outline index to grab, or None for a random near corner.
        direction: "along_x" / "along_y": the held edge most parallel to W x / y;
            "random": either.
        perpendicular_to: if given (fold 2), the held edge most perpendicular to this vector
            (overrides ``direction``).
    """
    o = np.array(outline, dtype=float).reshape(4, 3)  # a copy: plans must not alias inputs
    if first_corner is None:
        dist = np.linalg.norm(o[:, :2] - np.asarray(operator_xy)[:2], axis=1)
        near = np.argsort(dist, kind="stable")[:2]
        human = int(near[rng.integers(2)])
    else:
        human = int(first_corner)
    cands = neighbours(human)
    edges = [o[n, :2] - o[human, :2] for n in cands]
    edges = [e / (np.linalg.norm(e) + 1e-12) for e in edges]
    if perpendicular_to is not None:
        p = np.asarray(perpendicular_to, float)[:2]
        p = p / (np.linalg.norm(p) + 1e-12)
        robot = cands[int(np.argmin([abs(e @ p) for e in edges]))]
    elif direction in ("along_x", "along_y"):
        axis = 0 if direction == "along_x" else 1
        robot = cands[int(np.argmax([abs(e[axis]) for e in edges]))]
    else:
        robot = cands[int(rng.integers(2))]
    return plan_fold(o, human, robot)


def fold_path(p_A: np.ndarray, p_D: np.ndarray, s: float, lift: float,
              lateral: float, drop: float = 0.0) -> np.ndarray:
    """Pinch point along the fold arc at path fraction ``s`` ∈ [0, 1].

    Horizontal: straight from A to D plus a lateral bow ``lateral · sin(πs)`` [m] (left of the
    A→D direction). Vertical: a lift ``lift · sin(πs)`` above the straight line from A to D
    lowered by ``drop`` at the end.
    """
    s = float(np.clip(s, 0.0, 1.0))
    d = p_D - p_A
    n = np.array([-d[1], d[0], 0.0])
    n /= np.linalg.norm(n) + 1e-12
    p = p_A + s * d + (lateral * np.sin(np.pi * s)) * n
    p[2] += lift * np.sin(np.pi * s) - drop * s
    return p


@dataclasses.dataclass(frozen=True)
class Hesitation:
    """A pause of ``duration`` [s] at path fraction ``at`` of the fold."""

    at: float
    duration: float


def progress_with_pause(t: float, T: float, pause: Hesitation | None) -> float:
    """Path fraction at time ``t`` into a motion of travel time ``T`` [s] (pause excluded).

    Without a pause: ``min_jerk(t / T)``. With one: two minimum-jerk pieces, ``0 → at`` and
    ``at → 1``, with times proportional to the path length, and a stop of ``pause.duration``
    between them (zero velocity at the stop, as when a person hesitates).
    """
    if pause is None or not 0.0 < pause.at < 1.0:
        return float(min_jerk(t / T))
    T1 = T * pause.at
    if t <= T1:
        return float(pause.at * min_jerk(t / T1))
    t2 = t - T1 - pause.duration
    if t2 <= 0.0:
        return pause.at
    return float(pause.at + (1.0 - pause.at) * min_jerk(t2 / (T - T1)))


def motion_duration(T: float, pause: Hesitation | None) -> float:
    """Wall duration [s] of a motion with travel time ``T`` and an optional pause."""
    return T + (pause.duration if pause is not None and 0.0 < pause.at < 1.0 else 0.0)


#: The person starts folding once the robot's corner is this high above the table [m].
ROBOT_LIFT_SEEN = 0.03


def robot_holding(grasp_held: np.ndarray, grasp_point_W: np.ndarray, table_height: float,
                  lift: float = ROBOT_LIFT_SEEN) -> bool:
    """What the person sees: the robot holds its corner (grasp 0 attached) lifted off the table.

    Args:
        grasp_held: held particle per grasp (−1 = none).
        grasp_point_W: the robot's grasp point [m].
        table_height: table top z [m].
        lift: height above the table that counts as lifted [m].
    """
    return bool(grasp_held[0] >= 0 and grasp_point_W[2] > table_height + lift)
