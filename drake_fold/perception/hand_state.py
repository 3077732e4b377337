"""Open/closed hand classifier from a colour image (OpenCV), after the original cell's method.

Pipeline (seed-system-facts §2.2, with the weak points fixed): a region of interest around the
hand (a given box, or a square of half-size ``roi_half_size_at_1m / z`` px around the hand's
projected pixel); the hand's silhouette, either by the seed's fixed HSV skin range plus
morphology (``segmentation="hsv"``) or, by default, by GrabCut initialised with the box (a
colour model of hand vs surroundings learnt per image, which survives beige walls and dark
skin where the fixed HSV range fails); the largest contour, its convex hull and convexity
defects. A defect counts as a gap between two fingers when its angle φ ≤ 90° and its
depth d exceeds ``min_defect_depth`` × the ROI size (the seed used a fixed 30 px, which is
≈ 0.115 of its 260 px ROI at 1 m, so the threshold now scales with distance). fingers = gaps + 1.
The paper's rule (eq. 7): 1–2 fingers → closed if the hull/contour excess area ratio
R = 100·(A_hull − A)/A is below ``ratio_closed_at_1m / z`` %, else open; 3–5 → open; more →
unknown.
"""

from __future__ import annotations

import dataclasses

import cv2
import numpy as np

from drake_fold.kinect_bodies import HandState


@dataclasses.dataclass
class HandClassifierConfig:
    """Thresholds of :func:`classify_hand` (seed values, then tuned on the hands data).

    Tuning on ../shared/data/hands (fists vs open palms, bbox given): with GrabCut silhouettes
    the fists' hull ratios are 2–7 % and the open palms' 13–52 %, so the seed's 26 % (at 1 m)
    became 10 %; the HSV range, defect angle and (scaled) defect depth are the seed's.
    """

    segmentation: str = "grabcut"  # or "hsv" (the seed's fixed skin range)
    grabcut_iterations: int = 4
    roi_padding: float = 0.15  # background margin around the box for GrabCut [-]
    hsv_lower: tuple[int, int, int] = (0, 20, 70)
    hsv_upper: tuple[int, int, int] = (20, 255, 255)
    roi_half_size_at_1m: float = 130.0  # [px·m]
    open_iterations: int = 2
    dilate_iterations: int = 2
    max_defect_angle_deg: float = 90.0
    min_defect_depth: float = 0.115  # fraction of the ROI's larger side
    ratio_closed_at_1m: float = 10.0  # [%·m] (seed: 26)
    min_contour_fraction: float = 0.05  # of the ROI area; smaller → unknown


@dataclasses.dataclass
class HandClassification:
    """Result: state (HandState), finger count, hull ratio [%], confidence in [0, 1]."""

    state: int
    fingers: int
    hull_ratio: float
    confidence: float

    def state_name(self) -> str:
        return {HandState.Open: "open", HandState.Closed: "closed"}.get(self.state, "unknown")


def roi_from_pixel(u: float, v: float, z: float, shape: tuple[int, int],
                   half_size_at_1m: float = 130.0) -> tuple[int, int, int, int]:
    """Square ROI (x0, y0, x1, y1) of half-size ``half_size_at_1m / z`` px around pixel (u, v),
    shifted (not shrunk) to stay inside an image of ``shape`` (rows, cols)."""
    r = max(4, int(half_size_at_1m / max(z, 0.1)))
    h, w = shape[:2]
    r = min(r, h // 2, w // 2)
    x0 = int(min(max(u - r, 0), w - 2 * r))
    y0 = int(min(max(v - r, 0), h - 2 * r))
    return x0, y0, x0 + 2 * r, y0 + 2 * r


def skin_mask(bgr: np.ndarray, config: HandClassifierConfig) -> np.ndarray:
    """Binary (0/255) skin mask of a BGR (or BGRA) image after opening and dilation."""
    if bgr.ndim == 3 and bgr.shape[2] == 4:
        bgr = cv2.cvtColor(bgr, cv2.COLOR_BGRA2BGR)
    hsv = cv2.cvtColor(bgr, cv2.COLOR_BGR2HSV)
    mask = cv2.inRange(hsv, np.array(config.hsv_lower), np.array(config.hsv_upper))
    kernel = np.ones((3, 3), np.uint8)
    mask = cv2.morphologyEx(mask, cv2.MORPH_OPEN, kernel, iterations=config.open_iterations)
    mask = cv2.dilate(mask, kernel, iterations=config.dilate_iterations)
    return mask


def grabcut_mask(bgr: np.ndarray, rect: tuple[int, int, int, int],
                 iterations: int = 4) -> np.ndarray:
    """Binary (0/255) foreground mask by GrabCut initialised with ``rect`` = (x, y, w, h)."""
    if bgr.ndim == 3 and bgr.shape[2] == 4:
        bgr = cv2.cvtColor(bgr, cv2.COLOR_BGRA2BGR)
    bgr = np.ascontiguousarray(bgr)
    mask = np.zeros(bgr.shape[:2], np.uint8)
    bg, fg = np.zeros((1, 65)), np.zeros((1, 65))
    cv2.grabCut(bgr, mask, rect, bg, fg, iterations, cv2.GC_INIT_WITH_RECT)
    return np.where((mask == cv2.GC_FGD) | (mask == cv2.GC_PR_FGD), 255, 0).astype(np.uint8)


def _finger_gaps(contour: np.ndarray, min_depth_px: float, max_angle_deg: float) -> int:
    approx = cv2.approxPolyDP(contour, 0.0005 * cv2.arcLength(contour, True), True)
    if len(approx) < 4:
        return 0
    hull_idx = cv2.convexHull(approx, returnPoints=False)
    try:
        defects = cv2.convexityDefects(approx, hull_idx)
    except cv2.error:
        return 0
    if defects is None:
        return 0
    gaps = 0
    for s, e, f, _ in np.asarray(defects).reshape(-1, 4):
        S, E, F = (approx[i][0].astype(float) for i in (s, e, f))
        a, b, c = np.linalg.norm(E - S), np.linalg.norm(F - S), np.linalg.norm(E - F)
        if a == 0 or b == 0 or c == 0:
            continue
        u, v = E - S, F - S
        depth = abs(u[0] * v[1] - u[1] * v[0]) / a  # = 2·area / a (Heron)
        phi = np.degrees(np.arccos(np.clip((b * b + c * c - a * a) / (2 * b * c), -1.0, 1.0)))
        if phi <= max_angle_deg and depth > min_depth_px:
            gaps += 1
    return gaps


def classify_hand(image: np.ndarray, bbox: tuple[int, int, int, int] | None = None,
                  distance_m: float = 1.0,
                  config: HandClassifierConfig | None = None) -> HandClassification:
    """Classify the hand in ``image`` (BGR/BGRA uint8) inside ``bbox`` = (x0, y0, x1, y1) px.

    Args:
        image: colour image.
        bbox: region of interest (whole image when None).
        distance_m: hand distance from the camera [m] (scales the ratio threshold).
        config: thresholds.

    Returns:
        The classification; ``state`` is Unknown when no skin blob is found or > 5 fingers.
    """
    config = config or HandClassifierConfig()
    if image is None or image.ndim != 3 or image.dtype != np.uint8:
        raise ValueError("image must be an HxWx3 (or 4) uint8 array")
    h, w = image.shape[:2]
    x0, y0, x1, y1 = bbox if bbox is not None else (0, 0, w, h)
    x0, x1 = int(np.clip(x0, 0, w)), int(np.clip(x1, 0, w))
    y0, y1 = int(np.clip(y0, 0, h)), int(np.clip(y1, 0, h))
    if x1 - x0 < 8 or y1 - y0 < 8:
        return HandClassification(HandState.Unknown, 0, 0.0, 0.0)
    if config.segmentation == "hsv":
        mask = skin_mask(image[y0:y1, x0:x1], config)
    else:
        pw, ph = int(config.roi_padding * (x1 - x0)), int(config.roi_padding * (y1 - y0))
        X0, Y0 = max(0, x0 - pw), max(0, y0 - ph)
        X1, Y1 = min(w, x1 + pw), min(h, y1 + ph)
        rect = (x0 - X0, y0 - Y0, x1 - x0, y1 - y0)
        if rect[0] == 0 and rect[1] == 0 and rect[2] == X1 - X0 and rect[3] == Y1 - Y0:
            # No margin available (box = whole image): shrink the rectangle instead.
            rect = (pw, ph, x1 - x0 - 2 * pw, y1 - y0 - 2 * ph)
        mask = grabcut_mask(image[Y0:Y1, X0:X1], rect, config.grabcut_iterations)
    contours, _ = cv2.findContours(mask, cv2.RETR_EXTERNAL, cv2.CHAIN_APPROX_SIMPLE)
    if not contours:
        return HandClassification(HandState.Unknown, 0, 0.0, 0.0)
    contour = max(contours, key=cv2.contourArea)
    area = cv2.contourArea(contour)
    if area < config.min_contour_fraction * (x1 - x0) * (y1 - y0):
        return HandClassification(HandState.Unknown, 0, 0.0, 0.0)
    hull_area = cv2.contourArea(cv2.convexHull(contour))
    ratio = 100.0 * (hull_area - area) / area
    roi_size = max(x1 - x0, y1 - y0)
    fingers = _finger_gaps(contour, config.min_defect_depth * roi_size,
                           config.max_defect_angle_deg) + 1
    threshold = config.ratio_closed_at_1m / max(distance_m, 0.1)
    if fingers > 5:
        return HandClassification(HandState.Unknown, fingers, ratio, 0.0)
    if fingers >= 3:
        return HandClassification(HandState.Open, fingers, ratio, min(1.0, 0.5 + 0.15 * fingers))
    if ratio < threshold:
        conf = float(np.clip((threshold - ratio) / threshold, 0.2, 1.0))
        return HandClassification(HandState.Closed, fingers, ratio, conf)
    conf = float(np.clip((ratio - threshold) / threshold, 0.2, 1.0))
    return HandClassification(HandState.Open, fingers, ratio, conf)
