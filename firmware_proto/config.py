"""The node's configuration: its channels (ID, PWM pin, calibration), link and watchdog.

On a board it is the JSON file ``node_config.json`` next to ``main.py``; on the PC the same
file, or channels given on the command line. Every error names the key and the fix.

Example (two lip-corner servos on an RP2040, half-duplex buffer direction on GP2)::

    {
      "baud_rate": 1000000,
      "return_delay_us": 500,
      "watchdog_ms": 500,
      "uart": {"id": 0, "tx": 0, "rx": 1, "dir_pin": 2, "dir_tx_level": 1},
      "channels": [
        {"id": 4, "pin": 14, "calibration": {"min_us": 600, "max_us": 2400}},
        {"id": 5, "pin": 15, "calibration": {"direction": -1, "safe_action": "hold"}}
      ]
    }

MicroPython-compatible.
"""

from firmware_proto import node_table
from firmware_proto.calibration import Calibration, CalibrationError, calibration_from_dict

DEFAULT_WATCHDOG_MS = 500
DEFAULT_RETURN_DELAY_US = 2 * node_table.DEFAULT_RETURN_DELAY

_TOP_KEYS = ("baud_rate", "return_delay_us", "watchdog_ms", "uart", "channels")
_CHANNEL_KEYS = ("id", "pin", "calibration")
_UART_KEYS = ("id", "tx", "rx", "dir_pin", "dir_tx_level", "rxbuf")


class ConfigError(ValueError):
    """A configuration value the node cannot use; the message names the key and the fix."""


def _whole(where, value, low, high):
    if isinstance(value, bool) or not isinstance(value, int) or not low <= value <= high:
        raise ConfigError("%s=%r: use a whole number in %d..%d" % (where, value, low, high))
    return value


class ChannelSpec:
    """One channel: its bus ``id`` (0..252), PWM ``pin`` (board only) and calibration."""

    def __init__(self, id, pin=None, calibration=None):
        self.id = _whole("channel id", id, 0, 252)
        self.pin = pin
        self.calibration = calibration if calibration is not None else Calibration()

    def __repr__(self):
        return "ChannelSpec(id=%r, pin=%r)" % (self.id, self.pin)


class NodeConfig:
    """Everything the node needs to start. ``channels`` is a list of :class:`ChannelSpec`."""

    def __init__(
        self,
        channels,
        baud_rate=1000000,
        return_delay_us=DEFAULT_RETURN_DELAY_US,
        watchdog_ms=DEFAULT_WATCHDOG_MS,
        uart=None,
    ):
        if not channels:
            raise ConfigError("channels: the node needs at least one channel")
        ids = [c.id for c in channels]
        for dxl_id in ids:
            if ids.count(dxl_id) > 1:
                raise ConfigError(
                    "channels: ID %d is used twice; give each channel its own" % dxl_id
                )
        try:
            self.baud_index = node_table.baud_index(baud_rate)
        except ValueError as exc:
            raise ConfigError("baud_rate: %s" % exc.args[0]) from None
        return_delay_us = _whole("return_delay_us", return_delay_us, 0, 508)
        if return_delay_us % 2:
            raise ConfigError(
                "return_delay_us=%r: the register counts 2 us steps; use an even number"
                % (return_delay_us,)
            )
        watchdog_ms = _whole("watchdog_ms", watchdog_ms, 0, 127 * node_table.WATCHDOG_UNIT_MS)
        if watchdog_ms % node_table.WATCHDOG_UNIT_MS:
            raise ConfigError(
                "watchdog_ms=%r: Bus Watchdog counts %d ms steps; use a multiple of %d (0 = off)"
                % (watchdog_ms, node_table.WATCHDOG_UNIT_MS, node_table.WATCHDOG_UNIT_MS)
            )
        self.channels = list(channels)
        self.baud_rate = baud_rate
        self.return_delay = return_delay_us // 2
        self.watchdog_units = watchdog_ms // node_table.WATCHDOG_UNIT_MS
        self.uart = dict(uart) if uart else {}

    @property
    def ids(self):
        """The channels' IDs in configuration order."""
        return [c.id for c in self.channels]


def _check_keys(where, data, valid):
    if not isinstance(data, dict):
        raise ConfigError("%s: expected a table (JSON object), got %r" % (where, data))
    for key in data:
        if key not in valid:
            raise ConfigError("%s: unknown key %r; valid keys: %s" % (where, key, ", ".join(valid)))


def config_from_dict(data, where="node config"):
    """A :class:`NodeConfig` from the JSON form (see the module docstring)."""
    _check_keys(where, data, _TOP_KEYS)
    raw_channels = data.get("channels")
    if not isinstance(raw_channels, list) or not raw_channels:
        raise ConfigError("%s: 'channels' must be a non-empty list of channel tables" % where)
    channels = []
    for index, raw in enumerate(raw_channels):
        here = "%s: channels[%d]" % (where, index)
        _check_keys(here, raw, _CHANNEL_KEYS)
        if "id" not in raw:
            raise ConfigError("%s: missing 'id' (the channel's bus ID, 0..252)" % here)
        try:
            cal = calibration_from_dict(raw.get("calibration", {}), here + ".calibration")
        except CalibrationError as exc:
            raise ConfigError(exc.args[0]) from None
        try:
            channels.append(ChannelSpec(raw["id"], raw.get("pin"), cal))
        except ConfigError as exc:
            raise ConfigError("%s: %s" % (here, exc.args[0])) from None
    uart = data.get("uart")
    if uart is not None:
        _check_keys(where + ": uart", uart, _UART_KEYS)
    try:
        return NodeConfig(
            channels,
            baud_rate=data.get("baud_rate", 1000000),
            return_delay_us=data.get("return_delay_us", DEFAULT_RETURN_DELAY_US),
            watchdog_ms=data.get("watchdog_ms", DEFAULT_WATCHDOG_MS),
            uart=uart,
        )
    except ConfigError as exc:
        raise ConfigError("%s: %s" % (where, exc.args[0])) from None


def load_config(path):
    """Read and validate a JSON node configuration file."""
    import json

    try:
        with open(path) as fh:
            data = json.load(fh)
    except OSError as exc:
        raise ConfigError("node config %s: cannot read it (%s)" % (path, exc)) from None
    except ValueError as exc:
        raise ConfigError("node config %s: not valid JSON (%s)" % (path, exc)) from None
    return config_from_dict(data, "node config " + str(path))
