"""Simulated Kinect: geometry, error-model statistics, latency, occlusion, hand states."""

from __future__ import annotations

import dataclasses

import numpy as np
import pytest
from pydrake.common.value import AbstractValue
from pydrake.math import RigidTransform, RollPitchYaw
from pydrake.systems.analysis import Simulator
from pydrake.systems.framework import DiagramBuilder, LeafSystem
from pydrake.systems.primitives import ConstantVectorSource

from drake_fold.config.cell import CellConfig
from drake_fold.config.sensors import KinectConfig
from drake_fold.kinect_bodies import Body, HandState, TrackingState
from drake_fold.kinect_bodies import JointType as J
from drake_fold.sim import kinect_core
from drake_fold.sim.kinect_core import (
    HAND_GROUPS,
    PersonTrack,
    in_view,
    measure_person,
    segments_blocked,
    table_blocked,
)
from drake_fold.sim.kinect_sim import SimulatedKinect, error_model
from drake_fold.sim.operator.body import synthesize_body

FEET = np.array([1.35, 0.0, -0.70])
HAND_AT = np.array([0.78, 0.2, 0.25])


def default_X_WC() -> RigidTransform:
    cell = CellConfig()
    return RigidTransform(RollPitchYaw(np.radians(cell.kinect_rpy_deg)), cell.kinect_position)


def true_body_W(t: float = 0.0, v: np.ndarray | None = None) -> np.ndarray:
    g = HAND_AT + (np.zeros(3) if v is None else v * t)
    return synthesize_body(g, np.array([-1.0, 0.0, 0.0]), FEET, 1.75)


def test_segments_blocked_geometry():
    o = np.zeros(3)
    pts = np.array([[0.0, 0.0, 1.0], [0.5, 0.0, 1.0], [0.0, 0.0, 0.52]])
    blocked = segments_blocked(o, pts, np.array([[0.0, 0.0, 0.5]]), np.array([0.05]), 0.04)
    # on the ray: blocked; off the ray: free; the sphere right at the end (within margin): free
    assert blocked.tolist() == [True, False, False]
    assert not segments_blocked(o, pts, np.zeros((0, 3)), np.zeros(0), 0.04).any()


def test_table_hides_the_legs_not_the_hand():
    box = (0.32, 1.12, -0.6, 0.6, 0.2)  # the default table top
    P = true_body_W()
    blocked = table_blocked(default_X_WC().translation(), P, box)
    assert blocked[J.FootLeft] and blocked[J.AnkleRight]
    assert not blocked[J.HandRight] and not blocked[J.SpineBase]


def test_in_view():
    fov, rng = (np.radians(35.3), np.radians(30.0)), (0.5, 4.5)
    p = np.array([[0.0, 0.0, 1.0], [1.0, 0.0, 1.0], [0.0, 0.0, 0.3], [0.0, 0.5, 1.0]])
    assert in_view(p, fov, rng).tolist() == [True, False, False, True]


def _stream(cfg: KinectConfig, n: int, occluded=None, hand=HandState.Closed, seed=0):
    model = error_model(cfg)
    p_C = default_X_WC().inverse().multiply(true_body_W().T).T
    visible = np.ones(25, bool)
    occ = np.zeros(25, bool) if occluded is None else occluded
    track = PersonTrack()
    out = []
    for k in range(n):
        body, track = measure_person(p_C, occ, visible, hand, HandState.Open, track, model,
                                     np.random.default_rng([seed, k]), 1)
        out.append(body)
    return p_C, out, track


def test_jitter_and_spike_statistics_match_config():
    cfg = KinectConfig(jitter_std=0.005, trunk_jitter_std=0.001, spike_rate=0.03,
                       spike_magnitude=[0.05, 0.3], spike_frames=[1, 3],
                       spike_mean_frames=0.0, swap_rate=0.0, hand_state_flip_rate=0.0)
    n = 10000
    p_C, bodies, track = _stream(cfg, n)
    err = np.array([b.positions for b in bodies]) - p_C  # (n, 25, 3)
    hand = err[:, J.HandRight]
    spiking = np.linalg.norm(hand, axis=1) > 0.04
    # Jitter std per axis, outside spikes, matches (5 % at 10^4 samples).
    assert np.std(hand[~spiking], axis=0) == pytest.approx([0.005] * 3, rel=0.05)
    assert np.std(err[:, J.SpineBase], axis=0) == pytest.approx([0.001] * 3, rel=0.05)
    # Spike starts per eligible frame match the configured rate (20 %; ~300 events).
    starts = spiking[1:] & ~spiking[:-1]
    rate = starts.sum() / (~spiking[:-1]).sum()
    assert rate == pytest.approx(0.03, rel=0.2)
    # Spike sizes and lengths stay in their ranges; the whole hand group moves together.
    mags = np.linalg.norm(hand[spiking], axis=1)
    assert mags.min() > 0.04 and mags.max() < 0.3 + 0.03
    runs = np.diff(np.flatnonzero(np.diff(np.r_[0, spiking.astype(int), 0])))[::2]
    assert runs.max() <= 6  # back-to-back spikes may merge, single ones are 1..3
    assert np.mean(runs) == pytest.approx(2.0, rel=0.2)
    tip = err[:, J.HandTipRight]
    assert np.all(np.linalg.norm(tip[spiking], axis=1) > 0.03)
    assert track.spikes_started > 0 and set(HAND_GROUPS[0].tolist()) >= {int(J.HandRight)}


def test_geometric_spike_lengths_and_swaps():
    cfg = KinectConfig(spike_rate=0.03, spike_frames=[1, 6], spike_mean_frames=2.6,
                       swap_rate=0.0, hand_state_flip_rate=0.0)
    model, rng = error_model(cfg), np.random.default_rng(0)
    lengths = np.array([kinect_core._spike_length(model, rng) for _ in range(20000)])
    assert lengths.min() == 1 and lengths.max() == 6
    # geometric with mean 2.6 from 1 (p = 1/2.6), capped at 6: E = Σ_{k<6} (1-p)^k
    p = 1.0 / 2.6
    assert np.mean(lengths) == pytest.approx(sum((1 - p) ** k for k in range(6)), rel=0.02)
    swap = error_model(KinectConfig(spike_rate=0.0, swap_rate=1.0, swap_frames=[5, 5],
                                    hand_state_flip_rate=0.0))
    p_C = np.zeros((25, 3))
    p_C[kinect_core.HAND_GROUPS[0]] = [0.3, 0.0, 2.0]
    p_C[kinect_core.HAND_GROUPS[1]] = [-0.3, 0.0, 2.0]
    track = kinect_core.PersonTrack()
    none, every = np.zeros(25, bool), np.ones(25, bool)
    body, track = measure_person(p_C, none, every, HandState.Open, HandState.Open, track, swap,
                                 np.random.default_rng(1), 1)
    # the right hand group is reported on the left hand, for swap_frames frames
    assert np.linalg.norm(body.positions[J.HandRight] - p_C[J.HandLeft]) < 0.03
    assert track.swap_left == 4


def test_hand_state_flips_are_rare_and_short():
    cfg = KinectConfig(hand_state_flip_rate=0.02, spike_rate=0.0)
    _, bodies, _ = _stream(cfg, 5000)
    wrong = np.array([b.hand_right != HandState.Closed for b in bodies])
    assert all(b.hand_right in (HandState.Open, HandState.Closed) for b in bodies)
    starts = (wrong[1:] & ~wrong[:-1]).sum() / (~wrong[:-1]).sum()
    assert starts == pytest.approx(0.02, rel=0.3)
    assert 0.02 < wrong.mean() < 0.06  # 1..3 frames each


def test_occluded_hand_is_inferred_then_not_tracked_and_state_unknown():
    cfg = KinectConfig(not_tracked_after=5, spike_rate=0.0, hand_state_flip_rate=0.0)
    occ = np.zeros(25, bool)
    occ[[J.HandRight, J.HandTipRight]] = True
    _, bodies, _ = _stream(cfg, 10, occluded=occ)
    assert bodies[0].tracking[J.HandRight] == TrackingState.Inferred
    assert bodies[5].tracking[J.HandRight] == TrackingState.NotTracked
    assert bodies[0].tracking[J.WristRight] == TrackingState.Tracked
    assert all(b.hand_right == HandState.Unknown for b in bodies)
    np.testing.assert_array_equal(bodies[8].positions[J.HandRight],
                                  bodies[4].positions[J.HandRight])  # held while lost


class _MovingBody(LeafSystem):
    """Test source: the operator body with the hand moving at a constant velocity."""

    def __init__(self, v):
        super().__init__()
        self._v = np.asarray(v, float)
        self.DeclareAbstractOutputPort("body", lambda: AbstractValue.Make(
            Body(1, true_body_W(), np.full(25, 2))), self._calc)

    def _calc(self, context, output):
        output.set_value(Body(1, true_body_W(context.get_time(), self._v), np.full(25, 2),
                              hand_right=HandState.Closed))


def _diagram(cfg: KinectConfig, occluders=None, cloth=None, seed=0):
    builder = DiagramBuilder()
    m = 0 if occluders is None else len(occluders)
    n = 0 if cloth is None else len(cloth)
    kin = builder.AddSystem(SimulatedKinect(cfg, default_X_WC(), seed, m, n))
    src = builder.AddSystem(_MovingBody([0.0, -0.1, 0.0]))
    builder.Connect(src.get_output_port(), kin.GetInputPort("body_W"))
    if m:
        s = builder.AddSystem(ConstantVectorSource(np.asarray(occluders).reshape(-1)))
        builder.Connect(s.get_output_port(), kin.GetInputPort("occluders_W"))
    if n:
        s = builder.AddSystem(ConstantVectorSource(np.asarray(cloth).reshape(-1)))
        builder.Connect(s.get_output_port(), kin.GetInputPort("cloth_particles_W"))
    diagram = builder.Build()
    return diagram, kin


def test_latency_and_rate_in_a_diagram():
    cfg = KinectConfig(latency=0.06, jitter_std=0.0, trunk_jitter_std=0.0, spike_rate=0.0,
                       hand_state_flip_rate=0.0)
    diagram, kin = _diagram(cfg)
    sim = Simulator(diagram)
    ctx = kin.GetMyContextFromRoot(sim.get_mutable_context())
    X_CW = default_X_WC().inverse()
    lags, stamps = [], set()
    for t in np.arange(0.0, 2.0, 0.005):
        sim.AdvanceTo(t)
        frame = kin.get_output_port().Eval(ctx)
        if not frame.bodies:
            assert t < 0.06 + 1e-9
            continue
        lags.append(t - frame.timestamp)
        stamps.add(round(frame.timestamp, 6))
        # The positions are those of the body at the capture time.
        expect = X_CW.multiply(true_body_W(frame.timestamp, np.array([0, -0.1, 0])).T).T
        np.testing.assert_allclose(frame.bodies[0].positions[J.HandRight],
                                   expect[J.HandRight], atol=1e-9)
    lags = np.array(lags)
    assert lags.min() >= 0.06 - 1e-9 and lags.max() < 0.06 + 1 / 30 + 1e-9
    assert np.mean(lags) == pytest.approx(0.06 + 1 / 60, abs=0.004)
    np.testing.assert_allclose(np.diff(sorted(stamps)), 1 / 30, atol=2e-6)  # 30 Hz


def test_robot_sphere_and_cloth_occlude_the_hand():
    cfg = KinectConfig(latency=0.0, spike_rate=0.0, hand_state_flip_rate=0.0)
    # A robot link sphere 20 cm above the hand, on the camera ray.
    p_hand = true_body_W()[J.HandRight]
    p_WC = default_X_WC().translation()
    c = p_hand + 0.25 * (p_WC - p_hand) / np.linalg.norm(p_WC - p_hand)
    diagram, kin = _diagram(cfg)
    sim = Simulator(diagram)
    sim.AdvanceTo(0.001)
    clear = kin.get_output_port().Eval(kin.GetMyContextFromRoot(sim.get_context())).bodies[0]
    assert clear.tracking[J.HandRight] == TrackingState.Tracked
    for occluders, cloth in (([[*c, 0.06]], None), (None, [c, c + [0.01, 0, 0]])):
        diagram, kin = _diagram(cfg, occluders=occluders, cloth=cloth)
        sim = Simulator(diagram)
        ctx = kin.GetMyContextFromRoot(sim.get_mutable_context())
        sim.AdvanceTo(0.001)
        body = kin.get_output_port().Eval(ctx).bodies[0]
        assert body.tracking[J.HandRight] == TrackingState.Inferred
        assert body.hand_right == HandState.Unknown
        # Joints off the blocked ray keep the state they have with nothing in the way.
        assert body.tracking[J.SpineBase] == clear.tracking[J.SpineBase]
        assert body.tracking[J.KneeRight] == clear.tracking[J.KneeRight]


def test_second_person_and_determinism():
    cfg = dataclasses.replace(KinectConfig(latency=0.0), second_person=True)
    frames = []
    for _ in range(2):
        diagram, kin = _diagram(cfg, seed=4)
        sim = Simulator(diagram)
        ctx = kin.GetMyContextFromRoot(sim.get_mutable_context())
        sim.AdvanceTo(0.5)
        frames.append(kin.get_output_port().Eval(ctx))
    assert sorted(b.body_id for b in frames[0].bodies) == [1, 2]
    for a, b in zip(frames[0].bodies, frames[1].bodies, strict=True):
        np.testing.assert_array_equal(a.positions, b.positions)
