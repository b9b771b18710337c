"""espeak-ng through ctypes, on the library and data shipped in the ``espeakng-loader`` wheel.

Phones and times come from the synthesis itself: a synth callback receives the audio chunks
and ``espeakEVENT_PHONEME`` events (IPA names, with the IPA option set at initialization), and
each event's ``sample`` field is the phone's first sample in the delivered audio. Pauses are
the events with empty names. So the phones line up with the audio to the sample and the last
boundary is the sample count. ``espeakEVENT_WORD`` events say which text each run of phones
speaks (the aligner's word tier). C API: ``espeak-ng/speak_lib.h`` (espeak-ng 1.52).

Two things the raw events do not give, and this module adds:

- **No phone is lost.** espeak-ng emits some phonemes with zero samples, typically a
  word-final or pre-consonantal *l* (``byl``, ``vůl``, ``palma``) whose sound lies inside the
  vowel before it. Such a phone gets its share of that neighbour (the previous speech phone,
  else the next one), split by the phones' typical durations
  (:func:`~synthesis.frontend.czech_rules.typical_duration`).
- **Language switches are pauses, the foreign phones its own.** Where the voice's dictionary
  says a word is foreign (the Czech one says so of ``C++``, ``Windows``, ``meeting``),
  espeak-ng speaks it with that language's phones, between two marker events named after the
  language (``(en)`` ... ``(cs)``). The marker is not a phone: it sits on the silence of the
  word break, so its event becomes a pause. The foreign word's phones stay as spoken, since
  they are what the audio says (the inventory has espeak-ng's English phones, the language
  the Czech dictionary switches to); one the inventory lacks is shown as its nearest
  inventory phone (:func:`synthesis.inventory.nearest.nearest`). Speaking the word in the
  main language instead would need a second synthesis without the switch, which the C API
  does not offer, and would mispronounce words a Czech speaker says in English.
- **The leading pause is always there.** Words starting with a sonorant (``les``, ``mír``)
  have their first event at sample 0, others (``dům``) after a few ms of silence; every
  synthesis is padded so that at least :data:`MIN_LEADING_PAUSE_S` of silence precedes the
  first phone, and every utterance starts with a pause.
"""

from __future__ import annotations

import ctypes
import logging
import math
import re
import threading
from collections.abc import Sequence
from dataclasses import dataclass
from typing import Any

import numpy as np
from numpy.typing import NDArray

from synthesis.frontend.audio import phone_energy
from synthesis.frontend.base import Backend, FrontendError, NothingToSay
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
EVENT_WORD = 1
EVENT_PHONEME = 7
EE_OK = 0
PHONEMES_IPA = 0x02

MIN_LEADING_PAUSE_S = 0.010
"""Least silence before the first phone of every espeak-ng utterance (padded where shorter)."""

LANGUAGE_SWITCH = re.compile(r"\(([a-z]{2,3}(?:-[a-z0-9]+)*)\)")
"""A phoneme event or transcription name that is espeak-ng's language-switch marker."""

# Audio is gathered in blocks of about this many samples: the callback's small chunks are
# joined per block, so a long text holds a few hundred large arrays instead of 10^5 small
# ones (which the allocator would not give back).
_BLOCK_SAMPLES = 1 << 20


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
    """What one espeak-ng synthesis delivered: int16 audio and (sample, name) phoneme events.

    ``words`` has one ``(event_index, text_position, length)`` per espeak-ng word event: the
    index into ``events`` of the first phoneme event after it, and the word's place in the
    text (0-based character offset and length, in the text as given).
    """

    audio: NDArray[np.int16]
    events: tuple[tuple[int, str], ...]
    sample_rate: int
    words: tuple[tuple[int, int, int], ...] = ()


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
        self.lib.espeak_TextToPhonemes.restype = ctypes.c_char_p
        self.lib.espeak_TextToPhonemes.argtypes = (
            ctypes.POINTER(ctypes.c_void_p),
            ctypes.c_int,
            ctypes.c_int,
        )
        options = INITIALIZE_PHONEME_EVENTS | INITIALIZE_PHONEME_IPA | INITIALIZE_DONT_EXIT
        data = espeakng_loader.get_data_path().encode()
        rate = self.lib.espeak_Initialize(AUDIO_OUTPUT_SYNCHRONOUS, 0, data, options)
        if rate <= 0:
            raise FrontendError(f"espeak-ng failed to initialize with data at {data.decode()}")
        self.sample_rate = int(rate)
        self._chunks: list[NDArray[np.int16]] = []
        self._blocks: list[NDArray[np.int16]] = []
        self._pending = 0
        self._events: list[tuple[int, str]] = []
        self._words: list[tuple[int, int, int]] = []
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
            self._pending += n
            if self._pending >= _BLOCK_SAMPLES:
                self._flush_chunks()
        i = 0
        while events[i].type != EVENT_LIST_TERMINATED:
            ev = events[i]
            if ev.type == EVENT_PHONEME:
                name = bytes(ev.id.string).split(b"\0", 1)[0].decode("utf-8", "replace")
                self._events.append((int(ev.sample), name))
            elif ev.type == EVENT_WORD:
                # text_position counts characters from 1 (POS_CHARACTER).
                self._words.append((len(self._events), int(ev.text_position) - 1, int(ev.length)))
            i += 1
        return 0

    def _flush_chunks(self) -> None:
        if self._chunks:
            self._blocks.append(np.concatenate(self._chunks))
        self._chunks, self._pending = [], 0

    def synthesize(
        self, text: str, voice: str, as_float: bool = False
    ) -> tuple[NDArray[Any], tuple[tuple[int, str], ...], tuple[tuple[int, int, int], ...]]:
        """Audio (int16, or float32 in [-1, 1) with ``as_float``), phoneme and word events.

        The leading pause is padded to :data:`MIN_LEADING_PAUSE_S` here, while the audio is
        joined, so a long text is never copied twice."""
        with self.lock:
            if self.lib.espeak_SetVoiceByName(voice.encode()) != EE_OK:
                raise FrontendError(f"espeak-ng has no voice {voice!r}")
            self._chunks, self._blocks, self._pending = [], [], 0
            self._events, self._words = [], []
            data = text.encode("utf-8") + b"\0"
            status = self.lib.espeak_Synth(
                data, len(data), 0, POS_CHARACTER, 0, CHARS_UTF8, None, None
            )
            if status != EE_OK:
                raise FrontendError(
                    f"espeak-ng synthesis failed (status {status}) for {text[:40]!r}"
                )
            self.lib.espeak_Synchronize()
            self._flush_chunks()
            blocks, self._blocks = self._blocks, []
            events, words = tuple(self._events), tuple(self._words)
            self._events, self._words = [], []
        names = resolve_switches([name for _, name in events], voice)
        events = tuple((s, name) for (s, _), name in zip(events, names, strict=True))
        need = math.ceil(MIN_LEADING_PAUSE_S * self.sample_rate)
        pad = max(0, need - events[0][0]) if events else 0
        audio = _join_blocks(blocks, pad, np.float32 if as_float else np.int16)
        return audio, tuple((s + pad, name) for s, name in events), words

    def text_to_phonemes(self, text: str, voice: str) -> list[list[str]]:
        """espeak-ng's own transcription (``espeak_TextToPhonemes``, IPA): one list of phoneme
        names per word, clause after clause, stress marks kept. No audio is made."""
        sep = ord("_")
        with self.lock:
            if self.lib.espeak_SetVoiceByName(voice.encode()) != EE_OK:
                raise FrontendError(f"espeak-ng has no voice {voice!r}")
            buf = ctypes.create_string_buffer(text.encode("utf-8") + b"\0")
            ptr = ctypes.c_void_p(ctypes.addressof(buf))
            words: list[list[str]] = []
            while ptr.value:
                out = self.lib.espeak_TextToPhonemes(
                    ctypes.byref(ptr), CHARS_UTF8, PHONEMES_IPA | (sep << 8)
                )
                for word in (out or b"").decode("utf-8", "replace").split():
                    names = [n for n in word.split("_") if n]
                    if names:
                        words.append(names)
        # A switch marker may sit inside a word's name list; it is no phone here.
        flat = resolve_switches([n for w in words for n in w], voice)
        out_words, pos = [], 0
        for w in words:
            kept = [n for n in flat[pos : pos + len(w)] if n]
            pos += len(w)
            if kept:
                out_words.append(kept)
        return out_words


def resolve_switches(names: Sequence[str], voice: str) -> list[str]:
    """Phoneme ``names`` with espeak-ng's language-switch markers made pauses (``""``) and
    each phone of a switched-to language that the inventory lacks made its nearest inventory
    phone (see the module docstring). ``voice`` is the main voice (``cs``, ``en-us``)."""
    from synthesis import inventory
    from synthesis.inventory.nearest import nearest

    main = voice.split("-")[0]
    foreign: str | None = None
    out: list[str] = []
    for name in names:
        marker = LANGUAGE_SWITCH.fullmatch(name)
        if marker is not None:
            lang = marker.group(1)
            foreign = None if lang.split("-")[0] == main else lang
            out.append("")
            continue
        if foreign is not None and name and not inventory.is_known(inventory.canonical(name)):
            mapped = nearest(name)
            log.info("espeak-ng spoke %r of %s; shown as the inventory's %r", name, foreign, mapped)
            name = mapped
        out.append(name)
    return out


def _join_blocks(
    blocks: list[NDArray[np.int16]], pad: int, dtype: type[np.generic]
) -> NDArray[Any]:
    """One array of ``pad`` zeros and then ``blocks`` (int16 samples), as int16 or as float32
    scaled to [-1, 1); each block is released once it is copied, so the peak is one copy."""
    out = np.empty(pad + sum(b.shape[0] for b in blocks), dtype=dtype)
    out[:pad] = 0
    pos = pad
    scale = np.float32(1.0 / 32768.0)
    while blocks:
        block = blocks.pop(0)
        view = out[pos : pos + block.shape[0]]
        view[:] = block
        if dtype is np.float32:
            view *= scale
        pos += block.shape[0]
    return out


def _zero_length_shares(symbols: list[str], bounds: list[int], zero: list[bool]) -> list[int]:
    """Give each zero-length phone its share of a neighbour; returns the new boundaries.

    ``bounds`` has len(symbols) + 1 sample positions; ``zero[i]`` marks a named phone with no
    samples. A run of zero-length phones takes time from the speech phone before it (its
    sound is inside that phone), else from the speech phone after it, split by typical
    durations. Pauses never donate.
    """
    from synthesis.frontend.czech_rules import typical_duration

    out = list(bounds)
    n = len(symbols)
    i = 0
    while i < n:
        if not zero[i]:
            i += 1
            continue
        j = i
        while j < n and zero[j]:
            j += 1
        run = list(range(i, j))
        before = i - 1 if i > 0 and symbols[i - 1] != PAUSE else None
        after = j if j < n and symbols[j] != PAUSE else None
        donor = before if before is not None else after
        if donor is None:
            i = j
            continue
        members = [donor, *run] if donor == before else [*run, donor]
        weights = np.array([typical_duration(symbols[k]) for k in members])
        lo, hi = out[members[0]], out[members[-1] + 1]
        cuts = lo + np.round(np.cumsum(weights) / weights.sum() * (hi - lo)).astype(int)
        for k, cut in zip(members, cuts, strict=True):
            out[k + 1] = int(cut)
        i = j
    return out


def events_to_phones(
    events: tuple[tuple[int, str], ...], n_samples: int, sample_rate: int
) -> list[Phone]:
    """Turn espeak-ng phoneme events into contiguous phones covering ``[0, n_samples]``.

    Each event starts a phone that ends at the next event; empty names are pauses (adjacent
    ones are merged by :func:`~synthesis.frontend.phones.canonical_phones`, with every other
    pause spelling); audio before the first event is a leading pause. A named phone with zero
    samples (espeak emits a few, e.g. a coda *l*) gets its share of a neighbour
    (:func:`_zero_length_shares`), so every named event gives exactly one phone.
    """
    return event_phones(events, n_samples, sample_rate)[0]


def event_phones(
    events: tuple[tuple[int, str], ...], n_samples: int, sample_rate: int
) -> tuple[list[Phone], list[int]]:
    """:func:`events_to_phones` and, per event, the index of its phone in the list (-1 for a
    pause event with no samples of its own)."""
    if n_samples <= 0 or not events:
        raise FrontendError("espeak-ng produced no audio or no phoneme events for this text")
    marks: list[tuple[int, str, int]] = []
    if events[0][0] > 0:
        marks.append((0, "", -1))
    marks.extend((min(max(s, 0), n_samples), name, k) for k, (s, name) in enumerate(events))
    # Events out of order (never seen, but the phones must not overlap) keep the latest start.
    starts = np.maximum.accumulate([m[0] for m in marks]).tolist()
    symbols = [m[1].strip() or PAUSE for m in marks]
    bounds = [*starts, n_samples]
    zero = [bounds[i + 1] <= bounds[i] and symbols[i] != PAUSE for i in range(len(marks))]
    if any(zero):
        log.info(
            "espeak-ng gave zero-length phone(s) %s; each takes a share of its neighbour",
            [symbols[i] for i, z in enumerate(zero) if z],
        )
        bounds = _zero_length_shares(symbols, bounds, zero)
    phones: list[Phone] = []
    index = [-1] * len(events)
    for i, (_, _, k) in enumerate(marks):
        if bounds[i + 1] <= bounds[i]:
            if symbols[i] != PAUSE:
                log.warning("espeak-ng phone %r has no room to take time from", symbols[i])
            continue
        if k >= 0:
            index[k] = len(phones)
        phones.append(Phone(symbols[i], bounds[i] / sample_rate, bounds[i + 1] / sample_rate))
    return phones, index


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
        """The raw synthesis: int16 audio and phoneme events, for callers that want them.

        The audio starts with at least :data:`MIN_LEADING_PAUSE_S` of silence."""
        self.check_language(language)
        engine = _Engine.get()
        audio, events, words = engine.synthesize(clean_text(text), language)
        return RawSynthesis(audio, events, engine.sample_rate, words)

    def text_to_phonemes(self, text: str, language: str = "cs") -> list[list[str]]:
        """espeak-ng's own transcription of ``text`` without synthesis: one list of IPA
        phoneme names per word (``espeak_TextToPhonemes``; stress marks kept)."""
        self.check_language(language)
        return _Engine.get().text_to_phonemes(clean_text(text), language)

    def utterance(self, text: str, language: str = "cs") -> Utterance:
        """Synthesize ``text`` with the espeak-ng voice for ``language``.

        The audio goes straight from espeak-ng's blocks into one float32 array, so memory is
        about one copy of the audio (4 bytes a sample) at any length."""
        self.check_language(language)
        engine = _Engine.get()
        audio, events, _ = engine.synthesize(clean_text(text), language, as_float=True)
        return _utterance(audio, events, engine.sample_rate, text, language)

    @staticmethod
    def to_utterance(raw: RawSynthesis, text: str, language: str) -> Utterance:
        """The :class:`Utterance` of one raw synthesis: its phones, float audio and energy."""
        audio = raw.audio.astype(np.float32)
        audio *= np.float32(1.0 / 32768.0)
        return _utterance(audio, raw.events, raw.sample_rate, text, language)


def _utterance(
    audio: NDArray[np.float32],
    events: tuple[tuple[int, str], ...],
    sample_rate: int,
    text: str,
    language: str,
) -> Utterance:
    phones = events_to_phones(events, audio.shape[0], sample_rate)
    if all(p.symbol == PAUSE for p in phones):
        raise NothingToSay(f"espeak-ng found nothing to say in {text[:60]!r}; give words to say")
    phones = canonical_phones(phones, source="espeak-ng")
    return Utterance(
        text=text,
        language=language,
        phones=tuple(phones),
        audio=audio,
        sample_rate=sample_rate,
        energy=phone_energy(audio, phones, sample_rate),
    )
