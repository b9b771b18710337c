"""Stand-in for ``hypothesis.strategies`` inside MicroPython: every strategy is inert."""


class _Strategy:
    def __getattr__(self, name):
        return lambda *args, **kwargs: self

    def __or__(self, other):
        return self


_STRATEGY = _Strategy()


def composite(fn):
    return lambda *args, **kwargs: _STRATEGY


def __getattr__(name):
    return lambda *args, **kwargs: _STRATEGY
