"""``from __future__ import annotations`` inside MicroPython (which ignores annotations)."""

annotations = None
