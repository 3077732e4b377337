"""A frame's secondary joints may be filtered one poll later, with the same end result."""

import numpy as np

from drake_fold.config.estimation import tracker_preset
from drake_fold.estimation.hand_tracker_core import HandTrackerCore
from drake_fold.kinect_bodies import NUM_JOINTS, Body, BodyFrame, JointType


def _frames(n: int, seed: int = 2) -> list[BodyFrame]:
    rng = np.random.default_rng(seed)
    out = []
    for k in range(n):
        pos = np.tile([0.1, 0.2, 1.2], (NUM_JOINTS, 1)) + 0.005 * rng.standard_normal((NUM_JOINTS, 3))
        pos[:, 0] += 0.004 * k
        if k == 30:
            pos[int(JointType.WristRight)] += [0.0, 0.3, 0.0]  # a wrist spike
        out.append(BodyFrame(k / 30.0, [Body(1, pos, np.full(NUM_JOINTS, 2.0), 3, 3)]))
    return out


def _vector(core: HandTrackerCore) -> np.ndarray:
    e = core.estimate()
    return np.r_[e.position, e.velocity, e.wrist, e.hand_tip, e.thumb, e.hand_line, e.hand_state]


def test_deferred_processing_ends_where_the_direct_one_does():
    frames = _frames(60)
    direct, split = HandTrackerCore(tracker_preset("tuned")), HandTrackerCore(tracker_preset("tuned"))
    for f in frames:
        direct.process(f)
        split.process(f, defer=True)
        assert split.deferred is not None
        # HandRight is up to date at once; the wrist still shows the previous frame.
        np.testing.assert_array_equal(split.estimate().position, direct.estimate().position)
        assert split.process_deferred()
        assert split.deferred is None and not split.process_deferred()
        np.testing.assert_array_equal(_vector(split), _vector(direct))


def test_a_new_frame_first_files_what_the_last_one_left():
    frames = _frames(40)
    direct, split = HandTrackerCore(tracker_preset("tuned")), HandTrackerCore(tracker_preset("tuned"))
    for f in frames:
        direct.process(f)
        split.process(f, defer=True)  # never flushed by a poll: the next frame does it
    split.process_deferred()
    np.testing.assert_array_equal(_vector(split), _vector(direct))
