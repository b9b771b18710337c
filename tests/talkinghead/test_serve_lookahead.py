"""The service with the bounded synthesis look-ahead: a long utterance's producer stays a few
sentences ahead of its playback, so a barge-in must stop it too, or it would go on
synthesizing the rest of its text at speaking pace and hold up every later utterance.
Real ``talkinghead serve`` in a subprocess against the simulator on a pty."""

from __future__ import annotations

import time

import pytest

from tests.harness.serve import get, post, recording_sim, serve, wait_report, wait_until

pytestmark = pytest.mark.slow

LONG = " ".join(f"Tohle je dlouhá věta číslo {i}, nedořekne se." for i in range(1, 20))
"""Nineteen sentences (under the service's 1000 characters), some 50 s of speech: far more
than the look-ahead."""


def test_after_barge_in_on_a_long_text_the_next_utterance_speaks_at_once() -> None:
    with recording_sim() as (server, _rec), serve("--bus", server.path, "--idle", "off") as svc:
        long_id = post(f"{svc.url}/say", {"text": LONG})[1]["id"]
        queued = post(f"{svc.url}/say", {"text": LONG})[1]["id"]
        wait_until(lambda: get(f"{svc.url}/status")["current"] == long_id, 60, "speaking")
        time.sleep(1.0)
        assert post(f"{svc.url}/stop")[0] == 200
        assert wait_report(svc.url, long_id)["state"] == "stopped"
        assert wait_report(svc.url, queued)["state"] == "cancelled"
        t_asked = time.monotonic()
        next_id = post(f"{svc.url}/say", {"text": "Ahoj."})[1]["id"]
        report = wait_report(svc.url, next_id, timeout=60.0)
        waited = time.monotonic() - t_asked
    assert report["state"] == "done"
    # "Ahoj." lasts under a second; the stopped producer would have held it ~40 s
    assert waited < 15.0, waited
