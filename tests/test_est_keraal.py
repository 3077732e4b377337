"""Hand tracker presets on the real Keraal Kinect recordings, scored against Vicon."""

from __future__ import annotations

import pytest
from conftest import shared_data

from drake_fold.config.estimation import tracker_preset
from drake_fold.estimation.keraal_eval import score_trial

#: Registration RMS above this means the Kinect/Vicon registration itself failed (ELK: 0.42 m).
MAX_REGISTRATION_RMS = 0.15


@pytest.mark.parametrize("exercise", ["CTK", "ELK", "RTK"])
def test_keraal_scores(exercise):
    folder = shared_data("kinect_vicon_keraal")
    k = folder / f"G3-Kinect-{exercise}-P1T1-Unknown-C-0.txt"
    v = folder / f"G3-Vicon-{exercise}-P1T1-Unknown-C-0.txt"
    scores = {name: score_trial(k, v, tracker_preset(name))
              for name in ("keraal_fit", "tuned", "original")}
    raw = scores["tuned"].raw_rms
    print(f"\n{exercise}: raw {1000 * raw:.1f} mm; " + "; ".join(
        f"{n} {1000 * s.filtered_rms:.1f} mm lag {1000 * s.lag:.0f} ms"
        for n, s in scores.items()))
    if raw > MAX_REGISTRATION_RMS:
        pytest.skip(f"{exercise}: Kinect/Vicon registration failed (RMS {raw:.2f} m)")
    assert scores["keraal_fit"].filtered_rms < raw
    assert scores["keraal_fit"].lag < 0.05
    # The original preset lags and is worse than raw on these fast motions.
    assert scores["original"].filtered_rms > raw
