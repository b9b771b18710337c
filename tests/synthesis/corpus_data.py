"""Where the shared real articulation samples are (``../shared/corpus-samples/`` and
``corpus-extra/``, or where ``TALKINGHEAD_CORPUS_SAMPLES`` / ``_EXTRA`` point), and the marks
that skip a test cleanly where they are absent."""

from __future__ import annotations

import os
from pathlib import Path

import pytest

SAMPLES = Path(
    os.environ.get(
        "TALKINGHEAD_CORPUS_SAMPLES",
        Path(__file__).resolve().parents[3] / "shared" / "corpus-samples",
    )
)
HASKINS = SAMPLES / "F01_B01_S01_R01_N.mat"
XRMB = SAMPLES / "jw11_tp005.txy"
needs_samples = pytest.mark.skipif(
    not (HASKINS.is_file() and XRMB.is_file()), reason=f"shared corpus samples not in {SAMPLES}"
)

EXTRA = Path(
    os.environ.get(
        "TALKINGHEAD_CORPUS_EXTRA", Path(__file__).resolve().parents[3] / "shared" / "corpus-extra"
    )
)
JW12 = EXTRA / "jw12_vowel_midpoints.csv"
needs_extra = pytest.mark.skipif(
    not (JW12.is_file() and (EXTRA / "F01_B01_S01_R01_F.mat").is_file()),
    reason=f"shared corpus extras not in {EXTRA}",
)
