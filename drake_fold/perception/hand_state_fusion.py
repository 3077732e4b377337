"""Deterministic fusion of the Kinect's hand state with the image classifier's.

The original cell drew the final state at random (``p = [0.1, 0.9]``). Here every source casts
a signed vote (+1 closed, −1 open) weighted by its confidence; the votes update an evidence
value ``e ∈ [−1, 1]`` by exponential smoothing, and the state changes with hysteresis:

* from unknown, enter closed when ``e ≥ switch`` and open when ``e ≤ −switch``;
* a state is held while the evidence sits inside the band ``(−switch, switch)``: closed turns
  to open only when ``e ≤ −switch`` (and vice versa), so one stray vote never flips it;
* with no vote for ``unknown_after`` seconds the state becomes unknown and ``e`` resets.

Same inputs, same outputs: no randomness anywhere.
"""

from __future__ import annotations

import dataclasses

from drake_fold.config.estimation import HandStateFusionConfig
from drake_fold.kinect_bodies import Confidence, HandState
from drake_fold.numerics.fast_copy import fast_deepcopy


def kinect_vote(state: int, confidence: int, config: HandStateFusionConfig) -> float:
    """Signed, weighted vote of the Kinect hand state (+ closed, − open, 0 no opinion)."""
    w = config.kinect_weight_high if confidence == Confidence.High else config.kinect_weight_low
    if state == HandState.Closed:
        return w
    if state == HandState.Open:
        return -w
    return 0.0


def classifier_vote(state: int, confidence: float, config: HandStateFusionConfig) -> float:
    """Signed vote of the image classifier (state a HandState value, confidence in [0, 1])."""
    w = config.classifier_weight * min(max(float(confidence), 0.0), 1.0)
    if state == HandState.Closed:
        return w
    if state == HandState.Open:
        return -w
    return 0.0


@dataclasses.dataclass
class HandStateFusion:
    """Fusion state: evidence, current decision, time of the last vote."""

    config: HandStateFusionConfig = dataclasses.field(default_factory=HandStateFusionConfig)
    evidence: float = 0.0
    state: int = HandState.Unknown
    last_vote_time: float = float("-inf")

    def __deepcopy__(self, memo) -> HandStateFusion:
        # Part of the hand tracker's state, copied at each processed frame (the config is
        # shared, the rest are scalars).
        return fast_deepcopy(self, memo)

    def copy(self) -> HandStateFusion:
        """An independent copy (every field is immutable: the config is shared)."""
        new = object.__new__(HandStateFusion)
        new.__dict__.update(self.__dict__)
        return new

    def update(self, t: float, votes: list[float]) -> int:
        """Add the votes (see :func:`kinect_vote`, :func:`classifier_vote`) cast at time t [s].

        Returns:
            The fused HandState (Open, Closed or Unknown).
        """
        c = self.config
        votes = [v for v in votes if v != 0.0]
        if votes:
            v = max(-1.0, min(1.0, sum(votes)))
            self.evidence = (1.0 - c.smoothing) * self.evidence + c.smoothing * v
            self.last_vote_time = t
        elif t - self.last_vote_time > c.unknown_after:
            self.evidence = 0.0
            self.state = HandState.Unknown
            return self.state
        e = self.evidence
        if self.state == HandState.Closed:
            if e <= -c.switch_threshold:
                self.state = HandState.Open
        elif self.state == HandState.Open:
            if e >= c.switch_threshold:
                self.state = HandState.Closed
        elif e >= c.switch_threshold:
            self.state = HandState.Closed
        elif e <= -c.switch_threshold:
            self.state = HandState.Open
        return self.state
