"""Mirroring: the virtual head follows the commanded parameters or what the servos really did.

Present positions read back at the frame rate go through the inverse map
(:meth:`controller.mapping.ServoMap.inverse`) to *measured* parameters: a digital twin of
the physical head. Tracking error compares, per servo, present position with the
intended position (the saturated map of the timeline at the same instant, the lead time
having cancelled the lag), and, per parameter, measured with commanded parameters.
"""

from __future__ import annotations

from dataclasses import dataclass

import numpy as np
from numpy.typing import NDArray

from controller.mapping import ServoMap
from controller.player import Recording
from synthesis.types import Trajectory


@dataclass(frozen=True)
class Tracking:
    """RMS and maximum absolute error; ``frames`` is how many frames entered them.

    ``lag_s`` (servos only) is the residual lag: the shift of the measured series against
    the intended one that correlates best, in whole frames. With the right ``lead_time``
    it is 0; a positive value is lag the lead time has not cancelled.
    """

    rms: float
    max: float
    frames: int
    lag_s: float | None = None

    def as_dict(self) -> dict[str, float | int | None]:
        """JSON-ready, NaN as ``None``."""
        out: dict[str, float | int | None] = {
            "rms": None if np.isnan(self.rms) else self.rms,
            "max": None if np.isnan(self.max) else self.max,
            "frames": self.frames,
        }
        if self.lag_s is not None:
            out["lag_s"] = self.lag_s
        return out


def _tracking(err: NDArray[np.float64]) -> Tracking:
    e = err[np.isfinite(err)]
    if e.size == 0:
        return Tracking(float("nan"), float("nan"), 0)
    return Tracking(float(np.sqrt(np.mean(e**2))), float(np.max(np.abs(e))), int(e.size))


def residual_lag(
    intended: NDArray[np.float64], measured: NDArray[np.float64], period: float, max_s: float = 0.2
) -> float | None:
    """Shift (s, whole frames) of ``measured`` (n,) behind ``intended`` (n,) that correlates best.

    ``None`` when there is too little motion or data to tell.
    """
    ok = np.isfinite(measured)
    if ok.sum() < 10 or np.std(intended[ok]) < 1.0:
        return None
    a, b = intended.copy(), fill_missing(measured[:, None])[:, 0]
    best, best_r = 0, -np.inf
    for shift in range(-int(max_s / period), int(max_s / period) + 1):
        x = a[: a.size - shift] if shift >= 0 else a[-shift:]
        y = b[shift:] if shift >= 0 else b[: b.size + shift]
        if x.size < 10 or np.std(x) == 0 or np.std(y) == 0:
            continue
        r = float(np.corrcoef(x, y)[0, 1])
        if r > best_r:
            best, best_r = shift, r
    return best * period


def fill_missing(measured: NDArray[np.float64]) -> NDArray[np.float64]:
    """Forward-fill NaN readings per servo (then back-fill a leading gap); (n, m)."""
    out = measured.copy()
    for j in range(out.shape[1]):
        col = out[:, j]
        ok = np.isfinite(col)
        if not ok.any():
            continue
        idx = np.where(ok, np.arange(col.size), 0)
        np.maximum.accumulate(idx, out=idx)
        filled = col[idx]
        first = int(np.argmax(ok))
        filled[:first] = col[first]
        out[:, j] = filled
    return out


def twin(
    servo_map: ServoMap, measured: NDArray[np.float64], commanded: NDArray[np.float64]
) -> NDArray[np.float64]:
    """The digital twin: parameters (n, k) from present positions ``measured`` (n, m) in
    ticks, one row a frame, with ``commanded`` (n, k) the parameters those frames sent.

    The one inverse-map call of the twin, for a whole recording or a single frame (n = 1).
    A NaN reading (no answer that frame) takes the servo's last reading (a leading gap its
    first); a servo that never answered is left out of the least squares, and parameters no
    answering servo depends on take the commanded value (they are unobservable).
    """
    if measured.shape[0] == 0:
        return commanded
    valid = np.isfinite(measured).any(axis=0)
    # A servo that never answered stays NaN after the fill; it is outside the least
    # squares (``valid``), so any finite stand-in gives the same result: its neutral.
    ticks = np.where(valid, fill_missing(measured), servo_map.neutral)
    return servo_map.inverse(ticks, commanded, valid)


def measured_parameters(servo_map: ServoMap, rec: Recording) -> NDArray[np.float64]:
    """Parameters (n, k) reconstructed from the recorded present positions (:func:`twin`)."""
    return twin(servo_map, rec.array("measured"), rec.array("commanded"))


def measured_trajectory(servo_map: ServoMap, rec: Recording) -> Trajectory | None:
    """The digital twin's trajectory on the frame times, or ``None`` with under 2 frames."""
    if rec.frames_sent < 2:
        return None
    return Trajectory(np.asarray(rec.times), measured_parameters(servo_map, rec), servo_map.names)


def tracking_report(servo_map: ServoMap, rec: Recording) -> dict[str, dict[str, Tracking]]:
    """Tracking per servo (ticks) and per observable parameter (normalized units)."""
    per_servo: dict[str, Tracking] = {}
    per_param: dict[str, Tracking] = {}
    if rec.frames_sent == 0:
        return {"servos": per_servo, "parameters": per_param}
    measured = rec.array("measured")
    intended = rec.array("intended")
    for j, name in enumerate(rec.names):
        t = _tracking(measured[:, j] - intended[:, j])
        lag = residual_lag(intended[:, j], measured[:, j], rec.period)
        per_servo[name] = Tracking(t.rms, t.max, t.frames, lag)
    valid = np.isfinite(measured).any(axis=0)
    observable = servo_map.observable(valid)
    diff = measured_parameters(servo_map, rec) - rec.array("commanded")
    for j, name in enumerate(servo_map.names):
        if observable[j]:
            per_param[name] = _tracking(diff[:, j])
    return {"servos": per_servo, "parameters": per_param}
