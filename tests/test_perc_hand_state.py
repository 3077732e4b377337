"""Hand classifier on drawn hands and the real hands data; deterministic fusion."""

from __future__ import annotations

import json

import cv2
import numpy as np
import pytest
from conftest import shared_data

from drake_fold.cli import main
from drake_fold.commands.classify_hand import evaluate_directory
from drake_fold.config.estimation import HandStateFusionConfig
from drake_fold.kinect_bodies import Confidence, HandState
from drake_fold.perception.hand_state import HandClassifierConfig, classify_hand, roi_from_pixel
from drake_fold.perception.hand_state_fusion import HandStateFusion, classifier_vote, kinect_vote

SKIN = (120, 160, 215)  # BGR
WALL = (60, 70, 60)


def drawn_hand(open_hand: bool) -> np.ndarray:
    img = np.full((300, 300, 3), WALL, np.uint8)
    cv2.ellipse(img, (150, 190), (60, 70), 0, 0, 360, SKIN, -1)  # palm / fist
    if open_hand:
        for ang in (-50, -22, 0, 22, 48):
            a = np.deg2rad(ang)
            tip = (int(150 + 150 * np.sin(a)), int(190 - 150 * np.cos(a)))
            cv2.line(img, (150, 190), tip, SKIN, 18)
    return img


@pytest.mark.parametrize("segmentation", ["grabcut", "hsv"])
def test_drawn_hands(segmentation):
    cfg = HandClassifierConfig(segmentation=segmentation)
    bbox = (40, 20, 260, 280)
    o = classify_hand(drawn_hand(True), bbox, 1.0, cfg)
    c = classify_hand(drawn_hand(False), bbox, 1.0, cfg)
    assert o.state == HandState.Open and o.fingers == 5
    assert c.state == HandState.Closed and c.fingers == 1 and c.hull_ratio < 5


def test_empty_and_bad_input():
    blank = np.full((100, 100, 3), WALL, np.uint8)
    assert classify_hand(blank, None, 1.0, HandClassifierConfig(segmentation="hsv")).state \
        == HandState.Unknown
    with pytest.raises(ValueError):
        classify_hand(np.zeros((10, 10), np.uint8))


def test_roi_scales_with_depth_and_stays_inside():
    assert roi_from_pixel(960, 540, 1.0, (1080, 1920)) == (830, 410, 1090, 670)
    assert roi_from_pixel(960, 540, 2.0, (1080, 1920)) == (895, 475, 1025, 605)
    assert roi_from_pixel(5, 5, 1.0, (1080, 1920))[:2] == (0, 0)


def test_cli_json(tmp_path, capsys):
    p = tmp_path / "h.png"
    cv2.imwrite(str(p), drawn_hand(True))
    assert main(["classify-hand", str(p), "--bbox", "40,20,260,280", "--distance-m", "1.0"]) == 0
    out = json.loads(capsys.readouterr().out)
    assert out["state"] == "open" and out["fingers"] == 5 and out["hull_ratio"] > 10


def test_real_hands_accuracy():
    result = evaluate_directory(shared_data("hands"))
    print("\nhands:", json.dumps(result["open_closed"]), "partial", result["partial"])
    assert result["open_closed"]["n"] == 20
    assert result["open_closed"]["accuracy"] >= 0.85


def test_fusion_is_deterministic_with_hysteresis():
    cfg = HandStateFusionConfig()
    f = HandStateFusion(cfg)
    t = 0.0
    for _ in range(5):
        t += 1 / 30
        f.update(t, [kinect_vote(HandState.Closed, Confidence.High, cfg)])
    assert f.state == HandState.Closed
    # One stray 'open' frame does not flip it.
    f.update(t + 1 / 30, [kinect_vote(HandState.Open, Confidence.High, cfg)])
    assert f.state == HandState.Closed
    # A confident classifier saying open for several frames does.
    for k in range(2, 8):
        f.update(t + k / 30, [classifier_vote(HandState.Open, 1.0, cfg),
                              kinect_vote(HandState.Unknown, Confidence.Low, cfg)])
    assert f.state == HandState.Open
    # No votes for a while → unknown.
    f.update(t + 3.0, [])
    assert f.state == HandState.Unknown
    # Same input sequence → same output sequence.
    seq = [(k / 30, [kinect_vote(HandState.Closed if k % 3 else HandState.Open, k % 2, cfg)])
           for k in range(60)]
    runs = []
    for _ in range(2):
        g = HandStateFusion(cfg)
        runs.append([g.update(tk, v) for tk, v in seq])
    assert runs[0] == runs[1]
