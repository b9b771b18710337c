"""The report's schema: one ``Report`` for ``say --report`` and ``GET /utterances/{id}``.

Every key is always present (``null`` where not known); :data:`Report`'s ``speech`` only
with ``say --speech``. :data:`ServiceReport` is a :data:`Report` plus the service's fields.
Blocks keyed by servo or parameter name are ``dict[str, …]``; blocks another module owns and
documents (the simulator's stats, the plan's summary, the fidelity) are ``dict[str, Any]``.

- ``text``, ``language``, ``phones`` (``[symbol, start, end]`` on the timeline),
  ``audio_duration_s``, ``gaps`` (silences inserted because synthesis ran late),
  ``sentences`` (each one's place on the timeline and when its synthesis was ready,
  seconds after the run started);
- ``words`` (``[text, start, end]`` on the timeline: from its first phone's start to its last
  phone's end) and ``words_spoken`` (the texts of the words whose interval had begun by the
  last servo frame sent: all of them, unless the utterance was stopped; none if it never
  played);
- ``frames``: ``sent``, ``late``, ``skipped``, ``overruns``, ``rate_hz``, ``gaps`` (each
  pause of the player longer than a few periods, ``{t, seconds}``, after which the limiter
  restarted from the measured positions; also a ``gap`` fault event);
- ``goals_clamped``: totals by kind (``nonfinite``, ``range``, ``rate``, ``accel``,
  ``total``) and ``by_servo``;
- ``faults``: counts by kind, ``events`` (the first ones, in order), ``lost_servos``; the
  bus fault that ended the run (the port gone, in use, no servo answering) is counted and
  listed too, the last event; ``replies`` (the reply ledger,
  :meth:`controller.bus.ReplyLedger.as_dict`), ``recovery`` (lost servos and their way
  back, :meth:`controller.recovery.Recovery.as_dict`), ``bus_watchdog``;
- ``tracking``: ``servos`` (ticks, with ``lag_s``, the lag the lead time left) and
  ``parameters`` (normalized units), each ``{rms, max, frames}``;
- ``audio_sink`` ``{kind, reason, device}``, ``time_to_first_motion_s``,
  ``jitter_ms`` ``{p50, p99, max}``;
- ``timelines``: ``audio_s``, ``servo_s`` (last frame time), ``servo_frames``,
  ``video_s``, ``video_frames``, ``frame_s`` (one video frame);
- ``bus`` (port, kind, baud rate, limits written), ``exit`` (action applied, how the run
  ended: ``finished``, ``interrupted``, ``bus_fault``, ``error``, ``video_failed``,
  ``output_failed``; the service's states), ``error`` (a message, or ``null``), ``sim`` (the
  simulator's stats, if this run started it), ``window`` (the live window's mode and draw
  count, if one was open);
- ``plan``: ``mode`` (``on``: goals planned within the servos' limits, or ``off``) and, when
  on, the windows solved and their cost (:meth:`controller.goalplan.GoalPlan.summary`);
- ``fidelity``: the measured twin against the ideal trajectory, per parameter ``r``,
  ``rmse``, ``lag_s``, and ``targets_reached`` per key target (:mod:`controller.fidelity`);
- ``synthesis``: ``skipped`` (pieces with nothing to say), ``lookahead`` (sentences allowed
  ahead of playback), ``most_ahead`` (the most seen waiting);
- ``outputs``: ``audio`` and ``video`` (the files written, or ``null``), ``errors`` (each
  output that could not be written, and why);
- ``signals_deferred``: SIGINT/SIGTERM that arrived while the exit policy ran and were held
  back until it had finished (the run then exits as interrupted);
- ``torque``: what the exit policy did, servo by servo
  (:meth:`controller.exit_policy.ExitOutcome.as_dict`; the service holds the head, so its
  utterances say action ``none``); ``setup``: servos that could not be set up in the run
  (the utterance, for the service) and whether the head file allows running without them;
- ``clock_s``: ``start`` and ``first_motion`` on the run's clock (``time.monotonic``, shared
  with other processes), so a caller can time first motion from its own start;
- ``speech`` (``say --speech`` only): the recording, its match score and threshold, and each
  word with its times and confidence (:meth:`talkinghead.stages.speech.Voice.report`).

The service adds ``id``, ``state`` (queued, speaking, done, stopped, failed, cancelled),
``received_s`` (on the service's clock) and ``stop`` (a barge-in's timing, or ``null``); a
streamed utterance also ``stream``: ``id``, ``closed_by`` (``final``, ``timeout``, ``stop``,
``shutdown``, ``error``: its synthesis failed, or ``null`` while open), ``chunks``,
``chars``, ``idle_timeout_s``.
"""

# No ``from __future__ import annotations``: TypedDict reads NotRequired[...] only from
# evaluated annotations (Python 3.11).
import types
import typing
from typing import Any, NotRequired, TypedDict, Union, get_args, get_origin, get_type_hints


class Sentence(TypedDict):
    text: str | None
    start_s: float
    end_s: float
    ready_s: float | None


class Frames(TypedDict):
    sent: int
    late: int
    skipped: int
    overruns: int
    rate_hz: float | None
    gaps: list[Any]


class Clamps(TypedDict):
    nonfinite: int
    range: int
    rate: int
    accel: int


class GoalsClamped(Clamps):
    total: int
    by_servo: dict[str, Clamps]


class FaultEvent(TypedDict):
    kind: str
    servo: str | None
    message: str
    t: float | None


class ReplyTotals(TypedDict):
    answered: int
    no_reply: int
    corrupt: int


class Silent(TypedDict):
    expected_replies: int
    packets: int


class Replies(TypedDict):
    totals: ReplyTotals
    by_servo: dict[str, ReplyTotals]
    packets: dict[str, int]
    silent: dict[str, Silent]
    stray_bytes: int
    late_replies: int
    min_reply_bytes: int
    late_max: int
    reconcile: dict[str, str]


class RecoveryBlock(TypedDict):
    waiting: dict[str, dict[str, Any]]
    rejoined: dict[str, int]
    rebooted: dict[str, int]
    events: list[FaultEvent]


class Watchdog(TypedDict):
    timeout_ms: int
    servos: list[str]
    expired: dict[str, int]


class Faults(TypedDict):
    counts: dict[str, int]
    total: int
    events: list[FaultEvent]
    lost_servos: list[str]
    replies: Replies | None
    recovery: RecoveryBlock | None
    bus_watchdog: Watchdog | None


class ParameterTracking(TypedDict):
    rms: float | None
    max: float | None
    frames: int


class ServoTracking(ParameterTracking):
    lag_s: float | None


class TrackingBlock(TypedDict):
    servos: dict[str, ServoTracking]
    parameters: dict[str, ParameterTracking]


class AudioSinkInfo(TypedDict):
    kind: str
    reason: str | None
    device: Any


class Jitter(TypedDict):
    p50: float | None
    p99: float | None
    max: float | None


class Timelines(TypedDict):
    audio_s: float | None
    servo_s: float | None
    servo_frames: int
    video_s: float | None
    video_frames: int | None
    frame_s: float | None


class BusInfo(TypedDict):
    port: str
    kind: NotRequired[str]
    pty: NotRequired[str]
    baudrate: NotRequired[int]
    latency_ms: NotRequired[float]
    limits_written: NotRequired[list[Any]]
    guardian: NotRequired[dict[str, Any]]


class Exit(TypedDict):
    ended: str | None
    action: str


class Window(TypedDict):
    mode: str
    draws: int


class Synthesis(TypedDict):
    skipped: int
    lookahead: int | None
    most_ahead: int | None


class Outputs(TypedDict):
    audio: str | None
    video: str | None
    errors: list[str]


class ServoTorque(TypedDict):
    torque: str
    confirmed: bool
    attempts: int
    touched: bool
    note: str


class Torque(TypedDict):
    action: str
    summary: str
    confirmed: bool
    unconfirmed: list[str]
    limp: list[str]
    port_gone: bool
    deadline_s: float
    elapsed_s: float
    servos: dict[str, ServoTorque]


class Setup(TypedDict):
    failures: list[dict[str, Any]]
    allow_degraded: bool | None


class Clock(TypedDict):
    start: float | None
    first_motion: float | None


class Report(TypedDict):
    text: str | None
    language: str
    phones: list[list[Any]]
    audio_duration_s: float | None
    gaps: list[list[float]]
    sentences: list[Sentence]
    words: list[list[Any]]
    words_spoken: list[str]
    frames: Frames
    goals_clamped: GoalsClamped
    faults: Faults
    tracking: TrackingBlock
    audio_sink: AudioSinkInfo | None
    time_to_first_motion_s: float | None
    jitter_ms: Jitter
    timelines: Timelines
    bus: BusInfo
    exit: Exit
    error: str | None
    sim: dict[str, Any] | None
    window: Window | None
    synthesis: Synthesis
    outputs: Outputs
    signals_deferred: list[str]
    plan: dict[str, Any] | None
    fidelity: dict[str, Any] | None
    torque: Torque | None
    setup: Setup
    clock_s: Clock
    speech: NotRequired[dict[str, Any]]


class StopInfo(TypedDict):
    requested_s: float
    last_frame_s: float | None
    period_s: float


class ServiceFields(TypedDict):
    id: str
    state: str
    received_s: float
    stop: StopInfo | None
    stream: NotRequired[dict[str, Any]]


class ServiceReport(Report, ServiceFields):
    """A :data:`Report` plus the service's fields (``GET /utterances/{id}``)."""


SERVICE_FIELDS: tuple[str, ...] = tuple(ServiceFields.__required_keys__)
"""The keys the service adds to a :data:`Report`."""


def mismatches(value: Any, schema: Any, where: str = "report") -> list[str]:
    """Where ``value`` departs from ``schema`` in its keys, at every level: a missing or an
    extra key of a TypedDict, a dict or list that is something else. Scalars are not
    checked (a NaN is ``null`` anywhere). Empty when it conforms."""
    if schema is Any or (value is None and _optional(schema)):
        return []
    origin = get_origin(schema)
    if origin in (Union, types.UnionType):
        options = [a for a in get_args(schema) if a is not type(None)]
        return mismatches(value, options[0], where) if len(options) == 1 else []
    if typing.is_typeddict(schema):
        return _typeddict_mismatches(value, schema, where)
    if origin is dict:
        if not isinstance(value, dict):
            return [f"{where}: a dict expected, got {type(value).__name__}"]
        item = get_args(schema)[1]
        return [m for k, v in value.items() for m in mismatches(v, item, f"{where}.{k}")]
    if origin is list:
        if not isinstance(value, list):
            return [f"{where}: a list expected, got {type(value).__name__}"]
        item = get_args(schema)[0]
        return [m for i, v in enumerate(value) for m in mismatches(v, item, f"{where}[{i}]")]
    return []


def _optional(schema: Any) -> bool:
    return get_origin(schema) in (Union, types.UnionType) and type(None) in get_args(schema)


def _typeddict_mismatches(value: Any, schema: Any, where: str) -> list[str]:
    if not isinstance(value, dict):
        return [f"{where}: a {schema.__name__} (dict) expected, got {type(value).__name__}"]
    hints = get_type_hints(schema)
    out = [f"{where}.{k}: missing" for k in sorted(schema.__required_keys__ - set(value))]
    out += [f"{where}.{k}: not in {schema.__name__}" for k in sorted(set(value) - set(hints))]
    for key in set(value) & set(hints):
        out += mismatches(value[key], hints[key], f"{where}.{key}")
    return out
