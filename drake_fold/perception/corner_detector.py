"""Cloth corners from the Kinect's colour + depth images, for the TaskManager.

:func:`detect_cloth_corners` (pure) runs the fabric finder
(:mod:`drake_fold.perception.fabric_finder`) on one RGB-D frame and accepts the result only if it
is a plausible cloth: a flat, convex quadrilateral near the table whose opposite edges and
diagonals match a rectangle of the full cloth's size or of the cloth folded once along either
axis, within ``edge_tolerance``. Anything else (no cloth, the operator's hand or the robot making
the blob's hull wrong, a flap in the air, a corner without depth) is rejected with a reason.
Accepted corners are put in label order ``[BR, BL, TL, TR]`` with
:func:`drake_fold.decision.corners.label_corners_world` — the same rule the TaskManager applies
to its input.

:class:`ClothCornerDetector` (LeafSystem, thin shell) runs it from a periodic discrete update
(e.g. 2 Hz; the images are only evaluated there, so an on-demand renderer renders only then),
keeps the last accepted corners in its state and outputs NaN until the first one (the
TaskManager's :func:`~drake_fold.decision.corners.cloth_corner_problem` reads NaN as "no
corners").
"""

from __future__ import annotations

import dataclasses
import itertools

import cv2
import numpy as np
from pydrake.common.value import AbstractValue
from pydrake.math import RigidTransform
from pydrake.systems.framework import BasicVector, Context, DiscreteValues, LeafSystem
from pydrake.systems.sensors import ImageDepth32F, ImageRgba8U

from drake_fold.decision.corners import cloth_corner_problem, label_corners_world
from drake_fold.perception.fabric_finder import (
    Intrinsics,
    back_project,
    corners_from_edge_lines,
    label_corners,
    plane_edge_lengths,
)


@dataclasses.dataclass
class CornerDetectorParams:
    """What counts as the cloth in an RGB-D frame.

    Attributes:
        cloth_size: full (unfolded) cloth size [m], any order.
        table_height: table top height in W [m].
        edge_tolerance: each edge and diagonal within this of the expected rectangle's [m].
        max_height: every corner at most this high above the table top [m].
        hue_range: OpenCV hue band (0–180) of the cloth colour (default: the simulated denim).
        min_saturation: minimum HSV saturation (0–255) of cloth pixels (the light-blue
            background of the simulated cell is ≈ 50, the denim ≈ 180).
    """

    cloth_size: tuple[float, float]
    table_height: float
    edge_tolerance: float = 0.03
    max_height: float = 0.05
    hue_range: tuple[int, int] = (100, 130)
    min_saturation: int = 100

    def shapes(self) -> list[tuple[float, float]]:
        """The accepted rectangles (a, b) [m]: full cloth, folded once along either axis."""
        a, b = (float(v) for v in self.cloth_size)
        return [(a, b), (0.5 * a, b), (a, 0.5 * b)]


@dataclasses.dataclass
class CornerDetection:
    """One frame's result: ``corners_W`` (4, 3) in label order [m] or None, and why not."""

    corners_W: np.ndarray | None
    reason: str
    shape: tuple[float, float] | None = None


def cloth_pixels(color_rgba: np.ndarray, params: CornerDetectorParams) -> np.ndarray:
    """Binary (0/255) mask of the cloth-coloured pixels: the hue band, then a small closing.

    Every blob is kept: the robot's arm across a folded strip splits it in two, and the hull
    of all the pieces is still the cloth's outline (the fabric finder keeps the largest blob).
    """
    rgb = np.ascontiguousarray(color_rgba[..., :3], np.uint8)
    hsv = cv2.cvtColor(rgb, cv2.COLOR_RGB2HSV)
    lo, hi = params.hue_range
    mask = cv2.inRange(hsv, np.array([lo, params.min_saturation, 40]), np.array([hi, 255, 255]))
    return cv2.morphologyEx(cv2.medianBlur(mask, 3), cv2.MORPH_CLOSE, np.ones((3, 3), np.uint8))


def cloth_depth_at(depth: np.ndarray, mask: np.ndarray, u: float, v: float,
                   window: int = 9) -> float:
    """Median depth [m] of the cloth pixels (``mask`` > 0, valid depth) in a window around
    pixel (u, v): a hand or the table next to the corner does not count. NaN if none."""
    h, w = depth.shape
    r = window // 2
    x, y = int(round(u)), int(round(v))
    rows, cols = slice(max(0, y - r), min(h, y + r + 1)), slice(max(0, x - r), min(w, x + r + 1))
    patch, cloth = depth[rows, cols], mask[rows, cols] > 0
    valid = patch[cloth & np.isfinite(patch) & (patch > 0)]
    return float(np.median(valid)) if valid.size else float("nan")


def quad_from_mask(mask: np.ndarray, min_area_fraction: float = 0.001) -> np.ndarray | None:
    """Corners (4, 2) [px] in [BR, BL, TL, TR] image order of the largest-area quadrilateral on
    the convex hull of all blobs larger than ``min_area_fraction`` of the image; None if none."""
    contours, _ = cv2.findContours(np.ascontiguousarray(mask, np.uint8), cv2.RETR_EXTERNAL,
                                   cv2.CHAIN_APPROX_NONE)
    blobs = [c for c in contours if cv2.contourArea(c) >= min_area_fraction * mask.size]
    if not blobs:
        return None
    hull = cv2.convexHull(np.concatenate(blobs))
    eps = 0.005 * cv2.arcLength(hull, True)
    pts = cv2.approxPolyDP(hull, eps, True).reshape(-1, 2).astype(float)
    while len(pts) > 24:
        eps *= 1.5
        pts = cv2.approxPolyDP(hull, eps, True).reshape(-1, 2).astype(float)
    if len(pts) < 4:
        return None
    best, best_area = None, 0.0
    for idx in itertools.combinations(range(len(pts)), 4):
        q = pts[list(idx)]
        area = 0.5 * abs(float(np.dot(q[:, 0], np.roll(q[:, 1], -1))
                               - np.dot(q[:, 1], np.roll(q[:, 0], -1))))
        if area > best_area:
            best, best_area = q, area
    return label_corners(best)


def refine_quad(quad_px: np.ndarray, mask: np.ndarray, max_shift: float = 4.0) -> np.ndarray:
    """Sub-pixel corners from the mask outline: a line fitted to each edge's boundary pixels
    (their middle 70 %), moved out by half a pixel (boundary pixel centres lie half a pixel
    inside the true edge), adjacent lines intersected.

    Args:
        quad_px: (4, 2) ordered corners [px] (e.g. the finder's hull vertices).
        mask: binary cloth mask (H, W).
        max_shift: a refined corner further than this from ``quad_px`` keeps the input [px].

    Returns:
        (4, 2) corners [px], same order.
    """
    q = np.asarray(quad_px, float).reshape(4, 2)
    contours, _ = cv2.findContours(np.ascontiguousarray(mask, np.uint8), cv2.RETR_EXTERNAL,
                                   cv2.CHAIN_APPROX_NONE)
    if not contours:
        return q
    pts = np.concatenate(contours).reshape(-1, 2).astype(float)
    centre = q.mean(axis=0)
    lines = []
    for i in range(4):
        a, ab = q[i], q[(i + 1) % 4] - q[i]
        length = float(np.linalg.norm(ab))
        if length < 4.0:
            return q
        s = (pts - a) @ ab / length**2
        dist = np.abs((pts[:, 0] - a[0]) * ab[1] - (pts[:, 1] - a[1]) * ab[0]) / length
        sel = pts[(s > 0.15) & (s < 0.85) & (dist < max(4.0, 0.05 * length))]
        if len(sel) < 5:
            lines.append((a, ab / length))
            continue
        vx, vy, x0, y0 = cv2.fitLine(sel.astype(np.float32), cv2.DIST_HUBER, 0, 0.01, 0.01).ravel()
        p0, d = np.array([x0, y0], float), np.array([vx, vy], float)
        normal = np.array([-d[1], d[0]])
        if normal @ (p0 - centre) < 0:
            normal = -normal
        lines.append((p0 + 0.5 * normal, d))
    return corners_from_edge_lines(q, lines, lambda i: max_shift + 1e-9)


def occluded_edge(px: np.ndarray, depth: np.ndarray, intrinsics: Intrinsics, X_WC: np.ndarray,
                  params: CornerDetectorParams, offset: float = 3.0,
                  max_fraction: float = 0.75) -> str | None:
    """Why the quad's outline is an occluder's, or None: more than ``max_fraction`` of the pixels
    ``offset`` px outside an edge (its middle 80 %) are higher than ``max_height`` above the
    table (the robot or the operator's arm lying along it, so the edge is not the cloth's; an
    arm merely crossing an edge covers a smaller share)."""
    h, w = depth.shape
    centre = px.mean(axis=0)
    for i in range(4):
        a, b = px[i], px[(i + 1) % 4]
        d = (b - a) / max(float(np.linalg.norm(b - a)), 1e-9)
        normal = np.array([-d[1], d[0]])
        if normal @ (0.5 * (a + b) - centre) < 0:
            normal = -normal
        uv = a + np.outer(np.linspace(0.1, 0.9, 25), b - a) + offset * normal
        inside = (uv[:, 0] >= 0) & (uv[:, 0] < w - 0.5) & (uv[:, 1] >= 0) & (uv[:, 1] < h - 0.5)
        uv = uv[inside]
        if len(uv) == 0:
            continue
        z = depth[np.round(uv[:, 1]).astype(int), np.round(uv[:, 0]).astype(int)]
        ok = np.isfinite(z) & (z > 0)
        if not np.any(ok):
            continue
        p = back_project(uv[ok], z[ok], intrinsics) @ X_WC[:3, :3].T + X_WC[:3, 3]
        high = float(np.mean(p[:, 2] > params.table_height + params.max_height))
        if high > max_fraction:
            return (f"edge {i} ({100 * high:.0f} % of its outside) lies along something "
                    f"above the table: occluded")
    return None


def rectangle_mismatch(corners_W: np.ndarray, shape: tuple[float, float]) -> float:
    """Largest difference [m] of the four edges and two diagonals (in the corners' best-fit
    plane) from those of an a × b rectangle, ordered corners, best of both orientations."""
    p = np.asarray(corners_W, float).reshape(4, 3)
    edges = plane_edge_lengths(p)
    diagonals = np.array([np.linalg.norm(p[2] - p[0]), np.linalg.norm(p[3] - p[1])])
    a, b = shape
    d = np.hypot(a, b)
    return min(float(np.max(np.abs(np.concatenate([edges - [x, y, x, y], diagonals - d]))))
               for x, y in ((a, b), (b, a)))


def plausibility_problem(corners_W: np.ndarray, params: CornerDetectorParams
                         ) -> tuple[str | None, tuple[float, float] | None]:
    """(why the ordered corners (4, 3) [m] are not the cloth or None, the matching shape)."""
    problem = cloth_corner_problem(corners_W)
    if problem is not None:
        return problem, None
    height = np.asarray(corners_W)[:, 2] - params.table_height
    if np.any(height < -params.edge_tolerance) or np.any(height > params.max_height):
        return (f"corner heights {np.round(height, 3).tolist()} m above the table are outside "
                f"[-{params.edge_tolerance}, {params.max_height}] m"), None
    fits = [(rectangle_mismatch(corners_W, s), s) for s in params.shapes()]
    err, shape = min(fits)
    if err > params.edge_tolerance:
        edges = np.round(plane_edge_lengths(np.asarray(corners_W)), 3).tolist()
        return (f"edges {edges} m match no cloth shape (best {shape[0]:.3f} × {shape[1]:.3f} m, "
                f"off by {err:.3f} m > {params.edge_tolerance} m)"), None
    return None, shape


def detect_cloth_corners(color_rgba: np.ndarray, depth: np.ndarray, intrinsics: Intrinsics,
                         X_WC: RigidTransform, params: CornerDetectorParams) -> CornerDetection:
    """Find, check and label the cloth's corners in one RGB-D frame.

    Args:
        color_rgba: colour image (H, W, 4 or 3), RGB(A) channel order as Drake renders it.
        depth: depth along the optical axis [m] per colour pixel (H, W); 0/NaN/inf invalid.
        intrinsics: of the colour image [px].
        X_WC: Kinect camera-frame pose in W (C: X left, Y up, Z out).
        params: the cloth's sizes and the segmentation band.

    Returns:
        A :class:`CornerDetection`: corners in label order [BR, BL, TL, TR] in W [m] when
        accepted, else None with the reason.
    """
    mask = cloth_pixels(color_rgba, params)
    px = quad_from_mask(mask)
    if px is None:
        return CornerDetection(None, "no cloth-coloured quadrilateral in the image")
    px = refine_quad(px, mask)
    depth = np.asarray(depth, float).reshape(depth.shape[0], depth.shape[1])
    z = np.array([cloth_depth_at(depth, mask, u, v) for u, v in px])
    if not np.all(np.isfinite(z)):
        return CornerDetection(None, f"no valid depth at {int(np.sum(~np.isfinite(z)))} corner(s)")
    p_C = back_project(px, z, intrinsics)
    X = X_WC.GetAsMatrix4()
    p_W = p_C @ X[:3, :3].T + X[:3, 3]
    edge = occluded_edge(px, depth, intrinsics, X, params)
    if edge is not None:
        return CornerDetection(None, edge)
    problem, shape = plausibility_problem(p_W, params)
    if problem is not None:
        return CornerDetection(None, problem)
    try:
        order = label_corners_world(p_W, X)
    except ValueError as e:
        return CornerDetection(None, f"labelling: {e}")
    return CornerDetection(p_W[np.asarray(order)], "accepted", shape)


def corner_set_error(detected_W: np.ndarray, true_W: np.ndarray) -> float:
    """Largest distance [m] from a detected corner to the true one after the best matching
    (any permutation of four corners): how far off a detection is, whatever its labels."""
    d, t = np.asarray(detected_W, float).reshape(-1, 3), np.asarray(true_W, float).reshape(-1, 3)
    return min(float(np.max(np.linalg.norm(d - t[list(p)], axis=1)))
               for p in itertools.permutations(range(len(t))))


#: Discrete state layout: corners (12), last frame accepted (1), time of the held corners (1).
_STATE_SIZE = 14


class ClothCornerDetector(LeafSystem):
    """Periodic RGB-D cloth corner detection that holds the last accepted corners.

    Inputs: ``color_image`` (ImageRgba8U), ``depth_image`` (ImageDepth32F, m).
    Outputs: ``cloth_corners_W`` (12: [BR, BL, TL, TR] × xyz in W [m]; NaN until the first
    accepted frame), ``corners_valid`` (1: 1.0 when the latest frame was accepted, 0.0 when it
    was rejected or none was seen yet), ``corners_time`` (1: sim time of the held corners [s],
    NaN until the first). Outputs depend on the state only (images are read in the update);
    with an image input unconnected the update does nothing (the state is held).

    Args:
        intrinsics: of the images as rendered [px].
        X_WC: Kinect camera pose in W.
        params: :class:`CornerDetectorParams`.
        period: detection period [s] (first detection at t = 0).
    """

    def __init__(self, intrinsics: Intrinsics, X_WC: RigidTransform,
                 params: CornerDetectorParams, period: float) -> None:
        super().__init__()
        if not period > 0.0:
            raise ValueError(f"period must be > 0, got {period}")
        self._K, self._X_WC, self._params = intrinsics, X_WC, params
        self._color = self.DeclareAbstractInputPort("color_image",
                                                    AbstractValue.Make(ImageRgba8U()))
        self._depth = self.DeclareAbstractInputPort("depth_image",
                                                    AbstractValue.Make(ImageDepth32F()))
        init = np.concatenate([np.full(12, np.nan), [0.0, np.nan]])
        self._state = self.DeclareDiscreteState(init)
        self.DeclarePeriodicDiscreteUpdateEvent(period, 0.0, self._update)
        deps = {self.xd_ticket()}
        self.DeclareVectorOutputPort("cloth_corners_W", 12,
                                     lambda c, o: self._out(c, o, slice(0, 12)), deps)
        self.DeclareVectorOutputPort("corners_valid", 1,
                                     lambda c, o: self._out(c, o, slice(12, 13)), deps)
        self.DeclareVectorOutputPort("corners_time", 1,
                                     lambda c, o: self._out(c, o, slice(13, 14)), deps)

    def detect(self, context: Context) -> CornerDetection:
        """Run the detection on the current input images (for logging and tests)."""
        color = np.asarray(self._color.Eval(context).data)
        depth = np.asarray(self._depth.Eval(context).data)
        return detect_cloth_corners(color, depth, self._K, self._X_WC, self._params)

    def _update(self, context: Context, discrete_state: DiscreteValues) -> None:
        if not (self._color.HasValue(context) and self._depth.HasValue(context)):
            return  # no images (e.g. the controller timed alone): nothing to detect, state held
        det = self.detect(context)
        x = np.array(context.get_discrete_state(self._state).get_value())
        if det.corners_W is not None:
            x[:12] = det.corners_W.ravel()
            x[13] = context.get_time()
        x[12] = 1.0 if det.corners_W is not None else 0.0
        discrete_state.get_mutable_vector(self._state).SetFromVector(x)

    def _out(self, context: Context, output: BasicVector, part: slice) -> None:
        output.SetFromVector(context.get_discrete_state(self._state).get_value()[part])
