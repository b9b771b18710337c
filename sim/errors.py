"""The one error type of the simulator's setup: which setting, what is wrong, the fix."""

from __future__ import annotations


class SetupError(ValueError):
    """A bad setting of a simulated bus: ``key`` (e.g. ``drop``, ``baudrate``), ``problem``
    and ``fix``. The app side relocates it into a head file (file, full key, fix)."""

    def __init__(self, key: str, problem: str, fix: str) -> None:
        self.key, self.problem, self.fix = key, problem, fix
        super().__init__(f"{key}: {problem}; {fix}")
