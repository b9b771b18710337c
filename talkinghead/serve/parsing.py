"""Where ``POST /say`` bodies are parsed: never on the event loop, big ones not in this process.

A voice (``"speech"``, :mod:`talkinghead.serve.voice`) is aligned in the worker process,
whatever its size. A text request is small (at most 1000 characters) and its check needs espeak-ng's
transcription, which is warm in the service: it is parsed in a worker thread. A body over
:data:`PROCESS_BYTES` is a trajectory CSV (or junk): parsing 1 MB of CSV takes a few hundred
milliseconds of Python, and in a thread it holds the GIL against the event loop, the motion
thread and an in-process simulator (``/status`` took up to 0.5 s with four such clients,
about as long as with the parse on the loop). So it goes to one worker process, started with
the service (``spawn``: a fork would copy the motion thread's locks) at a lower CPU priority,
and only the parsed arrays come back. A worker that dies is replaced, and its request
answered 503.
"""

from __future__ import annotations

import asyncio
import concurrent.futures
import ctypes
import logging
import multiprocessing
import os
import signal
import sys
from collections.abc import Callable, Collection

from talkinghead.serve.requests import RequestError, SayRequest, parse_say

log = logging.getLogger(__name__)

PROCESS_BYTES = 64 * 1024
"""Bodies larger than this are parsed in the worker process (a text body is at most ~6 KB)."""

PR_SET_PDEATHSIG = 1  # <linux/prctl.h>

WORKER_NICE = 10
"""How much lower the worker's CPU priority is: its start (imports) and its parses must not
take the CPU from the motion thread, which has a frame due every 20 ms."""


def _ready() -> bool:
    return True


def _init_worker(nice: int, parent: int) -> None:
    """The worker's start: a lower priority, and death with the service.

    A service killed outright (``kill -9``, the OOM killer) must not leave this process
    behind: it would hold the service's stderr and its port's memory, and an orphan parser is
    of use to nobody. Linux delivers SIGKILL to it when the service's thread that started
    it dies (``PR_SET_PDEATHSIG``); a parent already gone by then is checked for too.
    """
    os.nice(nice)
    if sys.platform.startswith("linux"):
        libc = ctypes.CDLL(None, use_errno=True)
        libc.prctl(PR_SET_PDEATHSIG, signal.SIGKILL, 0, 0, 0)
    if os.getppid() != parent:
        os._exit(0)


class BodyParser:
    """Parses ``/say`` bodies against the service's ``languages`` and ``models``."""

    def __init__(
        self, languages: Callable[[], Collection[str]], models: Callable[[], Collection[str]]
    ) -> None:
        self.languages = languages
        self.models = models
        self._pool: concurrent.futures.ProcessPoolExecutor | None = None

    def _worker(self) -> concurrent.futures.ProcessPoolExecutor:
        if self._pool is None:
            self._pool = concurrent.futures.ProcessPoolExecutor(
                max_workers=1,
                mp_context=multiprocessing.get_context("spawn"),
                initializer=_init_worker,  # background work: the motion thread comes first
                initargs=(WORKER_NICE, os.getpid()),
            )
        return self._pool

    def start(self) -> None:
        """Start the worker process now (about a second), not on the first big body."""
        self._worker().submit(_ready)

    async def parse(self, body: bytes, content_type: str = "application/json") -> SayRequest:
        """The validated request, or a :class:`RequestError` (4xx; 503 if the worker died).

        A body that may carry a voice (multipart, or ``"speech"`` in it) goes to the worker
        process whatever its size: aligning it is seconds of Python and numpy."""
        languages, models = frozenset(self.languages()), tuple(self.models())
        voice = not content_type.startswith("application/json") or b'"speech"' in body
        args = (body, languages, models, content_type)
        if len(body) <= PROCESS_BYTES and not voice:
            return await asyncio.to_thread(parse_say, *args)
        loop = asyncio.get_running_loop()
        try:
            return await loop.run_in_executor(self._worker(), parse_say, *args)
        except concurrent.futures.process.BrokenProcessPool:
            log.warning("the body parser's worker process died; starting another")
            self.close()
            raise RequestError(503, "the body parser restarted; send the request again") from None

    def close(self) -> None:
        """Stop the worker process."""
        if self._pool is not None:
            self._pool.shutdown(wait=False, cancel_futures=True)
            self._pool = None
