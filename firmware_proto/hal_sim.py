"""HAL for tests and the PC: a simulated clock, a recorded pulse log, a byte-buffer UART.

All of it runs under CPython and MicroPython alike; tests step the clock by hand.

MicroPython-compatible.
"""

from firmware_proto.hal import Clock, Pwm, Uart


class SimClock(Clock):
    """A clock that moves only when told: ``advance_ms``; ``sleep_us`` advances it too."""

    def __init__(self, start_ms=0):
        self._us = start_ms * 1000

    def ticks_ms(self):
        return self._us // 1000

    def ticks_diff(self, a, b):
        return a - b

    def sleep_us(self, us):
        self._us += int(us)

    def advance_ms(self, ms):
        """Move time on by ``ms`` milliseconds."""
        self._us += int(ms * 1000)


class PulseLog(Pwm):
    """A PWM output that records every pulse width set, with the clock's time.

    ``entries`` is a list of ``(t_ms, pulse_us)``; ``pulse_us`` is None where the pulses were
    released. ``max_entries`` bounds memory (the oldest entries go first).
    """

    def __init__(self, clock, max_entries=100000):
        self.clock = clock
        self.entries = []
        self.max_entries = max_entries
        self.pulse_us = None

    def _record(self, value):
        self.pulse_us = value
        self.entries.append((self.clock.ticks_ms(), value))
        if len(self.entries) > self.max_entries:
            del self.entries[0 : len(self.entries) - self.max_entries]

    def set_pulse_us(self, us):
        self._record(float(us))

    def release(self):
        self._record(None)


class BufferUart(Uart):
    """A UART whose receive side is fed by ``inject`` and whose writes are kept in ``sent``."""

    def __init__(self):
        self._rx = bytearray()
        self.sent = []
        self.baudrate = 1000000

    def inject(self, data):
        """Bytes arriving from the bus."""
        self._rx.extend(data)

    def read(self):
        if not self._rx:
            return None
        data = bytes(self._rx)
        self._rx = bytearray()
        return data

    def write(self, data):
        self.sent.append(bytes(data))

    def take(self):
        """Everything written since the last call, as one bytes object."""
        data = b"".join(self.sent)
        self.sent = []
        return data

    def set_baudrate(self, bps):
        self.baudrate = bps


class SecondsClock(Clock):
    """A Clock HAL over any ``now()`` in seconds (e.g. the simulator's bus clock).

    It lets the node's channels sit on another bus's dispatcher and keep that bus's time.
    ``sleep_us`` does not wait: the host bus models reply delays itself.
    """

    def __init__(self, now):
        self._now = now

    def ticks_ms(self):
        return int(self._now() * 1000)

    def ticks_diff(self, a, b):
        return a - b

    def sleep_us(self, us):
        pass
