"""Checked inputs and trustworthy outputs for the ``drake-fold`` commands.

Every expected failure of a command (a bad file, an out-of-range number, an output folder that
cannot be written, a resource limit) is a :class:`CliError` or an ``argparse`` error; the CLI
(:func:`drake_fold.cli.main`) prints it as one line ``drake-fold: error: ...`` and exits 2.

* :func:`number` — an ``argparse`` ``type=`` that rejects NaN, infinities and values outside
  ``[lo, hi]`` (every numeric option of every command uses one);
* :func:`image_size` / :func:`read_image` — an image's size from its header (Pillow's lazy
  open, nothing decoded) and a refusal above :data:`MAX_IMAGE_PIXELS` before OpenCV decodes it;
* :func:`load_npy` — a ``.npy`` array checked from its header (format, dtype, size) first;
* :func:`check_out_dir` / :class:`OutputFolder` — an output folder checked writable before a
  command runs, written as a temporary sibling and renamed into place at the end, so a folder
  under the final name is always one complete run.
"""

from __future__ import annotations

import argparse
import math
import os
import shutil
import tempfile
from collections.abc import Callable
from pathlib import Path
from typing import TYPE_CHECKING

if TYPE_CHECKING:  # numpy is imported where an array is read (the CLI starts without it)
    import numpy as np

#: Largest image a command decodes [pixels] (a 50 MP colour image is 150 MB decoded).
MAX_IMAGE_PIXELS = 50_000_000
#: Largest ``.npy`` array a command loads [bytes].
MAX_ARRAY_BYTES = 1 << 30


class CliError(Exception):
    """An expected failure of a command: the message names the input and the problem."""


def number(lo: float | None = None, hi: float | None = None, *, lo_open: bool = False,
           integer: bool = False) -> Callable[[str], float | int]:
    """An ``argparse`` type: a finite number in ``[lo, hi]`` (``(lo, hi]`` with ``lo_open``).

    Args:
        lo, hi: bounds (None: unbounded on that side, still finite).
        lo_open: the lower bound is strict.
        integer: parse as an integer (``'3'``; ``'3.5'`` and ``'1e3'`` are refused).
    """

    def parse(text: str):
        try:
            v = int(text) if integer else float(text)
        except ValueError:
            kind = "an integer" if integer else "a number"
            raise argparse.ArgumentTypeError(f"{text!r} is not {kind}") from None
        if not math.isfinite(v):
            raise argparse.ArgumentTypeError(f"{text!r} must be finite")
        if lo is not None and (v <= lo if lo_open else v < lo):
            raise argparse.ArgumentTypeError(f"{text!r} must be {'>' if lo_open else '>='} {lo:g}")
        if hi is not None and v > hi:
            raise argparse.ArgumentTypeError(f"{text!r} must be <= {hi:g}")
        return v

    parse.__name__ = "integer" if integer else "number"
    return parse


def floats(text: str, count: int, name: str) -> list[float]:
    """``count`` finite comma-separated numbers from ``text`` (``name`` is the option)."""
    parts = [p.strip() for p in str(text).split(",")]
    if len(parts) != count:
        raise CliError(f"{name}: expected {count} comma-separated numbers, got {text!r}")
    out = []
    for p in parts:
        try:
            v = float(p)
        except ValueError:
            raise CliError(f"{name}: {p!r} is not a number (in {text!r})") from None
        if not math.isfinite(v):
            raise CliError(f"{name}: {p!r} must be finite")
        out.append(v)
    return out


def input_file(path: str | Path, what: str = "input") -> Path:
    """``path`` as a readable regular file, or a :class:`CliError` naming it."""
    p = Path(path)
    if not p.exists():
        raise CliError(f"{what} {p}: no such file")
    if not p.is_file():
        raise CliError(f"{what} {p}: not a regular file")
    if not os.access(p, os.R_OK):
        raise CliError(f"{what} {p}: not readable")
    return p


def image_size(path: str | Path, what: str = "image") -> tuple[int, int]:
    """(width, height) [px] from the file's header; nothing is decoded.

    Raises:
        CliError: not a file, not an image Pillow recognises, or over :data:`MAX_IMAGE_PIXELS`.
    """
    from PIL import Image

    p = input_file(path, what)
    bomb_limit = Image.MAX_IMAGE_PIXELS
    Image.MAX_IMAGE_PIXELS = None  # the size is checked below, against MAX_IMAGE_PIXELS
    try:
        with Image.open(p) as im:  # lazy: reads the header only
            w, h = im.size
    except (OSError, SyntaxError, ValueError) as e:
        raise CliError(f"{what} {p}: not a readable image ({e})") from None
    finally:
        Image.MAX_IMAGE_PIXELS = bomb_limit
    if w <= 0 or h <= 0:
        raise CliError(f"{what} {p}: empty image ({w}x{h})")
    if w * h > MAX_IMAGE_PIXELS:
        raise CliError(f"{what} {p}: {w}x{h} px is over the {MAX_IMAGE_PIXELS / 1e6:g} MP "
                       "limit, refused")
    return int(w), int(h)


def read_image(path: str | Path, flags: int | None = None, what: str = "image") -> np.ndarray:
    """The image decoded by OpenCV after :func:`image_size` checked its header.

    Raises:
        CliError: as :func:`image_size`, or OpenCV cannot decode it.
    """
    import cv2

    w, h = image_size(path, what)
    im = cv2.imread(str(path), cv2.IMREAD_COLOR if flags is None else flags)
    if im is None or im.size == 0:
        raise CliError(f"{what} {path}: OpenCV cannot decode it")
    if im.shape[1] != w or im.shape[0] != h:
        raise CliError(f"{what} {path}: decoded {im.shape[1]}x{im.shape[0]}, header says {w}x{h}")
    return im


def load_npy(path: str | Path, what: str = "array") -> np.ndarray:
    """A numeric ``.npy`` array, checked from its header before it is read.

    Raises:
        CliError: not a ``.npy`` file, a non-numeric dtype, over :data:`MAX_ARRAY_BYTES`, or
            truncated.
    """
    import numpy as np

    p = input_file(path, what)
    try:
        with p.open("rb") as f:
            version = np.lib.format.read_magic(f)
            read = (np.lib.format.read_array_header_1_0 if version == (1, 0)
                    else np.lib.format.read_array_header_2_0)
            shape, _, dtype = read(f)
    except (ValueError, OSError, EOFError) as e:
        raise CliError(f"{what} {p}: not a .npy array ({e})") from None
    if dtype.kind not in "biuf":
        raise CliError(f"{what} {p}: dtype {dtype} is not numeric")
    n_bytes = int(np.prod(shape, dtype=np.int64)) * dtype.itemsize
    if n_bytes > MAX_ARRAY_BYTES:
        raise CliError(f"{what} {p}: shape {shape} is {n_bytes / 2**30:.1f} GiB, over the "
                       f"{MAX_ARRAY_BYTES / 2**30:g} GiB limit")
    try:
        return np.load(p, allow_pickle=False)
    except (ValueError, OSError, EOFError) as e:
        raise CliError(f"{what} {p}: {e}") from None


def _nearest_existing(p: Path) -> Path:
    p = p.absolute()
    while not p.exists():
        p = p.parent
    return p


def check_out_dir(out: str | Path, *, force: bool = False, what: str = "--out") -> Path:
    """Check before anything runs that ``out`` can become this run's output folder.

    ``out`` must not be a file; if it exists and is not empty, ``force`` must be set (its
    contents are replaced when the run ends); the folder, or the nearest existing parent it
    will be created in, must be writable.

    Raises:
        CliError: naming ``out`` and the problem.
    """
    p = Path(out)
    if p.exists() and not p.is_dir():
        raise CliError(f"{what} {p}: exists and is not a folder")
    if p.is_dir() and any(p.iterdir()) and not force:
        raise CliError(f"{what} {p}: not empty (give --force to replace it)")
    base = _nearest_existing(p if not p.exists() else p.parent)
    if not base.is_dir():
        raise CliError(f"{what} {p}: {base} is not a folder")
    if not os.access(base, os.W_OK | os.X_OK):
        raise CliError(f"{what} {p}: {base} is not writable")
    return p


def check_out_file(out: str | Path, what: str = "--out") -> Path:
    """Check before anything runs that the file ``out`` can be written (not a folder, its
    folder exists and is writable)."""
    p = Path(out)
    if p.is_dir():
        raise CliError(f"{what} {p}: is a folder")
    parent = p.absolute().parent
    if not parent.is_dir():
        raise CliError(f"{what} {p}: folder {parent} does not exist")
    if not os.access(parent, os.W_OK | os.X_OK) or (p.exists() and not os.access(p, os.W_OK)):
        raise CliError(f"{what} {p}: not writable")
    return p


def write_text_atomic(path: Path, text: str) -> None:
    """Write ``text`` to ``path`` through a temporary file and a rename (never half a file)."""
    path = Path(path)
    fd, tmp = tempfile.mkstemp(prefix=f".{path.name}.", suffix=".tmp", dir=path.parent)
    try:
        with os.fdopen(fd, "w") as f:
            f.write(text)
        os.replace(tmp, path)
    except BaseException:
        Path(tmp).unlink(missing_ok=True)
        raise


class OutputFolder:
    """A run's output folder, written as a temporary sibling and renamed into place.

    Use as a context manager: files go into :attr:`path` (the temporary folder); on a clean
    exit :meth:`commit` replaces ``final`` with it (an older run in ``final`` is removed, so
    nothing of it is left beside the new one); on an exception the temporary folder is
    removed and ``final`` is left as it was.
    """

    def __init__(self, final: str | Path) -> None:
        self.final = Path(final)
        self.final.absolute().parent.mkdir(parents=True, exist_ok=True)
        self.path = Path(tempfile.mkdtemp(prefix=f".{self.final.name}.", suffix=".partial",
                                          dir=self.final.absolute().parent))
        self.committed = False

    def commit(self) -> Path:
        """Move the finished folder to its final name; returns it."""
        old = None
        if self.final.exists():
            old = self.final.with_name(f".{self.final.name}.{os.getpid()}.old")
            if old.exists():
                shutil.rmtree(old)
            os.replace(self.final, old)
        os.replace(self.path, self.final)
        self.committed = True
        if old is not None:
            shutil.rmtree(old, ignore_errors=True)
        return self.final

    def discard(self) -> None:
        """Remove the temporary folder (nothing is moved into place)."""
        shutil.rmtree(self.path, ignore_errors=True)

    def __enter__(self) -> OutputFolder:
        return self

    def __exit__(self, exc_type, exc, tb) -> None:
        if exc_type is None and not self.committed:
            self.commit()
        elif not self.committed:
            self.discard()


def load_intrinsics_checked(path: str | Path, what: str = "--intrinsics"):
    """Camera intrinsics from a JSON file (:func:`~drake_fold.perception.fabric_finder.
    load_intrinsics`), checked: a JSON object, finite values, focal lengths > 0.

    Raises:
        CliError: naming the file and the problem.
    """
    import json

    from drake_fold.perception.fabric_finder import load_intrinsics

    p = input_file(path, what)
    try:
        data = json.loads(p.read_text())
    except (UnicodeDecodeError, json.JSONDecodeError) as e:
        raise CliError(f"{what} {p}: not JSON ({e})") from None
    if not isinstance(data, dict):
        raise CliError(f"{what} {p}: expected a JSON object, got {type(data).__name__}")
    try:
        k = load_intrinsics(p)
        values = [k.fx, k.fy, k.cx, k.cy, *k.distortion]
        ok = all(math.isfinite(float(v)) for v in values)
    except (TypeError, ValueError, IndexError, KeyError) as e:
        raise CliError(f"{what} {p}: {e}") from None
    if not ok or k.fx <= 0 or k.fy <= 0:
        raise CliError(f"{what} {p}: fx, fy must be finite and > 0, cx, cy and the distortion "
                       "finite")
    return k
