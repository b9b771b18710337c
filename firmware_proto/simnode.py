"""A servo node wired to the simulated HAL: a byte-buffer UART, a stepped clock, pulse logs.

What the tests, the benchmark and a quick REPL session use to talk to the node exactly as a
bus client would, with time under control::

    sim = SimNode(NodeConfig([ChannelSpec(4)], watchdog_ms=0))
    sim.write(4, 64, 1, 1)                  # torque on
    sim.write(4, 116, 2600, 4)              # goal
    sim.run_ms(500)
    sim.logs[4].entries[-1]                 # (t_ms, pulse_us)
    sim.read(4, 132, 4, signed=True)        # present position

MicroPython-compatible.
"""

from dynamixel import protocol2 as _p
from firmware_proto.hal_sim import BufferUart, PulseLog, SimClock
from firmware_proto.node import ServoNode


class SimNode:
    """``node`` (a ServoNode), ``clock`` (SimClock), ``uart`` (BufferUart), ``logs`` by ID."""

    def __init__(self, config, store=None, start_ms=0):
        self.config = config
        self.clock = SimClock(start_ms)
        self.logs = {}
        self.uart = BufferUart()
        self.node = ServoNode(config, self.clock, self._pwm, store=store)

    def _pwm(self, spec):
        log = PulseLog(self.clock)
        self.logs[spec.id] = log
        return log

    def send(self, raw):
        """Put raw bytes on the line, run the main loop once, return the decoded replies."""
        self.uart.inject(raw)
        self.node.poll(self.uart)
        return _p.Parser().feed(self.uart.take())

    def ask(self, dxl_id, instruction, params=b""):
        """Send one instruction packet; the status packets that came back."""
        return self.send(_p.build_packet(dxl_id, instruction, params))

    def write(self, dxl_id, address, value, size):
        """WRITE ``value`` (``size`` bytes) at ``address``; the replies."""
        return self.ask(dxl_id, _p.INST_WRITE, _p.le_bytes(address, 2) + _p.le_bytes(value, size))

    def read(self, dxl_id, address, size, signed=False):
        """READ one register; ValueError when the node answers with an error or not at all."""
        params = _p.le_bytes(address, 2) + _p.le_bytes(size, 2)
        replies = self.ask(dxl_id, _p.INST_READ, params)
        if len(replies) != 1 or replies[0].error:
            raise ValueError(
                "read of %d bytes at %d from ID %d got %r" % (size, address, dxl_id, replies)
            )
        return _p.le_value(replies[0].data, 0, size, signed)

    def run_ms(self, ms, step=5):
        """Let ``ms`` milliseconds pass with the main loop running every ``step`` ms."""
        for _ in range(int(ms // step)):
            self.clock.advance_ms(step)
            self.node.poll(self.uart)
