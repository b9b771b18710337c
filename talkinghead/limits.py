"""The stated limits of the command line (data). Each refusal names its limit.

- ``MAX_SAY_CHARS``: text given to ``say``. It streams sentence by sentence, so the limit is
  about the text itself (1 M characters is some 18 hours of speech), not about memory.
- ``MAX_CHUNK_CHARS``: longest piece handed to the front end at once; longer sentences are
  cut at clause punctuation, then at spaces, so one synthesis stays short.
- ``LOOKAHEAD_SENTENCES``: how many synthesized sentences may wait ahead of playback.
- ``FPS_RANGE``: frames per second of ``trajectory --fps`` (inclusive).
- ``MAX_FRAMES``: frames one trajectory may have (duration x fps): 2 M frames is 5.5 hours
  at 100 fps, 80 MB of values.
- ``MAX_DURATION_S``: longest trajectory file ``say`` or ``render`` plays (24 hours).
- ``MAX_SPEECH_S``: longest ``--speech`` recording (10 minutes). It is aligned whole before
  it plays (about a third of its length in time, with the wrong-transcript check), so a
  longer one would keep the head waiting; the aligner itself takes up to 30 minutes
  (``synthesis.align.MAX_AUDIO_S``, ``talkinghead align``). The service takes a voice of at
  most ``talkinghead.serve.requests.MAX_VOICE_S`` (120 s) and ``MAX_SPEECH_BYTES`` (16 MiB).
- ``STREAM_IDLE_S``: a streamed utterance (``POST /say`` with ``stream``) that gets no text
  for this long is closed, what it holds spoken, and its report says ``closed_by: timeout``.
- ``MAX_STREAM_CHARS``: text one streamed utterance may gather over all its requests (each
  request's ``text`` is within ``talkinghead.serve.requests.MAX_TEXT_CHARS`` as ever).

Limits that belong to a lower package live there and are named in its refusals too: model
files (``synthesis.models.files.MAX_MODEL_FILE_BYTES``, 32 MiB, checked before a byte is
read; ``MAX_MODEL_NUMBER``, 1e15), head and calibration files
(``controller.config.base.MAX_FILE_BYTES``), label files
(``synthesis.frontend.labels.MAX_LABEL_SECONDS``), answers read by ``say --server``
(``talkinghead.client.MAX_ANSWER_BYTES``).
"""

from __future__ import annotations

MAX_SAY_CHARS = 1_000_000
MAX_CHUNK_CHARS = 400
LOOKAHEAD_SENTENCES = 3
FPS_RANGE = (1.0, 1000.0)
MAX_FRAMES = 2_000_000
MAX_DURATION_S = 24 * 3600.0
MAX_SPEECH_S = 600.0
STREAM_IDLE_S = 10.0
MAX_STREAM_CHARS = 20_000
