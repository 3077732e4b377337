"""Find the cloth's four corners in a colour image, label them, lift them to 3-D and world.

1. Segmentation: with a background image, the colour difference to it (Otsu threshold); without,
   the colour distance to the table colour estimated from the image border (Otsu), or a hue
   band (``hue_range``) for a coloured cloth. Closing + hole filling make checks and folds solid.
2. The largest blob's contour → convex hull → the largest-area quadrilateral on the hull's
   vertices (more robust than the seed's approxPolyDP tolerance search) → each corner refined to sub-pixel as the intersection of lines
   fitted (cv2.fitLine) to the contour points of its two adjacent edges.
3. Labels ``[BR, BL, TL, TR]``: the two corners lowest in the image (nearest a tilted sensor)
   are the bottom; of those the one with the larger column (lower camera-space x, the sensor's
   right) is BR; then clockwise as seen from the sensor: BL, TL, TR.
4. With depth (metres, aligned with the colour image) and intrinsics: back-projection into the
   Kinect camera frame C (SDK camera space: X = −x_cv, Y = −y_cv, Z = z), then world via X_WC;
   edge lengths are measured between the world corners projected onto their best-fit plane.
"""

from __future__ import annotations

import dataclasses
import itertools
import json
from pathlib import Path

import cv2
import numpy as np
from pydrake.math import RigidTransform

CORNER_LABELS = ("BR", "BL", "TL", "TR")


@dataclasses.dataclass
class Intrinsics:
    """Pinhole intrinsics [px] and OpenCV distortion (k1, k2, p1, p2, k3)."""

    fx: float
    fy: float
    cx: float
    cy: float
    distortion: tuple[float, ...] = (0.0, 0.0, 0.0, 0.0, 0.0)

    def matrix(self) -> np.ndarray:
        return np.array([[self.fx, 0, self.cx], [0, self.fy, self.cy], [0, 0, 1.0]])

    def scaled(self, s: float) -> Intrinsics:
        """Intrinsics of the image resized by factor s."""
        return Intrinsics(self.fx * s, self.fy * s, self.cx * s, self.cy * s, self.distortion)


def load_intrinsics(path: str | Path) -> Intrinsics:
    """Read ``{"fx","fy","cx","cy"[,"distortion"]}`` or the seed's calibration JSON
    (``"Old Camera Matrix"``, ``"Distortion Parameters"``).

    Raises:
        ValueError: neither layout.
    """
    d = json.loads(Path(path).read_text())
    if "Old Camera Matrix" in d:
        K = np.array(d["Old Camera Matrix"], float)
        dist = tuple(np.ravel(d.get("Distortion Parameters", [0] * 5)).tolist())
        return Intrinsics(K[0, 0], K[1, 1], K[0, 2], K[1, 2], dist)
    if all(k in d for k in ("fx", "fy", "cx", "cy")):
        return Intrinsics(float(d["fx"]), float(d["fy"]), float(d["cx"]), float(d["cy"]),
                          tuple(d.get("distortion", (0.0,) * 5)))
    raise ValueError(f"{path}: no intrinsics (need fx, fy, cx, cy or 'Old Camera Matrix')")


@dataclasses.dataclass
class FabricDetection:
    """Corners in [BR, BL, TL, TR] order: pixels (4, 2); camera C and world W (4, 3) [m] or
    None without depth; edge lengths [BR–BL, BL–TL, TL–TR, TR–BR] [m] or None."""

    corners_px: np.ndarray
    corners_C: np.ndarray | None = None
    corners_W: np.ndarray | None = None
    edge_lengths: np.ndarray | None = None


def cloth_mask(image: np.ndarray, background: np.ndarray | None = None,
               hue_range: tuple[int, int] | None = None, min_saturation: int = 60) -> np.ndarray:
    """Binary (0/255) cloth mask of a BGR image (see the module docstring, step 1)."""
    image = np.ascontiguousarray(image[..., :3])
    if background is not None:
        diff = cv2.absdiff(image, np.ascontiguousarray(background[..., :3]))
        score = cv2.cvtColor(diff, cv2.COLOR_BGR2GRAY)
    elif hue_range is not None:
        hsv = cv2.cvtColor(image, cv2.COLOR_BGR2HSV)
        score = cv2.inRange(hsv, np.array([hue_range[0], min_saturation, 40]),
                            np.array([hue_range[1], 255, 255]))
    else:
        lab = cv2.cvtColor(image, cv2.COLOR_BGR2LAB).astype(float)
        b = max(2, min(image.shape[:2]) // 100)
        border = np.concatenate([lab[:b].reshape(-1, 3), lab[-b:].reshape(-1, 3),
                                 lab[:, :b].reshape(-1, 3), lab[:, -b:].reshape(-1, 3)])
        dist = np.linalg.norm(lab - np.median(border, axis=0), axis=2)
        score = np.clip(dist * 2.0, 0, 255).astype(np.uint8)
    score = cv2.medianBlur(score, 5)
    _, mask = cv2.threshold(score, 0, 255, cv2.THRESH_BINARY + cv2.THRESH_OTSU)
    k = max(3, int(0.02 * np.hypot(*image.shape[:2])) | 1)
    mask = cv2.morphologyEx(mask, cv2.MORPH_CLOSE, cv2.getStructuringElement(
        cv2.MORPH_ELLIPSE, (k, k)))
    mask = cv2.morphologyEx(mask, cv2.MORPH_OPEN, np.ones((5, 5), np.uint8))
    contours, _ = cv2.findContours(mask, cv2.RETR_EXTERNAL, cv2.CHAIN_APPROX_NONE)
    filled = np.zeros_like(mask)
    if contours:
        cv2.drawContours(filled, [max(contours, key=cv2.contourArea)], -1, 255, cv2.FILLED)
    return filled


def _quad_from_hull(hull: np.ndarray) -> np.ndarray | None:
    """The largest-area quadrilateral whose vertices are vertices of the (simplified) hull."""
    perimeter = cv2.arcLength(hull, True)
    pts = cv2.approxPolyDP(hull, 0.005 * perimeter, True).reshape(-1, 2).astype(float)
    eps = 0.005
    while len(pts) > 24:
        eps *= 1.5
        pts = cv2.approxPolyDP(hull, eps * perimeter, True).reshape(-1, 2).astype(float)
    n = len(pts)
    if n < 4:
        return None
    best, best_area = None, 0.0
    for a, b, c, d in itertools.combinations(range(n), 4):
        q = pts[[a, b, c, d]]
        x, y = q[:, 0], q[:, 1]
        area = 0.5 * abs(np.dot(x, np.roll(y, -1)) - np.dot(y, np.roll(x, -1)))
        if area > best_area:
            best, best_area = q, area
    return best


def _refine_corners(quad: np.ndarray, contour: np.ndarray) -> np.ndarray:
    """Intersect lines fitted to the contour points along each edge (sub-pixel corners)."""
    pts = contour.reshape(-1, 2).astype(float)
    lines = []
    for i in range(4):
        a, b = quad[i], quad[(i + 1) % 4]
        ab = b - a
        L = np.linalg.norm(ab)
        s = (pts - a) @ ab / L**2
        dist = np.abs((pts[:, 0] - a[0]) * ab[1] - (pts[:, 1] - a[1]) * ab[0]) / L
        sel = pts[(s > 0.1) & (s < 0.9) & (dist < 0.01 * L)]
        if len(sel) < 5:
            lines.append((a, ab / L))
            continue
        vx, vy, x0, y0 = cv2.fitLine(sel.astype(np.float32), cv2.DIST_HUBER, 0, 0.01, 0.01).ravel()
        lines.append((np.array([x0, y0]), np.array([vx, vy])))
    # Keep the hull vertex when the edges are ragged and the fit wanders off.
    return corners_from_edge_lines(quad, lines,
                                   lambda i: 0.01 * np.linalg.norm(quad[i] - quad[(i + 2) % 4]))


def corners_from_edge_lines(quad: np.ndarray, lines: list, max_shift) -> np.ndarray:
    """Corner ``i`` = intersection of edge lines ``i − 1`` and ``i`` (each (point, direction),
    pixels), kept only if it moves the corner by less than ``max_shift(i)`` [px]; parallel
    lines keep the input corner."""
    out = np.array(quad, dtype=float)
    for i in range(4):
        (p1, d1), (p2, d2) = lines[i - 1], lines[i]
        A = np.column_stack([d1, -d2])
        if abs(np.linalg.det(A)) < 1e-6:
            continue
        cand = p1 + np.linalg.solve(A, p2 - p1)[0] * d1
        if np.linalg.norm(cand - quad[i]) < max_shift(i):
            out[i] = cand
    return out


def label_corners(quad: np.ndarray) -> np.ndarray:
    """Order 4 image corners as [BR, BL, TL, TR] (module docstring, step 3)."""
    quad = np.asarray(quad, float).reshape(4, 2)
    by_row = np.argsort(quad[:, 1])
    top, bottom = quad[by_row[:2]], quad[by_row[2:]]
    br, bl = sorted(bottom, key=lambda p: -p[0])
    tl, tr = sorted(top, key=lambda p: p[0])
    return np.array([br, bl, tl, tr])


def find_fabric_corners(image: np.ndarray, background: np.ndarray | None = None,
                        hue_range: tuple[int, int] | None = None,
                        min_saturation: int = 60) -> np.ndarray:
    """Sub-pixel corner pixels (4, 2) [u, v] in [BR, BL, TL, TR] order.

    Raises:
        ValueError: no cloth blob, or its outline is not a quadrilateral.
    """
    if image is None or image.ndim != 3:
        raise ValueError("image must be an HxWx3 colour array")
    mask = cloth_mask(image, background, hue_range, min_saturation)
    contours, _ = cv2.findContours(mask, cv2.RETR_EXTERNAL, cv2.CHAIN_APPROX_NONE)
    if not contours or cv2.contourArea(max(contours, key=cv2.contourArea)) < 0.001 * mask.size:
        raise ValueError("no cloth found in the image")
    contour = max(contours, key=cv2.contourArea)
    quad = _quad_from_hull(cv2.convexHull(contour))
    if quad is None:
        raise ValueError("the cloth outline is not a quadrilateral")
    return label_corners(_refine_corners(label_corners(quad), contour))


def depth_at(depth: np.ndarray, u: float, v: float, window: int = 5) -> float:
    """Median of the valid (finite, > 0) depths [m] in a window around pixel (u, v); NaN if none."""
    h, w = depth.shape[:2]
    r = window // 2
    x, y = int(round(u)), int(round(v))
    patch = depth[max(0, y - r):min(h, y + r + 1), max(0, x - r):min(w, x + r + 1)]
    valid = patch[np.isfinite(patch) & (patch > 0)]
    return float(np.median(valid)) if valid.size else float("nan")


def back_project(uv: np.ndarray, z: np.ndarray, intrinsics: Intrinsics) -> np.ndarray:
    """Pixels (N, 2) with depths (N,) [m] → points (N, 3) in Kinect camera space C [m]."""
    uv = np.asarray(uv, float).reshape(-1, 1, 2)
    norm = cv2.undistortPoints(uv, intrinsics.matrix(), np.array(intrinsics.distortion)).reshape(-1, 2)
    z = np.asarray(z, float).reshape(-1)
    return np.column_stack([-norm[:, 0] * z, -norm[:, 1] * z, z])


def plane_edge_lengths(corners: np.ndarray) -> np.ndarray:
    """Edge lengths [m] of 4 ordered 3-D corners after projection onto their best-fit plane."""
    c = corners - corners.mean(axis=0)
    normal = np.linalg.svd(c)[2][-1]
    flat = c - np.outer(c @ normal, normal)
    return np.linalg.norm(flat - np.roll(flat, -1, axis=0), axis=1)


def find_fabric_corners_world(color: np.ndarray, depth: np.ndarray, intrinsics: Intrinsics,
                              X_WC: RigidTransform, background: np.ndarray | None = None,
                              hue_range: tuple[int, int] | None = None) -> FabricDetection:
    """Corners of the cloth in pixels, camera frame and world, with edge lengths.

    Args:
        color: BGR image (H, W, 3).
        depth: depth [m] per colour pixel (H, W), 0/NaN where invalid.
        intrinsics: of the colour image.
        X_WC: Kinect camera pose in the world (C = SDK camera space).
        background, hue_range: segmentation options (see :func:`cloth_mask`).

    Raises:
        ValueError: no cloth, not a quadrilateral, or no valid depth at a corner.
    """
    px = find_fabric_corners(color, background, hue_range)
    z = np.array([depth_at(depth, u, v) for u, v in px])
    if not np.all(np.isfinite(z)):
        raise ValueError(f"no valid depth at corner(s) {[CORNER_LABELS[i] for i in np.flatnonzero(~np.isfinite(z))]}")
    p_C = back_project(px, z, intrinsics)
    p_W = np.array([X_WC.multiply(p) for p in p_C])
    return FabricDetection(px, p_C, p_W, plane_edge_lengths(p_W))
