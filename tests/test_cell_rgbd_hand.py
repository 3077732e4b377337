"""The operator's forearm and hand in the cell's RGB-D images (issue 3, item 4: "table, cloth in
its current shape, robot, hand").

The station (``camera.enabled``) is run with the arm still at its initial pose and the gripper
open, so the person reaches a corner, closes the hand on it and waits for the robot with the
hand on the cloth. The depth at the hand's pixel must be the camera's distance to the hand's
surface (a ray–ellipsoid intersection with the registered shape) within 2 cm, and the colour
there skin, not denim. With the person standing back, out of the camera's view, no pixel is
skin-coloured. The shapes themselves (:mod:`drake_fold.sim.operator.arm_geometry`) follow the body's
joints.
"""

from __future__ import annotations

import cv2
import numpy as np
import pytest
from pydrake.common.value import AbstractValue
from pydrake.geometry import GeometryFrame, SceneGraph
from pydrake.systems.analysis import Simulator
from pydrake.systems.framework import DiagramBuilder
from pydrake.systems.primitives import ConstantValueSource

from drake_fold.cell_geometry import kinect_pose
from drake_fold.kinect_bodies import Body, JointType, TrackingState
from drake_fold.scenario import load_scenario
from drake_fold.sim.cloth.fabric import CLOTH_RENDER_LABEL
from drake_fold.sim.operator.arm_geometry import (
    OPERATOR_ARM_RENDER_LABEL,
    SKIN_RGBA,
    ArmShape,
    OperatorArmPoses,
    arm_poses,
    poses_to_vector,
    vector_to_poses,
)
from drake_fold.sim.operator.body import synthesize_body
from drake_fold.sim.operator.core import Phase
from drake_fold.sim.operator.system import FORWARD
from drake_fold.sim.rgbd import drake_camera_pose, project_points
from drake_fold.station.scripted_robot import OPEN_COMMAND
from drake_fold.station.scripted_station import build_scripted_station
from drake_fold.station.sim_station import make_sim_station

J = JointType
#: Time after the start of the lift at which the images are taken [s].
T_CARRY = 1.0


def _skin(color: np.ndarray, tol: float = 0.02) -> np.ndarray:
    """Pixels whose chromaticity (r, g over r + g + b) is within ``tol`` of the skin colour's
    and that are bright enough (red > 100) for chromaticity to mean something: lit table
    brown, robot orange / grey, denim and the background are ≥ 0.03 away on these renders,
    but the darkest shaded orange (red ≈ 65) comes within 0.011."""
    c = color.astype(float)
    s = c.sum(axis=2) + 1e-9
    k = np.asarray(SKIN_RGBA[:3]) / sum(SKIN_RGBA[:3])
    return (np.hypot(c[:, :, 0] / s - k[0], c[:, :, 1] / s - k[1]) < tol) & (c[:, :, 0] > 100)


def _denim(color: np.ndarray) -> np.ndarray:
    c = color.astype(float)
    return (c[:, :, 2] > 1.8 * c[:, :, 0]) & (c[:, :, 2] > 1.2 * c[:, :, 1]) & (c[:, :, 2] > 15)


def _station(standing_position=None):
    sc = load_scenario("two_folds")
    sc.camera.enabled = True
    if standing_position is not None:
        sc.operator.standing_position = list(standing_position)
    station = make_sim_station(sc)
    ctx = station.CreateDefaultContext()
    station.GetInputPort("lwr.position").FixValue(ctx, np.deg2rad(sc.arm.initial_q_deg))
    station.GetInputPort("gripper.command").FixValue(ctx, OPEN_COMMAND)
    return sc, station, ctx


def _images(station, ctx):
    cam = station.GetSubsystemByName("kinect_rgbd")
    color = np.array(station.GetOutputPort("kinect.color_image").Eval(ctx).data)[:, :, :3]
    depth = np.array(station.GetOutputPort("kinect.depth_image").Eval(ctx).data)[:, :, 0]
    label = np.array(cam.label_image_output_port().Eval(
        station.GetSubsystemContext(cam, ctx)).data)[:, :, 0]
    return color, depth, label


def _ray(X_WC, camera, u: float, v: float):
    """Camera origin and unit direction in W of the ray through pixel centre (u, v)."""
    from drake_fold.cell_geometry import camera_info

    info = camera_info(camera)
    d_D = np.array([(u - info.center_x()) / info.focal_x(),
                    (v - info.center_y()) / info.focal_y(), 1.0])
    X_WD = drake_camera_pose(X_WC)
    d_W = X_WD.rotation().matrix() @ d_D
    return X_WD.translation(), d_W / np.linalg.norm(d_W), X_WD


def _ellipsoid_depth(o, d, X_WD, X_WG, semi_axes) -> float:
    """Depth (camera z) where the ray o + t·d first meets the ellipsoid at X_WG; infinite on
    a miss."""
    R = X_WG.rotation().matrix()
    o_G = R.T @ (o - X_WG.translation()) / semi_axes
    d_G = R.T @ d / semi_axes
    A, B, C = d_G @ d_G, 2 * o_G @ d_G, o_G @ o_G - 1.0
    if B * B - 4 * A * C <= 0:
        return np.inf
    t = (-B - np.sqrt(B * B - 4 * A * C)) / (2 * A)
    return float((X_WD.inverse() @ (o + t * d))[2])


def _capsule_depth(o, d, X_WD, X_WG, radius, length) -> float:
    """Depth of the ray's first hit on a capsule (axis X_WG's z, cylinder ``length``);
    infinite on a miss."""
    hits = []
    a, p0 = X_WG.rotation().matrix()[:, 2], X_WG.translation()
    w = o - p0
    dp, wp = d - (d @ a) * a, w - (w @ a) * a
    A, B, C = dp @ dp, 2 * dp @ wp, wp @ wp - radius**2
    if B * B - 4 * A * C > 0:
        t = (-B - np.sqrt(B * B - 4 * A * C)) / (2 * A)
        if abs((w + t * d) @ a) <= 0.5 * length:
            hits.append(t)
    for end in (p0 + 0.5 * length * a, p0 - 0.5 * length * a):
        we = o - end
        B, C = 2 * d @ we, we @ we - radius**2
        if B * B - 4 * C > 0:
            hits.append((-B - np.sqrt(B * B - 4 * C)) / 2)
    if not hits:
        return np.inf
    return float((X_WD.inverse() @ (o + min(hits) * d))[2])


def _cloth_depth_at(x, grid, X_WC, camera, r: int, c: int) -> float:
    """Depth of the nearest cloth triangle under pixel (c, r) (barycentric interpolation of
    the particles' depths)."""
    uvz = project_points(x, X_WC, camera)
    best = np.inf
    for tri in grid.triangles:
        (u0, v0, z0), (u1, v1, z1), (u2, v2, z2) = uvz[tri]
        M = np.array([[u1 - u0, u2 - u0], [v1 - v0, v2 - v0]])
        if abs(np.linalg.det(M)) < 1e-12:
            continue
        b1, b2 = np.linalg.solve(M, [c - u0, r - v0])
        if b1 >= -0.05 and b2 >= -0.05 and b1 + b2 <= 1.05:
            best = min(best, z0 + b1 * (z1 - z0) + b2 * (z2 - z0))
    return best


@pytest.fixture(scope="module")
def carrying():
    """The scripted cell (robot on its pre-computed path) in the middle of fold 1: the person
    carries the far corner over the cloth."""
    sc = load_scenario("two_folds")
    sc.operator.standing_position = [1.22, 0.08, -0.70]  # as tests/test_cell_rgbd.py
    sc.camera.enabled = True
    cell = build_scripted_station(sc)
    t_lift = next(t for t, s in cell.folds.operator_events if s.phase == Phase.LIFT)
    sim = Simulator(cell.diagram)
    sim.AdvanceTo(t_lift + T_CARRY)
    return sc, cell.station, cell.station.GetMyContextFromRoot(sim.get_context())


def test_arm_shapes_follow_the_body_joints():
    feet = np.array([1.22, 0.0, -0.7])
    g = np.array([0.75, 0.12, 0.21])
    P = synthesize_body(g, np.array([-0.8, 0.6, 0.0]), feet, 1.75, FORWARD)
    X_F, X_H = arm_poses(P)
    for X in (X_F, X_H):
        R = X.rotation().matrix()
        np.testing.assert_allclose(R.T @ R, np.eye(3), atol=1e-12)
        assert np.linalg.det(R) == pytest.approx(1.0)
    e, w = P[J.ElbowRight], P[J.WristRight]
    np.testing.assert_allclose(X_F.translation(), 0.5 * (e + w), atol=1e-12)
    np.testing.assert_allclose(X_F.rotation().matrix()[:, 2], (w - e) / np.linalg.norm(w - e),
                               atol=1e-12)
    # The capsule's cylinder spans elbow to wrist for this body height.
    assert np.linalg.norm(w - e) == pytest.approx(ArmShape.for_height(1.75).forearm_length,
                                                  abs=1e-6)
    tip, thumb = P[J.HandTipRight], P[J.ThumbRight]
    R_H = X_H.rotation().matrix()
    np.testing.assert_allclose(X_H.translation(), 0.5 * (w + tip), atol=1e-12)
    np.testing.assert_allclose(R_H[:, 0], (tip - w) / np.linalg.norm(tip - w), atol=1e-12)
    assert (thumb - X_H.translation()) @ R_H[:, 1] > 0.02  # width axis toward the thumb
    # The palm faces down (the hand pitched toward the tip, not rolled), and the hand's lowest
    # point is just above the pinch point (the fingers pinch the cloth there).
    assert R_H[2, 2] < -0.9 or R_H[2, 2] > 0.9
    assert abs(R_H[2, 1]) < 1e-12
    lowest = X_H.translation()[2] - np.linalg.norm(R_H[2, :] * ArmShape().hand_semi_axes)
    assert g[2] < lowest < g[2] + 0.01


def _body_at(g) -> Body:
    P = synthesize_body(np.asarray(g, float), np.array([-1.0, 0.0, 0.0]),
                        np.array([1.22, 0.0, -0.7]), 1.75, FORWARD)
    return Body(body_id=1, positions=P, tracking=np.full(25, 2))


def test_arm_pose_system_samples_the_body_into_state():
    b0, b1 = _body_at([0.9, 0.15, 0.35]), _body_at([0.7, -0.05, 0.25])
    sg = SceneGraph()
    source = sg.RegisterSource("test")
    frames = [sg.RegisterFrame(source, GeometryFrame(n)) for n in ("forearm", "hand")]
    builder = DiagramBuilder()
    body = builder.AddSystem(ConstantValueSource(AbstractValue.Make(b1)))
    arm = builder.AddSystem(OperatorArmPoses(*frames, initial_body=b0, update_period=0.01))
    builder.Connect(body.get_output_port(), arm.get_input_port())
    diagram = builder.Build()
    ctx = diagram.CreateDefaultContext()
    actx = arm.GetMyContextFromRoot(ctx)

    def check(expected: Body) -> None:
        poses = arm.get_output_port().Eval(actx)
        for fid, X in zip(frames, arm_poses(expected.positions), strict=True):
            np.testing.assert_allclose(poses.value(fid).GetAsMatrix4(), X.GetAsMatrix4(),
                                       atol=1e-12)

    check(b0)  # default state: the initial body, before any update
    Simulator(diagram, ctx).AdvanceTo(0.015)  # the updates at 0 and 10 ms read the input
    check(b1)
    v = poses_to_vector(arm_poses(b1.positions))
    assert v.shape == (24,)
    np.testing.assert_allclose(poses_to_vector(vector_to_poses(v)), v, atol=1e-15)


def test_arm_geometry_is_render_only(carrying):
    _, station, _ = carrying
    inspector = station.GetSubsystemByName("scene_graph").model_inspector()
    names = {inspector.GetName(g): g for g in inspector.GetAllGeometryIds()}
    for name in ("operator_forearm", "operator_hand"):
        gid = next(g for n, g in names.items() if n.endswith(name))
        assert inspector.GetPerceptionProperties(gid) is not None
        assert inspector.GetProximityProperties(gid) is None  # nothing collides with it
        assert inspector.GetIllustrationProperties(gid) is None  # no Meshcat in this station


@pytest.mark.slow
def test_hand_over_the_cloth_is_rendered_at_its_distance_in_skin(carrying):
    sc, station, ctx = carrying
    truth = station.GetOutputPort("truth.operator").Eval(ctx)
    assert Phase(int(truth[0])) in (Phase.LIFT, Phase.CARRY) and truth[2] == 1.0
    color, depth, label = _images(station, ctx)
    X_WC = kinect_pose(sc)
    body = station.GetOutputPort("truth.operator_body").Eval(ctx)
    X_F, X_H = arm_poses(body.positions)
    shape = ArmShape.for_height(sc.operator.height)
    x = np.asarray(station.GetOutputPort("truth.cloth_particles").Eval(ctx)).reshape(-1, 3)
    grid = station.GetSubsystemByName("fabric").grid
    cloth_area = np.zeros(label.shape, np.uint8)
    uv_cloth = project_points(x, X_WC, sc.camera)[:, :2]
    for tri in grid.triangles:
        cv2.fillConvexPoly(cloth_area, np.round(uv_cloth[tri] * 16).astype(np.int32), 1,
                           cv2.LINE_8, 4)
    hand = label == OPERATOR_ARM_RENDER_LABEL
    assert hand.sum() > 300
    assert (_skin(color) & hand).sum() >= 0.9 * hand.sum()
    assert not np.any(_denim(color) & hand)

    def true_depth(r: int, c: int) -> float:
        o, d, X_WD = _ray(X_WC, sc.camera, c, r)
        return min(_ellipsoid_depth(o, d, X_WD, X_H, np.asarray(shape.hand_semi_axes)),
                   _capsule_depth(o, d, X_WD, X_F, shape.forearm_radius, shape.forearm_length))

    # The shapes' centre pixels: depth = the ray's first hit on the registered shape.
    for X_WG, kind in ((X_H, "hand"), (X_F, "forearm")):
        u, v, _ = project_points(X_WG.translation()[None], X_WC, sc.camera)[0]
        r, c = int(round(v)), int(round(u))
        true = true_depth(r, c)
        print(f"{kind} centre: pixel ({c}, {r}) depth {depth[r, c]:.4f} m vs surface "
              f"{true:.4f} m, colour {color[r, c]}")
        assert label[r, c] == OPERATOR_ARM_RENDER_LABEL, kind
        assert depth[r, c] == pytest.approx(true, abs=0.02), kind
        assert _skin(color)[r, c], (kind, color[r, c])
    # Where the hand covers the cloth (its fingers on the held corner): the hand's distance,
    # in front of the cloth, in skin.
    over = np.argwhere(hand & cloth_area.astype(bool))
    assert len(over) >= 15, len(over)
    err = np.array([depth[r, c] - true_depth(r, c) for r, c in over])
    cloth_depth = np.array([_cloth_depth_at(x, grid, X_WC, sc.camera, r, c) for r, c in over])
    print(f"{len(over)} hand pixels over the cloth: |depth - surface| max {np.abs(err).max():.4f}"
          f" m, median {np.median(np.abs(err)):.4f} m; cloth behind by "
          f"{np.min(cloth_depth - depth[over[:, 0], over[:, 1]]):.4f} m or more")
    assert np.all(np.abs(err) < 0.02)
    assert np.all(depth[over[:, 0], over[:, 1]] < cloth_depth)
    assert not np.any(_denim(color)[over[:, 0], over[:, 1]])
    assert _skin(color)[over[:, 0], over[:, 1]].mean() >= 0.8  # the darkest rim pixels are not
    # The Kinect body model's occlusion is its own geometry (robot spheres, cloth particles):
    # the rendered hand does not hide the hand joint from it.
    frames = station.GetOutputPort("kinect.body_frames").Eval(ctx)
    assert frames.bodies[0].tracking[J.HandRight] == TrackingState.Tracked


def test_no_skin_when_the_person_is_out_of_view():
    # Standing 0.5 m further back, the resting hand (beside the hip) and the forearm are above
    # the top edge of the image.
    sc, station, ctx = _station(standing_position=[1.72, 0.0, -0.70])
    truth = station.GetOutputPort("truth.operator").Eval(ctx)
    assert Phase(int(truth[0])) == Phase.WAIT_START
    body = station.GetOutputPort("truth.operator_body").Eval(ctx)
    uv = project_points(body.positions[[J.ElbowRight, J.WristRight, J.HandTipRight]],
                        kinect_pose(sc), sc.camera)
    assert np.all(uv[:, 1] < -10)  # above the image
    color, _, label = _images(station, ctx)
    assert not np.any(label == OPERATOR_ARM_RENDER_LABEL)
    assert _skin(color).sum() == 0
    assert _denim(color).sum() > 1000 and np.any(label == CLOTH_RENDER_LABEL)  # a real image
    # Control: in the default stance the resting hand is at the image's top edge, in skin.
    sc0, st0, ctx0 = _station()
    color0, _, label0 = _images(st0, ctx0)
    seen = label0 == OPERATOR_ARM_RENDER_LABEL
    assert seen.sum() > 100 and (_skin(color0) & seen).sum() >= 0.8 * seen.sum()
