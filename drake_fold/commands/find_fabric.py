"""``drake-fold find-fabric IMAGE [--background IMG] [--depth FILE.npy] [--intrinsics FILE]``."""

from __future__ import annotations

import json
import sys

import cv2
import numpy as np

from drake_fold.perception.fabric_finder import (
    CORNER_LABELS,
    back_project,
    depth_at,
    find_fabric_corners,
    load_intrinsics,
    plane_edge_lengths,
)


def _hue(text: str | None) -> tuple[int, int] | None:
    if text is None:
        return None
    lo, hi = (int(v) for v in text.split(","))
    return lo, hi


def run(args) -> int:
    image = cv2.imread(args.image, cv2.IMREAD_COLOR)
    if image is None:
        print(f"find-fabric: cannot read image {args.image}", file=sys.stderr)
        return 2
    background = None
    if args.background:
        background = cv2.imread(args.background, cv2.IMREAD_COLOR)
        if background is None or background.shape != image.shape:
            print("find-fabric: background missing or of a different size", file=sys.stderr)
            return 2
    try:
        px = find_fabric_corners(image, background, _hue(args.hue))
    except ValueError as e:
        print(f"find-fabric: {e}", file=sys.stderr)
        return 1
    out = {"corners_px": {k: [round(float(u), 2), round(float(v), 2)]
                          for k, (u, v) in zip(CORNER_LABELS, px, strict=True)}}
    if args.depth:
        if not args.intrinsics:
            print("find-fabric: --depth needs --intrinsics", file=sys.stderr)
            return 2
        depth = np.load(args.depth).astype(float)
        if depth.shape[:2] != image.shape[:2]:
            print("find-fabric: depth must be aligned with the colour image", file=sys.stderr)
            return 2
        if args.depth_scale != 1.0:
            depth = depth * args.depth_scale
        z = np.array([depth_at(depth, u, v) for u, v in px])
        if not np.all(np.isfinite(z)):
            print("find-fabric: no valid depth at a corner", file=sys.stderr)
            return 1
        p_C = back_project(px, z, load_intrinsics(args.intrinsics))
        out["corners_C"] = {k: np.round(p, 4).tolist()
                            for k, p in zip(CORNER_LABELS, p_C, strict=True)}
        out["edge_lengths_m"] = np.round(plane_edge_lengths(p_C), 4).tolist()
    print(json.dumps(out, indent=1))
    return 0


def register(subparsers) -> None:
    p = subparsers.add_parser("find-fabric", help="cloth corners (pixels, and metres with depth)")
    p.add_argument("image")
    p.add_argument("--background", help="image of the empty table (same size)")
    p.add_argument("--depth", help="depth .npy aligned with IMAGE (metres unless --depth-scale)")
    p.add_argument("--depth-scale", type=float, default=1.0, help="depth unit in metres (0.001 for mm)")
    p.add_argument("--intrinsics", help="JSON with fx, fy, cx, cy (or the seed's calibration JSON)")
    p.add_argument("--hue", help="LO,HI OpenCV hue band of a coloured cloth (no background)")
    p.set_defaults(handler=run)
