"""The three tiny hardware interfaces the node talks to, as base classes to read and subclass.

- **UART** (:class:`Uart`): ``read()`` returns the bytes waiting (``bytes``) or ``None`` and
  never blocks; ``write(data)`` sends a reply and returns once it is on the wire (a half-duplex
  board turns its direction pin back to receive there); ``set_baudrate(bps)``.
- **PWM** (:class:`Pwm`), one per channel: ``set_pulse_us(us)`` sends pulses of that width
  at the servo frame rate (50 Hz); ``release()`` stops the pulses (a hobby servo goes limp).
- **Clock** (:class:`Clock`): ``ticks_ms()`` a millisecond counter that may wrap,
  ``ticks_diff(a, b)`` the signed difference ``a - b`` across a wrap, ``sleep_us(us)``.

Implementations: :mod:`firmware_proto.hal_board` (``machine.UART``, ``machine.PWM``,
``time.ticks_ms``; imported lazily, so this package imports on CPython and in the WebAssembly
build), :mod:`firmware_proto.hal_sim` (simulated clock, recorded pulse log, byte-buffer UART;
runs anywhere) and :mod:`firmware_proto.pc` (a pty UART and the wall clock; CPython only).

MicroPython-compatible.
"""


class Uart:
    """A byte link to the bus."""

    def read(self):
        """The bytes received since the last call, or None; never blocks."""
        raise NotImplementedError

    def write(self, data):
        """Send ``data``; returns when it has left (the bus is free again)."""
        raise NotImplementedError

    def set_baudrate(self, bps):
        """Switch the link to ``bps`` bits per second."""
        raise NotImplementedError


class Pwm:
    """One servo output."""

    def set_pulse_us(self, us):
        """Send pulses ``us`` microseconds wide."""
        raise NotImplementedError

    def release(self):
        """Stop sending pulses."""
        raise NotImplementedError


class Clock:
    """Milliseconds and short sleeps."""

    def ticks_ms(self):
        """A millisecond counter (may wrap; compare with ``ticks_diff``)."""
        raise NotImplementedError

    def ticks_diff(self, a, b):
        """``a - b`` in ms, correct across a wrap of the counter."""
        raise NotImplementedError

    def sleep_us(self, us):
        """Wait ``us`` microseconds."""
        raise NotImplementedError
