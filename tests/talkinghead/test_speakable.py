"""One speakability rule for ``say`` and ``POST /say`` (``validate.check_text``): refused up
front, never accepted and then failed. Real espeak-ng (its transcription, and synthesis to
check the duration estimate)."""

from __future__ import annotations

import os
import re
import subprocess
import sys

import pytest

from synthesis.frontend.espeak import EspeakBackend
from talkinghead.validate import SPOKEN_S_PER_BREAK, SPOKEN_S_PER_PHONE, check_text, read_text

NOTHING = ["😀😀", "...", "\u200b\u200b", "!!!", "١٢٣", "\u200b😀 ... !"]


@pytest.mark.parametrize("text", NOTHING)
def test_nothing_speakable_is_refused(text: str) -> None:
    with pytest.raises(ValueError, match="nothing speakable"):
        check_text(text, "TEXT", "cs")


@pytest.mark.parametrize(
    ("text", "named"),
    [
        ("P\udcf8\udcedli\udcb9", "byte 0xf8 at character 1"),  # Latin-2 bytes in argv
        ("Ahoj \ud800.", "lone surrogate U+D800 at character 5"),  # a broken JSON escape
    ],
)
def test_text_that_is_not_unicode_is_refused_naming_where(text: str, named: str) -> None:
    with pytest.raises(ValueError, match=re.escape(named)):
        check_text(text, "TEXT", "cs")


def test_a_voice_whose_phones_the_inventory_lacks_is_refused_naming_the_phone() -> None:
    with pytest.raises(ValueError, match="phone '.yː', which the phone inventory"):
        check_text("Über alles.", "TEXT", "de")


@pytest.mark.parametrize("text", ["Ahoj.", "Programuji v C++.", "Ahoj. ١٢٣.", "x\u0301"])
def test_speakable_text_passes(text: str) -> None:
    reading = check_text(text, "TEXT", "cs")
    assert reading is not None and reading.phones > 0 and reading.unknown is None


@pytest.mark.parametrize("arg", ["١٢٣".encode(), "Příliš".encode("iso-8859-2")])
def test_say_refuses_with_the_same_rule(arg: bytes) -> None:
    proc = subprocess.run(
        [sys.executable.encode(), b"-m", b"talkinghead", b"say", arg],
        capture_output=True,
        timeout=120,
    )
    stderr = proc.stderr.decode("utf-8", "replace")
    assert proc.returncode == 2, stderr
    with pytest.raises(ValueError) as err:  # argv as Python decodes it
        check_text(os.fsdecode(arg), "TEXT", "cs")
    assert str(err.value) in stderr and "Traceback" not in stderr


@pytest.mark.parametrize(
    "text",
    [
        "Dobrý den, jak se máte? Dnes je hezky.",
        "V roce 1989 padl režim; bylo to 17. listopadu.",
        "Telefon 777 123 456, prosím.",
        "Příliš žluťoučký kůň úpěl ďábelské ódy.",
    ],
)
def test_the_spoken_time_estimate_is_within_its_stated_spread(text: str) -> None:
    raw = EspeakBackend().synthesize(text, "cs")
    actual = raw.audio.shape[0] / raw.sample_rate
    reading = read_text(text, "cs")
    estimate = SPOKEN_S_PER_PHONE * reading.phones + SPOKEN_S_PER_BREAK * reading.breaks
    assert estimate == pytest.approx(reading.spoken_s)
    assert 0.65 <= actual / reading.spoken_s <= 1.25, (actual, reading)
