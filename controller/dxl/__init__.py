"""The Dynamixel driver: the only package that imports ``dynamixel_sdk``.

- :mod:`controller.dxl.bus`: :class:`DynamixelBus` (Protocol 1.0 and 2.0 over dynamixel-sdk)
  and :func:`scan`.
- :mod:`controller.dxl.serial_port`: the exclusive open of a port, "the OS says the port is
  gone", writes bounded in time.
- :mod:`controller.dxl.fast_read`: judging reads from their bytes (pure functions).

Callers import from here (``from controller.dxl import DynamixelBus``), so the modules
inside may be split without touching them.
"""

from controller.dxl.bus import DEFAULT_SCAN_BAUDRATES, PROTOCOLS, DynamixelBus, scan

__all__ = ["DEFAULT_SCAN_BAUDRATES", "PROTOCOLS", "DynamixelBus", "scan"]
