"""The scripted operator as a Drake LeafSystem (thin shell over :mod:`.script`).

Ports:
    inputs:  ``cloth_corners`` (12: [BR, BL, TL, TR] corner positions in W [m]),
             ``robot_holding`` (1: ≥ 0.5 while the robot holds a cloth corner),
             optional ``robot_grasp_point_W`` (3: the robot's grasp point [m]; read while the
             person waits for the robot to take its corner, to fold with the corner it took,
             and by a person who adapts to the robot, ``adapt_to_robot``).
    outputs: ``body_W`` (AbstractValue of :class:`drake_fold.kinect_bodies.Body`, joint positions in W),
             ``hand_grasp_point_W`` (3: right-hand pinch point in W [m]),
             ``hand_closed`` (1: 1.0 while the right hand is closed),
             ``truth`` (:data:`TRUTH_SIZE`, see :data:`TRUTH_FIELDS`).

The script state is one abstract state value advanced by a periodic event (``update_period``);
outputs are evaluated from that state and the context time, so the hand moves smoothly.
"""

from __future__ import annotations

import numpy as np
from pydrake.common.value import AbstractValue
from pydrake.systems.framework import BasicVector, LeafSystem

from drake_fold.config.operator import CORNERS, OperatorConfig
from drake_fold.kinect_bodies import Body, Confidence, HandState
from drake_fold.sim.operator.body import rest_pinch_point, synthesize_body
from drake_fold.sim.operator.core import Phase, robot_holding
from drake_fold.sim.operator.script import (
    ScriptParams,
    ScriptState,
    fold_progress,
    hand_yaw,
    initial_state,
    pinch,
    step,
)

#: Names of the ``truth`` entries, in order. Corner positions in W [m]; A/D the human's start
#: and target, B/C the robot's (see :mod:`.core`); NaN before the first plan.
TRUTH_FIELDS = (
    "phase", "fold", "hand_closed", "released_early",
    "A_x", "A_y", "A_z", "D_x", "D_y", "D_z", "B_x", "B_y", "B_z", "C_x", "C_y", "C_z",
    "hand_line_x", "hand_line_y", "fold_progress", "human_corner_index",
)
TRUTH_SIZE = len(TRUTH_FIELDS)
FORWARD = np.array([-1.0, 0.0, 0.0])
OPERATOR_BODY_ID = 1


def script_params(config: OperatorConfig, seed: int, table_height: float) -> ScriptParams:
    """The fixed script parameters of a run.

    ``table_height`` [m]: the person's shoulders must be above it, and the pinch point of a grab
    never goes below it (:func:`~drake_fold.sim.operator.script.grasp_goal`).
    """
    feet = np.asarray(config.standing_position, float)
    if 0.818 * config.height + feet[2] <= table_height:
        raise ValueError(f"operator: shoulders ({0.818 * config.height + feet[2]:.2f} m) are not "
                         f"above the table top ({table_height:.2f} m); check standing_position")
    first = None if config.first_corner == "random" else CORNERS.index(config.first_corner)
    return ScriptParams(
        seed=int(seed), rest=rest_pinch_point(feet, config.height, FORWARD),
        operator_xy=feet[:2].copy(), first_corner=first, fold_direction=config.fold_direction,
        start_delay=config.start_delay, reach_duration=config.reach_duration,
        dwell=config.dwell, fold_speed=config.fold_speed, lift_height=config.lift_height,
        lift_per_flap=config.lift_per_flap,
        speed_variability=config.speed_variability, path_variability=config.path_variability,
        hesitation_probability=config.hesitation_probability,
        release_early_at=config.release_early_at, never_grab=config.never_grab,
        fold_speeds=tuple(config.fold_speeds), lift_heights=tuple(config.lift_heights),
        adapt_to_robot=config.adapt_to_robot, adapt_distance=config.adapt_distance,
        adapt_patience=config.adapt_patience, table_top=float(table_height))


def truth_vector(s: ScriptState, t: float) -> np.ndarray:
    """The ``truth`` output for state ``s`` at time ``t``."""
    v = np.full(TRUTH_SIZE, np.nan)
    v[0], v[1], v[2], v[3] = s.phase, s.fold, float(s.closed), float(s.early)
    if s.plan is not None:
        o = s.plan.outline
        v[4:7], v[7:10] = o[s.plan.human], o[s.plan.human_target]
        v[10:13], v[13:16] = o[s.plan.robot], o[s.plan.robot_target]
        v[16:18] = s.plan.hand_line[:2]
        v[19] = s.plan.human
    v[18] = fold_progress(s, t)
    return v


class Operator(LeafSystem):
    """A scripted person who folds the cloth twice with the robot.

    Args:
        config: the operator configuration.
        seed: random seed (all variability comes from it).
        table_height: table top height in W [m].
        update_period: script event period [s].
    """

    def __init__(self, config: OperatorConfig, seed: int, table_height: float,
                 update_period: float = 0.01) -> None:
        super().__init__()
        self._params = script_params(config, seed, table_height)
        self._feet = np.asarray(config.standing_position, float)
        self._height = float(config.height)
        self._corners_port = self.DeclareVectorInputPort("cloth_corners", 12)
        self._holding_port = self.DeclareVectorInputPort("robot_holding", 1)
        self._robot_point_port = self.DeclareVectorInputPort("robot_grasp_point_W", 3)
        self._state_index = self.DeclareAbstractState(
            AbstractValue.Make(initial_state(self._params)))
        self.DeclarePeriodicUnrestrictedUpdateEvent(update_period, 0.0, self._update)
        self._body_port = self.DeclareAbstractOutputPort(
            "body_W", lambda: AbstractValue.Make(self._make_body(initial_state(self._params),
                                                                 0.0)), self._calc_body)
        self._pinch_port = self.DeclareVectorOutputPort("hand_grasp_point_W", 3,
                                                        self._calc_pinch)
        self._closed_port = self.DeclareVectorOutputPort("hand_closed", 1, self._calc_closed)
        self._truth_port = self.DeclareVectorOutputPort("truth", TRUTH_SIZE, self._calc_truth)

    def _script(self, context) -> ScriptState:
        return context.get_abstract_state(self._state_index).get_value()

    def _update(self, context, state) -> None:
        s = self._script(context)
        t = context.get_time()
        needs_corners = Phase(s.phase) in (Phase.WAIT_START, Phase.PAUSE)
        if needs_corners and not self._corners_port.HasValue(context):
            raise RuntimeError("Operator: input port 'cloth_corners' is not connected")
        corners = (self._corners_port.Eval(context) if self._corners_port.HasValue(context)
                   else np.full(12, np.nan))
        if needs_corners and not np.all(np.isfinite(corners)):
            return  # wait for a valid cloth reading
        holding = (self._holding_port.HasValue(context)
                   and float(self._holding_port.Eval(context)[0]) >= 0.5)
        # the person looks at the robot's grasp while waiting for it (which corner it took)
        # and, adapting, while carrying
        looks = self._params.adapt_to_robot or s.phase == int(Phase.WAIT_ROBOT)
        robot_point = (self._robot_point_port.Eval(context)
                       if looks and self._robot_point_port.HasValue(context) else None)
        new = step(self._params, s, t, corners, holding, robot_point)
        if new is not s:
            state.get_mutable_abstract_state(self._state_index).set_value(new)

    def _make_body(self, s: ScriptState, t: float) -> Body:
        g = pinch(self._params, s, t)
        yaw = hand_yaw(s, t)
        u = np.array([np.cos(yaw), np.sin(yaw), 0.0])
        P = synthesize_body(g, u, self._feet, self._height, FORWARD)
        hand = HandState.Closed if s.closed else HandState.Open
        return Body(body_id=OPERATOR_BODY_ID, positions=P, tracking=np.full(25, 2),
                    hand_left=HandState.Open, hand_right=hand,
                    hand_left_confidence=Confidence.High,
                    hand_right_confidence=Confidence.High)

    def _calc_body(self, context, output) -> None:
        output.set_value(self._make_body(self._script(context), context.get_time()))

    def _calc_pinch(self, context, output: BasicVector) -> None:
        output.SetFromVector(pinch(self._params, self._script(context), context.get_time()))

    def _calc_closed(self, context, output: BasicVector) -> None:
        output.SetFromVector([1.0 if self._script(context).closed else 0.0])

    def _calc_truth(self, context, output: BasicVector) -> None:
        output.SetFromVector(truth_vector(self._script(context), context.get_time()))


class RobotHoldingFlag(LeafSystem):
    """``holding`` (1: 1.0 while :func:`robot_holding`) from ``grasp_held`` (K) and the robot's
    ``grasp_point_W`` (3)."""

    def __init__(self, num_grasps: int, table_height: float):
        super().__init__()
        self._table = float(table_height)
        self._held = self.DeclareVectorInputPort("grasp_held", num_grasps)
        self._point = self.DeclareVectorInputPort("grasp_point_W", 3)
        self.DeclareVectorOutputPort("holding", BasicVector(1), self._calc)

    def _calc(self, context, output) -> None:
        held = robot_holding(self._held.Eval(context), self._point.Eval(context), self._table)
        output.SetAtIndex(0, 1.0 if held else 0.0)
