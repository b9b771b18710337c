"""The servo node: PWM channels that answer on the Dynamixel bus as Protocol 2.0 devices.

One :class:`NodeChannel` per hobby servo is a :class:`dynamixel.dispatch.Device` with
the channel's control table (node_table.py) and hooks that drive its PWM output. A
:class:`ServoNode` holds the channels, the shared :class:`~dynamixel.dispatch.Dispatcher`,
the packet parser and the watchdog, and serves a UART::

    node = ServoNode(config, clock, pwm_factory)
    while True:
        node.poll(uart)          # read, answer, advance the pulses, check the watchdog

The channels can also be put on someone else's dispatcher (the simulator's bus, next to
simulated X-series servos): a channel advances its node to the clock's time in its
``refresh``/``receive`` hooks, so it needs no loop of its own; ``node.tick(now)`` may be
called as often as the host likes for finer pulse timing.

Time: the pulses advance in servo frames (``FRAME_MS`` = 20 ms, what a hobby servo samples);
a late frame advances by the real elapsed time (at most ``MAX_FRAME_MS``), so a stalled loop
never breaks the rate limit.

MicroPython-compatible.
"""

from dynamixel import protocol2 as _p
from dynamixel.control_table import ControlTable
from dynamixel.dispatch import Device, Dispatcher
from firmware_proto import node_table
from firmware_proto.calibration import SAFE_HOLD, SAFE_NEUTRAL, SAFE_RELEASE
from firmware_proto.channel import Channel
from firmware_proto.watchdog import Watchdog

FRAME_MS = 20
MAX_FRAME_MS = 50
IDLE_EXPIRE_MS = 10  # a partial packet older than this on a quiet line is dropped
PREDECESSOR_TIMEOUT_MS = 5  # how long a reply waits for the reply of the ID before it


def _read_order(packet):
    """The ids a sync or bulk read asks, in the order their replies follow; None otherwise."""
    if packet.instruction in (_p.INST_SYNC_READ, _p.INST_FAST_SYNC_READ):
        return list(packet.params[4:])
    if packet.instruction in (_p.INST_BULK_READ, _p.INST_FAST_BULK_READ):
        return [packet.params[i] for i in range(0, len(packet.params), 5)]
    return None


class NodeChannel(Device):
    """One PWM channel on the bus. ``node`` is the :class:`ServoNode` it belongs to."""

    def __init__(self, node, index, spec, pwm):
        cal = spec.calibration
        self.node = node
        self.index = index
        self.spec = spec
        self.calibration = cal
        self.motion = Channel(cal, pwm)
        self.updated_ms = None  # when the pulse was last written (None: at the node's frames)
        fields = node_table.channel_fields(
            cal,
            spec.id,
            baud=node.config.baud_index,
            return_delay=node.config.return_delay,
            watchdog=node.config.watchdog_units,
        )
        Device.__init__(self, ControlTable(fields, node_table.TABLE_SIZE))

    # -- dispatcher hooks -----------------------------------------------------------------

    def receive(self, packet):
        self.node.packet_received(packet)
        return True

    def refresh(self):
        self.node.advance()
        table = self.table
        motion = self.motion
        table.set("present_position", motion.present_ticks())
        table.set("present_velocity", node_table.velocity_units(motion.present_velocity_ticks()))
        table.set("moving", 1 if motion.moving() else 0)
        table.set("realtime_tick", self.node.now_ms() % 32768)
        table.set("watchdog_status", self.node.watchdog.status())

    def validate_write(self, writes):
        error = Device.validate_write(self, writes)
        if error:
            return error
        values = {}
        for f, value in writes:
            values[f.name] = value
        if "id" in values:
            for other in self.node.channels:
                if other is not self and other.id == values["id"]:
                    return _p.ERR_DATA_RANGE  # two channels of one node cannot share an ID
        if "min_position_limit" in values or "max_position_limit" in values:
            low = values.get("min_position_limit", self.table.get("min_position_limit"))
            high = values.get("max_position_limit", self.table.get("max_position_limit"))
            if low > high:
                return _p.ERR_DATA_RANGE
        return _p.ERR_NONE

    def on_write(self, fields):
        self.node.advance()
        table = self.table
        motion = self.motion
        eeprom = False
        for f in fields:
            name = f.name
            eeprom = eeprom or f.eeprom
            if name == "torque_enable":
                motion.set_torque(table.get(name) == 1)
                # Pulses start now, between frames: the next step counts from here.
                self.updated_ms = self.node.now_ms()
            elif name == "goal_position":
                motion.set_goal_ticks(table.get(name))
            elif name in ("profile_velocity", "profile_acceleration", "velocity_limit"):
                self._apply_profile()
            elif name in node_table.NODE_WIDE:
                self.node.node_wide_write(self, name, table.get(name))
        if eeprom:
            self.node.eeprom_changed()

    def on_reboot(self):
        # The RAM area is back to its initial values: torque off, goal at neutral.
        self.motion.set_torque(False)
        self.motion.set_goal_ticks(self.table.get("goal_position"))
        self._apply_profile()
        self.node.sync_node_wide(self)

    def on_factory_reset(self):
        self.on_reboot()
        self.node.eeprom_changed()

    # -- helpers --------------------------------------------------------------------------

    def _apply_profile(self):
        table = self.table
        limit = table.get("velocity_limit") * node_table.VELOCITY_UNIT_TICKS_PER_S
        velocity = table.get("profile_velocity") * node_table.VELOCITY_UNIT_TICKS_PER_S
        if velocity <= 0 or velocity > limit:
            velocity = limit
        accel = table.get("profile_acceleration") * node_table.ACCELERATION_UNIT_TICKS_PER_S2
        self.motion.set_profile(velocity, accel)

    def apply_safe_action(self):
        """What the watchdog does to this channel; the registers follow the new state."""
        motion = self.motion
        if not motion.torque:
            return  # no pulses already: nothing moves
        action = self.calibration.safe_action
        if action == SAFE_RELEASE:
            motion.set_torque(False)
            self.table.set("torque_enable", 0)
            return
        if action == SAFE_NEUTRAL:
            motion.go_neutral()
        elif action == SAFE_HOLD:
            motion.hold()
        self.table.set("goal_position", self.calibration.ticks_from_us(motion.target_us))

    def eeprom_values(self):
        """The channel's EEPROM registers that persist across power cycles."""
        out = {}
        for f in self.table.fields:
            if f.eeprom and f.writable:
                out[f.name] = self.table.get(f.name)
        return out

    def load_eeprom(self, values):
        """Restore saved EEPROM registers; unknown or out-of-range values are refused."""
        for name in values:
            value = values[name]
            if not self.table.has(name):
                raise ValueError(
                    "saved EEPROM of channel %d: unknown field %r" % (self.index, name)
                )
            f = self.table.field(name)
            if not f.eeprom or not f.writable:
                raise ValueError(
                    "saved EEPROM of channel %d: %r is not a writable EEPROM field"
                    % (self.index, name)
                )
            error = self.table.check(f.address, _p.le_bytes(value, f.size))
            if error:
                raise ValueError(
                    "saved EEPROM of channel %d: %s=%r is refused (%s)"
                    % (self.index, name, value, _p.error_text(error))
                )
            self.table.set(name, value)
        self._apply_profile()


class ServoNode:
    """The whole node: channels, dispatcher, parser, watchdog; serves one UART.

    ``config`` is a :class:`firmware_proto.config.NodeConfig`; ``clock`` a Clock HAL;
    ``pwm_factory(channel_spec)`` returns the PWM HAL of a channel. ``store`` (optional) has
    ``load() -> dict or None`` and ``save(dict)`` for the EEPROM registers.
    """

    def __init__(self, config, clock, pwm_factory, store=None):
        self.config = config
        self.clock = clock
        self.store = store
        timeout_ms = config.watchdog_units * node_table.WATCHDOG_UNIT_MS
        self.watchdog = Watchdog(timeout_ms, clock.ticks_diff)
        self.parser = _p.Parser()
        self.channels = []
        self._frame_ms = None
        self._last_packet = None
        self._last_rx_ms = None
        self._pending = []  # [reply, wait_for_id or None, deadline_ms]
        self._baud_pending = None
        self.baudrate = node_table.BAUD_RATES[config.baud_index]
        self.replies_sent = 0
        self.fast_reads_refused = 0
        for index, spec in enumerate(config.channels):
            self.channels.append(NodeChannel(self, index, spec, pwm_factory(spec)))
        if store is not None:
            saved = store.load()
            if saved:
                self._restore(saved)
        self.dispatcher = Dispatcher(self.channels)

    # -- time -----------------------------------------------------------------------------

    def now_ms(self):
        """The clock's current ticks_ms."""
        return self.clock.ticks_ms()

    def advance(self):
        """Bring the pulses and the watchdog up to the clock's time."""
        self.tick(self.clock.ticks_ms())

    def tick(self, now_ms):
        """Check the watchdog and advance every channel by the servo frames since the last."""
        if self.watchdog.check(now_ms):
            for channel in self.channels:
                channel.apply_safe_action()
        if self._frame_ms is None:
            self._frame_ms = now_ms
            return
        elapsed = self.clock.ticks_diff(now_ms, self._frame_ms)
        if elapsed < FRAME_MS:
            return
        self._frame_ms = now_ms
        diff = self.clock.ticks_diff
        for channel in self.channels:
            since = elapsed if channel.updated_ms is None else diff(now_ms, channel.updated_ms)
            channel.updated_ms = now_ms
            channel.motion.update(min(since, MAX_FRAME_MS) / 1000.0)

    # -- packets --------------------------------------------------------------------------

    def packet_received(self, packet):
        """A valid packet addressed to one of our channels (called once per channel)."""
        if packet is self._last_packet:
            return
        self._last_packet = packet
        now = self.clock.ticks_ms()
        self.tick(now)  # a trip that is due happens before the packet clears it
        self.watchdog.feed(now)

    def handle(self, packet):
        """Execute one decoded packet; returns the dispatcher's replies in bus order."""
        return self.dispatcher.handle(packet)

    def feed(self, data):
        """Decode received bytes and execute every complete packet; returns all replies."""
        replies = []
        for packet in self.parser.feed(data):
            replies.extend(self.handle(packet))
        return replies

    def poll(self, uart):
        """One pass of the main loop: read the UART, answer, send what is due, tick."""
        now = self.clock.ticks_ms()
        data = uart.read()
        if data:
            self._last_rx_ms = now
            for packet in self.parser.feed(data):
                self._on_packet(packet, now)
        elif self.parser.pending and self._last_rx_ms is not None:
            if self.clock.ticks_diff(now, self._last_rx_ms) > IDLE_EXPIRE_MS:
                for packet in self.parser.expire():
                    self._on_packet(packet, now)
        self._send_due(uart, now)
        self.tick(self.clock.ticks_ms())

    def _on_packet(self, packet, now):
        if packet.is_status:
            # Another device's reply (or our own echo): it may be the one ours waits for.
            for entry in self._pending:
                if entry[1] == packet.id:
                    entry[1] = None
            return
        replies = self.handle(packet)
        if not replies:
            return
        order = _read_order(packet)
        if packet.instruction in (_p.INST_FAST_SYNC_READ, _p.INST_FAST_BULK_READ):
            if any(self.dispatcher.find(dxl_id) is None for dxl_id in order):
                # Our parts would have to follow a foreign device's inside one packet,
                # with its bytes in our CRC: not done; the node stays silent instead.
                self.fast_reads_refused += 1
                return
        for reply in replies:
            wait_for = None
            if order is not None and reply.id in order:
                position = order.index(reply.id)
                if position > 0 and self.dispatcher.find(order[position - 1]) is None:
                    wait_for = order[position - 1]  # a device on the bus that is not ours
            self._pending.append([reply, wait_for, now + PREDECESSOR_TIMEOUT_MS])

    def _send_due(self, uart, now):
        while self._pending:
            reply, wait_for, deadline = self._pending[0]
            if wait_for is not None and self.clock.ticks_diff(now, deadline) < 0:
                return  # the device before us has not answered yet
            self._pending.pop(0)
            if reply.delay_us:
                self.clock.sleep_us(reply.delay_us)
            uart.write(reply.packet)
            self.replies_sent += 1
        if self._baud_pending is not None:
            # The reply to the write that changed it went out at the old rate.
            self.baudrate = self._baud_pending
            self._baud_pending = None
            uart.set_baudrate(self.baudrate)

    # -- node-wide registers --------------------------------------------------------------

    def node_wide_write(self, source, name, value):
        """A write to a node-wide register on ``source``: mirror it and act on it."""
        for channel in self.channels:
            if channel is not source:
                channel.table.set(name, value)
        if name == "baud_rate":
            self._baud_pending = node_table.BAUD_RATES[value]
        elif name == "bus_watchdog":
            self.watchdog.set_timeout_ms(value * node_table.WATCHDOG_UNIT_MS)
        elif name == "watchdog_status":
            self.watchdog.clear_latch()

    def sync_node_wide(self, channel):
        """After a reboot of one channel, give it the node's current node-wide values."""
        channel.table.set("baud_rate", node_table.baud_index(self.baudrate))
        channel.table.set("bus_watchdog", self.watchdog.timeout_ms // node_table.WATCHDOG_UNIT_MS)
        channel.table.set("watchdog_status", self.watchdog.status())

    def eeprom_changed(self):
        """Persist the EEPROM registers of every channel (when a store is configured)."""
        if self.store is not None:
            self.store.save({"channels": [c.eeprom_values() for c in self.channels]})

    def _restore(self, saved):
        channels = saved.get("channels") if isinstance(saved, dict) else None
        if not isinstance(channels, list) or len(channels) != len(self.channels):
            raise ValueError(
                "saved EEPROM does not match the configured channels (%d); delete it to start "
                "from the configuration" % len(self.channels)
            )
        for channel, values in zip(self.channels, channels):
            channel.load_eeprom(values)
        ids = [c.id for c in self.channels]
        for dxl_id in ids:
            if ids.count(dxl_id) > 1:
                raise ValueError("saved EEPROM gives ID %d to two channels" % dxl_id)
        baud = self.channels[0].table.get("baud_rate")
        for channel in self.channels:
            channel.table.set("baud_rate", baud)  # node-wide: the first channel's counts
        self.baudrate = node_table.BAUD_RATES[self.channels[0].table.get("baud_rate")]

    def stats(self):
        """Counters for a report: packets, parser errors, watchdog trips, per instruction."""
        parser = self.parser
        return {
            "packets": parser.packets,
            "crc_errors": parser.crc_errors,
            "malformed": parser.malformed,
            "discarded_bytes": parser.discarded_bytes,
            "replies": self.replies_sent,
            "fast_reads_refused": self.fast_reads_refused,
            "watchdog_trips": self.watchdog.trips,
            "instructions": dict(self.dispatcher.counts),
            "errors": dict(self.dispatcher.errors),
        }
