"""Start the node on a MicroPython board: config file, board HAL, EEPROM store, main loop.

``main.py`` on the board calls :func:`run`. Everything board-specific is in
``node_config.json`` (pins, UART, calibration; see config.py and README.md); EEPROM register
writes from the bus (ID, baud rate, limits...) persist in ``eeprom.json``.

MicroPython-compatible.
"""

from firmware_proto.config import ConfigError, load_config
from firmware_proto.node import ServoNode

CONFIG_PATH = "node_config.json"
EEPROM_PATH = "eeprom.json"


class JsonStore:
    """Keeps the EEPROM registers in a small JSON file (written only when they change)."""

    def __init__(self, path=EEPROM_PATH):
        self.path = path

    def load(self):
        """The saved dict, or None when there is no file yet."""
        import json

        try:
            with open(self.path) as fh:
                return json.load(fh)
        except OSError:
            return None
        except ValueError:
            raise ConfigError(
                "%s is not valid JSON; delete it to start from %s" % (self.path, CONFIG_PATH)
            ) from None

    def save(self, data):
        """Write ``data``; a temporary file is renamed over the old one so power loss mid-write
        leaves the previous values."""
        import json
        import os

        tmp = self.path + ".tmp"
        with open(tmp, "w") as fh:
            json.dump(data, fh)
        try:
            os.rename(tmp, self.path)
        except OSError:  # FAT will not rename over an existing file
            os.remove(self.path)
            os.rename(tmp, self.path)


def build(config_path=CONFIG_PATH, eeprom_path=EEPROM_PATH, clock=None):
    """The node and its UART on this board, from the configuration file.

    ``clock`` defaults to the board's ``time.ticks_ms``; tests pass a simulated one.
    """
    from firmware_proto.hal_board import BoardClock, BoardPwm, BoardUart

    config = load_config(config_path)
    for index, spec in enumerate(config.channels):
        if spec.pin is None:
            raise ConfigError(
                "%s: channels[%d] has no 'pin'; give the GPIO number of its servo signal"
                % (config_path, index)
            )
    uart = config.uart
    for key in ("id", "tx", "rx"):
        if key not in uart:
            raise ConfigError(
                '%s: uart needs %r (e.g. {"id": 0, "tx": 0, "rx": 1, "dir_pin": 2})'
                % (config_path, key)
            )
    if clock is None:
        clock = BoardClock()
    node = ServoNode(config, clock, lambda spec: BoardPwm(spec.pin), store=JsonStore(eeprom_path))
    link = BoardUart(
        uart["id"],
        node.baudrate,
        uart["tx"],
        uart["rx"],
        dir_pin=uart.get("dir_pin"),
        dir_tx_level=uart.get("dir_tx_level", 1),
        rxbuf=uart.get("rxbuf", 1024),
    )
    return node, link


def run(config_path=CONFIG_PATH, eeprom_path=EEPROM_PATH):
    """Serve the bus forever (Ctrl-C in the REPL stops it)."""
    node, link = build(config_path, eeprom_path)
    print("servo node: IDs %s at %d bps" % (node.config.ids, node.baudrate))
    poll = node.poll
    while True:
        poll(link)
