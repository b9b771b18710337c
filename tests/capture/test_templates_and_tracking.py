"""Template sets, mouth location and the estimate, on hand-made images with known answers."""

from __future__ import annotations

from pathlib import Path

import numpy as np
import pytest

cv2 = pytest.importorskip("cv2")

from capture import CaptureError, MouthTracker, TemplateSet, load_templates, save_templates  # noqa: E402
from capture.track import smooth  # noqa: E402
from tests.capture.conftest import cli  # noqa: E402


def _blob_images(n: int, size: tuple[int, int] = (40, 60)) -> list[np.ndarray]:
    """n distinct mouth-like images: a dark ellipse whose height grows with the index."""
    out = []
    for i in range(n):
        img = np.full((*size, 3), 200, np.uint8)
        cv2.ellipse(img, (30, 22), (18, 2 + 3 * i), 0, 0, 360, (60, 40, 120), -1)
        cv2.line(img, (5, 5), (55, 8), (90, 90, 90), 2)  # a fixed feature above the mouth
        out.append(img)
    return out


@pytest.fixture()
def blob_set(tmp_path: Path) -> Path:
    params = np.array([[i / 4, 0.0, 0.0, i / 8] for i in range(5)])
    save_templates(tmp_path / "t", _blob_images(5), params)
    return tmp_path / "t"


def test_templates_round_trip(blob_set: Path) -> None:
    t = load_templates(blob_set)
    assert len(t) == 5 and t.size == (40, 60)
    np.testing.assert_allclose(t.params[:, 0], [0, 0.25, 0.5, 0.75, 1.0])
    assert t.images.dtype == np.float32 and 0.0 <= t.images.min() <= t.images.max() <= 1.0


def test_a_missing_index_is_named(tmp_path: Path) -> None:
    tmp_path.joinpath("x").mkdir()
    with pytest.raises(CaptureError, match="has no templates.csv"):
        load_templates(tmp_path / "x")


def test_a_missing_column_is_named(blob_set: Path) -> None:
    index = blob_set / "templates.csv"
    lines = index.read_text().splitlines()
    index.write_text("\n".join(ln.rsplit(",", 1)[0] for ln in lines) + "\n")
    with pytest.raises(CaptureError, match="lacks the column.*jaw_rotation"):
        load_templates(blob_set)


def test_an_unreadable_image_is_named(blob_set: Path) -> None:
    (blob_set / "mouth_002.png").write_bytes(b"not a png")
    with pytest.raises(CaptureError, match="line 4: cannot read image .*mouth_002.png"):
        load_templates(blob_set)


def test_templates_of_different_sizes_are_refused(blob_set: Path) -> None:
    cv2.imwrite(str(blob_set / "mouth_001.png"), np.zeros((10, 12), np.uint8))
    with pytest.raises(CaptureError, match="all must be one size"):
        load_templates(blob_set)


def test_the_mouth_is_found_at_its_place_and_scale(blob_set: Path) -> None:
    t = load_templates(blob_set)
    rng = np.random.default_rng(0)
    frame = rng.uniform(0.3, 0.5, (240, 320)).astype(np.float32)
    scale = 1.25
    patch = cv2.resize(t.images[3], None, fx=scale, fy=scale, interpolation=cv2.INTER_LINEAR)
    frame[100 : 100 + patch.shape[0], 140 : 140 + patch.shape[1]] = patch
    x, y, s, score = MouthTracker(t).locate(frame)
    assert abs(x - 140) <= 2 and abs(y - 100) <= 2
    assert s == pytest.approx(scale, abs=0.05)
    assert score > 0.8


def test_each_template_matches_itself_best(blob_set: Path) -> None:
    t = load_templates(blob_set)
    tracker = MouthTracker(t, k=1)
    for i in range(len(t)):
        frame = np.full((120, 160), 0.4, np.float32)
        frame[30:70, 50:110] = t.images[i]
        m = tracker.match(frame)
        np.testing.assert_allclose(m.params, t.params[i])
        assert m.score > 0.99


def test_the_estimate_weights_the_best_templates_by_similarity() -> None:
    params = np.array([[0.0, 0, 0, 0], [1.0, 0, 0, 0], [0.5, 0, 0, 1.0]])
    t = TemplateSet(
        np.random.default_rng(1).random((3, 20, 20), np.float32), params, ("a", "b", "c")
    )
    tracker = MouthTracker(t, k=2, temperature=0.1)
    # Two best (0.9 and 0.8): weights 1 and exp(-1); the third is outside k.
    est = tracker.estimate(np.array([0.9, 0.8, 0.1], np.float32))
    w = np.array([1.0, np.exp(-1.0)])
    assert est[0] == pytest.approx((w @ [0.0, 1.0]) / w.sum())
    assert est[3] == pytest.approx(0.0)


def test_smoothing_keeps_constants_and_spreads_an_impulse() -> None:
    const = np.full((20, 2), 0.7)
    np.testing.assert_allclose(smooth(const, 1.5), const)
    impulse = np.zeros((21, 1))
    impulse[10] = 1.0
    out = smooth(impulse, 1.0)[:, 0]
    assert out.sum() == pytest.approx(1.0)
    assert out[10] == pytest.approx(1 / np.sum(np.exp(-0.5 * np.arange(-3, 4) ** 2)))


def test_cli_capture_errors_are_one_line(tmp_path: Path, blob_set: Path) -> None:
    missing = cli("capture", str(tmp_path / "nope.mp4"), "--templates", str(blob_set))
    assert missing.returncode == 2 and "nope.mp4 does not exist" in missing.stderr
    junk = tmp_path / "junk.mp4"
    junk.write_bytes(b"\0" * 1000)
    bad = cli("capture", str(junk), "--templates", str(blob_set))
    assert bad.returncode == 2 and "junk.mp4" in bad.stderr and "Traceback" not in bad.stderr
    no_tpl = cli("capture", str(junk), "--templates", str(tmp_path / "none"))
    assert no_tpl.returncode == 2 and "template directory" in no_tpl.stderr
    for out in (missing, bad, no_tpl):
        assert len(out.stderr.strip().splitlines()) == 1
