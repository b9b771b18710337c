"""espeak-ng through ctypes, on the library and data shipped in the ``espeakng-loader`` wheel.

Phones and times come from the synthesis itself: a synth callback receives the audio chunks
and ``espeakEVENT_PHONEME`` events (IPA names, with the IPA option set at initialization), and
each event's ``sample`` field is the phone's first sample in the delivered audio. Pauses are
the events with empty names. So the phones line up with the audio to the sample and the last
boundary is the sample count. C API: ``espeak-ng/speak_lib.h`` (espeak-ng 1.52).
"""

from __future__ import annotations

import ctypes
import logging
import threading
from dataclasses import dataclass
from typing import Any

import numpy as np
from numpy.typing import NDArray

from synthesis.frontend.audio import phone_energy
from synthesis.frontend.base import Backend, FrontendError
from synthesis.frontend.phones import canonical_phones
from synthesis.frontend.text import clean_text
from synthesis.types import PAUSE, Phone, Utterance

log = logging.getLogger(__name__)

# speak_lib.h enums and flags.
AUDIO_OUTPUT_SYNCHRONOUS = 2
INITIALIZE_PHONEME_EVENTS = 0x0001
INITIALIZE_PHONEME_IPA = 0x0002
INITIALIZE_DONT_EXIT = 0x8000
CHARS_UTF8 = 1
POS_CHARACTER = 1
EVENT_LIST_TERMINATED = 0
EVENT_PHONEME = 7
EE_OK = 0


class _EventId(ctypes.Union):
    _fields_ = (
        ("number", ctypes.c_int),
        ("name", ctypes.c_char_p),
        ("string", ctypes.c_char * 8),
    )


class _Event(ctypes.Structure):
    _fields_ = (
        ("type", ctypes.c_int),
        ("unique_identifier", ctypes.c_uint),
        ("text_position", ctypes.c_int),
        ("length", ctypes.c_int),
        ("audio_position", ctypes.c_int),
        ("sample", ctypes.c_int),
        ("user_data", ctypes.c_void_p),
        ("id", _EventId),
    )


class _Voice(ctypes.Structure):
    _fields_ = (
        ("name", ctypes.c_char_p),
        # Raw pointer: the field holds several NUL-terminated strings, which c_char_p would cut.
        ("languages", ctypes.c_void_p),
        ("identifier", ctypes.c_char_p),
        ("gender", ctypes.c_ubyte),
        ("age", ctypes.c_ubyte),
        ("variant", ctypes.c_ubyte),
        ("xx1", ctypes.c_ubyte),
        ("score", ctypes.c_int),
        ("spare", ctypes.c_void_p),
    )


_SynthCallback = ctypes.CFUNCTYPE(
    ctypes.c_int, ctypes.POINTER(ctypes.c_short), ctypes.c_int, ctypes.POINTER(_Event)
)


@dataclass(frozen=True)
class RawSynthesis:
    """What one espeak-ng synthesis delivered: int16 audio and (sample, name) phoneme events."""

    audio: NDArray[np.int16]
    events: tuple[tuple[int, str], ...]
    sample_rate: int


class _Engine:
    """The process-wide espeak-ng instance. The C library is global state, so one lock
    serializes every call into it (the player synthesizes on a worker thread)."""

    _instance: _Engine | None = None
    _create_lock = threading.Lock()

    def __init__(self) -> None:
        import espeakng_loader

        self.lock = threading.Lock()
        self.lib = ctypes.CDLL(espeakng_loader.get_library_path())
        self.lib.espeak_Initialize.restype = ctypes.c_int
        self.lib.espeak_Initialize.argtypes = (
            ctypes.c_int,
            ctypes.c_int,
            ctypes.c_char_p,
            ctypes.c_int,
        )
        self.lib.espeak_SetVoiceByName.argtypes = (ctypes.c_char_p,)
        self.lib.espeak_Synth.argtypes = (
            ctypes.c_void_p,
            ctypes.c_size_t,
            ctypes.c_uint,
            ctypes.c_int,
            ctypes.c_uint,
            ctypes.c_uint,
            ctypes.c_void_p,
            ctypes.c_void_p,
        )
        self.lib.espeak_ListVoices.restype = ctypes.POINTER(ctypes.POINTER(_Voice))
        self.lib.espeak_ListVoices.argtypes = (ctypes.c_void_p,)
        options = INITIALIZE_PHONEME_EVENTS | INITIALIZE_PHONEME_IPA | INITIALIZE_DONT_EXIT
        data = espeakng_loader.get_data_path().encode()
        rate = self.lib.espeak_Initialize(AUDIO_OUTPUT_SYNCHRONOUS, 0, data, options)
        if rate <= 0:
            raise FrontendError(f"espeak-ng failed to initialize with data at {data.decode()}")
        self.sample_rate = int(rate)
        self._chunks: list[NDArray[np.int16]] = []
        self._events: list[tuple[int, str]] = []
        # Keep a reference: ctypes frees the trampoline when the Python object dies.
        self._callback = _SynthCallback(self._on_synth)
        self.lib.espeak_SetSynthCallback(self._callback)
        self.languages = self._list_languages()

    @classmethod
    def get(cls) -> _Engine:
        with cls._create_lock:
            if cls._instance is None:
                cls._instance = cls()
            return cls._instance

    def _list_languages(self) -> tuple[str, ...]:
        voices = self.lib.espeak_ListVoices(None)
        langs: set[str] = set()
        i = 0
        while voices[i]:
            raw = voices[i].contents.languages
            # languages: repeated (priority byte, NUL-terminated name), ended by a zero byte.
            pos = 0
            while raw is not None:
                priority = ctypes.c_ubyte.from_address(raw + pos).value
                if priority == 0:
                    break
                name = ctypes.string_at(raw + pos + 1)
                langs.add(name.decode("ascii", "replace"))
                pos += len(name) + 2
            i += 1
        return tuple(sorted(langs))

    def _on_synth(self, wav: Any, n: int, events: Any) -> int:
        if n > 0:
            self._chunks.append(np.ctypeslib.as_array(wav, shape=(n,)).copy())
        i = 0
        while events[i].type != EVENT_LIST_TERMINATED:
            ev = events[i]
            if ev.type == EVENT_PHONEME:
                name = bytes(ev.id.string).split(b"\0", 1)[0].decode("utf-8", "replace")
                self._events.append((int(ev.sample), name))
            i += 1
        return 0

    def synthesize(self, text: str, voice: str) -> RawSynthesis:
        with self.lock:
            if self.lib.espeak_SetVoiceByName(voice.encode()) != EE_OK:
                raise FrontendError(f"espeak-ng has no voice {voice!r}")
            self._chunks, self._events = [], []
            data = text.encode("utf-8") + b"\0"
            status = self.lib.espeak_Synth(
                data, len(data), 0, POS_CHARACTER, 0, CHARS_UTF8, None, None
            )
            if status != EE_OK:
                raise FrontendError(
                    f"espeak-ng synthesis failed (status {status}) for {text[:40]!r}"
                )
            self.lib.espeak_Synchronize()
            audio = np.concatenate(self._chunks) if self._chunks else np.zeros(0, np.int16)
            return RawSynthesis(audio.astype(np.int16), tuple(self._events), self.sample_rate)


def events_to_phones(
    events: tuple[tuple[int, str], ...], n_samples: int, sample_rate: int
) -> list[Phone]:
    """Turn espeak-ng phoneme events into contiguous phones covering ``[0, n_samples]``.

    Each event starts a phone that ends at the next event; empty names are pauses (adjacent
    ones are merged by :func:`~synthesis.frontend.phones.canonical_phones`, with every other
    pause spelling); audio before the first event is a leading pause. A named phone with zero
    samples (espeak emits a few) is merged into the phone that follows and logged.
    """
    if n_samples <= 0 or not events:
        raise FrontendError("espeak-ng produced no audio or no phoneme events for this text")
    marks: list[tuple[int, str]] = []
    if events[0][0] > 0:
        marks.append((0, ""))
    marks.extend((min(max(s, 0), n_samples), name) for s, name in events)
    phones: list[Phone] = []
    pending: list[str] = []
    for i, (start, name) in enumerate(marks):
        end = marks[i + 1][0] if i + 1 < len(marks) else n_samples
        symbol = name.strip() or PAUSE
        if end <= start:
            if symbol != PAUSE:
                pending.append(symbol)
            continue
        if pending:
            log.info("espeak-ng gave zero-length phone(s) %s; merged into %r", pending, symbol)
            pending = []
        phones.append(Phone(symbol, start / sample_rate, end / sample_rate))
    if pending:
        log.info("espeak-ng gave zero-length phone(s) %s at the end; dropped", pending)
    return phones


class EspeakBackend(Backend):
    """The default front end: espeak-ng synthesis with phone events (any espeak-ng voice)."""

    name = "espeak"

    @classmethod
    def is_available(cls) -> bool:
        try:
            import espeakng_loader

            return bool(espeakng_loader.get_library_path())
        except (ImportError, OSError):
            return False

    def supported_languages(self) -> tuple[str, ...]:
        return _Engine.get().languages

    def synthesize(self, text: str, language: str = "cs") -> RawSynthesis:
        """The raw synthesis: int16 audio and phoneme events, for callers that want them."""
        self.check_language(language)
        return _Engine.get().synthesize(clean_text(text), language)

    def utterance(self, text: str, language: str = "cs") -> Utterance:
        """Synthesize ``text`` with the espeak-ng voice for ``language``."""
        return self.to_utterance(self.synthesize(text, language), text, language)

    @staticmethod
    def to_utterance(raw: RawSynthesis, text: str, language: str) -> Utterance:
        """The :class:`Utterance` of one raw synthesis: its phones, float audio and energy."""
        phones = events_to_phones(raw.events, raw.audio.shape[0], raw.sample_rate)
        if all(p.symbol == PAUSE for p in phones):
            raise FrontendError(
                f"espeak-ng found nothing to say in {text[:60]!r}; give words to say"
            )
        audio = raw.audio.astype(np.float32) / 32768.0
        phones = canonical_phones(phones, source="espeak-ng")
        return Utterance(
            text=text,
            language=language,
            phones=tuple(phones),
            audio=audio,
            sample_rate=raw.sample_rate,
            energy=phone_energy(audio, phones, raw.sample_rate),
        )
