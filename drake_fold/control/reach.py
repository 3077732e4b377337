"""Where the arm can grasp, carry and release a corner: tool poses by Drake's IK.

The gripper may tilt: its axis (the grasp frame's z, pointing down at the cloth) lies within
a cone of half-angle ``reach.tool_cone_deg`` about −W z, and its x axis keeps the grasp's
heading (the corner's inward bisector, ``yaw``) in the table plane. A pose is *feasible* when
Drake's :class:`~pydrake.multibody.inverse_kinematics.InverseKinematics` finds joints with

* the grasp point within ``position_tolerance`` of the wanted point,
* the tool axis inside the cone and the x axis within ``heading_tolerance_deg`` of the
  vertical plane through the heading, on the heading's side,
* every arm joint ``joint_margin_deg`` inside its limits,
* the arm, the F/T sensor and the palm at least ``table_clearance`` from the table (the
  fingers may touch it: the thumb slides under the corner),
* for the grasp itself, the preshaped fingers low enough that the descent feels the table
  before it stops (their lowest point at most ``max_overtravel − touch_height`` − half the
  cloth's thickness − 2 mm above the grasp point; a tilted tool lifts the thumb),

and the cost ``w_tilt · angle(R, R_down)² + w_q · |q − q_nominal|²`` picks the most upright
pose. A fold uses one tilt for all its poses (relative to the straight-down grasp frame at
each pose's heading), so the follower keeps the tool's orientation through the fold: none
(straight down) when that reaches every pose, else the grasp pose's most upright one, or, when
that fails elsewhere on the plan, the failing pose's. When a
pose is not feasible the *shortfall* [m] is how far the nearest reachable grasp point (the
same constraints, the position as a cost) is from it.
"""

from __future__ import annotations

import dataclasses
import math

import numpy as np
from pydrake.math import RigidTransform, RotationMatrix
from pydrake.multibody.inverse_kinematics import InverseKinematics
from pydrake.multibody.plant import AddMultibodyPlantSceneGraph
from pydrake.solvers import Solve
from pydrake.systems.framework import DiagramBuilder

from drake_fold.control.reach_poses import (
    NO_TILT,
    PlanReach,
    PoseReach,
    ToolPose,
    tilt_angle_deg,
)
from drake_fold.plant_models import GRASP_FRAME, add_cell_models, filter_robot_self_collisions


def _half_extents(shape) -> np.ndarray:
    """Half extents (3) [m] of a collision shape's bounding box in its own frame."""
    from pydrake.geometry import Box, Capsule, Cylinder, Sphere

    if isinstance(shape, Sphere):
        return np.full(3, shape.radius())
    if isinstance(shape, Box):
        return 0.5 * np.array([shape.width(), shape.depth(), shape.height()])
    if isinstance(shape, Cylinder | Capsule):
        r = shape.radius()
        extra = r if isinstance(shape, Capsule) else 0.0
        return np.array([r, r, 0.5 * shape.length() + extra])
    return np.zeros(3)


def down_rotation(yaw: float) -> RotationMatrix:
    """R_WG of the straight-down grasp frame with its x axis at ``yaw`` [rad]: Rz(yaw)·Rx(π)."""
    return RotationMatrix.MakeZRotation(yaw) @ RotationMatrix.MakeXRotation(math.pi)


class ReachModel:
    """The arm, F/T sensor, gripper and table of a Scenario, for IK queries.

    Args:
        scenario: :class:`~drake_fold.scenario.Scenario` (cell geometry, arm start).
        preset: the controller preset's ``reach`` section
            (:class:`~drake_fold.control.presets.ReachPreset`).
    """

    def __init__(self, scenario, preset) -> None:
        self.preset = preset
        g = scenario.task.grasp
        # The descent to a corner at the cloth's mid-height stops max_overtravel below
        # touch_height above it; the table must be felt (a finger touching it) before: the
        # preshaped fingers' lowest point at most this high above the grasp point (less 2 mm).
        self.max_fingers_above = (g.max_overtravel - g.touch_height
                                  - 0.5 * scenario.fabric.thickness - 0.002)
        self._preshape = np.array([g.finger_down, g.finger_down, 0.0, 0.0, 0.0])
        b = DiagramBuilder()
        plant, scene_graph = AddMultibodyPlantSceneGraph(b, 0.0)
        models = add_cell_models(plant, scenario, gripper=True, scene=True)
        filter_robot_self_collisions(plant, scene_graph, models)
        self._allow_finger_contact(plant, scene_graph, models)
        plant.Finalize()
        self._diagram = b.Build()
        self._context = self._diagram.CreateDefaultContext()
        self.plant = plant
        self._plant_context = plant.GetMyContextFromRoot(self._context)
        self._G = plant.GetFrameByName(GRASP_FRAME)
        self._W = plant.world_frame()
        nq = plant.num_positions()
        arm = [plant.get_joint(j) for j in plant.GetJointIndices(models.arm)
               if plant.get_joint(j).num_positions() == 1]
        self._arm_idx = np.array([j.position_start() for j in arm])
        margin = math.radians(preset.joint_margin_deg)
        self._lower = plant.GetPositionLowerLimits().copy()
        self._upper = plant.GetPositionUpperLimits().copy()
        self._lower[self._arm_idx] += margin
        self._upper[self._arm_idx] -= margin
        rest = np.zeros(nq)  # the gripper open, every other joint at 0
        self._lower = np.where(np.isfinite(self._lower), self._lower, -np.pi)
        self._upper = np.where(np.isfinite(self._upper), self._upper, np.pi)
        fixed = np.ones(nq, bool)
        fixed[self._arm_idx] = False
        self._lower[fixed] = self._upper[fixed] = np.clip(rest[fixed], self._lower[fixed],
                                                          self._upper[fixed])
        self._nominal = rest.copy()
        self._nominal[self._arm_idx] = np.deg2rad(scenario.arm.initial_q_deg)
        from drake_fold.plant_models import GRIPPER_COUPLING

        self._preshape_q = {plant.GetJointByName(name).position_start(): ratio * self._preshape[k]
                            for name, (k, ratio) in GRIPPER_COUPLING.items()
                            if plant.HasJointNamed(name)}
        inspector = scene_graph.model_inspector()
        self._gripper_geometry = [
            (plant.get_body(i), inspector.GetPoseInFrame(gid), _half_extents(inspector.GetShape(gid)))
            for i in plant.GetBodyIndices(models.gripper)
            for gid in plant.GetCollisionGeometriesForBody(plant.get_body(i))]

    @staticmethod
    def _allow_finger_contact(plant, scene_graph, models) -> None:
        """Leave the fingers out of the table clearance (they reach under the corner)."""
        from pydrake.geometry import CollisionFilterDeclaration, GeometrySet

        if models.gripper is None or models.table is None:
            return
        fingers = []
        for i in plant.GetBodyIndices(models.gripper):
            body = plant.get_body(i)
            if "palm" not in body.name():
                fingers += list(plant.GetCollisionGeometriesForBody(body))
        table = []
        for i in plant.GetBodyIndices(models.table):
            table += list(plant.GetCollisionGeometriesForBody(plant.get_body(i)))
        if fingers and table:
            scene_graph.collision_filter_manager().Apply(
                CollisionFilterDeclaration().ExcludeBetween(GeometrySet(fingers),
                                                            GeometrySet(table)))

    def _program(self, pose: ToolPose, tilt_wxyz, position_as_cost: bool):
        pr = self.preset
        ik = InverseKinematics(self.plant, self._plant_context, with_joint_limits=False)
        q = ik.q()
        prog = ik.get_mutable_prog()
        prog.AddBoundingBoxConstraint(self._lower, self._upper, q)
        p = np.asarray(pose.p_W, float)
        if position_as_cost:
            ik.AddPositionCost(self._G, np.zeros(3), self._W, p, 100.0 * np.eye(3))
        else:
            tol = pr.position_tolerance
            ik.AddPositionConstraint(self._G, np.zeros(3), self._W, p - tol, p + tol)
        R_down = down_rotation(pose.yaw)
        if tilt_wxyz is None:
            ik.AddAngleBetweenVectorsConstraint(self._G, [0.0, 0.0, 1.0], self._W,
                                                [0.0, 0.0, -1.0], 0.0,
                                                math.radians(pr.tool_cone_deg))
            side = np.array([-math.sin(pose.yaw), math.cos(pose.yaw), 0.0])
            tol = math.radians(pr.heading_tolerance_deg)
            ik.AddAngleBetweenVectorsConstraint(self._G, [1.0, 0.0, 0.0], self._W, side,
                                                0.5 * math.pi - tol, 0.5 * math.pi + tol)
            heading = np.array([math.cos(pose.yaw), math.sin(pose.yaw), 0.0])
            ik.AddAngleBetweenVectorsConstraint(self._G, [1.0, 0.0, 0.0], self._W, heading, 0.0,
                                                math.radians(pr.tool_cone_deg) + tol)
            ik.AddOrientationCost(self._W, R_down, self._G, RotationMatrix(), 1.0)
        else:
            w, x, y, z = (float(v) for v in tilt_wxyz)
            from pydrake.common.eigen_geometry import Quaternion

            R = R_down @ RotationMatrix(Quaternion(w, x, y, z))
            ik.AddOrientationConstraint(self._W, R, self._G, RotationMatrix(),
                                        math.radians(pr.tilt_tolerance_deg))
        if pr.table_clearance > 0.0:
            ik.AddMinimumDistanceLowerBoundConstraint(pr.table_clearance,
                                                      pr.table_clearance + 0.02)
        prog.AddQuadraticErrorCost(pr.posture_weight * np.eye(len(self._nominal)),
                                   self._nominal, q)
        return ik, q

    def _seeds(self, pose: ToolPose, q_seed) -> list[np.ndarray]:
        """Starting points (the solver is local): the given one (or the start posture), the
        start posture turned about joint 1 towards the point, and that with joint 7 turned to
        the pose's heading either way."""
        first = self._nominal if q_seed is None else np.asarray(q_seed, float)
        turned = self._nominal.copy()
        j1, j7 = self._arm_idx[0], self._arm_idx[-1]
        turned[j1] = np.clip(math.atan2(pose.p_W[1], pose.p_W[0]), self._lower[j1],
                             self._upper[j1])
        seeds = [first, turned]
        # ... and with the wrist turned to the pose's heading, either way round
        R = self.grasp_point(turned[self._arm_idx]).rotation().matrix()
        miss = (pose.yaw - math.atan2(R[1, 0], R[0, 0]) + math.pi) % (2 * math.pi) - math.pi
        for turn in (miss, -miss):
            q = turned.copy()
            q[j7] = np.clip(q[j7] + turn, self._lower[j7], self._upper[j7])
            seeds.append(q)
        return seeds

    def solve(self, pose: ToolPose, tilt_wxyz=None, q_seed=None, shortfall: bool = True
              ) -> PoseReach:
        """IK of one pose, within the cone (``tilt_wxyz`` None) or at that tilt; with
        ``shortfall`` an unreachable pose also gets its distance out of reach (a second IK)."""
        ik, q = self._program(pose, tilt_wxyz, position_as_cost=False)
        seeds = self._seeds(pose, q_seed)
        above = 0.0
        for seed in seeds:
            ik.get_mutable_prog().SetInitialGuess(q, seed)
            r = Solve(ik.prog())
            if r.is_success():
                q_arm = tuple(r.GetSolution(q)[self._arm_idx])
                if not pose.meets_cloth:
                    return PoseReach(pose, True, 0.0, q_arm)
                above = self.fingers_above(q_arm)
                if above <= self.max_fingers_above:
                    return PoseReach(pose, True, 0.0, q_arm)
        if above > 0.0:  # reachable, but the fingers would not meet the cloth
            return PoseReach(pose, False, 0.0, None, above)
        if not shortfall:
            return PoseReach(pose, False, math.nan)
        return PoseReach(pose, False, self.shortfall(pose, tilt_wxyz, seeds[-1]))

    def fingers_above(self, q_arm) -> float:
        """Height [m] of the preshaped gripper's lowest point (of its collision geometry) above
        the grasp point at arm joints ``q_arm`` (negative: below it)."""
        q = self._nominal.copy()
        q[self._arm_idx] = np.asarray(q_arm, float)
        for i, v in self._preshape_q.items():
            q[i] = v
        self.plant.SetPositions(self._plant_context, q)
        z_g = self._G.CalcPoseInWorld(self._plant_context).translation()[2]
        low = math.inf
        for body, X_BG, half in self._gripper_geometry:
            X = self.plant.EvalBodyPoseInWorld(self._plant_context, body).multiply(X_BG)
            low = min(low, X.translation()[2] - float(np.abs(X.rotation().matrix()[2]) @ half))
        return float(low - z_g)

    def shortfall(self, pose: ToolPose, tilt_wxyz, q_seed) -> float:
        """Distance [m] from ``pose`` to the nearest grasp point the constraints allow."""
        ik, q = self._program(pose, tilt_wxyz, position_as_cost=True)
        best = math.inf
        for seed in (q_seed, *self._seeds(pose, None)):
            ik.get_mutable_prog().SetInitialGuess(q, seed)
            r = Solve(ik.prog())
            if r.is_success():
                self.plant.SetPositions(self._plant_context, r.GetSolution(q))
                X = self._G.CalcPoseInWorld(self._plant_context)
                best = min(best, float(np.linalg.norm(X.translation()
                                                      - np.asarray(pose.p_W, float))))
        return best

    def relative_tilt(self, reach: PoseReach) -> tuple[float, float, float, float]:
        """The tool's rotation relative to the straight-down frame at its heading (w, x, y, z)."""
        q = self._nominal.copy()
        q[self._arm_idx] = reach.q
        self.plant.SetPositions(self._plant_context, q)
        R = self._G.CalcPoseInWorld(self._plant_context).rotation()
        rel = (down_rotation(reach.pose.yaw).inverse() @ R).ToQuaternion()
        v = np.array([rel.w(), rel.x(), rel.y(), rel.z()])
        v = v if v[0] >= 0.0 else -v
        if tilt_angle_deg(v) < 0.5:
            return NO_TILT
        return tuple(float(x) for x in v)

    def check(self, poses: list[ToolPose]) -> PlanReach:
        """Every pose at one tilt: straight down if that reaches them all, else the first
        pose's most upright tilt in the cone, else a failing pose's (up to three tilts). The
        shortfalls are worked out for the verdict returned only."""
        out = self._try_tilt(poses, NO_TILT)
        if out.feasible:
            return out
        first = self.solve(poses[0], shortfall=False)
        if not first.feasible:
            return self._with_shortfalls(PlanReach(
                (first, *(self.solve(p, shortfall=False) for p in poses[1:]))))
        tried = [NO_TILT]
        candidate = self.relative_tilt(first)
        while len(tried) < 4 and not any(np.allclose(candidate, t, atol=1e-3) for t in tried):
            tried.append(candidate)
            out = self._try_tilt(poses, candidate)
            if out.feasible:
                return out
            free = self.solve(next(v for v in out.poses if not v.feasible).pose, shortfall=False)
            if not free.feasible:
                out = PlanReach(tuple(v if v.pose is not free.pose else free for v in out.poses),
                                candidate)
                break
            candidate = self.relative_tilt(free)
        return self._with_shortfalls(out)

    def _try_tilt(self, poses: list[ToolPose], tilt) -> PlanReach:
        return PlanReach(tuple(self.solve(p, tilt, shortfall=False) for p in poses), tilt)

    def _with_shortfalls(self, out: PlanReach) -> PlanReach:
        """``out`` with the shortfall of each unreachable pose (within the cone)."""
        return dataclasses.replace(out, poses=tuple(
            dataclasses.replace(v, shortfall_m=self.shortfall(v.pose, None, self._nominal))
            if not v.feasible and v.fingers_above_m <= 0.0 else v for v in out.poses))

    def grasp_point(self, q_arm) -> RigidTransform:
        """X_WG of the grasp frame for arm joints ``q_arm`` [rad] (gripper open)."""
        q = self._nominal.copy()
        q[self._arm_idx] = np.asarray(q_arm, float)
        self.plant.SetPositions(self._plant_context, q)
        return self._G.CalcPoseInWorld(self._plant_context)


