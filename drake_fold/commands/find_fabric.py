"""``drake-fold find-fabric IMAGE [--background IMG] [--depth FILE.npy] [--intrinsics FILE]``."""

from __future__ import annotations

import json
import sys

from drake_fold.cli_args import (
    CliError,
    floats,
    load_intrinsics_checked,
    load_npy,
    number,
    read_image,
)


def _hue(text: str | None) -> tuple[int, int] | None:
    """LO,HI OpenCV hue band (whole numbers 0..179, LO <= HI)."""
    if text is None:
        return None
    v = floats(text, 2, "--hue")
    if any(x != int(x) or not 0 <= x <= 179 for x in v) or v[0] > v[1]:
        raise CliError(f"--hue: {text!r}: expected LO,HI whole numbers in 0..179, LO <= HI")
    return int(v[0]), int(v[1])


def run(args) -> int:
    # (OpenCV is imported when the command runs, not for `find-fabric --help`)
    import cv2
    import numpy as np

    from drake_fold.perception.fabric_finder import (
        CORNER_LABELS,
        back_project,
        depth_at,
        find_fabric_corners,
        plane_edge_lengths,
    )

    hue = _hue(args.hue)
    if args.depth and not args.intrinsics:
        raise CliError("--depth needs --intrinsics")
    intrinsics = load_intrinsics_checked(args.intrinsics) if args.intrinsics else None
    image = read_image(args.image, cv2.IMREAD_COLOR)
    background = None
    if args.background:
        background = read_image(args.background, cv2.IMREAD_COLOR, "--background")
        if background.shape != image.shape:
            raise CliError(f"--background {args.background}: {background.shape[1]}x"
                           f"{background.shape[0]}, the image is {image.shape[1]}x{image.shape[0]}")
    depth = None
    if args.depth:
        depth = load_npy(args.depth, "--depth")
        if depth.ndim != 2 or depth.shape != image.shape[:2]:
            raise CliError(f"--depth {args.depth}: shape {depth.shape}, expected the image's "
                           f"{image.shape[:2]} (aligned with the colour image)")
    try:
        px = find_fabric_corners(image, background, hue)
    except ValueError as e:
        print(f"find-fabric: {e}", file=sys.stderr)
        return 1
    out = {"corners_px": {k: [round(float(u), 2), round(float(v), 2)]
                          for k, (u, v) in zip(CORNER_LABELS, px, strict=True)}}
    if depth is not None:
        depth = depth.astype(float) * args.depth_scale
        z = np.array([depth_at(depth, u, v) for u, v in px])
        if not np.all(np.isfinite(z)):
            print("find-fabric: no valid depth at a corner", file=sys.stderr)
            return 1
        p_C = back_project(px, z, intrinsics)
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
    p.add_argument("--depth-scale", type=number(0.0, 1.0, lo_open=True), default=1.0,
                   help="depth unit in metres, (0, 1] (0.001 for mm)")
    p.add_argument("--intrinsics", help="JSON with fx, fy, cx, cy (or the seed's calibration JSON)")
    p.add_argument("--hue", help="LO,HI OpenCV hue band of a coloured cloth (no background)")
    p.set_defaults(handler=run)
