"""The bus watchdog: no valid packet for ``timeout_ms`` -> every channel to its safe action.

Valid means a packet with a good CRC addressed to one of the node's IDs or to broadcast. The
watchdog is armed by the first valid packet after boot (before that every channel is torque
off, which is safe already), trips once when the silence exceeds the timeout, and is cleared
by the next valid packet. ``timeout_ms == 0`` disables it, as Bus Watchdog = 0 does on the
X-series.

Times are ``clock.ticks_ms()`` values; differences go through ``ticks_diff`` so a board's
wrapping millisecond counter is handled.

MicroPython-compatible.
"""

# Bits of the node's Watchdog Status register (see node_table.py).
STATUS_TRIPPED = 0x01  # tripped now; the next valid packet clears it
STATUS_LATCHED = 0x02  # tripped at least once since the register was last written


def _plain_diff(a, b):
    return a - b


class Watchdog:
    """Tracks the time since the last valid packet. ``ticks_diff`` defaults to plain ``a - b``."""

    def __init__(self, timeout_ms, ticks_diff=None):
        self.timeout_ms = 0
        self.set_timeout_ms(timeout_ms)
        self.ticks_diff = ticks_diff if ticks_diff is not None else _plain_diff
        self.last_ms = None
        self.tripped = False
        self.latched = False
        self.trips = 0

    def set_timeout_ms(self, timeout_ms):
        """Change the timeout (ms, >= 0; 0 disables)."""
        if isinstance(timeout_ms, bool) or not isinstance(timeout_ms, int) or timeout_ms < 0:
            raise ValueError(
                "watchdog timeout_ms=%r: use a whole number of ms >= 0" % (timeout_ms,)
            )
        self.timeout_ms = timeout_ms

    def feed(self, now_ms):
        """A valid packet arrived at ``now_ms``. Returns True when this cleared a trip."""
        self.last_ms = now_ms
        if self.tripped:
            self.tripped = False
            return True
        return False

    def check(self, now_ms):
        """Returns True exactly once, when the silence first exceeds the timeout."""
        if self.tripped or self.timeout_ms == 0 or self.last_ms is None:
            return False
        if self.ticks_diff(now_ms, self.last_ms) > self.timeout_ms:
            self.tripped = True
            self.latched = True
            self.trips += 1
            return True
        return False

    def status(self):
        """The Watchdog Status register value (STATUS_* bits)."""
        return (STATUS_TRIPPED if self.tripped else 0) | (STATUS_LATCHED if self.latched else 0)

    def clear_latch(self):
        """Forget past trips (a write to the Watchdog Status register)."""
        self.latched = False
