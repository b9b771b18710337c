"""The shared codec (protocol, control_table, dispatch) runs under real MicroPython.

MicroPython 1.27 compiled to WebAssembly runs under Node.js. It has no host filesystem,
so the script writes the three module sources into MicroPython's in-memory filesystem as
a ``firmware_proto`` package, then imports and exercises them exactly as the firmware does.
Skipped where Node.js or the npm package is missing (``make install`` fetches it).
"""

from __future__ import annotations

import shutil
import subprocess
from pathlib import Path

import pytest

from sim.models import xl430_w250

ROOT = Path(__file__).resolve().parents[2]
MICROPYTHON = ROOT / "node_modules/@micropython/micropython-webassembly-pyscript/micropython.mjs"
MODULES = ("protocol", "control_table", "dispatch")

# MicroPython-only test body: no f-strings with '=', no typing, no dataclasses.
BODY = r"""
from firmware_proto import protocol as p
from firmware_proto.control_table import ControlTable
from firmware_proto.dispatch import Device, Dispatcher

assert p.build_packet(1, p.INST_PING) == b"\xff\xff\xfd\x00\x01\x03\x00\x01\x19\x4e"
assert p.crc16(b"\xff\xff\xfd\x00\x01\x07\x00\x55\x00\x06\x04\x26") == 0x5D65
assert p.unstuff(p.stuff(b"\xff\xff\xfd\xff\xff\xfd")) == b"\xff\xff\xfd\xff\xff\xfd"
assert p.le_value(p.le_bytes(-5, 4), 0, 4, True) == -5

parser = p.Parser()
junk = b"\x00\xff\xff\xfd\x00\x01\x20\x00"
got = parser.feed(junk + p.build_packet(2, p.INST_PING))
got = got + parser.expire()
assert [q.id for q in got] == [2], got

table = ControlTable(FIELDS)
assert table.get("model_number") == 1060
devices = []
for i in (1, 2):
    d = Device(ControlTable(FIELDS))
    d.table.set("id", i)
    d.table.set("present_position", 2000 + i)
    devices.append(d)
bus = Dispatcher(devices)

def ask(dxl_id, inst, params=b""):
    (packet,) = p.Parser().feed(p.build_packet(dxl_id, inst, params))
    return [p.Parser().feed(r.packet)[0] for r in bus.handle(packet)]

assert [r.id for r in ask(p.BROADCAST_ID, p.INST_PING)] == [1, 2]
assert ask(1, p.INST_PING)[0].data == b"\x24\x04\x2e"
replies = ask(p.BROADCAST_ID, p.INST_SYNC_READ, b"\x84\x00\x04\x00\x02\x01")
assert [p.le_value(r.data, 0, 4, True) for r in replies] == [2002, 2001]
assert ask(1, p.INST_WRITE, b"\x74\x00" + p.le_bytes(1234, 4))[0].error == 0
assert devices[0].table.get("goal_position") == 1234
assert ask(1, p.INST_WRITE, b"\x07\x00\xfd")[0].error == p.ERR_DATA_RANGE
assert ask(1, p.INST_WRITE, b"\x40\x00\x01")[0].error == 0
assert ask(1, p.INST_WRITE, b"\x07\x00\x05")[0].error == p.ERR_ACCESS
assert ask(1, 0x77)[0].error == p.ERR_INSTRUCTION
print("MICROPYTHON CODEC OK")
"""


def build_script() -> str:
    """One MicroPython script: write the package into the VFS, then run the body."""
    lines = [
        "import os",
        "try:",
        "    os.mkdir('/firmware_proto')",
        "except OSError:",
        "    pass",
        "open('/firmware_proto/__init__.py', 'w').close()",
    ]
    for name in MODULES:
        source = (ROOT / "firmware_proto" / f"{name}.py").read_text(encoding="utf-8")
        lines.append(f"with open('/firmware_proto/{name}.py', 'w') as f:")
        lines.append(f"    f.write({source!r})")
    lines.append("import sys")
    lines.append("sys.path.insert(0, '/')")
    lines.append(f"FIELDS = {xl430_w250.FIELDS!r}")
    return "\n".join(lines) + "\n" + BODY


@pytest.mark.skipif(
    shutil.which("node") is None or not MICROPYTHON.exists(),
    reason="needs node and @micropython/micropython-webassembly-pyscript (make install)",
)
def test_codec_runs_under_micropython(tmp_path: Path) -> None:
    script = tmp_path / "codec_check.py"
    script.write_text(build_script(), encoding="utf-8")
    result = subprocess.run(
        ["node", str(MICROPYTHON), str(script)],
        capture_output=True,
        text=True,
        timeout=120,
        check=False,
    )
    assert "MICROPYTHON CODEC OK" in result.stdout, result.stdout + result.stderr
