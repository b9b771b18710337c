"""Haskins (HPRC) MVIEW ``.mat`` recordings: EMA sensors, audio and ARPAbet phones in one file.

An MVIEW file holds one MATLAB struct array named after the recording. Each element has
``NAME``, ``SRATE`` and ``SIGNAL``; the ``AUDIO`` element (44.1 kHz) also carries ``PHONES``
(``LABEL`` ARPAbet with stress digits, ``OFFS`` [start end] seconds). Sensor elements (UL, LL,
JAW, TT, TB, TR ...) have ``SIGNAL`` of shape (n, 6): x, y, z in mm (x anterior, z vertical)
and three angles, at 100 Hz.

The parameters: lip aperture = |UL - LL| in 3D, protrusion = mean x of UL and LL, upper lip
raise = UL z, jaw = lowering of JAW z; the x and z directions are checked against anatomy.
"""

from __future__ import annotations

from pathlib import Path
from typing import Any

import numpy as np

from synthesis.corpora.base import Recording, fill_gaps, lip_parameters, speaker_of
from synthesis.corpora.labels import labelled_phones
from synthesis.types import PARAMETERS, Phone, Trajectory, Utterance

SENSORS_NEEDED = ("UL", "LL", "JAW")
TONGUE_BACK = ("TR", "TD", "TB")


def _elements(path: Path) -> dict[str, Any]:
    from scipy.io import loadmat
    from scipy.io.matlab import MatReadError

    try:
        mat = loadmat(str(path), squeeze_me=True, struct_as_record=False)
    except (OSError, ValueError, NotImplementedError, MatReadError) as exc:
        raise ValueError(f"Haskins file {path} cannot be read as a MATLAB file: {exc}") from None
    arrays = [v for k, v in mat.items() if not k.startswith("__")]
    if len(arrays) != 1:
        raise ValueError(
            f"Haskins file {path}: expected one MVIEW struct array, found {len(arrays)}"
        )
    out = {}
    for element in np.atleast_1d(arrays[0]):
        name = getattr(element, "NAME", None)
        if isinstance(name, str):
            out[name.upper()] = element
    return out


def load_haskins(path: str | Path, alphabet: str = "auto") -> tuple[list[Recording], list[str]]:
    """One raw (unnormalized, mm) recording from an MVIEW ``.mat`` file, and load notes."""
    from synthesis.frontend.audio import phone_energy

    p = Path(path)
    elements = _elements(p)
    missing = [s for s in (*SENSORS_NEEDED, "AUDIO") if s not in elements]
    if missing:
        raise ValueError(
            f"Haskins file {p} lacks {missing}; it has {sorted(elements)} (needs UL, LL, JAW "
            f"sensors and AUDIO with PHONES)"
        )
    audio_el = elements["AUDIO"]
    audio = np.asarray(audio_el.SIGNAL, dtype=np.float32).reshape(-1)
    rate = round(float(audio_el.SRATE))
    labels = np.atleast_1d(getattr(audio_el, "PHONES", np.array([])))
    if labels.size == 0:
        raise ValueError(f"Haskins file {p}: AUDIO has no PHONES labels")
    raw_phones = [
        Phone(str(lab.LABEL).strip() or "sil", float(lab.OFFS[0]), float(lab.OFFS[1]))
        for lab in labels
    ]
    audio_end = audio.shape[0] / rate
    if raw_phones[-1].end < audio_end - 1e-6:  # unlabelled audio after the last label
        raw_phones.append(Phone("sil", raw_phones[-1].end, audio_end))
    phones = labelled_phones(raw_phones, f"Haskins file {p}", alphabet)
    if phones[-1].end > audio_end + 1e-6:
        audio = np.pad(audio, (0, int(np.ceil(phones[-1].end * rate)) - audio.shape[0]))
    back_name = next((s for s in TONGUE_BACK if s in elements), None)
    if back_name is None:
        raise ValueError(f"Haskins file {p}: no tongue sensor ({TONGUE_BACK}) to orient the axes")
    sig = {
        s: np.asarray(elements[s].SIGNAL, dtype=np.float64)[:, :3]
        for s in (*SENSORS_NEEDED, back_name)
    }
    n = min(v.shape[0] for v in sig.values())
    raw = lip_parameters(sig["UL"][:n], sig["LL"][:n], sig["JAW"][:n], sig[back_name][:n], 0, 2)
    srate = float(elements["UL"].SRATE)
    times, values, note = fill_gaps(np.arange(n) / srate, raw, f"Haskins file {p}")
    utt = Utterance(
        text=str(getattr(audio_el, "SENTENCE", "")) or p.stem,
        language="en",
        phones=phones,
        audio=audio,
        sample_rate=rate,
        energy=phone_energy(audio, phones, rate),
    )
    rec = Recording(p.stem, speaker_of(p), utt, Trajectory(times, values, PARAMETERS), p, "mm")
    return [rec], [note] if note else []
