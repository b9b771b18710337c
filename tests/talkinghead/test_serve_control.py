"""``WS /control`` on the live service: a client's parameter frames drive the head through the
same limiter as speech, take over from idle and hand back to it without a jump; speech has
priority; bad messages get an error and keep the connection; the token and Origin rules are
/live's; the page's sliders use it (in a real headless Chromium).

As in test_serve_motion, the simulator runs in the test process on a real pty and records
every Goal Position its servos receive (device side, the machine's monotonic clock); the
real ``talkinghead serve`` in a subprocess drives it with dynamixel-sdk over that pty.
"""

from __future__ import annotations

import contextlib
import json
import threading
import time
from collections.abc import Iterator
from pathlib import Path
from typing import Any

import numpy as np
import pytest
from websockets.exceptions import InvalidStatus
from websockets.sync.client import ClientConnection, connect
from websockets.typing import Origin

from controller.config import load_head
from controller.follow import EASE_S, RETURN_S
from synthesis.idle import IdleMotion
from talkinghead.serve.control import (
    CONTROL_RANGES,
    MAX_MESSAGE_BYTES,
    TIMEOUT_S,
    ControlSource,
    ControlTimeline,
    parse_frame,
)
from talkinghead.serve.live import NAMES
from tests.harness.serve import (
    frames,
    frames_spanned,
    get,
    http,
    post,
    recording_sim,
    serve,
    wait_report,
    wait_until,
    wobble_csv,
)
from tests.talkinghead.test_serve_motion import assert_rate_limited

try:  # the page's Chromium harness (its module skips where Debian's chromium is missing)
    from tests.talkinghead.test_serve_browser import Page, browser
except pytest.skip.Exception as exc:  # only the slider test needs it
    _why = str(exc)
    Page = Any  # type: ignore[misc,assignment]

    @pytest.fixture
    def browser() -> Any:
        pytest.skip(_why)


pytestmark = pytest.mark.slow

HEAD = load_head()
PERIOD = HEAD.bus.period
LIP = [s.name for s in HEAD.servos].index("lower_lip")  # lip_opening's servo (weight 1)
VMAX = np.array([s.velocity_limit for s in HEAD.servos])
MID, AMP, FREQ, RATE = 0.4, 0.3, 1.0, 50.0  # the sine a client streams on lip_opening


def ws_url(url: str, path: str) -> str:
    return url.replace("http://", "ws://", 1) + path


def hello(ws: ClientConnection) -> dict[str, Any]:
    msg = json.loads(ws.recv(timeout=10))
    assert msg["type"] == "hello", msg
    return dict(msg)


def step_bound(times: np.ndarray, i: int) -> np.ndarray:
    """The limiter's bound on the step into row ``i`` (n_servos,): one frame's worth, or the
    frames that step spans (a skipped frame)."""
    return VMAX * PERIOD * frames_spanned(times[i - 1 : i + 1], PERIOD)[0] + 1.0


@contextlib.contextmanager
def controlled() -> Iterator[tuple[Any, Any, list[dict[str, Any]], ClientConnection]]:
    """The service (idle on) on a recording simulator, its ``/live`` frames and one
    ``/control`` client past its hello: (service, recorder, frames, socket)."""
    with (
        recording_sim() as (server, rec),
        serve("--bus", server.path, "--idle", "on") as svc,
        live_frames(svc.url) as live,
        connect(ws_url(svc.url, "/control"), open_timeout=20) as ws,
    ):
        info = hello(ws)
        assert info["names"] == list(CONTROL_RANGES) and info["priority"] == "speech"
        yield svc, rec, live, ws


@contextlib.contextmanager
def live_frames(url: str) -> Iterator[list[dict[str, Any]]]:
    """Every ``/live`` frame while the block runs, in order, with its arrival time."""
    got: list[dict[str, Any]] = []
    done = threading.Event()

    def read() -> None:
        with connect(ws_url(url, "/live"), open_timeout=20) as ws:
            ready.set()
            while not done.is_set():
                with contextlib.suppress(TimeoutError):
                    msg = json.loads(ws.recv(timeout=0.2))
                    if msg["type"] == "frame":
                        got.append({**msg, "arrived": time.monotonic()})

    ready = threading.Event()
    reader = threading.Thread(target=read, daemon=True)
    reader.start()
    assert ready.wait(20)
    try:
        yield got
    finally:
        done.set()
        reader.join(10)


def sine(t: np.ndarray) -> np.ndarray:
    return MID + AMP * np.sin(2 * np.pi * FREQ * t)


def stream_sine(ws: ClientConnection, seconds: float) -> tuple[np.ndarray, np.ndarray]:
    """Send lip_opening = the sine at each send's own time, at ``RATE`` Hz for ``seconds``:
    the monotonic times sent (n,) and the values (n,)."""
    start = time.monotonic()
    sent: list[tuple[float, float]] = []
    k = 0
    while True:
        due = start + k / RATE
        time.sleep(max(0.0, due - time.monotonic()))
        now = time.monotonic()
        if now - start > seconds:
            break
        v = float(sine(np.array([now - start]))[0])
        ws.send(json.dumps({"t": now - start, "params": {"lip_opening": round(v, 6)}}))
        sent.append((now, v))
        k += 1
    arr = np.array(sent)
    return arr[:, 0], arr[:, 1]


def best_lag_r(t_goal: np.ndarray, goal: np.ndarray, t0: float) -> tuple[float, float]:
    """The largest correlation of ``goal`` at ``t_goal`` with the sine delayed by a lag in
    [0, 0.3] s (10 ms steps), and that lag."""
    best = (-1.0, 0.0)
    for lag in np.arange(0.0, 0.3001, 0.01):
        r = float(np.corrcoef(goal, sine(t_goal - t0 - lag))[0, 1])
        best = max(best, (r, float(lag)))
    return best


def test_the_control_timeline_starts_and_ends_on_idle_and_holds_what_was_set() -> None:
    # A fake clock: the service clock at 100 s, the epoch 0, timeline t = service time.
    now = [100.0]
    source = ControlSource(lambda: now[0], epoch=0.0)
    tl = ControlTimeline(source.follow, IdleMotion(HEAD.idle, NAMES), idle_on=True,
                         since=100.0, breathing_since=90.0)  # fmt: skip

    def frame(t: float) -> np.ndarray:  # one servo frame's query, then the frame is out
        values = tl.at(t)
        source.follow.frame_sent()
        return values

    def idle(t: float) -> np.ndarray:
        return tl.base(np.array([t]))[0]

    client = source.connect()
    source.receive(client, parse_frame('{"params": {"lip_opening": 0.5, "gaze_x": 0.3}}'))
    assert source.streaming()
    assert np.array_equal(frame(100.0), idle(100.0))  # take-over: exactly idle's command
    held = frame(100.45)  # past the blends, within the timeout
    assert held[0] == pytest.approx(0.5) and held[5] == pytest.approx(0.3)
    others = [i for i in range(len(NAMES)) if i not in (0, 5)]
    assert np.allclose(held[others], idle(100.45)[others])  # the rest is idle's (breathing)
    now[0] = 100.0 + TIMEOUT_S + 0.01
    assert not source.streaming()
    easing = frame(100.0 + TIMEOUT_S + EASE_S / 2)
    assert 0.0 < easing[0] < 0.5 and tl.weight > 0  # on the way back
    t_end = 100.0 + TIMEOUT_S + EASE_S + 0.01
    assert np.allclose(frame(t_end), idle(t_end)) and tl.weight == 0.0  # back on idle
    source.handed_back()
    assert source.status()["controlled"] == []


def test_a_sine_on_lip_opening_is_followed_through_the_limiter_and_handed_back() -> None:
    with controlled() as (svc, rec, live, ws):
        time.sleep(1.0)  # idle runs
        assert get(f"{svc.url}/status")["control"]["active"] is False
        t_sent, _ = stream_sine(ws, 2.0)
        status = get(f"{svc.url}/status")
        time.sleep(TIMEOUT_S + 1.2)  # the timeout, then the ease back to idle
        after = get(f"{svc.url}/status")
    begin, end = t_sent[0], t_sent[-1]
    times, goals = frames(rec, begin - 0.5, end + TIMEOUT_S + 1.0)
    assert_rate_limited(times, goals)
    # The control was on while the client streamed, off once it stopped.
    assert status["state"] == "control" and status["control"]["active"] is True
    assert status["control"]["clients"] == 1 and status["control"]["controlled"] == ["lip_opening"]
    assert status["control"]["frames"] >= len(t_sent) - 2  # the last ones may be in flight
    assert 0 <= status["control"]["last_frame_age_s"] < TIMEOUT_S
    assert after["state"] == "idle" and after["control"]["active"] is False
    assert after["control"]["frames"] == len(t_sent) and after["control"]["refused"] == 0
    # The lip servo follows the sine: past the take-over's blend, r after the lag.
    follow = (times >= begin + 0.4) & (times <= end)
    r, lag = best_lag_r(times[follow], goals[follow, LIP], begin)
    print(f"sine on lip_opening: r = {r:.4f} at lag {lag:.2f} s")
    assert r >= 0.9 and lag <= 0.2, (r, lag)
    # No jump at take-over or hand-back: on /live the first control frame is what idle
    # commanded (lips closed: idle never opens them), and so is the last; their goals move
    # at most one frame's limiter bound from the goals before.
    states = [f["state"] for f in live]
    first = states.index("control")
    last = len(states) - 1 - states[::-1].index("control")
    assert set(states[:first]) == {"idle"} and set(states[last + 1 :]) == {"idle"}
    assert states[first : last + 1].count("control") == last + 1 - first  # one episode
    lips = np.array([f["commanded"]["lip_opening"] for f in live])
    assert lips[first - 1] == 0.0 and lips[first] <= 0.01, lips[first - 1 : first + 3]
    assert lips[last] <= 0.01 and lips[last + 1] == 0.0, lips[last - 2 : last + 2]
    assert lips[first:last].max() >= MID + 0.8 * AMP  # it did follow in between
    # The commanded steps (before the limiter) are smooth. Bound per step over its gap dt:
    # the take-over blends (the follow's and the episode's, two smoothsteps from the same
    # start: their product's slope peaks at 1.98 / RETURN_S) over the farthest the sine is
    # from idle's 0 (MID + AMP), plus the sine's own slope (2 pi f AMP), plus one sample's
    # step (a frame may see two new samples when the client's send was late).
    gaps = np.diff([f["t"] for f in live[first : last + 1]])
    slope = 1.98 / RETURN_S * (MID + AMP) + 2 * np.pi * FREQ * AMP
    steps = np.abs(np.diff(lips[first : last + 1]))
    assert np.all(steps <= slope * gaps + 2 * np.pi * FREQ * AMP / RATE), steps.max()
    taken = int(np.searchsorted(times, begin))  # the first goal after the first frame sent
    handed = int(np.searchsorted(times, end + TIMEOUT_S))  # the first after the timeout
    for i in (taken, handed):
        assert np.all(np.abs(goals[i] - goals[i - 1]) <= step_bound(times, i)), i
    rest = HEAD.servos[LIP].neutral
    assert abs(goals[-1, LIP] - rest) <= 0.6 * HEAD.idle.jaw * 512 + 2  # back on idle


def test_speech_has_priority_and_control_resumes_after_it() -> None:
    with controlled() as (svc, rec, live, ws):
        stop = threading.Event()

        def hold_open() -> None:
            while not stop.is_set():
                ws.send(json.dumps({"params": {"lip_opening": 0.8}}))
                time.sleep(0.04)

        sender = threading.Thread(target=hold_open, daemon=True)
        sender.start()
        begin = time.monotonic()
        try:
            wait_until(lambda: get(f"{svc.url}/status")["state"] == "control", 10, "control")
            job = post(f"{svc.url}/say", {"trajectory": wobble_csv(1.5)})[1]["id"]
            speaking = wait_until(
                lambda: (s := get(f"{svc.url}/status"))["state"] == "speaking" and s, 30, "speech"
            )
            assert wait_report(svc.url, job)["state"] == "done"
            wait_until(lambda: get(f"{svc.url}/status")["state"] == "control", 10, "resumed")
            time.sleep(0.5)
        finally:
            stop.set()
            sender.join(5)
        end = time.monotonic()
        wait_until(lambda: get(f"{svc.url}/status")["state"] == "idle", 10, "handed back")
    # while speaking the client still streams, the service keeps its frames and plays speech
    assert speaking["control"]["streaming"] is True and speaking["control"]["active"] is False
    states = [f["state"] for f in live]
    runs = [s for i, s in enumerate(states) if i == 0 or s != states[i - 1]]
    assert runs[-4:] == ["control", "speaking", "control", "idle"], runs
    times, goals = frames(rec, begin - 0.5, end + 2.0)
    assert_rate_limited(times, goals)  # every hand-over through the limiter


def test_bad_messages_get_an_error_and_keep_the_connection() -> None:
    bad: list[tuple[str | bytes, str | None, str | None]] = [
        ("not json", "not JSON", None),
        ("[1, 2]", "JSON object", None),
        ('{"params": {"lip_openin": 0.4}}', "unknown parameter 'lip_openin'", "params.lip_openin"),
        ('{"params": {"lip_opening": NaN}}', "NaN", None),
        ('{"params": {"lip_opening": 1e999}}', "finite", "params.lip_opening"),
        ('{"params": {"lip_opening": 1.5}}', "outside [0, 1]", "params.lip_opening"),
        ('{"params": {"gaze_x": -1.01}}', "outside [-1, 1]", "params.gaze_x"),
        ('{"params": {"blink": "shut"}}', "must be a number", "params.blink"),
        ('{"params": {}}', "non-empty", "params"),
        ('{"param": {"blink": 1}}', "unknown field 'param'", "param"),
        ('{"t": "now", "params": {"blink": 1}}', "t must be a number", "t"),
        ('{"t": 5, "params": {"blink": 1}}', None, None),  # fine
        ('{"t": 4, "params": {"blink": 1}}', "t went backwards", "t"),
        ('{"params": {"blink": 0.5}, "pad": "' + "x" * MAX_MESSAGE_BYTES + '"}', "bytes", None),
        (b'{"params": {"blink": 0.5}}', "binary", None),
    ]
    with serve("--idle", "off") as svc:
        with connect(ws_url(svc.url, "/control"), open_timeout=20) as ws:
            hello(ws)
            for message, error, field in bad:
                ws.send(message)
                if error is None:
                    continue
                reply = json.loads(ws.recv(timeout=10))
                assert reply["type"] == "error" and error in reply["error"], (message, reply)
                assert reply["field"] == field, (message, reply)
            # still open, and a good frame still drives the head
            ws.send(json.dumps({"params": {"jaw_rotation": 0.5}}))
            status = wait_until(
                lambda: (s := get(f"{svc.url}/status"))["state"] == "control" and s, 10, "control"
            )
            assert set(status["control"]["controlled"]) == {"blink", "jaw_rotation"}
        refused = sum(1 for _, error, _ in bad if error is not None)
        assert status["control"]["refused"] == refused and status["control"]["frames"] == 2
        # the last client gone: handed back at once (no timeout needed), nothing set
        after = wait_until(
            lambda: (s := get(f"{svc.url}/status"))["state"] == "idle" and s, 10, "idle"
        )
        assert after["control"]["clients"] == 0 and after["control"]["controlled"] == []
        # the same rules as /live: another site's page may not drive the head
        with pytest.raises(InvalidStatus) as refused_origin:
            connect(ws_url(svc.url, "/control"), origin=Origin("http://evil.example"),
                    open_timeout=20)  # fmt: skip
        assert refused_origin.value.response.status_code == 403


def test_control_needs_the_token_where_the_service_has_one() -> None:
    token = "control-test-token"
    env = {"TALKINGHEAD_TOKEN": token}
    with serve("--idle", "off", "--host", "0.0.0.0", env=env) as svc:
        url = ws_url(svc.url, "/control")
        with pytest.raises(InvalidStatus) as err, connect(url, open_timeout=20):
            pass
        assert err.value.response.status_code == 401
        with connect(f"{url}?token={token}", open_timeout=20) as ws:
            hello(ws)
            ws.send(json.dumps({"params": {"blink": 1.0}}))

            def controlled_now() -> bool:
                answer = http(f"{svc.url}/status?token={token}")[1]
                return isinstance(answer, dict) and answer["state"] == "control"

            wait_until(controlled_now, 10, "control with the token")


def drag(page: Page, kind: str, x: float, y: float) -> None:
    """One real mouse event (left button) at (x, y) CSS pixels."""
    page.call(
        "Input.dispatchMouseEvent", type=kind, x=x, y=y, button="left", buttons=1, clickCount=1
    )


def test_the_pages_sliders_drive_the_servos_in_headless_chromium(
    browser: Any, tmp_path: Path
) -> None:
    rest = HEAD.servos[LIP].neutral
    with (
        recording_sim() as (server, rec),
        serve("--bus", server.path, "--idle", "off") as svc,
    ):
        page = browser(f"{svc.url}/?view=both")
        wait_until(lambda: page.js("window.twin && window.twin.ready"), 120, "the head to load")
        wait_until(lambda: page.js("window.twin.control.hello !== null"), 30, "/control's hello")
        names = page.js("[...document.querySelectorAll('#sliders input')].map(e => e.id)")
        assert names == [f"slider-{n}" for n in CONTROL_RANGES]  # one per column
        box = json.loads(
            page.js(
                "(() => { const e = document.getElementById('slider-lip_opening');"
                " e.scrollIntoView(); return JSON.stringify(e.getBoundingClientRect()); })()"
            )
        )
        y = box["y"] + box["height"] / 2
        x0, x1 = box["x"] + 2, box["x"] + 0.85 * box["width"]
        before = time.monotonic()
        drag(page, "mousePressed", x0, y)  # a real drag: press, move right, hold
        for i in range(1, 11):
            drag(page, "mouseMoved", x0 + (x1 - x0) * i / 10, y)
            time.sleep(0.03)
        held = float(page.js("Number(document.getElementById('slider-lip_opening').value)"))
        assert held >= 0.6, held
        servo = HEAD.servos[LIP]

        def lip_goals() -> list[np.ndarray]:  # non-empty (truthy) once the goal has followed
            g = rec.series(servo.id, before)[1]
            return [g] if g.size and g.max() >= rest + 0.9 * held * (servo.max - rest) else []

        opened = wait_until(lip_goals, 10, "the lip servo's goal to follow the slider")[0]
        for i in range(10):  # held still: the page re-sends, the control stays on
            drag(page, "mouseMoved", x1 + (i % 2), y)
            time.sleep(0.1)
        status = get(f"{svc.url}/status")
        assert status["state"] == "control", status["state"]
        assert status["control"]["controlled"] == ["lip_opening"]
        from PIL import Image

        shot = page.screenshot()
        Image.fromarray(shot.astype(np.uint8)).save(tmp_path / "sliders_held.png")
        Image.fromarray(shot.astype(np.uint8)).save("/tmp/wscontrol_sliders_held.png")
        released = time.monotonic()
        drag(page, "mouseReleased", x1, y)
        after = wait_until(
            lambda: (s := get(f"{svc.url}/status"))["state"] == "idle" and s, 10, "handed back"
        )
        sent = page.js("window.twin.control.sent")
        errors = page.js("window.twin.control.errors")
        time.sleep(0.5)
        _, back = rec.series(HEAD.servos[LIP].id, released)
    assert errors == [] and sent >= 10, (errors, sent)
    assert after["control"]["frames"] == sent + 1  # every frame sent, and the release
    assert opened.max() <= HEAD.servos[LIP].max  # within range
    assert back.max() <= HEAD.servos[LIP].max and abs(back[-1] - rest) <= 1.0  # back at rest
    assert back.size >= 10  # eased there over frames, not one jump
