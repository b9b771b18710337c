"""Finding the mouth in a frame and matching it against the templates (paper §4).

The mouth is located once over the whole (half-size) frame at several scales with the mean
template, then followed frame by frame inside a search window around its last place. It is
followed by the top of the templates (the nose and the skin above the upper lip), which the
jaw and the lips do not move: a box that followed the lips would lose the jaw, whose main
sign in a front view is how far the mouth has dropped below the face. The mouth patch
(brought to template size, then to the working resolution) is compared with every template
by normalized cross-correlation, each template allowed a small shift of its own; the
parameters are the similarity-weighted mean of the best templates' values. Optionally the
comparison runs in the space of the templates' principal components (appearance PCA).
"""

from __future__ import annotations

from dataclasses import dataclass

import numpy as np
from numpy.typing import NDArray

from capture.templates import CaptureError, TemplateSet

SCALES: tuple[float, ...] = tuple(np.round(np.arange(0.6, 1.61, 0.05), 3))
"""Mouth sizes, relative to the templates, searched when locating the mouth."""


def _unit_rows(x: NDArray[np.float32]) -> NDArray[np.float32]:
    """Rows of ``x`` (k, p) with zero mean and unit norm (the NCC normalization)."""
    x = x - x.mean(axis=1, keepdims=True)
    return x / (np.linalg.norm(x, axis=1, keepdims=True) + 1e-8)


@dataclass(frozen=True)
class Match:
    """One frame's result: parameters (4,), the best NCC score, the mouth box."""

    params: NDArray[np.float64]
    score: float
    x: int
    y: int
    scale: float


class MouthTracker:
    """Locate and match the mouth, frame after frame.

    ``k`` best templates are averaged, weighted by ``exp((s - s_best) / temperature)`` of
    their NCC similarities ``s``; ``shift`` is the per-template search radius in working
    pixels; ``margin`` the search window around the last place in frame pixels; ``anchor``
    the share of the template height (from the top) the box is followed by; ``work`` the
    size, relative to the templates, at which patches are compared; ``pca`` the number of
    appearance components to compare in (``None``: raw pixels).
    """

    def __init__(
        self,
        templates: TemplateSet,
        k: int = 6,
        temperature: float = 0.03,
        shift: int = 1,
        margin: int = 24,
        anchor: float = 0.3,
        work: float = 0.5,
        pca: int | None = None,
    ) -> None:
        if k < 1:
            raise CaptureError(f"k must be at least 1, got {k}")
        if not temperature > 0:
            raise CaptureError(f"temperature must be positive, got {temperature}")
        if pca is not None and not 1 <= pca <= len(templates):
            raise CaptureError(f"pca must be between 1 and {len(templates)} components, got {pca}")
        self.templates = templates
        self.k = min(k, len(templates))
        self.temperature = temperature
        self.shift = shift
        self.margin = margin
        self.pca = pca
        if not 0.1 <= anchor <= 1.0:
            raise CaptureError(f"anchor must be a share of the height in [0.1, 1], got {anchor}")
        if not 0.1 <= work <= 1.0:
            raise CaptureError(f"work must be a size ratio in [0.1, 1], got {work}")
        import cv2

        th, tw = templates.size
        self.work_size = (max(8, round(tw * work)), max(8, round(th * work)))  # (w, h)
        small = np.stack(
            [
                cv2.resize(im, self.work_size, interpolation=cv2.INTER_AREA)
                for im in templates.images
            ]
        )
        h, w = small.shape[1:]
        self.inner = (h - 2 * shift, w - 2 * shift)
        if min(self.inner) < 4:
            raise CaptureError(f"templates of {tw}x{th} pixels are too small to match")
        inner = small[:, shift : h - shift, shift : w - shift]
        self._bank = _unit_rows(inner.reshape(len(templates), -1))
        self._mean_template = templates.images.mean(axis=0)
        self._anchor = self._mean_template[: max(4, round(th * anchor))]
        self._basis: NDArray[np.float32] | None = None
        if pca is not None:
            centred = self._bank - self._bank.mean(axis=0)
            _, _, vt = np.linalg.svd(centred, full_matrices=False)
            self._basis = vt[:pca].astype(np.float32)
            self._bank_mean = self._bank.mean(axis=0)
            proj = (self._bank - self._bank_mean) @ self._basis.T
            self._bank_proj = proj / (np.linalg.norm(proj, axis=1, keepdims=True) + 1e-8)
        self._state: tuple[int, int, float] | None = None

    # --- locating ------------------------------------------------------------------------

    def locate(self, frame: NDArray[np.float32]) -> tuple[int, int, float, float]:
        """Search the whole ``frame`` (h, w) gray for the mouth: (x, y, scale, score)."""
        import cv2

        half = cv2.resize(frame, None, fx=0.5, fy=0.5, interpolation=cv2.INTER_AREA)
        th, tw = self.templates.size
        best = (-2.0, 0, 0, 1.0)
        for s in SCALES:
            h, w = round(th * s / 2), round(tw * s / 2)
            if h < 4 or w < 4 or h > half.shape[0] or w > half.shape[1]:
                continue
            tmpl = cv2.resize(self._mean_template, (w, h), interpolation=cv2.INTER_AREA)
            res = cv2.matchTemplate(half, tmpl, cv2.TM_CCOEFF_NORMED)
            _, score, _, (x, y) = cv2.minMaxLoc(res)
            if score > best[0]:
                best = (float(score), 2 * x, 2 * y, float(s))
        if best[0] <= -1.5:
            raise CaptureError(
                f"the frame ({frame.shape[1]}x{frame.shape[0]}) is smaller than the mouth "
                f"templates at every scale; use templates cropped to the video's size"
            )
        score, x, y, s = best
        # Refine at full resolution around the coarse hit.
        x, y, score = self._search(frame, x, y, s, [self._mean_template], radius=6)
        return x, y, s, score

    def _search(
        self,
        frame: NDArray[np.float32],
        x: int,
        y: int,
        scale: float,
        templates: list[NDArray[np.float32]],
        radius: int,
    ) -> tuple[int, int, float]:
        """Best top-left corner near (x, y) for any of ``templates`` (given at template
        resolution, the full height or a top strip) at ``scale``."""
        import cv2

        best = (-2.0, x, y)
        for t in templates:
            h, w = round(t.shape[0] * scale), round(t.shape[1] * scale)
            x0, y0 = max(0, x - radius), max(0, y - radius)
            x1, y1 = min(frame.shape[1], x + w + radius), min(frame.shape[0], y + h + radius)
            window = frame[y0:y1, x0:x1]
            if window.shape[0] < h or window.shape[1] < w:
                continue
            tmpl = cv2.resize(t, (w, h), interpolation=cv2.INTER_AREA)
            res = cv2.matchTemplate(window, tmpl, cv2.TM_CCOEFF_NORMED)
            _, score, _, (dx, dy) = cv2.minMaxLoc(res)
            if score > best[0]:
                best = (float(score), x0 + dx, y0 + dy)
        return best[1], best[2], best[0]

    # --- matching ------------------------------------------------------------------------

    def _patch(
        self, frame: NDArray[np.float32], x: int, y: int, scale: float
    ) -> NDArray[np.float32]:
        """The mouth box at (x, y) at the working size (edge-padded at the borders)."""
        import cv2

        th, tw = self.templates.size
        h, w = round(th * scale), round(tw * scale)
        pad = max(0, -x, -y, x + w - frame.shape[1], y + h - frame.shape[0])
        src = cv2.copyMakeBorder(frame, pad, pad, pad, pad, cv2.BORDER_REPLICATE) if pad else frame
        box = src[y + pad : y + pad + h, x + pad : x + pad + w]
        return np.asarray(
            cv2.resize(box, self.work_size, interpolation=cv2.INTER_AREA), dtype=np.float32
        )

    def similarities(self, patch: NDArray[np.float32]) -> NDArray[np.float32]:
        """NCC of a working-size ``patch`` with every template; shape (n,).

        Every template is compared unshifted; the ``4 * k`` best are compared again at each
        shift within ``shift`` pixels and keep their best (a small misplacement of the box
        must not decide between neighbouring shapes)."""
        s = self.shift
        ih, iw = self.inner
        centre = self._compare(patch[s : s + ih, s : s + iw].ravel()[None, :])[0]
        if s == 0:
            return centre
        top = np.argsort(centre)[::-1][: 4 * self.k]
        crops = np.stack(
            [
                patch[dy : dy + ih, dx : dx + iw].ravel()
                for dy in range(2 * s + 1)
                for dx in range(2 * s + 1)
            ]
        )
        out = centre.copy()
        out[top] = self._compare(crops, top).max(axis=0)
        return out

    def _compare(
        self, crops: NDArray[np.float32], which: NDArray[np.int64] | None = None
    ) -> NDArray[np.float32]:
        """NCC (c, m) of ``crops`` (c, p) with the templates ``which`` (default all)."""
        crops = _unit_rows(crops)
        if self._basis is None:
            bank = self._bank if which is None else self._bank[which]
            return np.asarray(crops @ bank.T)
        proj = (crops - self._bank_mean) @ self._basis.T
        proj /= np.linalg.norm(proj, axis=1, keepdims=True) + 1e-8
        bank = self._bank_proj if which is None else self._bank_proj[which]
        return np.asarray(proj @ bank.T)

    def estimate(self, sims: NDArray[np.float32]) -> NDArray[np.float64]:
        """Similarity-weighted mean of the ``k`` best templates' parameters, shape (4,)."""
        top = np.argsort(sims)[::-1][: self.k]
        w = np.exp((sims[top].astype(np.float64) - float(sims[top[0]])) / self.temperature)
        return np.asarray((w[:, None] * self.templates.params[top]).sum(axis=0) / w.sum())

    def match(self, frame: NDArray[np.float32]) -> Match:
        """Locate the mouth in ``frame`` (h, w) gray (searching near the last place) and
        estimate its parameters."""
        if self._state is None:
            x, y, scale, _ = self.locate(frame)
            x, y, _ = self._search(frame, x, y, scale, [self._anchor], radius=4)
        else:
            px, py, scale = self._state
            x, y, score = self._search(frame, px, py, scale, [self._anchor], radius=self.margin)
            if score < 0.3:  # lost: search the whole frame again
                x, y, scale, _ = self.locate(frame)
                x, y, _ = self._search(frame, x, y, scale, [self._anchor], radius=4)
        sims = self.similarities(self._patch(frame, x, y, scale))
        self._state = (x, y, scale)
        return Match(self.estimate(sims), float(sims.max()), x, y, scale)


def smooth(values: NDArray[np.float64], sigma: float) -> NDArray[np.float64]:
    """Gaussian smoothing of each column of ``values`` (T, k) over time, ``sigma`` in
    frames (0: unchanged); edges are held, not faded."""
    if sigma <= 0 or values.shape[0] < 2:
        return values
    radius = max(1, int(np.ceil(3 * sigma)))
    t = np.arange(-radius, radius + 1, dtype=np.float64)
    kernel = np.exp(-0.5 * (t / sigma) ** 2)
    kernel /= kernel.sum()
    padded = np.pad(values, ((radius, radius), (0, 0)), mode="edge")
    out = np.empty_like(values)
    for j in range(values.shape[1]):
        out[:, j] = np.convolve(padded[:, j], kernel, mode="valid")
    return out
