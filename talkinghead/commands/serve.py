"""``talkinghead serve``: the live head service (HTTP + WebSocket, the browser twin).

One process holds the bus, the models and the front end warm; its first stdout line is its
URL, ``http://HOST:PORT``, printed once it listens (a wildcard bind, ``0.0.0.0``, is named by
its loopback address, which works on this machine; the log names the host for others). The
API is in :mod:`talkinghead.serve.app`; the engine in :mod:`talkinghead.serve.service`.
SIGINT or SIGTERM stops it within the server's graceful-shutdown deadline (2 s), the head
is left as ``on_exit`` says, and it exits 130 for either signal, as ``say`` does.

The token is never an argument (a command line is visible to every user in ``ps``): it
comes from ``$TALKINGHEAD_TOKEN`` or the first line of ``--token-file``.
"""

from __future__ import annotations

import argparse
import logging
import os
import signal
import socket
import stat
import sys
from pathlib import Path

TOKEN_ENV = "TALKINGHEAD_TOKEN"

EXIT_SIGNAL = 130
"""Exit status after SIGINT or SIGTERM (the head left as ``on_exit`` says), as ``say``."""

log = logging.getLogger("talkinghead.serve")


def register(sub: argparse._SubParsersAction) -> None:
    """Add the ``serve`` subcommand."""
    p = sub.add_parser(
        "serve",
        help="serve the head live: POST /say, POST /stop, GET /status, WS /live, the twin page",
        description=(
            "Hold the head's bus, models and front end warm and speak on request. Prints its "
            "URL first. A non-local --host needs a token ($TALKINGHEAD_TOKEN or --token-file). "
            "Logs one line per request on stderr (-q: warnings only; -v: more). SIGINT or "
            "SIGTERM: exit 130 with the head as on_exit says."
        ),
    )
    p.add_argument("--head", type=Path, help="head file (default: the shipped six-servo mouth)")
    p.add_argument("--bus", help="'sim' or a serial port such as /dev/ttyUSB0 (default: head's)")
    p.add_argument("--host", default="127.0.0.1", help="address to bind (default 127.0.0.1)")
    p.add_argument("--port", type=int, default=8765, help="TCP port (default 8765; 0: any free)")
    p.add_argument(
        "--idle",
        choices=("on", "off"),
        help="life between sentences (breathing, blinks, gaze); default: the head file's [idle]",
    )
    p.add_argument(
        "--plan",
        choices=("on", "off"),
        default="on",
        help="plan each utterance's servo goals within the servos' velocity, acceleration and "
        "lag (default on, as say); off: lead times and the limiter only. A request's "
        '"plan": true|false overrides it',
    )
    p.add_argument(
        "--token-file",
        type=Path,
        metavar="FILE",
        help=f"read the token every request must carry from FILE's first line (or set "
        f"${TOKEN_ENV}); keep the file private (chmod 600)",
    )
    p.add_argument("--token", help=argparse.SUPPRESS)  # refused with the way to do it instead
    p.add_argument(
        "--model",
        action="append",
        default=[],
        metavar="NAME=PATH",
        help="also offer a trained model file under NAME (repeatable)",
    )
    p.add_argument(
        "--trust-model",
        action="store_true",
        help="also load pickle/joblib --model files, which can run code; only for files you "
        "trust (model files are JSON data otherwise)",
    )
    p.add_argument(
        "--sink",
        choices=("auto", "sounddevice", "wav"),
        default="auto",
        help="audio output: a sound card if there is one (auto), else none (wav: no file)",
    )
    p.add_argument("--gltf", type=Path, help="serve this head.glb to the page (default: export)")
    p.add_argument("--three", type=Path, help="three.js package folder (default node_modules)")
    p.set_defaults(func=run)


def _models(specs: list[str]) -> dict[str, str]:
    out = {}
    for spec in specs:
        name, sep, path = spec.partition("=")
        if not sep or not name or not path:
            raise ValueError(f"--model {spec!r}: give NAME=PATH, e.g. --model cart=cart.json")
        if not Path(path).is_file():
            raise ValueError(f"--model {spec!r}: no file {path}; train one with talkinghead train")
        out[name] = path
    return out


def read_token(args: argparse.Namespace) -> str | None:
    """The token from ``--token-file`` or ``$TALKINGHEAD_TOKEN`` (None if neither)."""
    if args.token is not None:
        raise ValueError(
            f"--token puts the token on the command line, which every user sees in ps; set "
            f"${TOKEN_ENV} or put it in a file for --token-file FILE"
        )
    if args.token_file is None:
        return os.environ.get(TOKEN_ENV) or None
    path: Path = args.token_file
    try:
        if not path.is_file():
            raise ValueError(f"--token-file {path}: no such file; write the token into one")
        mode = path.stat().st_mode
        lines = path.read_text(encoding="utf-8").splitlines()
    except (OSError, UnicodeDecodeError) as exc:
        raise ValueError(f"--token-file {path}: cannot read it ({exc})") from None
    token = lines[0].strip() if lines else ""
    if not token:
        raise ValueError(f"--token-file {path}: the first line is empty; write the token there")
    if mode & (stat.S_IRWXG | stat.S_IRWXO):
        log.warning("--token-file %s can be read by other users; chmod 600 it", path)
    return token


def run(args: argparse.Namespace) -> int:
    """Bind, bring the head up, print the URL, serve until a signal."""
    from talkinghead.serve.app import build_app
    from talkinghead.serve.logs import configure, verbosity_of
    from talkinghead.serve.middleware import is_local
    from talkinghead.serve.server import bind, serve_forever
    from talkinghead.serve.service import LiveService, ServiceOptions

    configure(verbosity_of(args))
    token = read_token(args)
    local = is_local(args.host)
    if not local and token is None:
        raise ValueError(
            f"--host {args.host} is not local: give a token in ${TOKEN_ENV} or with "
            "--token-file FILE, or bind 127.0.0.1"
        )
    if not 0 <= args.port <= 65535:
        raise ValueError(f"--port {args.port}: use 0 .. 65535")
    if args.gltf is not None and not args.gltf.is_file():
        raise ValueError(f"--gltf {args.gltf}: no such file; write one with talkinghead export")
    options = ServiceOptions(
        head=args.head,
        bus=args.bus,
        idle=None if args.idle is None else args.idle == "on",
        plan=args.plan == "on",
        sink=args.sink,
        models=_models(args.model),
        trust_model=args.trust_model,
    )
    try:
        sock = bind(args.host, args.port)
    except OSError as exc:
        raise ValueError(
            f"cannot listen on {args.host}:{args.port} ({exc.strerror}); pick another --port"
        ) from None
    service = LiveService(options)
    try:
        service.start()
    except BaseException as exc:
        sock.close()
        service.close()
        if isinstance(exc, ValueError | KeyboardInterrupt):
            raise
        print(f"talkinghead serve: error: the head did not come up: {exc}", file=sys.stderr)
        return 1
    app = build_app(service, token=token, local=local, three_dir=args.three, gltf=args.gltf)

    def announce(url: str) -> None:
        print(url, flush=True)
        if args.host in ("0.0.0.0", "::"):
            port = url.rsplit(":", 1)[1]
            log.info(
                "listening on every interface; from another machine: http://%s:%s",
                socket.gethostname(),
                port,
            )

    try:
        stopped_by = serve_forever(app, sock, announce, on_signal=service.begin_close)
    finally:
        service.close()
    if stopped_by is None:
        return 0
    print(
        f"talkinghead serve: {signal.Signals(stopped_by).name}: stopped; the head is left as "
        "on_exit says",
        file=sys.stderr,
    )
    if not service.running:
        # Nothing is left to do: the head is at its on_exit, the bus closed. The interpreter's
        # teardown of the models would take another second of CPU here (1.4 s measured on a
        # loaded machine), past the 3 s a supervisor's SIGTERM is given before its SIGKILL.
        sys.stdout.flush()
        sys.stderr.flush()
        logging.shutdown()
        os._exit(EXIT_SIGNAL)
    return EXIT_SIGNAL
