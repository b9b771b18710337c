"""The device-side package stands alone: ``dynamixel`` imports no other package of the
project and nothing outside the standard library; ``sim`` and ``firmware_proto`` reach each
other only through it (the codec used to live in firmware_proto, imported by sim)."""

from __future__ import annotations

import sys
from pathlib import Path

from tests.harness.layers import imported_packages

ROOT = Path(__file__).resolve().parents[2]
PROJECT = {"synthesis", "face", "controller", "sim", "firmware_proto", "talkinghead", "capture"}


def _imports(package: str) -> dict[str, set[str]]:
    return {
        str(path.relative_to(ROOT)): imported_packages(path)
        for path in sorted((ROOT / package).rglob("*.py"))
    }


def test_dynamixel_needs_only_the_standard_library() -> None:
    for path, names in _imports("dynamixel").items():
        outside = {n for n in names if n != "dynamixel" and n not in sys.stdlib_module_names}
        assert not outside, f"{path} imports {sorted(outside)}"
        assert not names & PROJECT, path


def test_sim_and_firmware_share_only_the_device_package() -> None:
    for path, names in _imports("sim").items():
        assert "firmware_proto" not in names, path
    for path, names in _imports("firmware_proto").items():
        assert "sim" not in names, path
    assert any("dynamixel" in names for names in _imports("sim").values())
    assert any("dynamixel" in names for names in _imports("firmware_proto").values())
