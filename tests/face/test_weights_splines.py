"""Weight functions (eqs. 3, 6) and the spline basis."""

from __future__ import annotations

import math

import numpy as np
import pytest

from face import splines, weights


@pytest.mark.parametrize(
    ("name", "at_half"),
    [
        ("alpha", 0.5),  # 0.5 (cos(pi/2) + 1)
        ("beta", 0.25),  # (0.5 (cos(pi/2) + 1))^2
        ("gamma", math.sqrt(2) / 2),  # cos(pi/4)
    ],
)
def test_weight_functions_at_zero_half_one(name: str, at_half: float) -> None:
    w = weights.WEIGHTS[name]
    assert w(0.0) == pytest.approx(1.0, abs=1e-15)
    assert w(0.5) == pytest.approx(at_half, abs=1e-12)
    assert w(1.0) == pytest.approx(0.0, abs=1e-15)
    # Beyond the zone boundary the weight stays 0, and it never increases with distance.
    assert w(1.7) == pytest.approx(0.0, abs=1e-15)
    d = np.linspace(0, 1, 101)
    assert np.all(np.diff(w(d)) <= 1e-15)


def test_weight_lipschitz_constants_bound_the_slope() -> None:
    d = np.linspace(0, 1, 20001)
    for name, w in weights.WEIGHTS.items():
        slope = np.max(np.abs(np.diff(w(d)) / np.diff(d)))
        assert slope <= weights.LIPSCHITZ[name] + 1e-6
        assert slope >= 0.99 * weights.LIPSCHITZ[name]  # and the constant is tight


def test_overlap_weight_is_rescaled_sigmoid() -> None:
    c1, c2 = 6.0, 3.6
    assert weights.w_overlap(0.0, c1, c2) == 1.0
    assert weights.w_overlap(1.0, c1, c2) == 0.0
    s = lambda d: 1 / (1 + math.exp(c1 * d - c2))  # noqa: E731 - the paper's eq. 6
    expect = (s(0.5) - s(1)) / (s(0) - s(1))
    assert weights.w_overlap(0.5, c1, c2) == pytest.approx(expect, rel=1e-12)
    d = np.linspace(0, 1, 20001)
    slope = np.max(np.abs(np.diff(weights.w_overlap(d, c1, c2)) / np.diff(d)))
    assert slope == pytest.approx(weights.overlap_lipschitz(c1, c2), rel=1e-3)


def test_weights_reject_nan() -> None:
    with pytest.raises(ValueError, match="NaN"):
        weights.w_alpha(np.array([0.1, np.nan]))


def test_spline_interpolates_its_feature_points_and_closed_is_periodic() -> None:
    pts = np.array([[0.0, 0, 0], [1, 1, 0], [2, 0, 0.5], [1, -1, 0]])
    for kind in ("open", "closed"):
        k = splines.knots(pts, kind)
        b = splines.basis_matrix(pts, kind, k[: len(pts)])
        np.testing.assert_allclose(b, np.eye(len(pts)), atol=1e-12)
    k = splines.knots(pts, "closed")
    ends = splines.basis_matrix(pts, "closed", np.array([k[0], k[-1]])) @ pts
    np.testing.assert_allclose(ends[0], ends[1], atol=1e-12)


def test_spline_is_linear_in_its_points() -> None:
    rng = np.random.default_rng(0)
    pts = rng.normal(size=(5, 3))
    u = np.linspace(0, splines.knots(pts, "open")[-1], 37)
    b = splines.basis_matrix(pts, "open", u)
    moved = pts + rng.normal(size=pts.shape)
    # The same B maps moved points, because the knots stay where the neutral points put them.
    from scipy.interpolate import CubicSpline

    ref = CubicSpline(splines.knots(pts, "open"), moved, bc_type="natural")(u)
    np.testing.assert_allclose(b @ moved, ref, atol=1e-12)


def test_approximation_points_follow_spacing_and_include_feature_points() -> None:
    # A straight open curve of length 10 with spacing 0.7: floor(5 / 0.7) = 7 pieces per half.
    pts = np.array([[0.0, 0, 0], [5, 0, 0], [10, 0, 0]])
    approx, basis, segment = splines.approximation_points(
        pts, "open", lambda p: np.full(len(p), 0.7)
    )
    gaps = np.diff(approx[:, 0])
    assert np.all(gaps >= 0.7 - 1e-9)  # never finer than the mesh
    np.testing.assert_allclose(gaps, 5 / 7, atol=1e-6)
    for p in pts:
        assert np.min(np.linalg.norm(approx - p, axis=1)) < 1e-12
    np.testing.assert_allclose(basis @ pts, approx, atol=1e-12)
    assert list(np.bincount(segment)) == [7, 8]  # the end point belongs to the last segment


def test_single_point_curve() -> None:
    approx, basis, segment = splines.approximation_points(
        np.array([[1.0, 2, 3]]), "point", lambda p: p[:, 0]
    )
    np.testing.assert_array_equal(approx, [[1.0, 2, 3]])
    np.testing.assert_array_equal(basis, [[1.0]])
    np.testing.assert_array_equal(segment, [0])
