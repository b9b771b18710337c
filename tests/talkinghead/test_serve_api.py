"""The live service's API end to end: the real ``talkinghead serve`` (simulated bus on a pty,
real dynamixel-sdk, real espeak-ng, uvicorn) driven over HTTP and WebSocket. No sound card
here: the service's audio goes to the WAV sink without a file, and its report says so."""

from __future__ import annotations

import json
import subprocess
import sys
from collections.abc import Iterator
from pathlib import Path

import numpy as np
import pytest
from websockets.sync.client import connect

from controller.config import load_head
from talkinghead import client
from talkinghead.serve.requests import MAX_TEXT_CHARS
from tests.talkinghead.serve_harness import (
    REPORT_KEYS,
    Served,
    get,
    http,
    post,
    serve,
    wait_report,
    wait_until,
)

pytestmark = pytest.mark.slow

JSON = "application/json"


@pytest.fixture(scope="module")
def service() -> Iterator[Served]:
    with serve("--idle", "off") as served:
        yield served


def test_say_queues_and_reports_in_the_say_schema(service: Served) -> None:
    status, answer = post(f"{service.url}/say", {"text": "Dobrý den.", "lang": "cs"})
    assert status == 202 and set(answer) >= {"id"}
    report = wait_report(service.url, answer["id"])
    assert set(report) >= REPORT_KEYS
    assert report["state"] == "done" and report["error"] is None
    assert report["text"] == "Dobrý den."
    assert report["frames"]["sent"] > 10
    assert 0 < report["time_to_first_motion_s"] < 5.0
    assert report["audio_sink"]["kind"] in ("wav", "sounddevice")
    assert [p[0] for p in report["phones"]][:2] != []
    assert report["plan"]["mode"] == "on" and report["plan"]["windows"] >= 1  # serve's default
    assert set(report["fidelity"]["targets_reached"]) >= {"bilabial_closure", "open_vowel"}


def test_utterances_play_in_order(service: Served) -> None:
    ids = [post(f"{service.url}/say", {"text": t})[1]["id"] for t in ("Jedna.", "Dva.", "Tři.")]
    reports = [wait_report(service.url, i) for i in ids]
    assert [r["text"] for r in reports] == ["Jedna.", "Dva.", "Tři."]
    starts = [r["received_s"] + r["time_to_first_motion_s"] for r in reports]
    ends = [s + r["timelines"]["servo_s"] for s, r in zip(starts, reports, strict=True)]
    assert starts[1] >= ends[0] - 0.05 and starts[2] >= ends[1] - 0.05  # one after the other


@pytest.mark.parametrize(
    ("body", "content_type", "status", "named"),
    [
        (b"{not json", "application/json", 400, "not valid JSON"),
        (b"[1, 2]", "application/json", 400, "JSON object"),
        (json.dumps({"text": "x", "speed": 2}).encode(), "application/json", 400, "'speed'"),
        (
            json.dumps({"text": "a" * (MAX_TEXT_CHARS + 1)}).encode(),
            "application/json",
            413,
            "limit",
        ),
        (json.dumps({"text": "Ahoj.", "model": "nope"}).encode(), "application/json", 400, "nope"),
        (
            json.dumps({"text": "Ahoj.", "lang": "xx-none"}).encode(),
            "application/json",
            400,
            "lang",
        ),
        (json.dumps({"text": 5}).encode(), "application/json", 400, "'text' must be a string"),
        (json.dumps({"text": "Ahoj.", "plan": "no"}).encode(), "application/json", 400, "'plan'"),
        (json.dumps({"text": "   "}).encode(), "application/json", 400, "empty"),
        (json.dumps({}).encode(), "application/json", 400, "either 'text' or 'trajectory'"),
        (
            json.dumps({"text": "a", "trajectory": "t\n"}).encode(),
            "application/json",
            400,
            "not both",
        ),
        (json.dumps({"trajectory": "t,x\n0,1\n"}).encode(), "application/json", 400, "lacks"),
        (
            json.dumps(
                {
                    "trajectory": "t,lip_opening,lip_protrusion,upper_lip_raise,jaw_rotation,"
                    "match_score\n0,0,0,0,0,0.9\n"
                }
            ).encode(),
            "application/json",
            400,
            "match_score",
        ),
        (json.dumps({"trajectory": "garbage"}).encode(), "application/json", 400, "trajectory"),
        (b'{"text": "Ahoj."}', "text/plain", 415, "application/json"),
    ],
)
def test_malformed_say_gets_a_named_4xx(
    service: Served, body: bytes, content_type: str, status: int, named: str
) -> None:
    code, answer, _ = http(f"{service.url}/say", "POST", body, {"Content-Type": content_type})
    assert code == status, answer
    assert isinstance(answer, dict) and named in answer["error"]
    assert get(f"{service.url}/status")["state"] in ("idle", "speaking")  # still serving


def test_other_bad_requests(service: Served) -> None:
    code, answer, _ = http(f"{service.url}/utterances/nosuchid")
    assert code == 404 and "nosuchid" in answer["error"]
    code, answer = post(f"{service.url}/stop", {"now": True})
    assert code == 400 and answer["field"] == "now"
    code, answer, _ = http(f"{service.url}/nowhere")
    assert code == 404 and "/nowhere" in answer["error"]
    code, answer, _ = http(f"{service.url}/say")  # GET on a POST route
    assert code == 405


def test_local_bind_refuses_foreign_host_and_origin(service: Served) -> None:
    code, answer, _ = http(f"{service.url}/status", headers={"Host": "evil.example:80"})
    assert code == 400 and "Host" in answer["error"]
    code, answer, _ = http(
        f"{service.url}/say",
        "POST",
        {"text": "Ahoj."},
        headers={"Origin": "http://evil.example"},
    )
    assert code == 403
    host = service.url.removeprefix("http://")
    code, _, _ = http(f"{service.url}/status", headers={"Origin": f"http://{host}"})
    assert code == 200


def test_status_shows_telemetry_of_every_servo(service: Served) -> None:
    # With idle off the service reads the servos every 0.2 s: the first read may be still
    # to come when this runs first (a hang guard, not a timing).
    status = wait_until(
        lambda: (s := get(f"{service.url}/status"))["servos"]["jaw"]["position"] is not None and s,
        60,
        "the first read of the servos",
    )
    assert status["state"] in ("idle", "speaking")
    assert set(status["servos"]) == set(load_head().names)
    jaw = status["servos"]["jaw"]
    assert {"position", "goal", "load", "temperature", "hardware_error"} <= set(jaw)
    assert jaw["position"] is not None and jaw["hardware_error"] == []
    assert status["lost_servos"] == []
    # a loaded machine may make a read time out now and then (and a stall of half a second
    # let a servo's Bus Watchdog expire, found and cleared before the next goal); no worse
    assert set(status["faults"]["counts"]) <= {"timeout", "corrupt", "rx_fail", "bus_watchdog"}
    assert {"rate", "accel", "range", "nonfinite"} <= set(status["clamps"])


def test_live_streams_frames_at_the_servo_rate(service: Served) -> None:
    ws_url = service.url.replace("http://", "ws://") + "/live"
    with connect(ws_url, open_timeout=10) as ws:
        hello = json.loads(ws.recv(timeout=10))
        assert hello["type"] == "hello" and hello["rate_hz"] == 50.0
        job = post(f"{service.url}/say", {"text": "Máma mele maso."})[1]["id"]
        frames = []
        while True:  # until the service says the utterance is over
            msg = json.loads(ws.recv(timeout=20))
            if msg["type"] == "frame" and msg["id"] == job:
                frames.append(msg)
            if msg["type"] == "utterance" and msg["id"] == job:
                break
    report = wait_report(service.url, job)
    assert len(frames) == report["frames"]["sent"] > 20  # every frame reached the client
    ts = [f["t"] for f in frames]
    steps = np.diff(ts) / 0.02  # on the 50 Hz grid (a frame the CPU could not make is skipped)
    assert np.allclose(steps, np.rint(steps), atol=1e-3) and np.median(steps) == pytest.approx(1)
    phones = {f["phone"] for f in frames} - {None}
    assert phones & {"m", "a", "aː", "ˈm", "ˈa"}
    last = frames[-1]
    assert set(last["commanded"]) >= {"lip_opening", "jaw_rotation", "blink"}
    assert set(last["measured"]) == set(last["commanded"])
    assert set(last["servos"]) == set(hello["servos"])


def test_python_client_and_say_server(service: Served, tmp_path: Path) -> None:
    report = client.say(service.url, "Ahoj.")
    assert report["state"] == "done" and report["frames"]["sent"] > 0
    with pytest.raises(client.ServiceError) as err:
        client.say(service.url, "Ahoj.", model="nope")
    assert err.value.status == 400
    out = tmp_path / "report.json"
    proc = subprocess.run(
        [
            sys.executable,
            "-m",
            "talkinghead",
            "say",
            "Nazdar.",
            "--server",
            service.url,
            "--report",
            str(out),
        ],
        capture_output=True,
        text=True,
        timeout=120,
    )
    assert proc.returncode == 0, proc.stderr
    summary = json.loads(proc.stdout.strip().splitlines()[-1])
    assert summary["ended"] == "done" and summary["frames_sent"] > 0
    assert json.loads(out.read_text())["text"] == "Nazdar."
    assert json.loads(out.read_text())["plan"]["mode"] == "on"  # the service's default
    # say --server --plan off reaches the service: that utterance is not planned
    proc = subprocess.run(
        [
            *(sys.executable, "-m", "talkinghead", "say", "Nazdar.", "--server", service.url),
            *("--plan", "off", "--report", str(out)),
        ],
        capture_output=True,
        text=True,
        timeout=120,
    )
    assert proc.returncode == 0, proc.stderr
    assert json.loads(out.read_text())["plan"]["mode"] == "off"
    bad = subprocess.run(
        [sys.executable, "-m", "talkinghead", "say", "x", "--server", service.url, "--lang", "zz"],
        capture_output=True,
        text=True,
        timeout=60,
    )
    assert bad.returncode == 2 and "lang" in bad.stderr and "Traceback" not in bad.stderr


def test_say_server_that_is_not_there() -> None:
    proc = subprocess.run(
        [sys.executable, "-m", "talkinghead", "say", "x", "--server", "http://127.0.0.1:9"],
        capture_output=True,
        text=True,
        timeout=60,
    )
    assert proc.returncode == 1 and "cannot reach" in proc.stderr
    assert "Traceback" not in proc.stderr


TOKEN = "s3cret-token"


@pytest.fixture(scope="module")
def guarded() -> Iterator[Served]:
    with serve("--idle", "off", "--host", "0.0.0.0", env={"TALKINGHEAD_TOKEN": TOKEN}) as served:
        yield served


def test_non_local_bind_needs_a_token() -> None:
    proc = subprocess.run(
        [sys.executable, "-m", "talkinghead", "serve", "--host", "0.0.0.0", "--port", "0"],
        capture_output=True,
        text=True,
        timeout=60,
        env={k: v for k, v in __import__("os").environ.items() if k != "TALKINGHEAD_TOKEN"},
    )
    assert proc.returncode == 2 and "token" in proc.stderr and "Traceback" not in proc.stderr


@pytest.mark.parametrize(
    ("method", "path"),
    [
        ("GET", "/"),
        ("GET", "/status"),
        ("GET", "/utterances/abc"),
        ("GET", "/head.glb"),
        ("GET", "/static/twin.js"),
        ("POST", "/say"),
        ("POST", "/stop"),
        ("GET", "/nowhere"),
    ],
)
def test_every_request_without_the_token_is_401(guarded: Served, method: str, path: str) -> None:
    url = guarded.url  # a wildcard bind prints its loopback URL
    body = {"text": "Ahoj."} if method == "POST" else None
    for headers in ({}, {"Authorization": "Bearer wrong"}):
        code, answer, got = http(url + path, method, body, headers)
        assert code == 401, (path, answer)
        assert "token" in answer["error"] and got.get("www-authenticate") == "Bearer"


def test_the_token_opens_every_way(guarded: Served) -> None:
    url = guarded.url
    code, _, _ = http(f"{url}/status", headers={"Authorization": f"Bearer {TOKEN}"})
    assert code == 200
    code, _, got = http(f"{url}/?token={TOKEN}")
    assert code == 200 and "talkinghead_token=" in got.get("set-cookie", "")
    code, _, _ = http(f"{url}/static/twin.js", headers={"Cookie": f"talkinghead_token={TOKEN}"})
    assert code == 200
    report = client.say(url, "Ahoj.", token=TOKEN)
    assert report["state"] == "done"


def test_live_without_the_token_is_refused(guarded: Served) -> None:
    from websockets.exceptions import InvalidStatus

    ws_url = guarded.url.replace("http://", "ws://") + "/live"
    with pytest.raises(InvalidStatus) as err, connect(ws_url, open_timeout=10):
        pass
    assert err.value.response.status_code == 401
    with connect(f"{ws_url}?token={TOKEN}", open_timeout=10) as ws:
        assert json.loads(ws.recv(timeout=10))["type"] == "hello"


@pytest.mark.parametrize(
    ("args", "code", "named"),
    [
        (["--bus", "/dev/no-such-adapter"], 1, "did not come up"),
        (["--head", "/no/such/head.toml"], 2, "head.toml"),
        (["--port", "70000"], 2, "--port"),
        (["--model", "cart"], 2, "NAME=PATH"),
    ],
)
def test_serve_that_cannot_start_says_why_in_one_line(
    args: list[str], code: int, named: str
) -> None:
    proc = subprocess.run(
        [sys.executable, "-m", "talkinghead", "serve", "--port", "0", *args],
        capture_output=True,
        text=True,
        timeout=120,
    )
    assert proc.returncode == code, proc.stderr
    assert named in proc.stderr and "Traceback" not in proc.stderr
    assert proc.stdout == ""  # no URL: it never listened
