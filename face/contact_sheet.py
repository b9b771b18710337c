"""Contact sheets: one labelled frame per phone of an utterance, on one PNG.

This is what a person looks at to judge the articulation: each cell is the head at the
centre of a phone, labelled with the phone, its time and the parameter values there.
"""

from __future__ import annotations

import math
from collections.abc import Sequence
from pathlib import Path

import numpy as np
from numpy.typing import NDArray
from PIL import Image, ImageDraw

from face.model import FaceModel, Framing
from face.video import font
from synthesis.types import Phone, Trajectory

CELL = (256, 192)
"""Cell size in pixels (width, height)."""


def mouth_framing(head: FaceModel) -> Framing:
    """A close-up on the lower face: from below the nose to below the chin."""
    fp = head.feature_points
    if all(k in fp for k in ("8.3", "8.4", "2.2")):
        left, right = np.asarray(fp["8.3"].position), np.asarray(fp["8.4"].position)
        centre = (left + right) / 2
        width = float(np.linalg.norm(left - right))
        lip = np.asarray(fp["2.2"].position)
        target = (float(centre[0]), float(lip[1] - 0.1 * width), float(lip[2]))
        return Framing(target, 1.55 * width)
    from face.render import default_framing

    full = default_framing(head)
    return Framing(
        (full.target[0], full.target[1] - full.height / 4, full.target[2]), full.height / 2
    )


def contact_sheet(
    path: str | Path,
    trajectory: Trajectory,
    phones: Sequence[Phone] | None = None,
    *,
    times: Sequence[float] | None = None,
    head: FaceModel | None = None,
    title: str | None = None,
    columns: int = 6,
    cell: tuple[int, int] = CELL,
    view: str = "front",
    close_up: bool = True,
) -> Path:
    """Render one frame per phone (at its centre) or per entry of ``times``, and tile them.

    Labels give the phone symbol (``sil`` for pauses), the time and the four standard
    parameters. Returns ``path``.
    """
    from face.animator import Animator
    from face.default_head import load_default_face
    from face.render import Renderer

    if (phones is None) == (times is None):
        raise ValueError("contact_sheet needs either phones or times")
    if phones is not None:
        if not phones:
            raise ValueError("contact_sheet: the utterance has no phones")
        stamps = [(p.centre, p.symbol) for p in phones]
    else:
        stamps = [(float(t), f"t={float(t):.2f}s") for t in (times or [])]
        if not stamps:
            raise ValueError("contact_sheet: no times given")
    if not isinstance(columns, int) or columns < 1:
        raise ValueError(f"columns must be a positive integer, got {columns!r}")
    head = head if head is not None else load_default_face()
    anim = Animator(head)
    params = anim.params_from_trajectory(trajectory, [t for t, _ in stamps])
    w, h = cell
    rows = math.ceil(len(stamps) / columns)
    header = 34 if title else 0
    sheet = Image.new("RGB", (columns * w, rows * h + header), (28, 30, 34))
    draw = ImageDraw.Draw(sheet)
    if title:
        draw.text((10, 7), title, fill=(240, 240, 240), font=font(20))
    small = font(12)
    big = font(20)
    framing = mouth_framing(head) if close_up else None
    with Renderer(head, w, h, view=view, animator=anim, framing=framing) as renderer:
        for i, ((t, label), p) in enumerate(zip(stamps, params, strict=True)):
            img: NDArray[np.uint8] = renderer.render(p)
            x, y = (i % columns) * w, (i // columns) * h + header
            sheet.paste(Image.fromarray(img), (x, y))
            draw.rectangle((x, y, x + w - 1, y + 40), fill=(20, 22, 26))
            draw.text((x + 6, y + 1), label, fill=(255, 230, 140), font=big)
            draw.text((x + w - 56, y + 5), f"{t:.2f} s", fill=(220, 220, 220), font=small)
            vals = "  ".join(
                f"{k} {v:+.2f}" for k, v in zip(("op", "pr", "ur", "jw"), p[:4], strict=True)
            )
            draw.text((x + 6, y + 25), vals, fill=(170, 200, 220), font=small)
            draw.rectangle((x, y, x + w - 1, y + h - 1), outline=(60, 62, 68))
    out = Path(path)
    out.parent.mkdir(parents=True, exist_ok=True)
    sheet.save(out)
    return out


VIEWS_TEXT = "Dobrý den, ušij mi modrou košili."
"""The sentence whose first "u" the views sheet shows."""


def views_sheet(
    path: str | Path,
    text: str = VIEWS_TEXT,
    symbol: str = "u",
    *,
    head: FaceModel | None = None,
    cell: tuple[int, int] = (320, 320),
) -> Path:
    """The head in the front, three-quarter and profile views, at rest and on ``symbol``.

    The phone's parameters come from the real pipeline (espeak-ng's phones for ``text``,
    the default articulatory model) at the centre of its first occurrence.
    """
    from face.animator import Animator
    from face.default_head import load_default_face
    from face.render import VIEWS, Renderer
    from synthesis.models import load_model
    from synthesis.pipeline import text_to_utterance

    utt = text_to_utterance(text)
    phone = next((p for p in utt.phones if p.symbol.strip("ˈˌː") == symbol), None)
    if phone is None:
        raise ValueError(f"{text!r} has no phone {symbol!r} to show")
    traj = load_model(None).trajectory(utt, fps=100.0)
    head = head if head is not None else load_default_face()
    anim = Animator(head)
    rows = [("rest", anim.full_params(np.zeros(len(anim.parameters))))]
    rows.append(
        (f"{symbol} ({phone.centre:.2f} s)", anim.params_from_trajectory(traj, [phone.centre])[0])
    )
    w, h = cell
    sheet = Image.new("RGB", (len(VIEWS) * w, len(rows) * h), (28, 30, 34))
    draw = ImageDraw.Draw(sheet)
    for j, view in enumerate(VIEWS):
        with Renderer(head, w, h, view=view, animator=anim) as renderer:
            for i, (label, p) in enumerate(rows):
                sheet.paste(Image.fromarray(renderer.render(p)), (j * w, i * h))
                draw.text(
                    (j * w + 8, i * h + 6), f"{label}, {view}", fill=(240, 240, 240), font=font(16)
                )
    out = Path(path)
    out.parent.mkdir(parents=True, exist_ok=True)
    sheet.save(out)
    return out
