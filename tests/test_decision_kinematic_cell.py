"""A kinematic stand-in for the cell that drives the task manager in tests.

Not a physics simulation: the end effector goes exactly to the task's target (pose mode), moves
with the hand's displacement (collaborate mode, a stand-in for the MPC) or stays (hold); the F/T
reads a 1 N step when the grasp point is at the cloth and the weight of the held corner when it
is pinched above it; the operator follows a phase-reactive script. Faults are switches.
"""

from __future__ import annotations

import dataclasses

import numpy as np

from drake_fold.decision.corners import camera_pose_from_rpy, label_corners_world
from drake_fold.decision.phases import ControlMode, Phase, TaskInputs
from drake_fold.kinect_bodies import HandState

X_WC = camera_pose_from_rpy([0.635, 0.0, 1.5], [180.0, 0.0, 90.0])
LABELS = ("BR", "BL", "TL", "TR")
REST = np.array([1.2, 0.3, 0.45])


def rectangle(center=(0.635, 0.0), size=(0.3, 0.5), yaw=0.0, z=0.2) -> np.ndarray:
    hx, hy = size[0] / 2, size[1] / 2
    local = np.array([[-hx, -hy], [hx, -hy], [hx, hy], [-hx, hy]])
    c, s = np.cos(yaw), np.sin(yaw)
    xy = local @ np.array([[c, s], [-s, c]]) + np.asarray(center)
    P = np.column_stack([xy, np.full(4, z)])
    return P[label_corners_world(P, X_WC)]


@dataclasses.dataclass
class Faults:
    never_grab: bool = False
    open_hand_mid_fold_at: float = -1.0  # fraction of the first fold's hand path
    lose_tracking_at: float = -1.0  # fraction of the first fold's hand path
    no_contact: bool = False  # the F/T never feels the cloth
    no_load: bool = False  # the corner is never lifted
    safety_hold_between: tuple[float, float] = (-1.0, -1.0)
    early_grab: bool = False  # after letting go of fold 1, grab the next corner at once
    slip_after: float = -1.0  # the held corner falls out of the gripper from this time [s]
    no_tactile: bool = False  # the gripper reports no contact flags (NaN)
    lost_while_approaching: bool = False  # the arm hides the hand from the Kinect until the fold


@dataclasses.dataclass
class KinematicCell:
    """Scripted world: cloth, operator and end effector (positions in W [m])."""

    corners: np.ndarray
    grabs: tuple[tuple[str, str], ...] = (("TL", "TR"), ("TR", "BR"))  # (corner, edge towards)
    faults: Faults = dataclasses.field(default_factory=Faults)
    seed: int = 0
    ee: np.ndarray = dataclasses.field(default_factory=lambda: np.array([0.45, 0.0, 0.55]))
    hand: np.ndarray = dataclasses.field(default_factory=lambda: REST.copy())
    hand_speed: float = 0.5
    fold_speed: float = 0.15
    hand_closed: bool = False
    lost: bool = False
    at_end_since: float = -1.0
    path_start: np.ndarray | None = None
    fold: int = 0
    stop_at: float | None = None
    early_held: bool = False

    def __post_init__(self) -> None:
        self.rng = np.random.default_rng(self.seed)
        self.cloth_z = float(self.corners[0, 2])
        self.camera_corners = self.corners.copy()

    def hand_line(self, state) -> np.ndarray:
        corners = state.corners_W if state.corners_W is not None else self.corners
        corner, towards = self.grabs[min(self.fold, len(self.grabs) - 1)]
        e = corners[LABELS.index(towards)] - corners[LABELS.index(corner)]
        a = self.rng.normal(0.0, np.deg2rad(8.0))
        c, s = np.cos(a), np.sin(a)
        return np.array([c * e[0] - s * e[1], s * e[0] + c * e[1], -0.02])

    def inputs(self, t: float, state) -> TaskInputs:
        f = np.zeros(3)
        touch = self.cloth_z + 0.0
        if self.ee[2] <= touch and not self.faults.no_contact:
            f[2] += 1.0 + 200.0 * (touch - self.ee[2])
        held = state.gripper[2] >= 1.9 and self.ee[2] > touch + 0.004
        slipped = 0.0 <= self.faults.slip_after <= t
        if held and not self.faults.no_load and not slipped:
            f[2] -= 0.35
        f += self.rng.normal(0.0, 0.01, 3)
        # The fingers touch the corner whenever the pinch is closed on it, lifted or not.
        in_pinch = state.gripper[2] >= 1.9 and not self.faults.no_load and not slipped
        contact = np.full(3, np.nan) if self.faults.no_tactile else np.full(3, float(in_pinch))
        lo, hi = self.faults.safety_hold_between
        safety = 1 if lo <= t < hi else 0
        hand_state = HandState.Closed if self.hand_closed else HandState.Open
        return TaskInputs.from_vectors(
            t, self.camera_corners, self.hand + self.rng.normal(0.0, 0.003, 3),
            self.hand_line(state), int(hand_state), 1.0 if self.lost else 0.0, self.ee, f, 0.0,
            np.array(state.gripper), safety, gripper_contact=contact)

    def _move_hand(self, goal: np.ndarray, speed: float, dt: float) -> None:
        d = goal - self.hand
        n = float(np.linalg.norm(d))
        self.hand = goal.copy() if n <= speed * dt else self.hand + d * (speed * dt / n)

    def advance(self, t: float, dt: float, state) -> None:
        """Operator script and end-effector response for one tick."""
        phase = Phase(state.phase)
        prev_hand = self.hand.copy()
        if phase in (Phase.Setup, Phase.WaitForOperator) or (
                phase == Phase.Hold and state.plan is None):
            if phase == Phase.Setup and state.fold_index > self.fold:
                self.fold = state.fold_index
            corners = state.corners_W if state.corners_W is not None else self.corners
            corner = self.grabs[min(self.fold, len(self.grabs) - 1)][0]
            goal = corners[LABELS.index(corner)] + [0.0, 0.0, 0.03]
            if self.faults.never_grab:
                goal = REST
            if t < 1.0 or (phase == Phase.Setup and not self.faults.early_grab):
                goal = REST
            self._move_hand(goal, self.hand_speed, dt)
            self.hand_closed = bool(np.linalg.norm(self.hand - goal) < 0.01) and goal is not REST
        elif phase == Phase.Collaborate or (phase == Phase.Hold and state.hold_from == Phase.Collaborate):
            plan = state.plan
            if self.path_start is None:
                self.path_start = self.hand.copy()
            goal = plan.human_end_W + [0.0, 0.0, 0.03]
            total = float(np.linalg.norm((goal - self.path_start)[:2]))
            done = 1.0 - float(np.linalg.norm((goal - self.hand)[:2])) / max(total, 1e-9)
            if self.fold == 0 and 0 <= self.faults.open_hand_mid_fold_at <= done:
                self.hand_closed = False
            if self.fold == 0 and 0 <= self.faults.lose_tracking_at <= done:
                self.lost = True
            if self.hand_closed and not self.lost:
                lift = 0.12 * np.sin(np.pi * min(max(done, 0.0), 1.0))
                flat = goal.copy()
                flat[:2] = self.hand[:2]
                step_goal = goal.copy()
                self._move_hand(step_goal, self.fold_speed, dt)
                self.hand[2] = goal[2] + lift
                if np.linalg.norm((goal - self.hand)[:2]) < 1e-6:
                    self.at_end_since = t if self.at_end_since < 0 else self.at_end_since
        elif phase in (Phase.Release, Phase.Done):
            self.path_start = None
            self.at_end_since = -1.0
            if phase == Phase.Release and state.release_step >= 1 and not self.early_held:
                self.hand_closed = False
            if self.faults.early_grab and phase == Phase.Release and self.fold == 0 \
                    and state.release_step >= 1:
                from drake_fold.decision.fold_plan import folded_corners

                corner = self.grabs[1][0]
                goal = folded_corners(state.plan, X_WC)[LABELS.index(corner)] + [0.0, 0.0, 0.03]
                self._move_hand(goal, self.hand_speed, dt)
                self.early_held = bool(np.linalg.norm(self.hand - goal) < 0.01)
                self.hand_closed = self.early_held
            elif not self.hand_closed:
                self._move_hand(REST, self.hand_speed, dt)
        if self.faults.lost_while_approaching:
            before_fold = (Phase.RobotApproach, Phase.Grasp)
            self.lost = phase in before_fold or (
                phase == Phase.Hold and Phase(state.hold_from) in before_fold)
        mode = ControlMode(state.mode)
        if mode == ControlMode.POSE:
            self.ee = np.array(state.target_W)
        elif mode == ControlMode.COLLABORATE:
            self.ee = self.ee + (self.hand - prev_hand)

    def run(self, task, t_end: float, dt: float = 0.01):
        """Drive ``task`` (callable (state, inputs) → state) from its initial state; returns it."""
        return self.run_from(task, task.initial, 0.0, t_end, dt)

    def run_from(self, task, state, t: float, t_end: float, dt: float = 0.01):
        """Drive ``task`` from ``state`` at time ``t`` until ``t_end``; returns the last state."""
        while t < t_end:
            state = task.step(state, self.inputs(t, state))
            if Phase(state.phase) in (Phase.Done, Phase.Abort):
                break
            self.advance(t, dt, state)
            t += dt
        return state


def test_the_stand_in_cell_reads_contact_and_load():
    from drake_fold.decision.task_state import TaskState

    cell = KinematicCell(rectangle())
    s = TaskState()
    assert abs(cell.inputs(0.0, s).force_W[2]) < 0.05
    cell.ee = np.array([0.6, 0.0, 0.199])
    assert cell.inputs(0.0, s).force_W[2] > 1.0
    cell.ee = np.array([0.6, 0.0, 0.25])
    held = dataclasses.replace(s, gripper=(2.25, 2.25, 2.0, 0.9, 0.9))
    assert cell.inputs(0.0, held).force_W[2] < -0.02
