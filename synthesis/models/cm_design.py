"""The rows of a Cohen–Massaro fit: fit settings, and every measured frame or vowel token with
the phone occurrences within reach of it (:mod:`synthesis.models.cm_fit` solves for them)."""

from __future__ import annotations

from collections.abc import Sequence
from dataclasses import dataclass

import numpy as np
from numpy.typing import NDArray

from synthesis.corpora.midpoints import TokenSet
from synthesis.models.base import PAUSE_HOLD, PhoneTimes, Series, phone_times, split_diphthongs
from synthesis.models.cm_params import MAX_REACH, CMParameters, fit_class
from synthesis.types import PARAMETERS, PAUSE, Phone, Utterance

TARGET_BOUND = 0.5
"""A fitted class or key target shift stays within ±this (normalized units)."""

LOG_BOUND = 2.0
"""Fitted log shifts of α and θ stay within ±this (a factor of e² ≈ 7.4)."""


@dataclass(frozen=True)
class FitSettings:
    """Weights and prior widths of the objective (see the module docstring)."""

    fit_fps: float = 50.0
    effective_rate: float = 10.0
    frame_sigma: float = 0.1
    token_weight: float = 1.0
    target_prior: float = 0.2
    key_prior: float = 0.1
    alpha_prior: float = 0.3
    theta_prior: float = 0.5
    context_duration: float = 0.08
    pause_duration: float = 0.2
    max_nfev: int = 200
    speaker_prior: float = 1.0
    speaker_timing_prior: float = 3.0
    lead_prior: float = 0.02

    def __post_init__(self) -> None:
        for name, value in self.__dict__.items():
            if not (isinstance(value, int | float) and np.isfinite(value) and value > 0):
                raise ValueError(f"fit setting {name} must be a positive number, got {value!r}")


@dataclass
class _Pairs:
    """Every (row, phone occurrence) pair within reach, sorted by row (P pairs, R rows, O
    occurrences); the table's values are stored per occurrence, (O, 4) each."""

    row: NDArray[np.int32]
    occ: NDArray[np.int32]
    cls: NDArray[np.int32]
    key: NDArray[np.int32]
    tau: NDArray[np.float64]  # time minus the phone's centre (signed), seconds
    held: NDArray[np.float64]  # half-width of the phone's held interior
    spk: NDArray[np.int32]
    occ_target: NDArray[np.float64]
    occ_log_alpha: NDArray[np.float64]
    occ_theta_b: NDArray[np.float64]
    occ_theta_a: NDArray[np.float64]
    starts: NDArray[np.int64]  # (R,) first pair of each row
    n_rows: int


def held_halfwidths(phones: PhoneTimes) -> NDArray[np.float64]:
    """Half-width (n,) of each phone's held interior: nonzero only for long pauses."""
    pause = np.array([i.is_pause for i in phones.infos])
    return np.where(pause, np.maximum(0.5 * phones.durations - PAUSE_HOLD, 0.0), 0.0)


def token_utterance(
    previous: str, vowel: str, following: str, duration: float, settings: FitSettings
) -> Utterance:
    """The three-phone utterance a vowel token stands for (its centre is the vowel's)."""

    def length(symbol: str) -> float:
        return settings.pause_duration if symbol == PAUSE else settings.context_duration

    t0 = length(previous)
    t1 = t0 + duration
    phones = (
        Phone(previous, 0.0, t0),
        Phone(vowel, t0, t1),
        Phone(following, t1, t1 + length(following)),
    )
    return Utterance(f"{previous} {vowel} {following}", "en", phones)


class _Design:
    """The rows (frames and tokens) of one fit, with their phone occurrences."""

    def __init__(
        self,
        series: Sequence[Series],
        token_sets: Sequence[TokenSet],
        params: CMParameters,
        settings: FitSettings,
    ) -> None:
        self.settings = settings
        self.exponent = float(params.exponent)
        self.classes: dict[str, int] = {}
        self.keys: dict[str, int] = {}
        self.class_keys: dict[str, set[str]] = {}  # the keys seen in each class
        self.speakers: dict[str, int] = {}  # every speaker of the rows, in order of appearance
        self._n_occ = 0
        chunks: list[dict[str, NDArray]] = []
        rows = 0
        frames_y = []
        # (speaker, parameter) -> frame rows whose parameter is right up to an affine map
        self.unanchored: dict[tuple[str, int], list[NDArray[np.int64]]] = {}
        for item in series:
            utt, measured = item.utterance, item.measured
            t0 = max(float(measured.times[0]), 0.0)
            t1 = min(float(measured.times[-1]), utt.duration)
            if t1 <= t0:
                continue
            times = np.arange(t0, t1, 1.0 / settings.fit_fps)
            phones = split_diphthongs(phone_times(utt))
            chunks.append(self._pairs(phones, times, rows, params, item.speaker))
            frames_y.append(measured.select(PARAMETERS).at(times))
            block = np.arange(rows, rows + times.shape[0])
            for name in item.unanchored:
                key = (item.speaker, PARAMETERS.index(name))
                self.unanchored.setdefault(key, []).append(block)
            rows += times.shape[0]
        self.n_frames = rows
        self.y = np.concatenate(frames_y) if frames_y else np.zeros((0, len(PARAMETERS)))
        self.frame_weight = settings.effective_rate / settings.fit_fps
        self.token_group: list[NDArray[np.int64]] = []
        self.token_y: list[NDArray[np.float64]] = []
        for ts in token_sets:
            first = rows
            for tok in ts.tokens:
                utt = token_utterance(
                    tok.previous, tok.vowel, tok.following, tok.duration, settings
                )
                pt = phone_times(utt)
                at = pt.centres[1:2]  # the vowel's centre, before any diphthong is split
                chunks.append(self._pairs(split_diphthongs(pt), at, rows, params, ts.speaker))
                rows += 1
            self.token_group.append(np.arange(first, rows))
            self.token_y.append(ts.raw)
        if not chunks:
            raise ValueError("fit: no recording has measured frames inside its phones")
        pair_keys = ("row", "occ", "cls", "key", "tau", "held", "spk")
        cat = {k: np.concatenate([c[k] for c in chunks]) for k in pair_keys}
        occ = {
            k: np.concatenate([c[k] for c in chunks])
            for k in ("target", "log_alpha", "theta_b", "theta_a")
        }
        chunks.clear()
        # Rows grow chunk by chunk and np.nonzero lists each chunk's pairs row by row.
        assert np.all(np.diff(cat["row"]) >= 0)
        starts = np.searchsorted(cat["row"], np.arange(rows))
        self.pairs = _Pairs(
            cat["row"],
            cat["occ"],
            cat["cls"],
            cat["key"],
            cat["tau"],
            cat["held"],
            cat["spk"],
            occ["target"],
            occ["log_alpha"],
            occ["theta_b"],
            occ["theta_a"],
            starts,
            rows,
        )
        self.n_rows = rows

    def _pairs(
        self,
        phones: PhoneTimes,
        times: NDArray[np.float64],
        row0: int,
        params: CMParameters,
        speaker: str,
    ) -> dict[str, NDArray]:
        centres, held = phones.centres, held_halfwidths(phones)
        tau = times[:, None] - centres[None, :]
        gap = np.maximum(np.abs(tau) - held[None, :], 0.0)
        near = gap <= MAX_REACH
        near[np.arange(near.shape[0]), np.argmin(gap, axis=1)] = True  # as the model does
        i, j = np.nonzero(near)
        keys = [params.key(s) for s in phones.symbols]
        cls = np.array([self.classes.setdefault(fit_class(k), len(self.classes)) for k in keys])
        for k in keys:
            self.class_keys.setdefault(fit_class(k), set()).add(k)
        key = np.array([self.keys.setdefault(k, len(self.keys)) for k in keys])
        target, log_alpha, theta_b, theta_a = CMParameters.table().arrays(keys)
        occ0 = self._n_occ
        self._n_occ += len(keys)
        return {
            "row": (row0 + i).astype(np.int32),
            "occ": (occ0 + j).astype(np.int32),
            "cls": cls[j].astype(np.int32),
            "key": key[j].astype(np.int32),
            "tau": tau[i, j],
            "held": held[j],
            "spk": np.full(
                i.shape[0], self.speakers.setdefault(speaker, len(self.speakers)), np.int32
            ),
            "target": target,
            "log_alpha": log_alpha,
            "theta_b": theta_b,
            "theta_a": theta_a,
        }
