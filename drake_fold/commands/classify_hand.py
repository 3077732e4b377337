"""``drake-fold classify-hand IMAGE [--bbox X0,Y0,X1,Y1] [--distance-m Z]`` and ``--evaluate DIR``."""

from __future__ import annotations

import csv
import json
from pathlib import Path

from drake_fold.cli_args import CliError, floats, number, read_image


def _bbox(text: str | None, width: int, height: int) -> tuple[int, int, int, int] | None:
    """The hand box X0,Y0,X1,Y1 [px]: whole pixels, X0 < X1 and Y0 < Y1, inside the image."""
    if text is None:
        return None
    v = floats(text, 4, "--bbox")
    if any(x != int(x) for x in v):
        raise CliError(f"--bbox: {text!r}: expected whole pixels")
    x0, y0, x1, y1 = (int(x) for x in v)
    if not (x0 < x1 and y0 < y1):
        raise CliError(f"--bbox: {text!r}: needs X0 < X1 and Y0 < Y1")
    if x0 < 0 or y0 < 0 or x1 > width or y1 > height:
        raise CliError(f"--bbox: {text!r}: outside the {width}x{height} image")
    return x0, y0, x1, y1


def evaluate_directory(directory: Path) -> dict:
    """Open-vs-closed accuracy on a folder with ``labels.csv`` (hands data set layout:
    filename, hand_state open/closed/partial, xmin, ymin, xmax, ymax). Partial hands are
    reported separately (they count as correct when classified open)."""
    import cv2  # (imported when the command runs, not for `classify-hand --help`)

    from drake_fold.perception.hand_state import classify_hand

    if not directory.is_dir():
        raise CliError(f"--evaluate {directory}: not a folder")
    labels = directory / "labels.csv"
    rows = list(csv.DictReader(labels.open()))
    need = {"filename", "hand_state", "xmin", "ymin", "xmax", "ymax"}
    if not rows or not need <= set(rows[0]):
        raise CliError(f"{labels}: needs a header with {', '.join(sorted(need))} and rows")
    result = {"open_closed": {"n": 0, "correct": 0}, "partial": {"n": 0, "open": 0}, "errors": []}
    for i, r in enumerate(rows, 2):
        image = read_image(directory / r["filename"], cv2.IMREAD_COLOR, f"{labels}:{i}")
        try:
            box = (int(r["xmin"]), int(r["ymin"]), int(r["xmax"]), int(r["ymax"]))
        except (TypeError, ValueError):
            raise CliError(f"{labels}:{i}: xmin, ymin, xmax, ymax must be integers") from None
        c = classify_hand(image, box)
        if r["hand_state"] in ("open", "closed"):
            result["open_closed"]["n"] += 1
            if c.state_name() == r["hand_state"]:
                result["open_closed"]["correct"] += 1
            else:
                result["errors"].append({"file": r["filename"], "truth": r["hand_state"],
                                         "got": c.state_name()})
        else:
            result["partial"]["n"] += 1
            result["partial"]["open"] += int(c.state_name() == "open")
    oc = result["open_closed"]
    oc["accuracy"] = oc["correct"] / oc["n"] if oc["n"] else float("nan")
    return result


def run(args) -> int:
    if args.evaluate:
        print(json.dumps(evaluate_directory(Path(args.evaluate)), indent=2))
        return 0
    if not args.image:
        raise CliError("give IMAGE or --evaluate DIR")
    import cv2

    from drake_fold.perception.hand_state import classify_hand

    image = read_image(args.image, cv2.IMREAD_UNCHANGED)
    if image.dtype != "uint8":
        raise CliError(f"image {args.image}: {image.dtype} pixels, expected 8-bit")
    if image.ndim == 2:
        image = cv2.cvtColor(image, cv2.COLOR_GRAY2BGR)
    box = _bbox(args.bbox, image.shape[1], image.shape[0])
    c = classify_hand(image[..., :3].copy(), box, args.distance_m)
    print(json.dumps({"state": c.state_name(), "fingers": c.fingers,
                      "hull_ratio": round(c.hull_ratio, 3)}))
    return 0


def register(subparsers) -> None:
    p = subparsers.add_parser("classify-hand", help="open/closed hand classifier (OpenCV)")
    p.add_argument("image", nargs="?", help="colour image")
    p.add_argument("--bbox", help="X0,Y0,X1,Y1 hand box in pixels")
    p.add_argument("--distance-m", type=number(0.3, 8.0), default=1.0,
                   help="hand distance, 0.3..8 m (the Kinect v2's depth range is 0.5..4.5 m)")
    p.add_argument("--evaluate", metavar="DIR", help="accuracy on a folder with labels.csv")
    p.set_defaults(handler=run)
