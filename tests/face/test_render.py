"""Offscreen rendering through EGL (Mesa's llvmpipe here): small frames to stay quick."""

from __future__ import annotations

import itertools

import numpy as np
import pytest

from face import Animator, Renderer
from face.contact_sheet import mouth_framing
from face.model import FaceModel

W, H = 160, 120


@pytest.fixture(scope="module")
def renderer(default_head: FaceModel, default_animator: Animator) -> Renderer:
    r = Renderer(default_head, W, H, animator=default_animator)
    yield r
    r.close()


def _mouth_box(r: Renderer, head: FaceModel) -> tuple[slice, slice]:
    fp = head.feature_points
    px = r.project([fp[n].position for n in ("8.3", "8.4", "8.1", "2.1")])
    x0, x1 = int(px[:, 0].min()) - 2, int(px[:, 0].max()) + 3
    y0, y1 = int(px[2, 1]) - 4, int(px[3, 1])  # from above the upper lip down to the chin
    y1 = int(px[2, 1] + 0.6 * (px[3, 1] - px[2, 1]))  # not the shade under the chin
    return slice(max(y0, 0), min(y1, H)), slice(max(x0, 0), min(x1, W))


def _dark(img: np.ndarray) -> int:
    # The inside of the mouth, in its shade (the background is as dark, so not that).
    background = np.all(np.abs(img.astype(int) - [92, 102, 117]) < 10, axis=2)
    return int(((img.max(axis=2) < 140) & ~background).sum())


def _teeth(img: np.ndarray) -> int:
    return int(((img.min(axis=2) > 170) & (img.max(axis=2) - img.min(axis=2) < 40)).sum())


def test_open_mouth_differs_from_closed_in_the_mouth_region(
    renderer: Renderer, default_head: FaceModel
) -> None:
    closed = renderer.render([0, 0, 0, 0]).astype(int)
    opened = renderer.render([0.8, 0, 0, 0.6]).astype(int)
    rows, cols = _mouth_box(renderer, default_head)
    diff = np.abs(opened - closed).sum(axis=2)
    assert diff[rows, cols].mean() > 20
    # The forehead does not move.
    eye = renderer.project([default_head.meshes["eye_left"].vertices.mean(axis=0)])[0]
    top = slice(0, int(eye[1]) - 8)
    assert diff[top].mean() < 1.0
    # Teeth show when the mouth is open, not when it is closed.
    assert _teeth(opened[rows, cols].astype(np.uint8)) > 10
    assert _teeth(closed[rows, cols].astype(np.uint8)) < 3


def test_dark_mouth_cavity_grows_with_lip_opening(
    default_head: FaceModel, default_animator: Animator
) -> None:
    """Seen close up (the contact sheet's framing), the mouth opening grows with lip_opening."""
    levels = [0.0, 0.25, 0.5, 0.75, 1.0]
    with Renderer(
        default_head, W, H, animator=default_animator, framing=mouth_framing(default_head)
    ) as r:
        rows, cols = _mouth_box(r, default_head)
        # With the jaw opening along, the shaded inside of the mouth grows.
        dark = [_dark(r.render([v, 0.0, 0.0, v])[rows, cols]) for v in levels]
        # With the jaw still, the visible opening, inside or teeth, grows.
        seen = []
        for v in levels:
            img = r.render([v, 0.0, 0.0, 0.0])[rows, cols]
            seen.append(_dark(img) + _teeth(img))
    assert all(b >= a for a, b in itertools.pairwise(dark)), dark
    assert dark[-1] > dark[0] + 100, dark
    assert all(b >= a for a, b in itertools.pairwise(seen)) and seen[-1] > seen[0] + 100, seen


def test_in_place_updates_give_the_same_image_as_rebuilding(
    default_head: FaceModel, default_animator: Animator
) -> None:
    seq = [[0.0, 0, 0, 0], [0.9, 0.3, 0.2, 0.7], [0.2, -0.8, 0.0, 0.1], [0.6, 1.0, 0.5, 0.4]]
    with Renderer(default_head, W, H, animator=default_animator, in_place=True) as fast:
        a = [fast.render(p) for p in seq]
    with Renderer(default_head, W, H, animator=default_animator, in_place=False) as slow:
        b = [slow.render(p) for p in seq]
    bg = np.array([92, 102, 117])
    for x, y in zip(a, b, strict=True):
        # The same geometry: the same silhouette, pixel for pixel ...
        np.testing.assert_array_equal(np.all(x == bg, axis=2), np.all(y == bg, axis=2))
        # ... and the same shading but for the normals: rebuilt meshes get exact ones, the
        # in-place path the linear normal map's.
        d = np.abs(x.astype(int) - y.astype(int))
        assert d.mean() < 1.0 and np.percentile(d, 99.5) < 24
    assert np.abs(a[0].astype(int) - a[1].astype(int)).max() > 50  # and the frames did change


def test_three_quarter_view(
    default_head: FaceModel, default_animator: Animator, renderer: Renderer
) -> None:
    front = renderer.render([0.5, 0, 0, 0.5])
    with Renderer(default_head, W, H, view="three_quarter", animator=default_animator) as r:
        side = r.render([0.5, 0, 0, 0.5])
        # The mouth is in the frame and the head fills a good part of it.
        mouth = r.project([default_head.feature_points["2.2"].position])[0]
        assert 0 < mouth[0] < W and 0 < mouth[1] < H
    background = np.all(np.abs(side.astype(int) - [92, 102, 117]) < 4, axis=2)
    assert 0.15 < 1 - background.mean() < 0.95
    assert np.abs(front.astype(int) - side.astype(int)).mean() > 6


def test_render_rejects_bad_input(default_head: FaceModel, renderer: Renderer) -> None:
    with pytest.raises(ValueError, match="shape"):
        renderer.render([0.1])
    with pytest.raises(ValueError, match="unknown mesh"):
        renderer.render_vertices({"hat": np.zeros((3, 3))})
    with pytest.raises(ValueError, match="unknown view"):
        Renderer(default_head, W, H, view="top")


def test_window_needs_a_display(default_head: FaceModel, monkeypatch: pytest.MonkeyPatch) -> None:
    from face.window import show_in_window

    monkeypatch.delenv("DISPLAY", raising=False)
    monkeypatch.setenv("PYOPENGL_PLATFORM", "egl")
    with pytest.raises(RuntimeError, match="no display"):
        show_in_window(default_head, [[0.0, 0, 0, 0]])
