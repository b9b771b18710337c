"""Template sets: mouth images with the articulatory parameters each one shows.

A template directory holds ``templates.csv`` with a header
``image,lip_opening,lip_protrusion,upper_lip_raise,jaw_rotation`` and one row a template
(``image`` a file name relative to the directory), and the images themselves (PNG or JPEG,
all the same size). ``talkinghead templates`` writes such a set from the project's own head;
for a real speaker, photograph the mouth in key shapes and write the CSV by hand (paper §4
used over 80 hand-parametrized templates).
"""

from __future__ import annotations

import csv
import math
from dataclasses import dataclass
from pathlib import Path

import numpy as np
from numpy.typing import NDArray

from synthesis.types import PARAMETERS

INDEX = "templates.csv"
COLUMNS: tuple[str, ...] = ("image", *PARAMETERS)
MIN_SIZE = 8


class CaptureError(ValueError):
    """Input capture cannot use (templates, video); the message names it and the fix."""


@dataclass(frozen=True, eq=False)
class TemplateSet:
    """``images`` (n, h, w) float32 grayscale in [0, 1], ``params`` (n, 4) in
    :data:`~synthesis.types.PARAMETERS` order, ``names`` the image files."""

    images: NDArray[np.float32]
    params: NDArray[np.float64]
    names: tuple[str, ...]

    def __post_init__(self) -> None:
        if self.images.ndim != 3 or self.images.shape[0] < 1:
            raise CaptureError(f"templates need shape (n, h, w), got {self.images.shape}")
        if self.params.shape != (self.images.shape[0], len(PARAMETERS)):
            raise CaptureError(
                f"templates: {self.images.shape[0]} images but params of shape "
                f"{self.params.shape}; need one row of {len(PARAMETERS)} values per image"
            )

    def __len__(self) -> int:
        return int(self.images.shape[0])

    @property
    def size(self) -> tuple[int, int]:
        """(height, width) of every template."""
        return int(self.images.shape[1]), int(self.images.shape[2])


def to_gray(image: NDArray[np.generic]) -> NDArray[np.float32]:
    """An image (h, w) or (h, w, 3) BGR/RGB uint8 (or float in [0, 1]) as float32 gray."""
    import cv2

    arr = np.asarray(image)
    if arr.ndim == 3:
        arr = cv2.cvtColor(np.ascontiguousarray(arr), cv2.COLOR_BGR2GRAY)
    out = arr.astype(np.float32)
    if np.issubdtype(np.asarray(image).dtype, np.integer):
        out /= 255.0
    return out


def load_templates(directory: str | Path) -> TemplateSet:
    """Read a template directory (see the module docstring)."""
    import cv2

    root = Path(directory)
    if not root.is_dir():
        raise CaptureError(f"template directory {root} does not exist")
    index = root / INDEX
    if not index.is_file():
        raise CaptureError(
            f"template directory {root} has no {INDEX}; write one with the columns "
            f"{','.join(COLUMNS)} (talkinghead templates makes a set from the default head)"
        )
    try:
        rows = list(csv.DictReader(index.read_text(encoding="utf-8").splitlines()))
    except UnicodeDecodeError:
        raise CaptureError(f"{index} is not UTF-8 text; save it as UTF-8") from None
    if not rows:
        raise CaptureError(f"{index} lists no templates")
    header = tuple(h.strip() for h in (rows[0]))
    missing = [c for c in COLUMNS if c not in header]
    if missing:
        raise CaptureError(f"{index} lacks the column(s) {', '.join(missing)}; need {COLUMNS}")
    images: list[NDArray[np.uint8]] = []
    params: list[list[float]] = []
    names: list[str] = []
    for line, row in enumerate(rows, start=2):
        name = (row["image"] or "").strip()
        try:
            values = [float(row[p]) for p in PARAMETERS]
        except (TypeError, ValueError):
            raise CaptureError(f"{index}, line {line}: parameter values must be numbers") from None
        if not all(math.isfinite(v) for v in values):
            raise CaptureError(f"{index}, line {line}: parameter values must be finite")
        path = root / name
        img = cv2.imread(str(path), cv2.IMREAD_GRAYSCALE) if path.is_file() else None
        if img is None:
            raise CaptureError(f"{index}, line {line}: cannot read image {path}")
        if images and img.shape != images[0].shape:
            raise CaptureError(
                f"{index}, line {line}: {name} is {img.shape[1]}x{img.shape[0]} but the first "
                f"template is {images[0].shape[1]}x{images[0].shape[0]}; all must be one size"
            )
        if min(img.shape) < MIN_SIZE:
            raise CaptureError(f"{path} is smaller than {MIN_SIZE}x{MIN_SIZE} pixels")
        images.append(np.asarray(img, dtype=np.uint8))
        params.append(values)
        names.append(name)
    return TemplateSet(np.stack(images).astype(np.float32) / 255.0, np.array(params), tuple(names))


def save_templates(
    directory: str | Path, images: list[NDArray[np.uint8]], params: NDArray[np.float64]
) -> Path:
    """Write ``images`` (each (h, w) or (h, w, 3) RGB uint8) as PNGs and their ``params``
    (n, 4) as ``templates.csv`` into ``directory``; returns the CSV's path."""
    import cv2

    root = Path(directory)
    root.mkdir(parents=True, exist_ok=True)
    rows = []
    for i, (img, p) in enumerate(zip(images, np.asarray(params), strict=True)):
        name = f"mouth_{i:03d}.png"
        arr = np.asarray(img)
        if arr.ndim == 3:
            arr = np.ascontiguousarray(arr[:, :, ::-1])  # RGB -> BGR for OpenCV
        if not cv2.imwrite(str(root / name), arr):
            raise CaptureError(f"cannot write {root / name}")
        rows.append([name, *(f"{v:.6g}" for v in p)])
    index = root / INDEX
    with index.open("w", encoding="utf-8", newline="") as fh:
        writer = csv.writer(fh, lineterminator="\n")
        writer.writerow(COLUMNS)
        writer.writerows(rows)
    return index
