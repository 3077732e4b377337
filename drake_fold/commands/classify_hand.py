"""``drake-fold classify-hand IMAGE [--bbox X0,Y0,X1,Y1] [--distance-m Z]`` and ``--evaluate DIR``."""

from __future__ import annotations

import csv
import json
import sys
from pathlib import Path

import cv2

from drake_fold.perception.hand_state import classify_hand


def _bbox(text: str | None) -> tuple[int, int, int, int] | None:
    if text is None:
        return None
    parts = [int(float(v)) for v in text.split(",")]
    if len(parts) != 4:
        raise ValueError(f"--bbox needs X0,Y0,X1,Y1, got {text!r}")
    return parts[0], parts[1], parts[2], parts[3]


def evaluate_directory(directory: Path) -> dict:
    """Open-vs-closed accuracy on a folder with ``labels.csv`` (hands data set layout:
    filename, hand_state open/closed/partial, xmin, ymin, xmax, ymax). Partial hands are
    reported separately (they count as correct when classified open)."""
    rows = list(csv.DictReader((directory / "labels.csv").open()))
    result = {"open_closed": {"n": 0, "correct": 0}, "partial": {"n": 0, "open": 0}, "errors": []}
    for r in rows:
        image = cv2.imread(str(directory / r["filename"]))
        if image is None:
            raise FileNotFoundError(directory / r["filename"])
        c = classify_hand(image, (int(r["xmin"]), int(r["ymin"]), int(r["xmax"]), int(r["ymax"])))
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
        print("classify-hand: give IMAGE or --evaluate DIR", file=sys.stderr)
        return 2
    image = cv2.imread(args.image, cv2.IMREAD_UNCHANGED)
    if image is None:
        print(f"classify-hand: cannot read image {args.image}", file=sys.stderr)
        return 2
    if image.ndim == 2:
        image = cv2.cvtColor(image, cv2.COLOR_GRAY2BGR)
    try:
        c = classify_hand(image[..., :3].copy(), _bbox(args.bbox), args.distance_m)
    except ValueError as e:
        print(f"classify-hand: {e}", file=sys.stderr)
        return 2
    print(json.dumps({"state": c.state_name(), "fingers": c.fingers,
                      "hull_ratio": round(c.hull_ratio, 3)}))
    return 0


def register(subparsers) -> None:
    p = subparsers.add_parser("classify-hand", help="open/closed hand classifier (OpenCV)")
    p.add_argument("image", nargs="?", help="colour image")
    p.add_argument("--bbox", help="X0,Y0,X1,Y1 hand box in pixels")
    p.add_argument("--distance-m", type=float, default=1.0, help="hand distance [m]")
    p.add_argument("--evaluate", metavar="DIR", help="accuracy on a folder with labels.csv")
    p.set_defaults(handler=run)
