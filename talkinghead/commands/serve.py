"""``talkinghead serve``: the live head service (HTTP + WebSocket, the browser twin).

One process holds the bus, the models and the front end warm; its first stdout line is its
URL, ``http://HOST:PORT``, printed once it listens. The API is in
:mod:`talkinghead.serve.app`; the engine in :mod:`talkinghead.serve.service`. SIGINT or
SIGTERM stops it; the head is left as ``on_exit`` says.
"""

from __future__ import annotations

import argparse
import os
import sys
from pathlib import Path

TOKEN_ENV = "TALKINGHEAD_TOKEN"


def register(sub: argparse._SubParsersAction) -> None:
    """Add the ``serve`` subcommand."""
    p = sub.add_parser(
        "serve",
        help="serve the head live: POST /say, POST /stop, GET /status, WS /live, the twin page",
        description=(
            "Hold the head's bus, models and front end warm and speak on request. Prints its "
            "URL first. A non-local --host needs a token (--token or $TALKINGHEAD_TOKEN)."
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
    p.add_argument("--token", help=f"required on every request (default ${TOKEN_ENV})")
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


def run(args: argparse.Namespace) -> int:
    """Bind, bring the head up, print the URL, serve until a signal."""
    from talkinghead.serve.app import bind, build_app, is_local, serve_forever
    from talkinghead.serve.service import HeadService, ServiceOptions

    token = args.token or os.environ.get(TOKEN_ENV) or None
    local = is_local(args.host)
    if not local and token is None:
        raise ValueError(
            f"--host {args.host} is not local: give a token with --token or ${TOKEN_ENV}, "
            "or bind 127.0.0.1"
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
    service = HeadService(options)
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

    try:
        serve_forever(app, sock, announce)
    finally:
        service.close()
    return 0
