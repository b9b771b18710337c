"""Lips that behave: closed at rest, closed on bilabials, rounding that narrows, nothing above
the upper lip moving (measured on the meshes, on every shipped head)."""

from __future__ import annotations

import numpy as np
import pytest

from face import Animator, lips
from face.model import FaceModel
from synthesis.models import load_model
from synthesis.pipeline import text_to_utterance
from synthesis.types import PARAMETERS

BILABIAL_TEXT = "Máma peče buchty a Pepa pije pivo, ubrousek, mumie, bába."
ROUNDING_TEXT = "Dobrý den, ušij mi modrou košili."


def _params(anim: Animator, **kw: float) -> np.ndarray:
    p = np.zeros(len(anim.parameters))
    for k, v in kw.items():
        p[anim.parameters.index(k)] = v
    return p


def _centres(text: str, symbols: set[str]) -> tuple[np.ndarray, list[str], object]:
    utt = text_to_utterance(text)
    traj = load_model(None).trajectory(utt, fps=100.0)
    stamps = [(p.centre, p.symbol.strip("ˈˌː")) for p in utt.phones]
    picked = [(t, s) for t, s in stamps if s in symbols]
    return np.array([t for t, _ in picked]), [s for _, s in picked], traj


def test_lips_are_closed_at_rest_and_teeth_hidden(
    default_head: FaceModel, default_animator: Animator
) -> None:
    gap = lips.head_aperture(default_head, default_animator.rest_vertices())
    assert gap.max() <= lips.CLOSED
    # The neutral hm08 mesh itself is open by up to 2.4 mm: the closure is real work.
    raw = lips.aperture(
        _asset_skin(),
        default_head.meshes["skin"].groups["inner_lip_upper"],
        default_head.meshes["skin"].groups["inner_lip_lower"],
        lips.mouth_frame(default_head.feature_points),
    )
    assert raw.max() > 0.002


def _asset_skin() -> np.ndarray:
    from face import makehuman

    return makehuman.asset()["skin_vertices"].astype(np.float64)


def test_bilabials_close_at_their_centres(
    default_head: FaceModel, default_animator: Animator
) -> None:
    times, symbols, traj = _centres(BILABIAL_TEXT, {"p", "b", "m"})
    assert len(times) >= 10 and set(symbols) == {"p", "b", "m"}
    params = default_animator.params_from_trajectory(traj, times)
    worst = 0.0
    for p in params:
        gap = lips.head_aperture(default_head, default_animator.deform(p))
        worst = max(worst, float(gap.max()))
    assert worst <= lips.CLOSED, f"widest gap at a bilabial's centre {worst * 1000:.2f} mm"
    # ... while the open vowels between them do open.
    t_a, _, _ = _centres(BILABIAL_TEXT, {"a"})
    open_gap = [
        lips.head_aperture(default_head, default_animator.deform(p)).max()
        for p in default_animator.params_from_trajectory(traj, t_a)
    ]
    assert min(open_gap) > 0.004


def test_rounding_narrows_the_mouth_u_against_i(
    default_head: FaceModel, default_animator: Animator
) -> None:
    times, symbols, traj = _centres(ROUNDING_TEXT, {"u", "i"})
    params = default_animator.params_from_trajectory(traj, times)
    width = {
        s: lips.mouth_width(default_head, default_animator.deform(p))
        for s, p in zip(symbols, params, strict=True)
    }
    assert set(width) == {"u", "i"}
    assert width["u"] <= 0.8 * width["i"], width
    # The parameter alone: fully rounded against fully spread.
    wide = lips.mouth_width(
        default_head, default_animator.deform(_params(default_animator, lip_protrusion=-1))
    )
    round_ = lips.mouth_width(
        default_head, default_animator.deform(_params(default_animator, lip_protrusion=1))
    )
    assert round_ < 0.75 * wide


def _opening_shape(head: FaceModel, verts: np.ndarray) -> tuple[float, float]:
    skin = head.meshes["skin"]
    origin, axes = lips.mouth_frame(head.feature_points)
    ring = np.concatenate([skin.groups["inner_lip_upper"], skin.groups["inner_lip_lower"]])
    local = (verts[ring] - origin) @ axes.T
    return float(np.ptp(local[:, 0])), float(np.ptp(local[:, 1]))


def test_protrusion_rounds_the_opening_and_moves_the_lips_forward(
    default_head: FaceModel, default_animator: Animator
) -> None:
    a = default_animator
    flat = a.deform(_params(a, lip_opening=0.6))["skin"]
    rounded = a.deform(_params(a, lip_opening=0.6, lip_protrusion=1.0))["skin"]
    w0, h0 = _opening_shape(default_head, flat)
    w1, h1 = _opening_shape(default_head, rounded)
    assert h1 / w1 > 1.3 * (h0 / w0)  # rounder, not only narrower
    fp = default_head.feature_points
    for name in ("8.1", "8.2", "2.2", "2.3"):
        assert rounded[fp[name].vertex, 2] - flat[fp[name].vertex, 2] > 0.004


def _still_vertices(head: FaceModel) -> dict[str, np.ndarray]:
    """Nose and nostrils (the skin above the subnasale, in the nose's box), the eyelids, eyes."""
    skin = head.meshes["skin"]
    from face import makehuman

    lids = np.flatnonzero(makehuman.asset()["mask_eyelids"] > 64)
    return {
        "skin": np.union1d(skin.groups["nose"], lids),
        "eye_left": np.arange(head.meshes["eye_left"].n_vertices),
        "eye_right": np.arange(head.meshes["eye_right"].n_vertices),
    }


@pytest.mark.parametrize("value", [1.0, -1.0])
def test_nothing_above_the_upper_lip_moves(
    default_head: FaceModel, default_animator: Animator, value: float
) -> None:
    still = _still_vertices(default_head)
    assert len(still["skin"]) > 300
    rest = default_animator.rest_vertices()
    for name in (*PARAMETERS, "tongue_tip_raise"):
        if value < 0 and name != "lip_protrusion":
            continue
        out = default_animator.deform(_params(default_animator, **{name: value}))
        for mesh, idx in still.items():
            moved = np.linalg.norm(out[mesh][idx] - rest[mesh][idx], axis=1).max()
            assert moved <= 0.0005, f"{name}={value} moves {mesh} by {moved * 1000:.2f} mm"
