"""A PNG of an offline Meshcat page (``replay.html``, ``cell.html``) from headless Chromium.

Chromium renders the page's WebGL with its software rasteriser (SwiftShader), so no GPU and no
display are needed. Debian: ``apt install chromium``.
"""

from __future__ import annotations

import shutil
import subprocess
import tempfile
from pathlib import Path

#: Flags for a closed network and no GPU (no sync, no update checks, software WebGL).
CHROMIUM_FLAGS = ("--headless", "--no-sandbox", "--disable-gpu", "--disable-quic",
                  "--no-first-run", "--disable-background-networking",
                  "--disable-component-update", "--disable-sync", "--hide-scrollbars",
                  "--use-angle=swiftshader", "--enable-unsafe-swiftshader")


def find_chromium() -> str:
    """Path of a Chromium binary (``chromium``, ``chromium-browser`` or ``google-chrome``).

    Raises:
        FileNotFoundError: none is installed.
    """
    for name in ("chromium", "chromium-browser", "google-chrome"):
        path = shutil.which(name)
        if path:
            return path
    raise FileNotFoundError("no Chromium found: install Debian's 'chromium' package")


def screenshot(html: Path, png: Path, *, width: int = 1280, height: int = 800,
               settle_ms: int = 8000, timeout_s: float = 120.0) -> Path:
    """Open ``html`` in headless Chromium and save what it shows as ``png``.

    Args:
        html: an HTML file (Meshcat's static page carries its scene and scripts inline).
        png: output image path.
        width, height: window size [px].
        settle_ms: virtual time the page's scripts get before the capture [ms].
        timeout_s: wall-clock limit for Chromium [s].

    Returns:
        ``png``.

    Raises:
        FileNotFoundError: ``html`` or Chromium is missing.
        RuntimeError: Chromium failed or wrote no image.
    """
    html = Path(html).resolve()
    if not html.is_file():
        raise FileNotFoundError(html)
    png = Path(png).resolve()
    png.parent.mkdir(parents=True, exist_ok=True)
    png.unlink(missing_ok=True)
    with tempfile.TemporaryDirectory(prefix="drake_fold_chromium_") as profile:
        cmd = [find_chromium(), *CHROMIUM_FLAGS, f"--user-data-dir={profile}",
               f"--window-size={width},{height}", f"--virtual-time-budget={settle_ms}",
               f"--screenshot={png}", html.as_uri()]
        proc = subprocess.run(cmd, capture_output=True, text=True, timeout=timeout_s)
    if not png.is_file():
        raise RuntimeError(f"chromium wrote no screenshot (exit {proc.returncode}): "
                           f"{proc.stderr.strip()[-500:]}")
    return png


def main(argv: list[str] | None = None) -> int:
    """``python -m drake_fold.report_screenshot PAGE.html OUT.png [--size 1280x800]``."""
    import argparse

    p = argparse.ArgumentParser(description="PNG of an offline Meshcat page via headless Chromium")
    p.add_argument("html", type=Path)
    p.add_argument("png", type=Path)
    p.add_argument("--size", default="1280x800", help="window WIDTHxHEIGHT [px]")
    p.add_argument("--settle-ms", type=int, default=8000, help="script time before the capture")
    args = p.parse_args(argv)
    width, height = (int(x) for x in args.size.lower().split("x"))
    print(screenshot(args.html, args.png, width=width, height=height, settle_ms=args.settle_ms))
    return 0


if __name__ == "__main__":
    raise SystemExit(main())
