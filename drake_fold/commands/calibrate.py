"""``drake-fold calibrate IMAGES... [--board 7x5] [--square-size M] [--pose-image IMG
--board-pose x,y,z,roll,pitch,yaw]`` → JSON intrinsics (and X_WC)."""

from __future__ import annotations

import json
import sys

import cv2
import numpy as np
from pydrake.math import RigidTransform, RollPitchYaw

from drake_fold.perception.calibration import (
    calibrate_intrinsics,
    camera_pose_from_board,
    find_board,
)
from drake_fold.perception.fabric_finder import load_intrinsics


def run(args) -> int:
    pattern = tuple(int(v) for v in args.board.lower().split("x"))
    images = []
    for path in args.images:
        im = cv2.imread(path, cv2.IMREAD_COLOR)
        if im is None:
            print(f"calibrate: cannot read {path}", file=sys.stderr)
            return 2
        images.append(im)
    out: dict = {}
    try:
        if images:
            res = calibrate_intrinsics(images, pattern, args.square_size)
            k = res.intrinsics
            intr = k
            out.update({"fx": k.fx, "fy": k.fy, "cx": k.cx, "cy": k.cy,
                        "distortion": list(k.distortion), "rms_reprojection_px": res.rms_reprojection_px,
                        "views": res.views, "image_size": list(res.image_size)})
        elif args.intrinsics:
            intr = load_intrinsics(args.intrinsics)
        else:
            print("calibrate: give chessboard IMAGES or --intrinsics", file=sys.stderr)
            return 2
        if args.pose_image:
            im = cv2.imread(args.pose_image, cv2.IMREAD_COLOR)
            corners = None if im is None else find_board(im, pattern)
            if corners is None:
                print(f"calibrate: no board found in {args.pose_image}", file=sys.stderr)
                return 1
            v = [float(x) for x in args.board_pose.split(",")]
            X_WB = RigidTransform(RollPitchYaw(np.deg2rad(v[3:6])), v[:3])
            X_WC, rms = camera_pose_from_board(corners, pattern, args.square_size, X_WB, intr)
            out["X_WC"] = X_WC.GetAsMatrix4().round(6).tolist()
            out["pose_rms_reprojection_px"] = rms
    except ValueError as e:
        print(f"calibrate: {e}", file=sys.stderr)
        return 1
    text = json.dumps(out, indent=1)
    if args.out:
        with open(args.out, "w") as f:
            f.write(text + "\n")
    print(text)
    return 0


def register(subparsers) -> None:
    p = subparsers.add_parser("calibrate", help="camera intrinsics and X_WC from chessboards")
    p.add_argument("images", nargs="*", help="chessboard views for the intrinsics")
    p.add_argument("--board", default="7x5", help="inner corners COLSxROWS (default 7x5)")
    p.add_argument("--square-size", type=float, default=0.03, help="square size [m]")
    p.add_argument("--intrinsics", help="use these intrinsics instead of calibrating")
    p.add_argument("--pose-image", help="image of a board at a known pose → X_WC")
    p.add_argument("--board-pose", default="0,0,0,0,0,0",
                   help="X_WB as x,y,z [m],roll,pitch,yaw [deg]")
    p.add_argument("--out", help="also write the JSON here")
    p.set_defaults(handler=run)
