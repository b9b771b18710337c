"""Articulatory parameters to servo goal ticks, and back (the inverse map for mirroring).

Per servo ``i`` the drive is ``u_i = curve_i(sum_p W[i, p] * params[p])``; the offset
``o_i = direction_i * u_i`` maps to ticks linearly on each side of neutral:
``neutral + o * (max - neutral)`` for ``o >= 0``, ``neutral + o * (neutral - min)`` below,
saturated into ``[min, max]``. Everything is vectorized over frames; the matrices are
built once per head.
"""

from __future__ import annotations

from collections.abc import Sequence

import numpy as np
from numpy.typing import ArrayLike, NDArray

from controller.config import ServoConfig
from controller.servo_arrays import ServoArrays
from synthesis.types import EXPRESSIONS, PARAMETERS

Array = NDArray[np.float64]


class ServoMap:
    """The map of one head's servos; ``names`` are the parameter columns it reads."""

    def __init__(self, servos: Sequence[ServoConfig], names: Sequence[str] = PARAMETERS) -> None:
        self.servos = tuple(servos)
        self.names = tuple(names)
        # An expression (blink, gaze) the columns lack is held at 0: its servos stay neutral.
        missing = {p for s in self.servos for p in s.map if p not in EXPRESSIONS} - set(self.names)
        if missing:
            raise ValueError(
                f"the servo map uses parameters {sorted(missing)} that the trajectory lacks "
                f"(it has {self.names}); give a trajectory with those columns"
            )
        self.weights: Array = np.array(
            [[s.map.get(p, 0.0) for p in self.names] for s in self.servos], dtype=np.float64
        )  # (m, k)
        arrays = ServoArrays.from_servos(self.servos)
        self.neutral: Array = arrays.neutral.astype(np.float64)
        self.low: Array = arrays.low.astype(np.float64)
        self.high: Array = arrays.high.astype(np.float64)
        self.direction: Array = arrays.direction.copy()
        self._pos_span = self.high - self.neutral
        self._neg_span = self.neutral - self.low
        self._curves = [
            None if s.curve is None else (np.array(s.curve)[:, 0], np.array(s.curve)[:, 1])
            for s in self.servos
        ]

    def _params(self, params: ArrayLike) -> Array:
        p = np.asarray(params, dtype=np.float64)
        if p.shape[-1:] != (len(self.names),) or p.ndim > 2:
            raise ValueError(
                f"params must have shape (k,) or (n, k) with k={len(self.names)} "
                f"({self.names}), got {p.shape}"
            )
        return p

    def drive(self, params: ArrayLike) -> Array:
        """Drives ``u`` of shape (m,) or (n, m) from params (k,) or (n, k); NaN propagates."""
        p = self._params(params)
        u = p @ self.weights.T
        for i, curve in enumerate(self._curves):
            if curve is not None:
                u[..., i] = np.interp(u[..., i], curve[0], curve[1])
        return u

    def ticks_per_servo(self, rows: ArrayLike) -> Array:
        """Goal ticks (m,) where servo ``i`` reads its own parameter row ``rows[i]`` (m, k).

        This is how per-servo lead times are applied: each servo sees the trajectory at
        its own time ``t + lead_time``.
        """
        p = np.asarray(rows, dtype=np.float64)
        if p.shape != self.weights.shape:
            raise ValueError(f"rows must have shape {self.weights.shape}, got {p.shape}")
        u = np.einsum("ik,ik->i", p, self.weights)
        for i, curve in enumerate(self._curves):
            if curve is not None:
                u[i] = np.interp(u[i], curve[0], curve[1])
        return self.ticks_from_drive(u)

    def ticks_from_drive(self, u: ArrayLike) -> Array:
        """Goal ticks (float, saturated into [min, max]) for drives ``u`` (..., m)."""
        off = np.asarray(u, dtype=np.float64) * self.direction
        ticks = self.neutral + np.where(off >= 0, off * self._pos_span, off * self._neg_span)
        return np.clip(ticks, self.low, self.high)

    def ticks(self, params: ArrayLike) -> Array:
        """Goal ticks (float, saturated) for params (k,) or (n, k): shape (m,) or (n, m)."""
        return self.ticks_from_drive(self.drive(params))

    def drive_from_ticks(self, ticks: ArrayLike) -> Array:
        """Inverse of :meth:`ticks_from_drive` (exact inside the range, curve undone)."""
        t = np.asarray(ticks, dtype=np.float64) - self.neutral
        with np.errstate(divide="ignore", invalid="ignore"):
            pos = np.where(self._pos_span > 0, t / self._pos_span, 0.0)
            neg = np.where(self._neg_span > 0, t / self._neg_span, 0.0)
        u = np.where(t >= 0, pos, neg) * self.direction
        for i, curve in enumerate(self._curves):
            if curve is not None:
                u[..., i] = np.interp(u[..., i], curve[1], curve[0])
        return u

    def observable(self, valid: ArrayLike | None = None) -> NDArray[np.bool_]:
        """Which parameters (k,) some valid servo depends on."""
        mask = self._valid(valid)
        return np.any(self.weights[mask] != 0.0, axis=0)

    def _valid(self, valid: ArrayLike | None) -> NDArray[np.bool_]:
        if valid is None:
            return np.ones(len(self.servos), dtype=bool)
        mask = np.asarray(valid, dtype=bool)
        if mask.shape != (len(self.servos),):
            raise ValueError(f"valid must have shape ({len(self.servos)},), got {mask.shape}")
        return mask

    def inverse(
        self, ticks: ArrayLike, fallback: ArrayLike, valid: ArrayLike | None = None
    ) -> Array:
        """Measured parameters (n, k) from present positions ``ticks`` (n, m).

        Least squares over the ``valid`` servos (m,) bool; parameters no valid servo
        depends on are unobservable and take the ``fallback`` value (n, k), e.g. the
        commanded one.
        """
        t = np.atleast_2d(np.asarray(ticks, dtype=np.float64))
        fb = np.atleast_2d(np.asarray(fallback, dtype=np.float64))
        if t.shape[1] != len(self.servos) or fb.shape != (t.shape[0], len(self.names)):
            raise ValueError(
                f"ticks must be (n, {len(self.servos)}) and fallback (n, {len(self.names)}), "
                f"got {t.shape} and {fb.shape}"
            )
        mask = self._valid(valid)
        obs = self.observable(mask)
        out = fb.copy()
        if obs.any():
            u = self.drive_from_ticks(t)[:, mask]  # (n, m_valid)
            w = self.weights[np.ix_(mask, obs)]  # (m_valid, k_obs)
            out[:, obs] = u @ np.linalg.pinv(w).T
        return out
