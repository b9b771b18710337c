"""The guardian: a small process that outlives the controller (``say``, ``serve``) and, if it
dies without a clean exit (``kill -9``, the OOM killer, a crash of the interpreter), takes
the port and leaves the head as the head file's ``on_exit`` says.

How it runs (``python -m controller.guardian --pid PID``):

- :meth:`Guardian.spawn` starts it early (``say`` does so before synthesis, so its imports
  overlap the controller's start-up), in a session of its own (``start_new_session``): the
  terminal's Ctrl-C and hang-up, sent to the controller's process group, never reach it,
  and it ignores SIGINT and SIGHUP as well. Its stdin is a pipe from the controller, stdout
  ``/dev/null``, stderr the controller's. First it opens a pidfd of the controller (its
  parent), then it imports all a take-over needs (nothing is loaded after a death), and
  holds no port.
- :meth:`Guardian.arm`, once the bus is up: one JSON line, the head (:func:`head_to_dict`,
  port and calibration applied). A controller that ends before that has nothing to guard:
  the guardian exits.
- :meth:`Guardian.release`: the controller has carried out its own exit policy and writes
  ``exit``; the guardian exits at once.
- A death: the pipe reads end-of-file with no ``exit`` (the kernel closes a dead process's
  descriptors, the port's ``flock`` with them), or the pidfd says the controller exited.
  The guardian waits for the port's lock, opens the port exclusively, sets the servos up
  (which clears an expired Bus Watchdog, :mod:`controller.bus_watchdog`, so they take goals
  again), starts the limiter from the present positions (a servo that reads no position or
  has torque off is not moved: it is left as it is), and carries out ``on_exit`` with
  :func:`~controller.exit_policy.apply_exit_policy` (:mod:`controller.takeover`):
  ``neutral`` by the planned time-optimal ramp within every limit
  (:func:`controller.planner.ramp`), then the torque read back; ``torque_off`` and ``hold``
  as the controller would. It closes the port (watchdog off) and exits, 0 if every servo's
  torque was confirmed, 1 otherwise, with one line on stderr saying what it did.

If another live process holds the port when the guardian gets to it (a new controller was
started), that one is in charge: the guardian exits and says so.

What a SIGKILL leaves where the guardian cannot act is in ``controller/README.md``.
"""

from __future__ import annotations

import argparse
import contextlib
import dataclasses
import errno
import json
import logging
import os
import select
import signal
import subprocess
import sys
from pathlib import Path
from typing import TYPE_CHECKING, Any

if TYPE_CHECKING:
    from controller.config import HeadConfig

# Only the standard library at the top: the guardian opens its pidfd before it loads the
# rest (numpy, scipy and the SDK take a second or two on a busy machine).

CLEAN_EXIT = b"exit"
"""What the controller writes once its own exit policy is done."""

EXIT_WAIT_S = 5.0
"""After an end-of-file, how long the guardian waits for the controller to be gone."""

REAP_WAIT_S = 2.0
"""How long a controller waits for its guardian to exit after a clean exit."""


def head_to_dict(head: HeadConfig) -> dict[str, Any]:
    """``head`` as the parsed-TOML form :func:`~controller.config.head_from_dict` reads back
    (JSON-ready; the calibration is already in the servos, the ``[sim]`` table left out)."""

    def table(obj: Any) -> dict[str, Any]:
        return {k: v for k, v in dataclasses.asdict(obj).items() if v is not None}

    return {
        "head": {"name": head.name},
        "bus": table(head.bus),
        "servos": [table(s) for s in head.servos],
        "idle": table(head.idle),
    }


class Guardian:
    """The controller's end of one guardian process (see the module docstring)."""

    def __init__(self, proc: subprocess.Popen[bytes]) -> None:
        self.proc = proc
        self.armed = False

    @property
    def pid(self) -> int:
        """The guardian's process id."""
        return self.proc.pid

    @classmethod
    def spawn(cls) -> Guardian:
        """Start a guardian of this process; ``OSError`` if it cannot be started."""
        package_root = Path(__file__).resolve().parents[1]  # this very code, whatever cwd
        proc = subprocess.Popen(
            [sys.executable, "-m", "controller.guardian", "--pid", str(os.getpid())],
            stdin=subprocess.PIPE,
            stdout=subprocess.DEVNULL,
            cwd=package_root,
            start_new_session=True,
        )
        return cls(proc)

    def arm(self, head: HeadConfig) -> None:
        """The bus is up: from now on a death of this process gets ``head``'s ``on_exit``
        (``head`` as the bus uses it: port, calibration). ``OSError`` if the guardian is
        gone."""
        line = json.dumps({"head": head_to_dict(head), "source": head.source})
        self._send(line.encode("utf-8"))
        self.armed = True

    def release(self) -> None:
        """The controller's exit policy is done (or the bus never came up): the guardian
        exits (reaped if it does so within :data:`REAP_WAIT_S`)."""
        stdin = self.proc.stdin
        if stdin is not None and not stdin.closed:
            with contextlib.suppress(OSError):
                self._send(CLEAN_EXIT)
            with contextlib.suppress(OSError):
                stdin.close()
        with contextlib.suppress(subprocess.TimeoutExpired):
            self.proc.wait(REAP_WAIT_S)

    def _send(self, line: bytes) -> None:
        assert self.proc.stdin is not None
        self.proc.stdin.write(line + b"\n")
        self.proc.stdin.flush()


# --- the guardian process ------------------------------------------------------------------


def _say(text: str) -> None:
    with contextlib.suppress(OSError):
        sys.stderr.write(f"talkinghead guardian: {text}\n")
        sys.stderr.flush()


def _watch_pid(pid: int) -> int | None:
    """A pidfd of the controller ``pid`` if it is still this process's parent (None if the
    system has no pidfds; -1 if the controller is gone already)."""
    try:
        fd = os.pidfd_open(pid)
    except (AttributeError, OSError) as exc:
        if getattr(exc, "errno", None) == errno.ESRCH:
            return -1
        return None
    if os.getppid() != pid:  # it died before the pidfd was opened: the pid may be another's
        os.close(fd)
        return -1
    return fd


class Link:
    """The pipe from the controller, read line by line (unbuffered), and its pidfd.

    ``pidfd``: None where the system has none (the pipe alone then tells of a death), -1
    when the controller is known to be gone already.
    """

    def __init__(self, fd: int, pidfd: int | None) -> None:
        self.fd = fd
        self.pidfd = pidfd
        self.data = b""
        self.ended = pidfd == -1  # end-of-file read, or the controller exited

    def line(self) -> bytes | None:
        """The next line; None once the controller has ended and sent nothing more."""
        while b"\n" not in self.data and not self.ended:
            watched = [self.fd] if self.pidfd is None or self.pidfd < 0 else [self.fd, self.pidfd]
            readable, _, _ = select.select(watched, [], [])
            if self.fd in readable:
                chunk = os.read(self.fd, 65536)
                self.data += chunk
                self.ended = not chunk
            if self.pidfd is not None and self.pidfd in readable:
                self.ended = True
        if self.ended and b"\n" not in self.data:
            os.set_blocking(self.fd, False)
            with contextlib.suppress(OSError):  # what it wrote before it went is there
                self.data += os.read(self.fd, 65536)
        if b"\n" not in self.data:
            return None
        line, _, self.data = self.data.partition(b"\n")
        return line

    def wait_gone(self) -> None:
        """After an end-of-file, let the controller finish exiting (its descriptors, the
        port's lock among them, are released by then), for at most :data:`EXIT_WAIT_S`."""
        if self.pidfd is not None and self.pidfd >= 0:
            select.select([self.pidfd], [], [], EXIT_WAIT_S)


def main(argv: list[str] | None = None) -> int:
    """``python -m controller.guardian --pid PID``: see the module docstring."""
    for sig in (signal.SIGINT, signal.SIGHUP):
        signal.signal(sig, signal.SIG_IGN)
    parser = argparse.ArgumentParser(prog="python -m controller.guardian")
    parser.add_argument("--pid", type=int, required=True, help="the controller's process id")
    pid = parser.parse_args(argv).pid
    link = Link(sys.stdin.fileno(), _watch_pid(pid))
    logging.basicConfig(level=logging.WARNING, format="talkinghead guardian: %(message)s")
    from controller import takeover  # all a take-over needs, loaded while the controller runs
    from controller.config import ConfigError, head_from_dict

    first = link.line()
    if first is None or first.strip() == CLEAN_EXIT:
        return 0  # it ended before its bus was up: nothing to guard
    try:
        config = json.loads(first)
        head = head_from_dict(config["head"], str(config.get("source", "<controller>")))
    except (ValueError, KeyError, TypeError, ConfigError) as exc:
        _say(f"the controller's head could not be read ({exc}); nothing guarded")
        return 2
    while (message := link.line()) is not None:
        if message.strip() == CLEAN_EXIT:
            return 0
    link.wait_gone()
    return takeover.run(head, pid, _say)


if __name__ == "__main__":
    sys.exit(main())
