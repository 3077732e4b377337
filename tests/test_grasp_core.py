"""Corner grasp core: geometry, the four-step sequence, contact and failure detection, slip."""

from __future__ import annotations

import dataclasses
import math

import numpy as np
import pytest
from pydrake.common.eigen_geometry import Quaternion
from pydrake.math import RollPitchYaw, RotationMatrix

from drake_fold.config.task import GraspConfig
from drake_fold.control.grasp_core import (
    GraspStep,
    SlipMonitor,
    approach_waypoints,
    corner_bisector_W,
    down_quaternion_wxyz,
    grasp_begin,
    grasp_gripper_command,
    grasp_point_W,
    grasp_update,
    grasp_yaw,
    pull_direction_W,
    ramp_toward,
    update_slip,
)

CLOTH_Z = 0.2
DT = 0.01


@pytest.mark.parametrize("yaw", [-2.5, -0.7, 0.0, 0.4, 3.0])
def test_down_quaternion_matches_drake(yaw):
    q = down_quaternion_wxyz(yaw)
    R = RotationMatrix(Quaternion(q)).matrix()
    R_ref = (RotationMatrix(RollPitchYaw(0, 0, yaw)) @ RotationMatrix(RollPitchYaw(np.pi, 0, 0)))
    np.testing.assert_allclose(R, R_ref.matrix(), atol=1e-12)
    np.testing.assert_allclose(R[:, 2], [0, 0, -1], atol=1e-12)
    np.testing.assert_allclose(R[:, 0], [np.cos(yaw), np.sin(yaw), 0], atol=1e-12)


def test_corner_bisector_is_at_45_degrees_and_the_thumb_points_at_the_corner():
    corner, prev, nxt = np.array([0.785, -0.25, 0.2]), np.array([0.485, -0.25, 0.2]), np.array(
        [0.785, 0.25, 0.2])
    d = corner_bisector_W(corner, prev, nxt)
    for e in (prev - corner, nxt - corner):
        assert math.degrees(math.acos(d @ e / np.linalg.norm(e))) == pytest.approx(45.0)
    R = RotationMatrix(Quaternion(down_quaternion_wxyz(grasp_yaw(d)))).matrix()
    thumb_dir = -R[:, 0]  # finger 3 sits at −x of the grasp frame
    assert thumb_dir @ (corner - (corner + d)) > 0  # from the palm centre towards the corner
    g = grasp_point_W(corner, d, GraspConfig())
    assert np.linalg.norm(g - corner) == pytest.approx(GraspConfig().corner_inset)
    with pytest.raises(ValueError):
        corner_bisector_W(corner, corner + [1, 0, 0], corner - [1, 0, 0])


def test_approach_waypoints_rise_travel_lower():
    cfg = GraspConfig()
    w = approach_waypoints(np.array([0.4, 0.0, 0.25]), np.array([0.7, 0.2, 0.2]), cfg)
    np.testing.assert_allclose(w[0, :2], [0.4, 0.0])
    assert w[0, 2] == w[1, 2] == pytest.approx(0.2 + cfg.travel_clearance)
    np.testing.assert_allclose(w[2], [0.7, 0.2, 0.2 + cfg.touch_height + cfg.approach_height])
    assert np.linalg.norm(ramp_toward(np.zeros(3), np.ones(3), 0.1)) == pytest.approx(0.1)
    np.testing.assert_allclose(ramp_toward(np.zeros(3), [0.01, 0, 0], 0.1), [0.01, 0, 0])


def run_grasp(cfg: GraspConfig, contact: bool = True, load: float = 0.35,
              step_size: float = 1.0, t_end: float = 40.0, noise: float = 0.01,
              finger_contact: np.ndarray | None = None):
    """Ideal tracking (ee = target), a force step at the cloth, the corner's weight when pinched
    (``finger_contact``: the tactile flags the gripper reports throughout; None: none)."""
    rng = np.random.default_rng(0)
    s = grasp_begin(0.0, np.array([0.7, 0.2, CLOTH_Z]), cfg)
    trace = []
    t = 0.0
    while not s.finished and t < t_end:
        ee = np.array(s.target_W)
        f = rng.normal(0.0, noise, 3)
        if contact and ee[2] <= CLOTH_Z + cfg.touch_height:
            f[2] += step_size
        if s.step >= GraspStep.RAISE and ee[2] > CLOTH_Z + 0.005:
            f[2] -= load
        s = grasp_update(s, t, DT, ee, f, 0.0, cfg, finger_contact)
        trace.append((t, s.step, ee[2], grasp_gripper_command(s, cfg)))
        t += DT
    return s, trace


def test_full_sequence_steps_and_finger_commands():
    cfg = GraspConfig()
    s, trace = run_grasp(cfg)
    assert s.step == GraspStep.DONE and s.load == pytest.approx(0.35, abs=0.01)
    steps = [k for i, (_, k, _, _) in enumerate(trace) if i == 0 or k != trace[i - 1][1]]
    assert steps == list(range(GraspStep.PRESHAPE, GraspStep.DONE + 1))
    cmd = {k: c for _, k, _, c in trace}
    np.testing.assert_allclose(cmd[GraspStep.DESCEND], [np.pi / 2, np.pi / 2, 0, 0, 0], atol=1e-4)
    np.testing.assert_allclose(cmd[GraspStep.LIFT_CORNER], [np.pi / 2, np.pi / 2, 1.85, 0, 0],
                               atol=1e-4)
    np.testing.assert_allclose(cmd[GraspStep.CENTRE], [np.pi / 2, np.pi / 2, 1.85, 0.9, 0.9],
                               atol=1e-4)
    np.testing.assert_allclose(cmd[GraspStep.PINCH], [2.25, 2.25, 2.0, 0.9, 0.9])
    assert s.contact_z == pytest.approx(CLOTH_Z + cfg.touch_height, abs=cfg.descend_speed * DT + 1e-9)
    z_press = [z for _, k, z, _ in trace if k == GraspStep.LIFT_CORNER]
    assert z_press[0] == pytest.approx(s.contact_z - cfg.press_depth)
    descent = [z for _, k, z, _ in trace if k == GraspStep.DESCEND]
    assert np.all(np.diff(descent) <= 1e-12) and np.max(-np.diff(descent)) <= (
        cfg.descend_speed * DT + 1e-12)


def test_contact_threshold():
    cfg = GraspConfig()
    s, _ = run_grasp(cfg, step_size=0.5, noise=0.0)  # below the 0.6 N step: never felt
    assert s.step == GraspStep.FAILED and "no contact within travel" in s.failure
    s, _ = run_grasp(cfg, step_size=0.7, noise=0.0)
    assert s.step == GraspStep.DONE
    # The wrench filter's force-step input alone also counts.
    g = dataclasses.replace(grasp_begin(0.0, np.array([0.7, 0.2, CLOTH_Z]), cfg),
                            step=int(GraspStep.DESCEND), baseline_W=(0.0, 0.0, 0.0))
    assert grasp_update(g, 1.0, DT, np.array(g.target_W), np.zeros(3), 0.65, cfg).step == (
        GraspStep.PRESS)
    assert grasp_update(g, 1.0, DT, np.array(g.target_W), np.zeros(3), 0.55, cfg).step == (
        GraspStep.DESCEND)


def test_no_contact_is_bounded_by_the_table():
    cfg = GraspConfig()
    s, trace = run_grasp(cfg, contact=False)
    assert s.step == GraspStep.FAILED and "no contact within travel" in s.failure
    floor = CLOTH_Z + cfg.touch_height - cfg.max_overtravel
    assert min(z for _, _, z, _ in trace) >= floor - 1e-12
    np.testing.assert_allclose(grasp_gripper_command(s, cfg), np.zeros(5))


def test_corner_not_lifted_and_check_can_be_disabled():
    s, _ = run_grasp(GraspConfig(), load=0.0)
    assert s.step == GraspStep.FAILED and "corner not lifted" in s.failure
    s, _ = run_grasp(GraspConfig(min_lift_force=0.0), load=0.0)
    assert s.step == GraspStep.DONE


def test_non_finite_force_fails():
    cfg = GraspConfig(slip_test=True)
    g = grasp_begin(0.0, np.array([0.7, 0.2, CLOTH_Z]), cfg)
    g = grasp_update(g, 0.0, DT, np.array(g.target_W), np.array([np.nan, 0, 0]), 0.0, cfg)
    assert g.step == GraspStep.FAILED and "not finite" in g.failure


def test_slip_monitor():
    cfg = GraspConfig(slip_test=True, slip_force=0.02, slip_time=0.5, slip_min_height=0.05,
                      slip_arm_force=0.04)
    base = np.zeros(3)
    rng = np.random.default_rng(1)
    m = SlipMonitor()
    slipped_any = False
    for k in range(200):  # holding: 0.06 N of cloth under 0.05 N noise
        m, slipped, _ = update_slip(m, k * DT, [0, 0, -0.06 + rng.normal(0, 0.05)], base, 0.1, cfg)
        slipped_any |= slipped
    assert not slipped_any
    results = []
    for k in range(200, 300):  # load gone
        m, slipped, mean = update_slip(m, k * DT, [0, 0, rng.normal(0, 0.05)], base, 0.1, cfg)
        results.append(slipped)
    assert any(results)
    m, slipped, _ = update_slip(SlipMonitor(), 0.0, [0, 0, 0], base, 0.01, cfg)  # too low
    assert not slipped and m.n == 0


def test_pull_direction_is_halfway_between_the_hand_and_down():
    u = pull_direction_W(np.array([0.0, 0.8, 0.1]))
    np.testing.assert_allclose(u, [0.0, 1 / math.sqrt(2), -1 / math.sqrt(2)])
    assert pull_direction_W(None) is None
    assert pull_direction_W(np.array([0.0, 0.0, 0.3])) is None  # hand straight above: unknown
    assert pull_direction_W(np.array([np.nan, 0.0, 0.0])) is None


def _slip_run(cfg, load_W, residual_W, seconds, rng, t0=0.0, dt=0.004, m=None):
    """Slip test on a 250 Hz signal: the cloth's pull plus an offset and 0.3 N noise per axis."""
    toward = np.array([0.0, 0.6, 0.0])  # the hand is at +y of the gripper
    m, first = m or SlipMonitor(), math.nan
    n = int(round(seconds / dt))
    for k in range(n):
        t = t0 + k * dt
        f = np.asarray(load_W) + np.asarray(residual_W) + rng.normal(0.0, 0.3, 3)
        m, slipped, _ = update_slip(m, t, f, np.zeros(3), 0.1, cfg, toward)
        if slipped and math.isnan(first):
            first = t
    return m, first, t0 + n * dt


def test_held_light_corner_is_not_a_slip_but_a_lost_one_is_within_a_second():
    cfg = GraspConfig(slip_test=True)
    rng = np.random.default_rng(7)
    # A held corner pulling 0.25 N towards the hand and 0.2 N down (its weight), with a
    # 0.5 N sideways residual of the tool's inertia: never a slip in 5 s.
    held = np.array([0.0, 0.25, -0.2])
    m, first, t = _slip_run(cfg, held, [0.5, 0.0, 0.0], 5.0, rng)
    assert math.isnan(first)
    # The corner falls at t: the 0.5 N residual stays (and a magnitude test would call it a
    # load), but along the pull nothing is left: flagged within two windows.
    _, first, _ = _slip_run(cfg, np.zeros(3), [0.5, 0.0, 0.0], 2.0, rng, t0=t, m=m)
    assert first - t <= 2 * cfg.slip_time + 1e-9
    assert first - t <= 1.5


def test_without_a_hand_direction_the_slip_test_uses_the_load_magnitude():
    cfg = GraspConfig(slip_test=True)
    m, t, out = SlipMonitor(), 0.0, []
    while t < cfg.slip_time + 0.01:
        m, slipped, mean = update_slip(m, t, np.array([0.3, 0.0, 0.0]), np.zeros(3), 0.1, cfg)
        out.append((slipped, mean))
        t += 0.004
    assert not any(s for s, _ in out)
    assert [mean for _, mean in out if not math.isnan(mean)] == [pytest.approx(0.3)]
    # The same sideways 0.3 N is no load along a pull towards +y and down (after a held window).
    m, t, out = SlipMonitor(armed=True), 0.0, []
    while t < cfg.slip_time + 0.01:
        m, slipped, mean = update_slip(m, t, np.array([0.3, 0.0, 0.0]), np.zeros(3), 0.1, cfg,
                                       np.array([0.0, 1.0, 0.0]))
        out.append(slipped)
        t += 0.004
    assert any(out)


def test_slip_is_not_tested_once_the_corner_is_being_laid_down():
    """Beyond ``slip_max_progress`` of the hand's way the cloth is slack: an empty-looking load
    is not a slip there, and the window restarts; before it the same load is one."""
    cfg = GraspConfig(slip_test=True, slip_force=0.03, slip_time=0.5, slip_min_height=0.05,
                      slip_max_progress=0.6)
    toward = np.array([0.0, 0.6, 0.0])
    for progress, expect in ((0.5, True), (0.75, False)):
        m, seen = SlipMonitor(armed=True), False
        for k in range(300):  # 1.2 s of no load at all
            m, slipped, _ = update_slip(m, k * DT, [0.0, 0.0, 0.0], np.zeros(3), 0.1, cfg, toward,
                                        fold_progress=progress)
            seen |= slipped
        assert seen is expect
        if not expect:
            assert m.n == 0


def test_the_slip_test_is_off_by_default():
    m, slipped, mean = update_slip(SlipMonitor(armed=True), 0.0, np.zeros(3), np.zeros(3), 0.1,
                                   GraspConfig(), np.array([0.0, 0.6, 0.0]))
    assert not GraspConfig().slip_test and not slipped and math.isnan(mean) and m.n == 0


def test_a_slip_needs_a_held_window_first():
    """No load from the start is not a slip (nothing was seen held: a force reading that does not
    show the pull); the same no-load after a held window is."""
    cfg = GraspConfig(slip_test=True)
    toward = np.array([0.0, 0.6, 0.0])
    held = np.array([0.0, 0.3, -0.3])  # +0.42 N along the pull

    def run(m, load, seconds, t0):
        seen, k = False, 0
        while k * DT < seconds:
            m, slipped, _ = update_slip(m, t0 + k * DT, load, np.zeros(3), 0.1, cfg, toward)
            seen |= slipped
            k += 1
        return m, seen

    m, seen = run(SlipMonitor(), np.zeros(3), 2.0, 0.0)
    assert not seen and not m.armed
    m, seen = run(SlipMonitor(), held, 0.6, 0.0)
    assert not seen and m.armed
    _, seen = run(m, np.zeros(3), 1.2, 0.6)
    assert seen
