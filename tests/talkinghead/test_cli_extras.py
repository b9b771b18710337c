"""A missing optional extra is named, with the command that installs it.

Fakes: the absent packages. Setting ``sys.modules[name] = None`` in a fresh interpreter makes
``import name`` fail as it does where the extra was never installed.
"""

from __future__ import annotations

import subprocess
import sys

import pytest


@pytest.mark.parametrize(
    ("absent", "argv", "extra"),
    [
        ("dynamixel_sdk", ["say", "ahoj"], "hardware"),
        ("trimesh", ["render", "ahoj", "--out", "x.png"], "render"),
    ],
)
def test_missing_extra_is_one_line(absent: str, argv: list[str], extra: str) -> None:
    code = (
        f"import sys; sys.modules[{absent!r}] = None\n"
        "from talkinghead.cli import main\n"
        f"sys.exit(main({argv!r}))\n"
    )
    proc = subprocess.run([sys.executable, "-c", code], capture_output=True, text=True, timeout=120)
    assert proc.returncode == 2
    assert f"talkinghead[{extra}]" in proc.stderr
    assert "Traceback" not in proc.stderr


def test_trajectories_need_no_extra() -> None:
    # The trajectory path must not import OpenGL or the SDK.
    code = (
        "import sys\n"
        "for m in ('pyrender', 'OpenGL', 'trimesh', 'dynamixel_sdk', 'serial'):\n"
        "    sys.modules[m] = None\n"
        "from talkinghead.cli import main\n"
        "sys.exit(main(['trajectory', 'mama', '--backend', 'czech-rules']))\n"
    )
    proc = subprocess.run([sys.executable, "-c", code], capture_output=True, text=True, timeout=120)
    assert proc.returncode == 0, proc.stderr
    assert (
        proc.stdout.splitlines()[0] == "t,lip_opening,lip_protrusion,upper_lip_raise,jaw_rotation"
    )
