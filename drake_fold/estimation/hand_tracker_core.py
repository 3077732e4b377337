"""The hand tracker's pure core: operator choice, per-joint filters, hand line, hand state.

Everything here is in the Kinect camera frame C and SI units; :mod:`drake_fold.estimation.
hand_tracker` wraps it in a Drake LeafSystem and rotates the outputs to the world frame.
"""

from __future__ import annotations

import dataclasses

import numpy as np

from drake_fold.config.estimation import HandStateFusionConfig, TrackerConfig
from drake_fold.estimation.hand_geometry import hand_line, select_operator
from drake_fold.estimation.joint_filter import JointFilter, MeasurementResult
from drake_fold.estimation.robust_joint_filter import RobustJointFilter
from drake_fold.kinect_bodies import BodyFrame, HandState, JointType, TrackingState
from drake_fold.numerics import vec
from drake_fold.numerics.fast_copy import fast_deepcopy
from drake_fold.perception.hand_state_fusion import HandStateFusion, classifier_vote, kinect_vote

#: The joints filtered, in output order.
TRACKED_JOINTS = (JointType.HandRight, JointType.WristRight, JointType.HandTipRight,
                  JointType.ThumbRight)
#: Each tracked joint's left-side counterpart (a right joint reported there has merged).
LEFT_COUNTERPART = {JointType.HandRight: JointType.HandLeft,
                    JointType.WristRight: JointType.WristLeft,
                    JointType.HandTipRight: JointType.HandTipLeft,
                    JointType.ThumbRight: JointType.ThumbLeft}
#: How :meth:`HandTrackerCore.copy` copies each attribute ("shared": immutable or never changed
#: in place; "own": its own copy). A new attribute must be added here (tested).
COPY_FIELDS = {"config": "shared", "operator_point_C": "shared", "filters": "own",
               "fusion": "own", "operator_id": "shared", "time": "shared",
               "filtered_time": "shared", "raw": "own",
               "results": "own", "deferred": "shared",
               "merged": "own"}
#: The joint the follower steers by: always filtered in the frame's own update. The others
#: (hand line and hand geometry) may wait for the next one (``process(..., defer=True)``).
PRIMARY_JOINT = JointType.HandRight


@dataclasses.dataclass
class HandEstimate:
    """The tracker's belief after the last processed frame (camera frame C, SI).

    Attributes:
        time: timestamp of the last processed frame [s].
        position, velocity: HandRight [m], [m/s].
        covariance: HandRight position covariance (3×3) [m²].
        hand_tip, wrist, thumb: filtered joint positions [m].
        hand_line: wrist → hand vector [m].
        prediction: HandRight at time + sensor latency + prediction horizon [m].
        tracking_lost: True when no operator or no recent accepted HandRight measurement.
        hand_state: fused HandState (Open, Closed or Unknown).
        operator_id: body_id of the operator, or -1.
    """

    time: float
    position: np.ndarray
    velocity: np.ndarray
    covariance: np.ndarray
    hand_tip: np.ndarray
    wrist: np.ndarray
    thumb: np.ndarray
    hand_line: np.ndarray
    prediction: np.ndarray
    tracking_lost: bool
    hand_state: int
    operator_id: int


class HandTrackerCore:
    """Operator selection + one :class:`JointFilter` per tracked joint + hand-state fusion.

    Args:
        config: tracker configuration (see :func:`drake_fold.config.estimation.tracker_preset`).
        fusion_config: hand-state fusion configuration (default values when None).
        operator_point_C: where the operator is expected [m], camera frame (None: nearest body).
    """

    def __deepcopy__(self, memo):
        # Drake copies the state at every update: skip copy.deepcopy's generic machinery.
        return fast_deepcopy(self, memo)

    def copy(self) -> HandTrackerCore:
        """An independent copy (the LeafSystem's copy on write of its state, per update).

        Each field copied as what it is (:data:`COPY_FIELDS`), without the generic deep copy:
        the filters and the fusion by their own ``copy``, the joint dictionaries entry by entry
        (the raw positions as new arrays); the configuration, the operator point and the
        deferred measurements (never changed once made) are shared.
        """
        new = object.__new__(HandTrackerCore)
        d = new.__dict__
        d.update(self.__dict__)
        d["filters"] = {j: f.copy() for j, f in self.filters.items()}
        d["fusion"] = self.fusion.copy()
        d["raw"] = {j: p.copy() for j, p in self.raw.items()}
        d["results"] = dict(self.results)
        d["merged"] = dict(self.merged)
        return new

    def __init__(self, config: TrackerConfig, fusion_config: HandStateFusionConfig | None = None,
                 operator_point_C: np.ndarray | None = None) -> None:
        self.config = config
        self.operator_point_C = None if operator_point_C is None else np.asarray(
            operator_point_C, dtype=float).reshape(3)
        self.filters = {j: make_joint_filter(config) for j in TRACKED_JOINTS}
        self.fusion = HandStateFusion(fusion_config or HandStateFusionConfig())
        self.operator_id: int | None = None
        self.time = float("-inf")
        #: Timestamp of the last frame the joint filters took [s] (``frame_interval``).
        self.filtered_time = float("-inf")
        self.raw = {j: np.full(3, np.nan) for j in TRACKED_JOINTS}
        self.results = {j: MeasurementResult.SKIPPED for j in TRACKED_JOINTS}
        #: Whether each joint's last measurement was a merge onto its left counterpart.
        self.merged = dict.fromkeys(TRACKED_JOINTS, False)
        #: Measurements of the last frame not filtered yet: (time [s], [(joint, p_C, tracking)]).
        self.deferred: tuple[float, list] | None = None

    def reset_filters(self) -> None:
        """Forget every joint's track (a new operator, or an explicit reset)."""
        self.filters = {j: make_joint_filter(self.config) for j in TRACKED_JOINTS}
        self.deferred = None

    def process(self, frame: BodyFrame, classified: tuple[int, float] | None = None,
                defer: bool = False) -> bool:
        """Feed one body frame (and optionally a classifier hand state with confidence).

        Frames whose timestamp is not newer than the last processed one are ignored.

        Args:
            frame: the Kinect body frame (camera frame C).
            classified: (HandState value, confidence ∈ [0, 1]) from the image classifier.
            defer: filter only :data:`PRIMARY_JOINT` now and keep the other joints'
                measurements for :meth:`process_deferred` (the LeafSystem's next poll, so a
                frame's work is split over two control periods). The result is the same as
                without ``defer`` once :meth:`process_deferred` has run; until then the wrist,
                hand tip and thumb are one frame old.

        Returns:
            True if the frame was processed.
        """
        t = float(frame.timestamp)
        if not np.isfinite(t) or t <= self.time:
            return False
        self.process_deferred()
        self.time = t
        body = select_operator(frame.bodies, self.operator_point_C, self.operator_id,
                               self.config.operator_max_distance)
        if body is not None and body.body_id != self.operator_id:
            if self.operator_id is not None:
                self.reset_filters()
            self.operator_id = body.body_id
        votes: list[float] = []
        later = []
        h = self.config.frame_interval
        # The first frame of each interval of the grid k·h (a mean rate of exactly 1/h).
        filter_now = h <= 0.0 or not np.isfinite(self.filtered_time) or (
            np.floor(t / h) > np.floor(self.filtered_time / h))
        if filter_now:
            self.filtered_time = t
        for j in (self.filters if filter_now else ()):
            if body is None:
                p, tracking = np.full(3, np.nan), int(TrackingState.NotTracked)
                merged = False
            else:
                p, tracking = body.positions[int(j)].copy(), int(body.tracking[int(j)])
                merged = self._merged(j, p, body)
            if defer and j != PRIMARY_JOINT:
                later.append((j, p, tracking, merged))
            else:
                self._filter_joint(j, t, p, tracking, merged)
        self.deferred = (t, later) if later else None
        if body is not None:
            votes.append(kinect_vote(body.hand_right, body.hand_right_confidence,
                                     self.fusion.config))
        if classified is not None:
            votes.append(classifier_vote(classified[0], classified[1], self.fusion.config))
        self.fusion.update(t, votes)
        return True

    def process_deferred(self) -> bool:
        """Filter the joints a ``process(..., defer=True)`` left; True if there were any."""
        if self.deferred is None:
            return False
        t, later = self.deferred
        self.deferred = None
        for j, p, tracking, merged in later:
            self._filter_joint(j, t, p, tracking, merged)
        return True

    def _merged(self, j: JointType, p: np.ndarray, body) -> bool:
        """Is joint j's measurement p [m] its left counterpart's position, reached by a jump?

        The Kinect sometimes reports a right-arm joint on top of the left one (Keraal ELK: the
        right hand jumps 1.1 m in one frame and sits 14–20 cm from the left hand for 1.3 s). A
        measurement within ``merge_distance`` of the counterpart while the estimate is not,
        which got there by a jump of more than ``merge_jump`` from the previous measurement
        (faster than a hand moves) or stays there after such a jump, is a merge; a hand moved
        there is not (its estimate followed it).
        """
        c = self.config
        if c.merge_distance <= 0.0 or not self.filters[j].initialised:
            return False
        other = body.positions[int(LEFT_COUNTERPART[j])]
        if not (vec.all_finite(p) and vec.all_finite(other)):
            return False
        if (float(np.linalg.norm(p - other)) >= c.merge_distance
                or float(np.linalg.norm(self.filters[j].position() - other)) < c.merge_distance):
            return False
        previous = self.raw[j]
        return self.merged[j] or (vec.all_finite(previous)
                                  and float(np.linalg.norm(p - previous)) > c.merge_jump)

    def _filter_joint(self, j: JointType, t: float, p: np.ndarray, tracking: int,
                      merged: bool = False) -> None:
        """One joint's measurement at time t [s] (NaN position: no body) through its filter;
        a merged measurement is rejected (:meth:`_merged`)."""
        f = self.filters[j]
        self.raw[j] = p
        self.merged[j] = merged
        if not vec.all_finite(p) and tracking == TrackingState.NotTracked:
            if f.initialised:
                f.step(t, p, TrackingState.NotTracked)
            self.results[j] = MeasurementResult.SKIPPED
            return
        if merged:
            if isinstance(f, RobustJointFilter):
                self.results[j] = f.step(t, p, tracking, suspect=True)
            else:
                f.step(t, np.full(3, np.nan), TrackingState.NotTracked)
                self.results[j] = MeasurementResult.GATED
            return
        self.results[j] = f.step(t, p, tracking)

    def tracking_lost(self) -> bool:
        """True without an operator or an accepted HandRight within ``tracking_lost_after``."""
        f = self.filters[JointType.HandRight]
        if self.operator_id is None or not f.initialised:
            return True
        return self.time - f.last_accepted_time > self.config.tracking_lost_after

    def hand_tip(self) -> np.ndarray:
        """The hand tip's estimate [m]; the hand's own while the tip has had no accepted
        measurement for ``tracking_lost_after`` (the Kinect reports a tip it cannot see as
        NotTracked, often at a stale or spiked place, for as long as it is hidden: its filter
        then holds that place, while the hand a few centimetres away is still seen)."""
        tip = self.filters[JointType.HandTipRight]
        hand = self.filters[JointType.HandRight]
        if hand.initialised and (not tip.initialised or self.time - tip.last_accepted_time
                                 > self.config.tracking_lost_after):
            return hand.position()
        return tip.position()

    def estimate(self) -> HandEstimate:
        """The current belief (NaN vectors before the first measurement)."""
        hand = self.filters[JointType.HandRight]
        wrist = self.filters[JointType.WristRight].position()
        p = hand.position()
        v_line = hand_line(wrist, p)
        look_ahead = self.config.sensor_latency + self.config.prediction_horizon
        lost = self.tracking_lost()
        return HandEstimate(
            time=self.time, position=p, velocity=hand.velocity(),
            covariance=hand.position_covariance(),
            hand_tip=self.hand_tip(), wrist=wrist,
            thumb=self.filters[JointType.ThumbRight].position(), hand_line=v_line,
            prediction=hand.predict_position(look_ahead), tracking_lost=lost,
            hand_state=int(self.fusion.state) if not lost else int(HandState.Unknown),
            operator_id=-1 if self.operator_id is None else int(self.operator_id))


def make_joint_filter(config: TrackerConfig) -> JointFilter | RobustJointFilter:
    """The per-joint filter that ``config.filter_model`` names."""
    if config.filter_model == "gated":
        return JointFilter(config)
    return RobustJointFilter(config)


def filter_positions(frames: list[BodyFrame], config: TrackerConfig,
                     joint: JointType = JointType.HandRight) -> tuple[np.ndarray, np.ndarray]:
    """Run a tracker over a whole stream and return (raw, estimated) positions of one joint.

    Returns:
        Two (N, 3) arrays [m] (camera frame), one row per processed frame; NaN where missing.
    """
    core = HandTrackerCore(config)
    raw, est = [], []
    for frame in frames:
        if core.process(frame):
            raw.append(core.raw[joint].copy())
            est.append(core.filters[joint].position())
    return np.array(raw).reshape(-1, 3), np.array(est).reshape(-1, 3)
