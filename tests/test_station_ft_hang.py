"""F/T reading with a cloth corner hanging from the closed gripper (issue 3, Done-when point 4).

The sim station, no controller. The arm goes (IK, ``drake_fold.station.scripted_robot``) to a
hang pose 0.35 m above the table over the cloth's BR corner and closes the gripper there with
nothing in reach: the reading averaged over one second is the *tare* (gripper weight in the
sensor frame plus the sensor's bias, which this test sets non-zero). It opens, descends to the
corner, pinches it, and lifts it back to the hang pose: the cloth hangs from the corner, its
lower part lying on the table (partly on the table — a fully free hang needs the corner
≈ 0.6 m above the table, outside the arm's reach with the gripper pointing down). After the
cloth has settled (arm still, cloth kinetic energy ≈ 0) the test averages over one second:

* the fabric's ``truth.attachment_forces`` for grasp 0 — the force the cloth exerts on the
  pinch point (W). That is the held cloth weight as the grasp feels it (the hanging part's
  weight plus the pull of the part on the table);
* ``ft.wrench_measured`` (sensor frame S, ATI sign: the wrench the tool exerts on the sensor).

The cloth's force reaches the sensor only through the physics: the fabric applies it to the
plant's gripper body (``ExternallyAppliedSpatialForce``) and the reading is the weld's reaction
force plus noise, bias and quantisation. Checks: reading − tare equals the attachment force
expressed in S within 5 % of the held force (its moment about the sensor origin within 5 % of
held force × lever), and the bias-free reading equals gripper weight + held force within 5 %.
"""

from __future__ import annotations

import numpy as np
import pytest
from pydrake.systems.analysis import Simulator
from pydrake.systems.framework import DiagramBuilder
from pydrake.systems.primitives import LogVectorOutput, TrajectorySource
from pydrake.trajectories import PiecewisePolynomial

from drake_fold.plant_models import tool_mass_properties
from drake_fold.scenario import load_scenario
from drake_fold.sim.cloth.fabric import fabric_from_scenario
from drake_fold.sim.ft_sim import run_bias
from drake_fold.station.scripted_robot import (
    GRASP_HEIGHT,
    OPEN_COMMAND,
    PINCH_COMMAND,
    joint_path,
)
from drake_fold.station.sim_scene import sub_seed
from drake_fold.station.sim_station import make_sim_station

G = 9.81
HANG_HEIGHT = 0.35  # grasp point above the table at the hang pose [m]
TARE = (3.0, 4.0)  # gripper closed, nothing held [s]
#: Cloth hanging, settled [s]. The part on the table slips a little now and then after the
#: lift (contact is sensitive to floating-point rounding): on one machine the cloth's kinetic
#: energy was 3e-5 J over 13-14 s and 1.8e-6 J over 16-17 s, so the window starts at 16 s.
MEASURE = (16.0, 17.0)


def _keyframes(corner: np.ndarray, table: float, start: np.ndarray):
    hang = np.array([corner[0], corner[1], table + HANG_HEIGHT])
    grasp = np.array([corner[0], corner[1], corner[2] + GRASP_HEIGHT])
    # (time, grasp point): to the hang pose, (tare), down, (pinch), back up, hold.
    return [(0.0, start), (2.0, hang), (4.6, hang), (5.4, grasp), (6.5, grasp), (8.5, hang),
            (MEASURE[1], hang)]


def _path(keys, dt=0.01):
    times = np.arange(0.0, keys[-1][0] + 0.5 * dt, dt)
    pts = []
    for t in times:
        for (t0, a), (t1, b) in zip(keys[:-1], keys[1:], strict=True):
            if t <= t1:
                s = np.clip((t - t0) / (t1 - t0), 0.0, 1.0)
                pts.append(a + (b - a) * s**3 * (10 - 15 * s + 6 * s * s))
                break
    return times, np.array(pts)


@pytest.fixture(scope="module")
def hang():
    sc = load_scenario("two_folds")
    sc.ft_sensor.bias = [0.4, -0.3, 0.6, 0.01, -0.02, 0.005]
    table = sc.cell.table_top_height
    fabric = fabric_from_scenario(sc)
    corner = fabric.x0[fabric.corner_indices[0]]  # BR, the corner nearest the robot
    q0 = np.deg2rad(sc.arm.initial_q_deg)
    from drake_fold.kinematics import grasp_point_pose

    X0 = grasp_point_pose(q0)
    times, pts = _path(_keyframes(corner, table, X0[:3, 3]))
    q = joint_path(times, pts, float(np.arctan2(X0[1, 0], X0[0, 0])), q0)
    builder = DiagramBuilder()
    station = builder.AddNamedSystem("station", make_sim_station(sc))
    arm = builder.AddSystem(TrajectorySource(PiecewisePolynomial.FirstOrderHold(times, q.T)))
    builder.Connect(arm.get_output_port(), station.GetInputPort("lwr.position"))
    cmd = PiecewisePolynomial.ZeroOrderHold(
        [0.0, 2.0, 4.0, 5.5, 100.0],
        np.array([OPEN_COMMAND, PINCH_COMMAND, OPEN_COMMAND, PINCH_COMMAND, PINCH_COMMAND]).T)
    grip = builder.AddSystem(TrajectorySource(cmd))
    builder.Connect(grip.get_output_port(), station.GetInputPort("gripper.command"))
    period = 1.0 / sc.ft_sensor.rate
    logs = {"ft": LogVectorOutput(station.GetOutputPort("ft.wrench_measured"), builder, period),
            "att": LogVectorOutput(station.GetOutputPort("truth.attachment_forces"), builder,
                                   sc.fabric.update_period),
            "held": LogVectorOutput(station.GetOutputPort("truth.grasp_held"), builder, 0.1),
            "summary": LogVectorOutput(station.GetOutputPort("truth.fabric_summary"), builder,
                                       0.1),
            "v": LogVectorOutput(station.GetOutputPort("lwr.velocity_estimated"), builder, 0.1)}
    diagram = builder.Build()
    sim = Simulator(diagram)
    sim.AdvanceTo(MEASURE[1])
    ctx = sim.get_context()
    st_ctx = station.GetMyContextFromRoot(ctx)
    plant = station.GetSubsystemByName("plant")
    p_ctx = plant.GetMyContextFromRoot(ctx)
    X_WS = plant.GetFrameByName("ft_sensor").CalcPoseInWorld(p_ctx)
    p_grasp = station.GetOutputPort("truth.ee_W").Eval(st_ctx)
    out = {k: (lg.FindLog(ctx).sample_times(), lg.FindLog(ctx).data().T) for k, lg in logs.items()}
    return sc, out, X_WS, p_grasp, fabric


def _mean(log, window):
    t, d = log
    return d[(t >= window[0]) & (t < window[1])].mean(axis=0)


@pytest.mark.slow
def test_hanging_corner_reading_equals_gripper_plus_held_cloth(hang):
    sc, logs, X_WS, p_grasp, fabric = hang
    # The corner is held, the cloth is at rest, the arm is still.
    t_h, held = logs["held"]
    assert held[t_h >= MEASURE[0]][:, 0].min() == fabric.corner_indices[0]
    assert held[(t_h >= TARE[0]) & (t_h < TARE[1])][:, 0].max() == -1  # nothing held at tare
    assert _mean(logs["summary"], MEASURE)[2] < 1e-5  # cloth kinetic energy [J]
    assert np.abs(logs["v"][1][logs["v"][0] >= MEASURE[0]]).max() < 1e-3  # [rad/s]

    f_W = _mean(logs["att"], MEASURE)[:3]  # the cloth's pull on the pinch point
    m_cloth = fabric.grid.masses.sum()
    # Partly on the table: the grasp carries a real part of the cloth's weight, not all of it.
    assert 0.3 * m_cloth * G < -f_W[2] < m_cloth * G
    R_SW = X_WS.rotation().inverse().matrix()
    r_W = p_grasp - X_WS.translation()
    expected = np.concatenate([R_SW @ f_W, R_SW @ np.cross(r_W, f_W)])
    tare = _mean(logs["ft"], TARE)
    reading = _mean(logs["ft"], MEASURE)
    delta = reading - tare
    held = np.linalg.norm(f_W)
    assert np.linalg.norm(delta[:3] - expected[:3]) < 0.05 * held, (delta, expected)
    # The force acts almost along the lever (grasp point below the sensor), so its moment is
    # small; compare it on the scale of a 5 % force error at the grasp point's lever.
    assert np.linalg.norm(delta[3:] - expected[3:]) < 0.05 * held * np.linalg.norm(r_W)

    # The absolute reading: gripper weight + held force, once the sensor's bias is removed.
    m_tool, _ = tool_mass_properties(sc)
    bias = run_bias(sc.ft_sensor, sub_seed(sc.seed, "ft"))
    total_W = np.array([0.0, 0.0, -m_tool * G]) + f_W
    np.testing.assert_allclose(tare[:3] - bias[:3], R_SW @ np.array([0, 0, -m_tool * G]),
                               atol=0.01 * m_tool * G)
    assert np.linalg.norm(reading[:3] - bias[:3] - R_SW @ total_W) < 0.05 * np.linalg.norm(total_W)
    print(f"held force {held:.4f} N (cloth weight {m_cloth * G:.4f} N); reading - tare "
          f"{np.round(delta[:3], 4)} vs {np.round(expected[:3], 4)} N: error "
          f"{100 * np.linalg.norm(delta[:3] - expected[:3]) / held:.2f} %")
