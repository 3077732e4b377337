"""KERAAL Kinect/Vicon readers and the Kinect → Vicon registration."""

from __future__ import annotations

import numpy as np
import pytest
from conftest import TEST_DATA, shared_data
from scipy.spatial.transform import Rotation

from drake_fold.datasets.keraal import (
    VICON_RIGHT_HAND,
    kabsch,
    load_kinect,
    load_vicon,
    register_kinect_to_vicon,
)

KINECT_PIECE = TEST_DATA / "keraal" / "G3-Kinect-CTK-P1T1-Unknown-C-0_first150.txt"
VICON_PIECE = TEST_DATA / "keraal" / "G3-Vicon-CTK-P1T1-Unknown-C-0_first297.txt"
HAND_RIGHT = 11


def test_load_shapes_and_units():
    k = load_kinect(KINECT_PIECE)
    v = load_vicon(VICON_PIECE)
    assert k.shape == (150, 25, 3)
    assert v.shape == (297, 17, 3)
    # Kinect: person ~2-3.5 m in front of the sensor (camera Z); Vicon converted from mm to m.
    assert 1.5 < np.median(k[:, 0, 2]) < 4.0
    assert np.all(np.abs(v) < 5.0)
    assert np.isclose(v[0, 0, 0], 687.672296e-3)


def test_load_errors(tmp_path):
    with pytest.raises(FileNotFoundError):
        load_kinect(tmp_path / "missing.txt")
    bad = tmp_path / "bad.txt"
    bad.write_text("1 2 3\n4 5 6\n")
    with pytest.raises(ValueError, match="175 columns"):
        load_kinect(bad)
    nan = tmp_path / "nan.txt"
    nan.write_text(" ".join(["nan"] * 119) + "\n")
    with pytest.raises(ValueError, match="NaN"):
        load_vicon(nan)


def test_kabsch_recovers_transform():
    rng = np.random.default_rng(1)
    A = rng.normal(size=(50, 3))
    R = Rotation.from_rotvec([0.3, -1.1, 2.0]).as_matrix()
    t = np.array([0.5, -0.2, 1.0])
    R_hat, t_hat = kabsch(A, A @ R.T + t)
    np.testing.assert_allclose(R_hat, R, atol=1e-9)
    np.testing.assert_allclose(t_hat, t, atol=1e-9)
    assert np.isclose(np.linalg.det(R_hat), 1.0)


def test_register_synthetic_recovers_offset_rate_and_pose():
    rng = np.random.default_rng(2)
    vicon_rate, offset = 61.3, 0.13
    t_v = np.arange(400) / vicon_rate
    traj = np.stack([0.3 * np.sin(1.3 * t_v), 0.2 * np.cos(0.7 * t_v + 0.4),
                     0.25 * np.sin(2.1 * t_v + 1.0)], axis=1)
    R = Rotation.from_euler("xyz", [90, 10, -30], degrees=True).as_matrix()
    t = np.array([1.0, 0.2, -0.5])
    t_k = np.arange(190) / 30.0
    p_vicon_at_k = np.stack([np.interp(t_k + offset, t_v, traj[:, a]) for a in range(3)], 1)
    kinect = (p_vicon_at_k - t) @ R + rng.normal(0.0, 0.002, size=p_vicon_at_k.shape)
    reg = register_kinect_to_vicon(kinect, traj)
    assert reg.time_offset == pytest.approx(offset, abs=0.01)
    assert reg.vicon_rate == pytest.approx(vicon_rate, rel=0.005)
    np.testing.assert_allclose(reg.R, R, atol=0.02)
    np.testing.assert_allclose(reg.t, t, atol=0.02)
    assert reg.rms < 0.005
    assert reg.kinect_in_vicon.shape == reg.vicon_at_kinect.shape == (len(reg.kinect_times), 3)


def test_register_rejects_bad_input():
    with pytest.raises(ValueError, match="expected"):
        register_kinect_to_vicon(np.zeros((50, 2)), np.zeros((100, 3)))
    with pytest.raises(ValueError, match="finite"):
        register_kinect_to_vicon(np.full((50, 3), np.nan), np.zeros((100, 3)))


def test_register_real_piece_right_hand():
    k = load_kinect(KINECT_PIECE)[:, HAND_RIGHT]
    v = load_vicon(VICON_PIECE)[:, VICON_RIGHT_HAND]
    reg = register_kinect_to_vicon(k, v)
    assert 58.0 < reg.vicon_rate < 62.0  # the Vicon ran at ~2x the Kinect
    assert abs(reg.time_offset) < 0.2
    assert reg.rms < 0.06  # hand joint vs a marker on the back of the hand
    assert len(reg.kinect_times) > 130
    assert np.isclose(np.linalg.det(reg.R), 1.0)


def test_register_full_trials():
    root = shared_data("kinect_vicon_keraal")
    for trial, rms_max in (("CTK", 0.05), ("RTK", 0.09)):
        k = load_kinect(root / f"G3-Kinect-{trial}-P1T1-Unknown-C-0.txt")[:, HAND_RIGHT]
        v = load_vicon(root / f"G3-Vicon-{trial}-P1T1-Unknown-C-0.txt")[:, VICON_RIGHT_HAND]
        reg = register_kinect_to_vicon(k, v)
        assert 59.0 < reg.vicon_rate < 62.0, trial
        assert reg.rms < rms_max, trial
