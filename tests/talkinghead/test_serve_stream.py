"""Streamed text (``POST /say`` with ``stream``), ``words_spoken`` and ``word`` events on
``WS /live`` (issue #22 items 5 and 6).

The units (the text source, its boundaries, the request checks, the stream registry, the
word cursor, espeak-ng's word times) run in this process. The end-to-end tests drive the
real ``talkinghead serve`` (simulated bus on a pty, real dynamixel-sdk and espeak-ng) with a
client that writes at typing speed. They assert what holds at any speed: order, nothing
dropped, the spoken text is the sent text, speech begins before ``final`` (which is sent only
once the utterance is seen speaking), ``words_spoken`` is a prefix ending where the stop
came. How fast is measured in ``benchmarks/bench_serve_stream.py``.
"""

from __future__ import annotations

import json
import re
import threading
import time
from collections.abc import Iterator
from typing import Any

import numpy as np
import pytest
from websockets.sync.client import ClientConnection, connect

from synthesis.frontend.text import clean_text
from synthesis.timeline import Timeline
from synthesis.types import Trajectory
from talkinghead.limits import MAX_STREAM_CHARS, STREAM_IDLE_S
from talkinghead.serve.jobs import Job
from talkinghead.serve.requests import RequestError, SayRequest, say_request
from talkinghead.serve.stream import Streams, stream_report
from talkinghead.stages.producer import SynthesisProducer
from talkinghead.stages.textsource import TextSource, last_boundary
from talkinghead.stages.words import WordCursor, spoken_with_words, words_spoken
from tests.harness.serve import Served, get, post, serve, wait_report, wait_until

TEXT = (
    "The quick brown fox jumps over the lazy dog, and then it runs away. "
    "Nobody saw where it went. "
    "Later that day, the farmer found it sleeping in the barn."
)
"""Three sentences, with clause boundaries in the first and last."""

WORDS = re.findall(r"[^\W_]+(?:['’][^\W_]+)*", TEXT)


def pieces(text: str, n: int = 3) -> list[str]:
    """``text`` in pieces of ``n`` words, each with the space after it (as a writer sends)."""
    words = text.split(" ")
    return [" ".join(words[i : i + n]) + " " for i in range(0, len(words), n)]


# --- units --------------------------------------------------------------------------------


@pytest.mark.parametrize(
    ("text", "cut"),
    [
        ("Hello there", 0),
        ("Hello there,", 12),  # a chunk ending at the boundary
        ("Hello there, my", 12),
        ("One. Two, three; four", 16),  # the last boundary
        ("It costs 3.", 0),  # 3. then 5 may be one number
        ("It costs 3. Then", 11),  # but not with a space after
        ("Wait… what", 5),
    ],
)
def test_the_last_boundary(text: str, cut: int) -> None:
    assert last_boundary(text) == cut


def test_the_source_gives_text_up_to_each_boundary_then_the_rest_at_final() -> None:
    source = TextSource(idle_s=60.0)
    got: list[str | None] = []
    reader = threading.Thread(target=lambda: got.extend(_drain(source)))
    reader.start()
    for piece in ("The quick ", "brown fox, ", "jumps over", " the dog. And", " so"):
        source.append(piece)
    source.append(" on", final=True)
    reader.join(30)
    assert not reader.is_alive()
    assert "".join(t for t in got if t) == "The quick brown fox, jumps over the dog. And so on"
    assert all(last_boundary(t) == len(t.rstrip()) for t in got[:-1] if t)  # cut at boundaries
    assert source.closed_by == "final" and source.chunks == 6
    with pytest.raises(RuntimeError, match="closed"):
        source.append("more")


def _drain(source: TextSource) -> Iterator[str]:
    while (text := source.next_text()) is not None:
        yield text


def test_the_source_closes_itself_after_no_text_for_its_idle_time() -> None:
    now = [0.0]
    source = TextSource(idle_s=10.0, clock=lambda: now[0])
    source.append("Half a sentence with no end")
    result: list[str | None] = []
    reader = threading.Thread(target=lambda: result.append(source.next_text()))
    reader.start()
    time.sleep(0.1)
    assert reader.is_alive()  # waiting: 0 s of the 10 have passed
    now[0] = 10.0  # the fake clock jumps past the idle time
    reader.join(30)
    assert result == ["Half a sentence with no end"]  # the pending text is still spoken
    assert source.closed_by == "timeout" and source.next_text() is None
    assert STREAM_IDLE_S > 0


def test_a_stop_wakes_the_waiting_reader() -> None:
    source = TextSource(idle_s=60.0)
    source.append("No boundary yet")
    result: list[str | None] = []
    reader = threading.Thread(target=lambda: result.append(source.next_text()))
    reader.start()
    source.close("stop")
    reader.join(30)
    assert result == ["No boundary yet"] and source.closed_by == "stop"


def test_the_producer_speaks_a_source_piece_by_piece_until_final() -> None:
    timeline = Timeline()
    source = TextSource(idle_s=60.0)
    producer = SynthesisProducer(timeline, source=source, language="en")
    producer.start()
    source.append("The quick brown ")
    source.append("fox jumps, over ")  # a boundary: "The quick brown fox jumps," can go
    assert timeline.wait_first(timeout=60)  # spoken before the rest arrives
    assert not timeline.closed
    source.append("the lazy dog. It ")
    source.append("ran", final=True)
    producer.join(60)
    assert timeline.closed and timeline.error is None
    texts = [seg.utterance.text for seg in timeline.segments if seg.utterance]
    assert texts[0] == "The quick brown fox jumps,"
    assert " ".join(texts) == "The quick brown fox jumps, over the lazy dog. It ran"
    words = [w.text for seg in timeline.segments if seg.utterance for w in seg.utterance.words]
    assert words == [
        "The",
        "quick",
        "brown",
        "fox",
        "jumps",
        "over",
        "the",
        "lazy",
        "dog",
        "It",
        "ran",
    ]


class _BrokenModel:
    """An articulatory model that fails (a fake: the real ones do not)."""

    def trajectory(self, *_args: Any, **_kwargs: Any) -> Any:
        raise RuntimeError("model broke")


def test_a_failed_synthesis_closes_its_source() -> None:
    timeline = Timeline()
    source = TextSource(idle_s=60.0)
    model: Any = _BrokenModel()
    producer = SynthesisProducer(timeline, source=source, language="en", model=model)
    producer.start()
    source.append("Hello there. ")
    producer.join(60)
    assert isinstance(timeline.error, RuntimeError) and source.closed_by == "error"
    with pytest.raises(RuntimeError, match="closed"):
        source.append("more")


LANGS = frozenset({"cs", "en"})


def _req(data: dict[str, Any]) -> SayRequest:
    return say_request(data, languages=lambda: LANGS, models=("cohen-massaro",))


@pytest.mark.parametrize(
    ("data", "status", "field", "says"),
    [
        ({"text": "a", "stream": 7}, 400, "stream", "1 to 64"),
        ({"text": "a", "stream": ""}, 400, "stream", "1 to 64"),
        ({"text": "a", "stream": "x" * 65}, 400, "stream", "1 to 64"),
        ({"text": "a", "stream": "a b"}, 400, "stream", "1 to 64"),
        ({"text": "a", "final": True}, 400, "stream", "add the stream's ID"),
        ({"trajectory": "t", "stream": "s1"}, 400, "trajectory", "not 'trajectory'"),
        ({"text": "a", "stream": "s1", "final": "yes"}, 400, "final", "true or false"),
        ({"stream": "s1"}, 400, "text", "needs 'text'"),
        ({"text": "\ud800", "stream": "s1"}, 400, "text", "lone surrogate"),
        ({"text": "١٢٣ ", "stream": "s1", "lang": "cs"}, 400, "text", "nothing speakable"),
        ({"text": "a" * 1001, "stream": "s1"}, 413, "text", "smaller pieces"),
        ({"text": "a", "stream": "s1", "lang": "xx"}, 400, "lang", "unknown lang"),
    ],
)
def test_bad_stream_requests_name_the_field(
    data: dict[str, Any], status: int, field: str, says: str
) -> None:
    with pytest.raises(RequestError) as err:
        _req(data)
    assert (err.value.status, err.value.field) == (status, field)
    assert says in str(err.value)


def test_a_stream_piece_is_a_request_with_its_id() -> None:
    req = _req({"text": "the quick", "stream": "s-1", "lang": "en"})
    assert (req.text, req.stream, req.final, req.language) == ("the quick", "s-1", False, "en")
    assert _req({"text": "", "stream": "s-1", "final": True}).final  # empty is fine at final
    assert _req({"text": " ", "stream": "s-1"}).text == " "  # a writer's token may be a space
    assert _req({"text": "!? ", "stream": "s-1"}).text == "!? "  # punctuation alone too
    assert _req({"text": "a", "stream": "s", "lang": "en", "plan": False}).given == (
        "lang",
        "plan",
    )


def _registry() -> tuple[Streams, list[Job]]:
    opened: list[Job] = []

    def open_job(request: SayRequest, source: TextSource, received: float) -> Job:
        job = Job(f"job{len(opened)}", request, received, None, None, source=source)
        opened.append(job)
        return job

    return Streams(open_job, lambda: TextSource(idle_s=60.0)), opened


def test_the_registry_opens_appends_and_refuses_a_closed_stream() -> None:
    streams, opened = _registry()
    first = streams.say(SayRequest(text="One, ", stream="a"), 0.0)
    again = streams.say(SayRequest(text="two ", stream="a"), 0.1)
    other = streams.say(SayRequest(text="Else ", stream="b"), 0.2)
    assert first is again and other is not first and len(opened) == 2
    streams.say(SayRequest(text="three.", stream="a", final=True), 0.3)
    assert first.source is not None and first.source.closed_by == "final"
    with pytest.raises(RequestError) as err:
        streams.say(SayRequest(text="four", stream="a"), 0.4)
    assert err.value.status == 409 and err.value.field == "stream"
    assert "'a' is closed (final" in str(err.value) and "new 'stream' ID" in str(err.value)
    report = stream_report(first)
    assert report == {
        "id": "a",
        "closed_by": "final",
        "chunks": 3,
        "chars": len("One, two three."),
        "idle_timeout_s": 60.0,
    }
    assert other.source is not None
    other.source.close("stop")  # a barge-in closed it: appending is refused too
    with pytest.raises(RequestError, match=r"'b' is closed \(stop"):
        streams.say(SayRequest(text="more", stream="b"), 0.5)


def test_a_later_piece_may_not_change_the_language() -> None:
    streams, _ = _registry()
    streams.say(_req({"text": "One ", "stream": "a", "lang": "en"}), 0.0)
    streams.say(_req({"text": "two ", "stream": "a"}), 0.0)  # left out: fine
    streams.say(_req({"text": "three ", "stream": "a", "lang": "en"}), 0.0)  # the same: fine
    with pytest.raises(RequestError) as err:
        streams.say(_req({"text": "čtyři", "stream": "a", "lang": "cs"}), 0.0)
    assert err.value.field == "lang" and 'opened with "en"' in str(err.value)


def test_a_stream_that_timed_out_is_closed_to_the_registry_too() -> None:
    now = [0.0]
    opened: list[Job] = []

    def open_job(request: SayRequest, source: TextSource, received: float) -> Job:
        opened.append(Job("j", request, received, None, None, source=source))
        return opened[-1]

    streams = Streams(open_job, lambda: TextSource(idle_s=10.0, clock=lambda: now[0]))
    streams.say(SayRequest(text="Waiting for ", stream="t"), 0.0)
    now[0] = 9.9
    streams.say(SayRequest(text="more ", stream="t"), 0.0)  # in time: the idle clock restarts
    now[0] = 20.0
    with pytest.raises(RequestError, match=r"'t' is closed \(timeout"):
        streams.say(SayRequest(text="late", stream="t"), 0.0)
    assert opened[0].source is not None and opened[0].source.closed_by == "timeout"


def test_one_final_request_opens_and_closes_a_stream() -> None:
    streams, opened = _registry()
    job = streams.say(SayRequest(text="All at once.", stream="once", final=True), 0.0)
    assert job.source is not None and job.source.closed_by == "final"
    assert job.source.next_text() == "All at once." and job.source.next_text() is None
    with pytest.raises(RequestError, match="closed"):
        streams.say(SayRequest(text="again", stream="once"), 0.0)
    assert len(opened) == 1


def test_the_registry_refuses_a_stream_past_its_limit() -> None:
    streams, _ = _registry()
    streams.say(SayRequest(text="x" * 900, stream="big"), 0.0)
    with pytest.raises(RequestError) as err:
        for _ in range(MAX_STREAM_CHARS // 900 + 1):
            streams.say(SayRequest(text="x" * 900, stream="big"), 0.0)
    assert err.value.status == 413 and "MAX_STREAM_CHARS" in str(err.value)


def test_espeak_word_times_cover_the_words_in_order() -> None:
    text = "Dobrý den, mám 21 korun."
    utt = spoken_with_words(text, "cs")
    assert [w.text for w in utt.words] == ["Dobrý", "den", "mám", "21", "korun"]
    speech = [p for p in utt.phones if p.symbol != "sil"]
    assert utt.words[0].start == pytest.approx(speech[0].start)  # padding shifted them too
    assert utt.words[-1].end == pytest.approx(speech[-1].end)
    for a, b in zip(utt.words, utt.words[1:], strict=False):
        assert a.start < a.end <= b.start + 1e-9
    assert clean_text(text)  # the words come from the text espeak-ng was given


def test_the_word_cursor_gives_each_word_once_as_the_playhead_passes() -> None:
    timeline = Timeline()
    cursor = WordCursor(timeline)
    assert cursor.advance(10.0) == []
    for sentence in ("Jedna dva.", "Tři čtyři."):
        utt = spoken_with_words(sentence, "cs")
        timeline.append(Trajectory(np.array([0.0, 0.1]), np.zeros((2, 4))), utt)
    segs = timeline.segments
    second = segs[1].utterance
    assert second is not None
    # On the timeline, the second sentence's words sit after the first's.
    tri = segs[1].start + second.words[0].start
    steps = [0.0, tri - 0.01, tri, 99.0]
    got = [[(i, w.text) for i, w in cursor.advance(t)] for t in steps]
    assert got == [[], [(0, "Jedna"), (1, "dva")], [(2, "Tři")], [(3, "čtyři")]]
    assert cursor.advance(99.0) == []
    words = [w for s in segs if s.utterance for w in s.utterance.words]
    shifted = [w.start + segs[1].start if k >= 2 else w.start for k, w in enumerate(words)]
    assert shifted == sorted(shifted)
    assert words_spoken(words, None) == []  # never played


# --- end to end ---------------------------------------------------------------------------


@pytest.fixture(scope="module")
def service() -> Iterator[Served]:
    with serve("--idle", "off") as served:
        yield served


class LiveLog:
    """Every ``/live`` message, read on a thread of its own (so the socket never backs up)."""

    def __init__(self, ws: ClientConnection) -> None:
        self.ws = ws
        self.messages: list[dict[str, Any]] = []
        self._thread = threading.Thread(target=self._read, daemon=True)
        self._thread.start()

    def _read(self) -> None:
        try:
            while True:
                self.messages.append(json.loads(self.ws.recv()))
        except Exception:  # closed
            return

    def of(self, kind: str, job: str) -> list[dict[str, Any]]:
        key = "utterance" if kind == "word" else "id"
        return [m for m in list(self.messages) if m["type"] == kind and m.get(key) == job]


@pytest.fixture
def live(service: Served) -> Iterator[LiveLog]:
    with connect(service.url.replace("http://", "ws://") + "/live", open_timeout=20) as ws:
        log = LiveLog(ws)
        wait_until(lambda: log.messages, 20, "the /live hello")
        yield log


def _send(url: str, stream: str, text: str, final: bool = False) -> str:
    status, answer = post(
        f"{url}/say", {"text": text, "stream": stream, "final": final, "lang": "en"}, timeout=60
    )
    assert status == 202, answer
    return str(answer["id"])


@pytest.mark.slow
def test_a_streamed_text_is_spoken_whole_in_order_starting_before_final(
    service: Served, live: LiveLog
) -> None:
    chunks = pieces(TEXT)
    ids = []
    for chunk in chunks:  # typing speed: 3 words every 0.3 s
        ids.append(_send(service.url, "typing-1", chunk))
        time.sleep(0.3)
    job = ids[0]
    assert set(ids) == {job}  # every piece went to the one utterance
    # Speech began at the first boundary, long before final: wait to see it speaking.
    wait_until(lambda: live.of("frame", job), 60, "the stream's first frame")
    assert get(f"{service.url}/utterances/{job}")["state"] == "speaking"
    assert _send(service.url, "typing-1", "", final=True) == job
    report = wait_report(service.url, job, timeout=120)
    assert report["state"] == "done" and report["error"] is None
    assert report["text"].split() == TEXT.split()  # the spoken text is the sent text
    assert [w[0] for w in report["words"]] == WORDS
    assert report["words_spoken"] == WORDS  # not stopped: every word
    assert report["stream"]["closed_by"] == "final"
    assert report["stream"]["chunks"] == len(chunks) + 1
    assert report["stream"]["chars"] == len("".join(chunks))
    wait_until(lambda: live.of("utterance", job), 20, "the end on /live")
    events = live.of("word", job)
    assert [e["text"] for e in events] == WORDS  # each word once, in order
    assert [e["index"] for e in events] == list(range(len(WORDS)))
    assert all(e["start"] < e["end"] for e in events)
    assert [e["start"] for e in events] == sorted(e["start"] for e in events)
    # Each word's event came with the first frame at or after its start, on the same clock.
    frames = live.of("frame", job)
    for event in events:
        after = [f for f in frames if f["t"] >= event["t"] - 1e-6]
        assert after, event
        # A frame goes out no earlier than its time (late, never early): on the one clock,
        # the frame that reached the word was sent at or after the word's start.
        assert after[0]["clock"] >= event["start"] - 2e-3, (event, after[0])
    status, answer = post(f"{service.url}/say", {"text": "more", "stream": "typing-1"}, timeout=30)
    assert status == 409 and answer["field"] == "stream" and "closed" in answer["error"]


@pytest.mark.slow
def test_stop_mid_stream_reports_the_words_spoken(service: Served, live: LiveLog) -> None:
    chunks = pieces(TEXT)
    job = _send(service.url, "typing-2", chunks[0])
    for chunk in chunks[1:5]:
        _send(service.url, "typing-2", chunk)
        time.sleep(0.3)
    wait_until(lambda: len(live.of("word", job)) >= 3, 60, "three words spoken")
    status, answer = post(f"{service.url}/stop", {}, timeout=30)
    assert status == 200 and answer["stopped"] == job
    report = wait_report(service.url, job, timeout=60)
    assert report["state"] == "stopped"
    spoken = report["words_spoken"]
    assert 3 <= len(spoken) < len(WORDS) and spoken == WORDS[: len(spoken)]  # a prefix
    # It ends where the stop came: the words /live announced are exactly those.
    wait_until(lambda: live.of("utterance", job), 20, "the end on /live")
    assert [e["text"] for e in live.of("word", job)] == spoken
    last_t = report["timelines"]["servo_s"]
    words = report["words"]
    assert words[len(spoken) - 1][1] <= last_t  # the last one said had begun
    if len(spoken) < len(words):
        assert words[len(spoken)][1] > last_t  # the next had not
    assert report["stream"]["closed_by"] == "stop"
    status, answer = post(f"{service.url}/say", {"text": "x", "stream": "typing-2"}, timeout=30)
    assert status == 409 and "stop" in answer["error"]


@pytest.mark.slow
def test_a_plain_say_reports_all_its_words_spoken(service: Served, live: LiveLog) -> None:
    status, answer = post(f"{service.url}/say", {"text": "Jedna, dva. Tři.", "lang": "cs"})
    assert status == 202
    report = wait_report(service.url, answer["id"], timeout=60)
    assert report["words_spoken"] == ["Jedna", "dva", "Tři"]
    assert "stream" not in report
    wait_until(lambda: live.of("utterance", answer["id"]), 20, "the end on /live")
    assert [e["text"] for e in live.of("word", answer["id"])] == ["Jedna", "dva", "Tři"]


@pytest.mark.slow
def test_stream_bad_input_over_http(service: Served) -> None:
    cases = [
        ({"text": "a", "stream": ["x"]}, 400, "stream"),
        ({"trajectory": "t,x\n0,0", "stream": "s9"}, 400, "trajectory"),
        ({"speech": "UklGRg==", "text": "a", "stream": "s9"}, 400, "speech"),
        ({"text": "a", "final": True}, 400, "stream"),
    ]
    for body, status, field in cases:
        got, answer = post(f"{service.url}/say", body, timeout=30)
        assert (got, answer["field"]) == (status, field), answer
    assert get(f"{service.url}/status")["queue"] == []  # nothing was queued


@pytest.mark.slow
def test_a_stream_left_open_closes_after_its_idle_time_and_says_its_rest(
    service: Served, live: LiveLog
) -> None:
    job = _send(service.url, "left-open", "Hello there, and")  # "and" waits for a boundary
    report = wait_report(service.url, job, timeout=STREAM_IDLE_S + 90)
    assert report["state"] == "done" and report["stream"]["closed_by"] == "timeout"
    assert report["words_spoken"] == ["Hello", "there", "and"]  # the pending word was said
    assert report["stream"]["idle_timeout_s"] == STREAM_IDLE_S
    status, answer = post(f"{service.url}/say", {"text": "x", "stream": "left-open"}, timeout=30)
    assert status == 409 and "timeout" in answer["error"]
