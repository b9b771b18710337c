"""The firmware's tests inside MicroPython (:mod:`.harness`; ``mp_runner.py`` and ``mp_shims/``
run on the board's side)."""
