"""Pure core of the simulated Kinect v2 body stream: visibility, occlusion and the error model.

Geometry: a joint is *occluded* when the segment from the camera origin to the joint passes
through an occluder sphere (robot links, ``[cx, cy, cz, r]`` in W) or within
``cloth_occlusion_radius`` of a cloth particle, ignoring anything closer than
``occlusion_margin`` to the joint itself (the hand touching the cloth or the gripper is not
hidden by it), or, when a table box is given, crosses the table top (legs under the table). A joint is *out of view* outside the field of view or the depth range.

Error model per frame (all draws from the generator passed in):

* jitter: white Gaussian per axis, ``jitter_std`` on the arm joints (elbows, wrists, hands,
  hand tips, thumbs), ``trunk_jitter_std`` elsewhere;
* spikes: each hand group (wrist, hand, hand tip, thumb) starts a spike with probability
  ``spike_rate`` per frame when none is running; a spike is one random direction with a size
  uniform in ``spike_magnitude`` held for a length uniform in ``spike_frames`` (or geometric
  with mean ``spike_mean_frames``, capped at its longest);
* swaps: with probability ``swap_rate`` per frame (when none is running) the right hand group
  is reported on the left hand (the true left-hand joints plus jitter) for a length uniform in
  ``swap_frames`` (Keraal ELK: the Kinect puts the right hand on the left for 37 frames);
* occluded joints are ``Inferred`` with ``inferred_jitter_std`` noise, and ``NotTracked`` (position
  held at the last report) after ``not_tracked_after`` consecutive occluded frames; out-of-view
  joints are ``NotTracked`` at once;
* hand state: ``Unknown`` (Low confidence) when the hand joint is not Tracked; otherwise a flip
  Open↔Closed starts with probability ``hand_state_flip_rate`` per frame and lasts 1–3 frames.
"""

from __future__ import annotations

import dataclasses

import numpy as np

from drake_fold.kinect_bodies import NUM_JOINTS, Body, Confidence, HandState, TrackingState
from drake_fold.kinect_bodies import JointType as J

ARM_JOINTS = np.array([J.ElbowLeft, J.WristLeft, J.HandLeft, J.ElbowRight, J.WristRight,
                       J.HandRight, J.HandTipLeft, J.ThumbLeft, J.HandTipRight, J.ThumbRight])
#: Spike groups: 0 = right hand, 1 = left hand.
HAND_GROUPS = (np.array([J.WristRight, J.HandRight, J.HandTipRight, J.ThumbRight]),
               np.array([J.WristLeft, J.HandLeft, J.HandTipLeft, J.ThumbLeft]))


@dataclasses.dataclass(frozen=True)
class ErrorModel:
    """Numbers of the error model (SI; see KinectConfig for meanings)."""

    jitter_std: float
    trunk_jitter_std: float
    spike_rate: float
    spike_magnitude: tuple[float, float]
    spike_frames: tuple[int, int]
    inferred_jitter_std: float
    not_tracked_after: int
    hand_state_flip_rate: float
    fov_half_rad: tuple[float, float]
    depth_range: tuple[float, float]
    swap_rate: float = 0.0
    swap_frames: tuple[int, int] = (1, 1)
    spike_mean_frames: float = 0.0


@dataclasses.dataclass(frozen=True)
class PersonTrack:
    """Per-person memory of the error model between frames."""

    def __deepcopy__(self, memo):  # immutable (replaced, never mutated): share
        return self


    spike_left: tuple[int, int] = (0, 0)
    spike_offset: np.ndarray = dataclasses.field(default_factory=lambda: np.zeros((2, 3)))
    occluded_frames: np.ndarray = dataclasses.field(
        default_factory=lambda: np.zeros(NUM_JOINTS, int))
    last_positions: np.ndarray | None = None
    flip_left: int = 0
    spikes_started: int = 0
    swap_left: int = 0


def segments_blocked(origin: np.ndarray, points: np.ndarray, centres: np.ndarray,
                     radii: np.ndarray, margin: float) -> np.ndarray:
    """For each point, whether the segment origin→point passes within a sphere.

    Args:
        origin: (3,) segment start (the camera) [m].
        points: (J, 3) segment ends [m].
        centres: (M, 3) sphere centres [m]; radii: (M,) [m].
        margin: spheres whose closest approach lies within this distance of the end are
            ignored [m].

    Returns:
        (J,) bool.
    """
    points = np.asarray(points, float).reshape(-1, 3)
    if len(centres) == 0:
        return np.zeros(len(points), bool)
    d = points - origin  # (J, 3)
    L2 = np.maximum(np.sum(d * d, axis=1), 1e-12)
    L = np.sqrt(L2)
    rel = np.asarray(centres, float)[None, :, :] - origin  # (1, M, 3)
    s = np.clip(np.einsum("jk,jmk->jm", d, np.broadcast_to(rel, (len(d), *rel.shape[1:])))
                / L2[:, None], 0.0, 1.0)  # (J, M)
    closest = origin + s[:, :, None] * d[:, None, :]
    dist = np.linalg.norm(closest - np.asarray(centres)[None], axis=2)
    before_end = s * L[:, None] < (L[:, None] - margin)
    return np.any((dist < np.asarray(radii)[None, :]) & before_end, axis=1)


def table_blocked(origin: np.ndarray, points: np.ndarray, box: tuple[float, ...]) -> np.ndarray:
    """(J,) whether the segment origin→point crosses the table top rectangle from above.

    Args:
        origin: (3,) camera position in W (above the table) [m].
        points: (J, 3) joints in W [m].
        box: ``(x_min, x_max, y_min, y_max, z_top)`` of the table top in W [m].
    """
    x0, x1, y0, y1, zt = box
    points = np.asarray(points, float).reshape(-1, 3)
    below = points[:, 2] < zt
    dz = origin[2] - points[:, 2]
    with np.errstate(divide="ignore", invalid="ignore"):
        s = np.where(below & (dz > 0), (origin[2] - zt) / dz, np.nan)
    hit = origin + s[:, None] * (points - origin)
    inside = (hit[:, 0] >= x0) & (hit[:, 0] <= x1) & (hit[:, 1] >= y0) & (hit[:, 1] <= y1)
    return below & (origin[2] > zt) & inside


def in_view(p_C: np.ndarray, fov_half: tuple[float, float],
            depth_range: tuple[float, float]) -> np.ndarray:
    """(J,) whether camera-frame points are inside the field of view and depth range."""
    z = p_C[:, 2]
    ok = (z >= depth_range[0]) & (z <= depth_range[1])
    with np.errstate(divide="ignore", invalid="ignore"):
        ok &= np.abs(p_C[:, 0]) <= np.tan(fov_half[0]) * z
        ok &= np.abs(p_C[:, 1]) <= np.tan(fov_half[1]) * z
    return ok


def _flip(state: int) -> int:
    if state == HandState.Open:
        return int(HandState.Closed)
    if state == HandState.Closed:
        return int(HandState.Open)
    return int(state)


def _spike_length(model: ErrorModel, rng: np.random.Generator) -> int:
    """A spike length [frames]: uniform in ``spike_frames``, or, with ``spike_mean_frames`` > 0,
    geometric from the shortest with that mean, capped at the longest."""
    lo, hi = model.spike_frames
    if model.spike_mean_frames <= 0.0:
        return int(rng.integers(lo, hi + 1))
    p = 1.0 / max(model.spike_mean_frames - lo + 1.0, 1.0)
    return int(min(lo + rng.geometric(p) - 1, hi))


def measure_person(p_C: np.ndarray, occluded: np.ndarray, visible: np.ndarray,
                   hand_right: int, hand_left: int, track: PersonTrack, model: ErrorModel,
                   rng: np.random.Generator, body_id: int) -> tuple[Body, PersonTrack]:
    """One frame of one person: the reported Body and the updated memory.

    Args:
        p_C: (25, 3) true joint positions in the camera frame [m].
        occluded: (25,) joints hidden by the robot or the cloth.
        visible: (25,) joints inside the field of view and depth range.
        hand_right, hand_left: true HandState values.
        track: memory from the previous frame.
        model: the error model.
        rng: generator for this frame.
        body_id: tracking id to report.
    """
    n = NUM_JOINTS
    std = np.full(n, model.trunk_jitter_std)
    std[ARM_JOINTS] = model.jitter_std
    pos = p_C + rng.standard_normal((n, 3)) * std[:, None]
    spike_left = list(track.spike_left)
    offset = track.spike_offset.copy()
    started = track.spikes_started
    for g, joints in enumerate(HAND_GROUPS):
        if spike_left[g] <= 0 and rng.random() < model.spike_rate:
            direction = rng.standard_normal(3)
            direction /= np.linalg.norm(direction)
            offset[g] = direction * rng.uniform(*model.spike_magnitude)
            spike_left[g] = _spike_length(model, rng)
            started += 1
        if spike_left[g] > 0:
            pos[joints] += offset[g]
            spike_left[g] -= 1
    swap_left = track.swap_left
    if model.swap_rate > 0.0 and swap_left <= 0 and rng.random() < model.swap_rate:
        swap_left = int(rng.integers(model.swap_frames[0], model.swap_frames[1] + 1))
    if swap_left > 0:
        right, left = HAND_GROUPS
        pos[right] = p_C[left] + rng.standard_normal((len(left), 3)) * model.jitter_std
        swap_left -= 1
    occ_frames = np.where(occluded & visible, track.occluded_frames + 1, 0)
    tracking = np.full(n, int(TrackingState.Tracked))
    inferred = occluded & visible
    tracking[inferred] = int(TrackingState.Inferred)
    pos[inferred] += rng.standard_normal((int(inferred.sum()), 3)) * model.inferred_jitter_std
    lost = (~visible) | (occ_frames > model.not_tracked_after)
    tracking[lost] = int(TrackingState.NotTracked)
    if track.last_positions is not None:
        pos[lost] = track.last_positions[lost]
    flip_left = track.flip_left
    right_ok = tracking[J.HandRight] == TrackingState.Tracked
    if right_ok and flip_left <= 0 and rng.random() < model.hand_state_flip_rate:
        flip_left = int(rng.integers(1, 4))
    if right_ok:
        reported_right = _flip(hand_right) if flip_left > 0 else int(hand_right)
        conf_right = int(Confidence.High)
    else:
        reported_right, conf_right = int(HandState.Unknown), int(Confidence.Low)
    flip_left = max(flip_left - 1, 0)
    left_ok = tracking[J.HandLeft] == TrackingState.Tracked
    body = Body(body_id=body_id, positions=pos, tracking=tracking,
                hand_left=int(hand_left) if left_ok else int(HandState.Unknown),
                hand_right=reported_right,
                hand_left_confidence=int(Confidence.High if left_ok else Confidence.Low),
                hand_right_confidence=conf_right)
    new = PersonTrack(spike_left=(spike_left[0], spike_left[1]), spike_offset=offset,
                      occluded_frames=occ_frames, last_positions=pos.copy(),
                      flip_left=flip_left, spikes_started=started, swap_left=swap_left)
    return body, new


def release(queue: tuple, t: float, eps: float = 1e-9):
    """The newest queued ``(release_time, frame)`` with release ≤ t (or None) and the queue
    pruned to that entry and the later ones."""
    ready = [i for i, (r, _) in enumerate(queue) if r <= t + eps]
    if not ready:
        return None, queue
    k = ready[-1]
    return queue[k][1], queue[k:]
