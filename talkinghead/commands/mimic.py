"""``talkinghead mimic (--camera N | VIDEO)``: the head follows a face live (servos through the
safety limiter, and the virtual twin); a video file stands in for a camera."""

from __future__ import annotations

import argparse
import json
import sys
from pathlib import Path
from typing import Any

from talkinghead.outputs import add_view_options
from talkinghead.progress import tell


def register(sub: argparse._SubParsersAction) -> None:
    """Add the ``mimic`` subcommand."""
    p = sub.add_parser(
        "mimic",
        help="the head follows a face live: a camera, or a video file played as one",
        description=(
            "Reads a face frame by frame (MediaPipe Face Mesh, offline) and drives the head "
            "with it as the frames come: mouth, jaw, blinks, gaze, brows and smile, each "
            "servo through the safety limiter. A video file is delivered at its own frame "
            "rate, as a camera would (frames the capture has no time for are dropped). "
            "Without a face the head holds, then eases to rest. With no hardware named the "
            "simulated bus is started on a pty and the real dynamixel-sdk drives it."
        ),
    )
    p.add_argument("video", nargs="?", type=Path, help="a video file to follow instead of a camera")
    p.add_argument("--camera", type=int, metavar="N", help="follow camera N (0: the first)")
    p.add_argument("--head", type=Path, help="head file (default: the shipped six-servo mouth)")
    p.add_argument("--bus", help="'sim' or a serial port such as /dev/ttyUSB0 (default: head's)")
    p.add_argument(
        "--calibration",
        help="the speaker's rest and range: a JSON from capture --save-calibration, or a video "
        "of them speaking (default: learned live, from the first --warmup seconds on)",
    )
    p.add_argument(
        "--warmup",
        type=float,
        default=1.0,
        metavar="SECONDS",
        help="without --calibration: seconds of face frames that set the speaker's rest and "
        "range while the head holds rest (default 1; it keeps adapting after)",
    )
    p.add_argument(
        "--duration",
        type=float,
        metavar="SECONDS",
        help="stop after this long (default: the video's end; a camera runs until Ctrl-C)",
    )
    p.add_argument("--report", type=Path, help="write the run report as JSON")
    p.add_argument("--video", dest="video_out", type=Path,
                   help="write commanded | measured twin side by side, MP4")  # fmt: skip
    p.add_argument("--out", type=Path, help="write the captured parameters as a CSV")
    add_view_options(p)
    p.set_defaults(func=run)


def summary(rep: dict[str, Any]) -> dict[str, Any]:
    """The one JSON line ``mimic`` prints; ``None`` where the report lacks a field."""

    def part(*keys: str) -> Any:
        value: Any = rep
        for key in keys:
            value = value.get(key) if isinstance(value, dict) else None
        return value

    fidelity = part("fidelity", "parameters") or {}
    return {
        "frames_sent": part("frames", "sent"),
        "frames_read": part("input", "read"),
        "faces": part("input", "frames"),
        "dropped": part("input", "dropped"),
        "latency_ms": {k: part("latency", "frame_to_goal_ms", k) for k in ("p50", "p95")},
        "r": {name: entry.get("r") for name, entry in fidelity.items()},
        "faults": part("faults", "counts"),
        "ended": part("exit", "ended"),
    }


def run(args: argparse.Namespace) -> int:
    """Run ``mimic``; exit 1 (with the report written) when the bus, the input or an output
    failed."""
    from talkinghead.mimic import MimicOptions, mimic

    opts = MimicOptions(
        video=args.video,
        camera=args.camera,
        head=args.head,
        bus=args.bus,
        calibration=args.calibration,
        warmup=args.warmup,
        duration=args.duration,
        report=args.report,
        video_out=args.video_out,
        out=args.out,
        mirror=args.mirror,
        window=args.window,
    )
    result = mimic(opts)
    rep = result.report
    print(json.dumps(summary(rep), ensure_ascii=False))
    spans = (rep.get("input") or {}).get("no_face_spans_total") or 0
    if spans:
        secs = rep["input"].get("no_face_s") or 0.0
        where = f"{spans} span{'s' if spans != 1 else ''}"
        tell(f"talkinghead mimic: note: no face for {secs:.2f} s in {where}; the head held, "
             f"then eased to rest (the report lists them)")  # fmt: skip
    if isinstance(result.error, KeyboardInterrupt):
        raise KeyboardInterrupt
    if result.error is not None:
        where = f"; report written to {args.report}" if result.report_written else ""
        print(f"talkinghead mimic: error: {result.error}{where}", file=sys.stderr)
        return 1
    return 0
