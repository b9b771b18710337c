"""How faithfully the physical head spoke: its measured twin against the ideal trajectory.

The measured twin is the present positions read back each frame, through the inverse map
(:func:`controller.mirror.measured_parameters`), at the instant each frame went out (its
send time, not its deadline: a late frame read the head late). It is compared with the
ideal trajectory (the timeline) at the same instants, over the speech (t >= 0; a planned
lead-in before the audio is left out):

- per parameter the answering servos determine (:func:`identifiable`): Pearson ``r``,
  ``rmse`` (normalized units) and ``lag_s``, the shift of the twin behind the ideal that
  correlates best (sub-frame: a parabola through the best whole-frame shift and its
  neighbours; positive = the head is late);
- ``targets_reached``: for each key target of :mod:`controller.key_targets`, the fraction
  of its phones at whose centre the twin was within ``tolerance`` of the ideal.
"""

from __future__ import annotations

from typing import Any

import numpy as np
from numpy.typing import NDArray

from controller.key_targets import KEY_TARGETS, TOLERANCE, key_phones
from controller.mapping import ServoMap
from controller.mirror import measured_parameters
from controller.player import Recording
from controller.timeline import Timeline

MAX_LAG_S = 0.2


def best_lag(
    ideal: NDArray[np.float64], measured: NDArray[np.float64], period: float
) -> float | None:
    """Seconds ``measured`` (n,) trails ``ideal`` (n,) by, sampled every ``period`` s.

    The whole-frame shift with the highest correlation within +-``MAX_LAG_S``, refined by a
    parabola through it and its neighbours; ``None`` if either series is (nearly) flat or
    too short.
    """
    n = ideal.size
    reach = min(int(MAX_LAG_S / period), n // 4)
    if n < 10 or np.std(ideal) < 1e-6 or np.std(measured) < 1e-6:
        return None
    shifts = np.arange(-reach, reach + 1)
    scores = np.full(shifts.size, -np.inf)
    for i, s in enumerate(shifts):
        a = ideal[: n - s] if s >= 0 else ideal[-s:]
        b = measured[s:] if s >= 0 else measured[: n + s]
        if np.std(a) > 0 and np.std(b) > 0:
            scores[i] = np.corrcoef(a, b)[0, 1]
    i = int(np.argmax(scores))
    offset = 0.0
    if 0 < i < shifts.size - 1 and np.all(np.isfinite(scores[i - 1 : i + 2])):
        left, mid, right = scores[i - 1], scores[i], scores[i + 1]
        curvature = left - 2 * mid + right
        if curvature < 0:
            offset = 0.5 * (left - right) / curvature
    return float((shifts[i] + offset) * period)


def identifiable(servo_map: ServoMap, valid: NDArray[np.bool_]) -> NDArray[np.bool_]:
    """Which parameters (k,) the ``valid`` servos (m,) determine: those whose unit vector
    lies in the row space of the valid servos' weights (the least-squares inverse then
    recovers them exactly, not a split of a sum with another parameter)."""
    w = servo_map.weights[valid]
    if w.size == 0:
        return np.zeros(len(servo_map.names), dtype=bool)
    projector = np.linalg.pinv(w) @ w  # (k, k)
    return np.isclose(np.diag(projector), 1.0, atol=1e-9)


def per_parameter(
    names: tuple[str, ...],
    observable: NDArray[np.bool_],
    ideal: NDArray[np.float64],
    twin: NDArray[np.float64],
    period: float,
) -> dict[str, dict[str, float | None]]:
    """``{name: {r, rmse, lag_s}}`` of the twin (n, k) against the ideal (n, k), sampled every
    ``period`` s, for the ``observable`` (k,) parameters; ``r`` is ``None`` where either
    series is flat."""
    out: dict[str, dict[str, float | None]] = {}
    for j, name in enumerate(names):
        if not observable[j]:
            continue
        a, b = ideal[:, j], twin[:, j]
        r = float(np.corrcoef(a, b)[0, 1]) if np.std(a) > 0 and np.std(b) > 0 else None
        out[name] = {
            "r": r,
            "rmse": float(np.sqrt(np.mean((b - a) ** 2))),
            "lag_s": best_lag(a, b, period),
        }
    return out


def follow_fidelity(servo_map: ServoMap, rec: Recording) -> dict[str, Any]:
    """The ``fidelity`` block of a live run (the head following a source with no timeline
    ahead, e.g. ``mimic``): per observable parameter, the measured twin against what each
    frame commanded (the newest sample), ``r``, ``rmse`` and ``lag_s``, and ``r_at_lag``:
    ``r`` with the twin moved back by its lag in whole frames (live, no lead time can
    cancel the servos' lag, so this says how well the shape is followed)."""
    out: dict[str, Any] = {"parameters": {}, "frames": rec.frames_sent, "against": "commanded"}
    if rec.frames_sent < 2:
        return out
    measured = rec.array("measured")
    valid: NDArray[np.bool_] = np.asarray(np.isfinite(measured).any(axis=0), dtype=bool)
    observable = identifiable(servo_map, valid)
    twin = measured_parameters(servo_map, rec)
    commanded = rec.array("commanded")
    found = per_parameter(servo_map.names, observable, commanded, twin, rec.period)
    n = commanded.shape[0]
    for name, entry in found.items():
        j = servo_map.names.index(name)
        shift = 0 if entry["lag_s"] is None else round(entry["lag_s"] / rec.period)
        a, b = commanded[: n - shift, j], twin[shift:, j]
        ok = 0 <= shift < n // 2 and np.std(a) > 0 and np.std(b) > 0
        entry["r_at_lag"] = float(np.corrcoef(a, b)[0, 1]) if ok else None
    out["parameters"] = found
    return out


def fidelity_report(
    servo_map: ServoMap, rec: Recording, timeline: Timeline, tolerance: float = TOLERANCE
) -> dict[str, Any]:
    """The ``fidelity`` block of the report (see the module docstring)."""
    out: dict[str, Any] = {
        "parameters": {},
        "targets_reached": {},
        "tolerance": tolerance,
        "frames": rec.frames_sent,
    }
    if rec.frames_sent < 2 or not timeline.segments:
        return out
    measured = rec.array("measured")
    valid: NDArray[np.bool_] = np.asarray(np.isfinite(measured).any(axis=0), dtype=bool)
    observable = identifiable(servo_map, valid)
    speech = np.asarray(rec.times) >= 0  # not the lead-in before the audio
    when = np.asarray(rec.sent_at, dtype=np.float64)[speech]
    twin = measured_parameters(servo_map, rec)[speech]  # (n, k)
    out["frames"] = int(when.size)
    if when.size < 2:
        return out
    ideal = timeline.at(when)  # (n, k)
    out["parameters"] = per_parameter(servo_map.names, observable, ideal, twin, rec.period)
    names = list(servo_map.names)
    phones = [
        (target, p)
        for target, p in key_phones(timeline.phones())
        if when[0] <= (p.start + p.end) / 2 <= when[-1]
    ]
    for target in KEY_TARGETS:
        entry: dict[str, Any] = {"parameter": target.parameter, "phones": 0, "reached": 0}
        mine = [p for t, p in phones if t is target]
        if target.parameter not in names or not observable[names.index(target.parameter)]:
            entry.update(phones=len(mine), fraction=None, note="parameter not observable")
            out["targets_reached"][target.name] = entry
            continue
        j = names.index(target.parameter)
        centres = np.array([(p.start + p.end) / 2 for p in mine])
        if centres.size:
            head = np.interp(centres, when, twin[:, j])
            want = timeline.at(centres)[:, j]
            reached = int(np.sum(np.abs(head - want) <= tolerance))
        else:
            reached = 0
        entry.update(
            phones=int(centres.size),
            reached=reached,
            fraction=reached / centres.size if centres.size else None,
        )
        out["targets_reached"][target.name] = entry
    return out
