"""``drake-fold calibrate IMAGES... [--board 7x5] [--square-size M] [--pose-image IMG
--board-pose x,y,z,roll,pitch,yaw]`` → JSON intrinsics (and X_WC)."""

from __future__ import annotations

import json
import sys
from pathlib import Path

from drake_fold.cli_args import (
    CliError,
    check_out_file,
    floats,
    load_intrinsics_checked,
    number,
    read_image,
    write_text_atomic,
)

#: Inner corners per side of a chessboard (OpenCV needs at least 2; 50 is a 51-square side).
BOARD_CORNERS = (2, 50)


def board_pattern(text: str) -> tuple[int, int]:
    """COLSxROWS inner corners from '7x5', each in :data:`BOARD_CORNERS`."""
    parts = str(text).lower().split("x")
    try:
        cols, rows = (int(v) for v in parts)
    except ValueError:
        raise CliError(f"--board: expected COLSxROWS inner corners such as 7x5, got {text!r}") from None
    lo, hi = BOARD_CORNERS
    if not (lo <= cols <= hi and lo <= rows <= hi):
        raise CliError(f"--board: {text!r}: each side needs {lo}..{hi} inner corners")
    return cols, rows


def run(args) -> int:
    # (OpenCV and Drake are imported when the command runs, not for `calibrate --help`)
    import cv2
    import numpy as np
    from pydrake.math import RigidTransform, RollPitchYaw

    from drake_fold.perception.calibration import (
        calibrate_intrinsics,
        camera_pose_from_board,
        find_board,
    )

    pattern = board_pattern(args.board)
    pose = floats(args.board_pose, 6, "--board-pose")
    if args.out:
        check_out_file(args.out)
    intr = load_intrinsics_checked(args.intrinsics) if args.intrinsics else None
    images = [read_image(path, cv2.IMREAD_COLOR) for path in args.images]
    pose_image = read_image(args.pose_image, cv2.IMREAD_COLOR, "--pose-image") if (
        args.pose_image) else None
    if not images and intr is None:
        raise CliError("give chessboard IMAGES or --intrinsics")
    out: dict = {}
    try:
        if images:
            res = calibrate_intrinsics(images, pattern, args.square_size)
            k = res.intrinsics
            intr = k
            out.update({"fx": k.fx, "fy": k.fy, "cx": k.cx, "cy": k.cy,
                        "distortion": list(k.distortion), "rms_reprojection_px": res.rms_reprojection_px,
                        "views": res.views, "image_size": list(res.image_size)})
        if pose_image is not None:
            corners = find_board(pose_image, pattern)
            if corners is None:
                print(f"calibrate: no board found in {args.pose_image}", file=sys.stderr)
                return 1
            v = pose
            X_WB = RigidTransform(RollPitchYaw(np.deg2rad(v[3:6])), v[:3])
            X_WC, rms = camera_pose_from_board(corners, pattern, args.square_size, X_WB, intr)
            out["X_WC"] = X_WC.GetAsMatrix4().round(6).tolist()
            out["pose_rms_reprojection_px"] = rms
    except ValueError as e:
        print(f"calibrate: {e}", file=sys.stderr)
        return 1
    text = json.dumps(out, indent=1)
    if args.out:
        write_text_atomic(Path(args.out), text + "\n")
    print(text)
    return 0


def register(subparsers) -> None:
    p = subparsers.add_parser("calibrate", help="camera intrinsics and X_WC from chessboards")
    p.add_argument("images", nargs="*", help="chessboard views for the intrinsics")
    p.add_argument("--board", default="7x5", help="inner corners COLSxROWS (default 7x5)")
    p.add_argument("--square-size", type=number(0.0, 1.0, lo_open=True), default=0.03,
                   help="square size, (0, 1] m")
    p.add_argument("--intrinsics", help="use these intrinsics instead of calibrating")
    p.add_argument("--pose-image", help="image of a board at a known pose → X_WC")
    p.add_argument("--board-pose", default="0,0,0,0,0,0",
                   help="X_WB as x,y,z [m],roll,pitch,yaw [deg]")
    p.add_argument("--out", help="also write the JSON here")
    p.set_defaults(handler=run)
