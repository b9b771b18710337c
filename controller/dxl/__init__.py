"""The Dynamixel driver: the only package that imports ``dynamixel_sdk`` (in :mod:`.sdk`).

- :mod:`controller.dxl.bus`: :class:`DynamixelBus` (Protocol 1.0 and 2.0 over dynamixel-sdk).
- :mod:`controller.dxl.scan`: :func:`scan`, the servos answering on a port.
- :mod:`controller.dxl.sdk`: the one import of ``dynamixel_sdk``, its names re-exported.
- :mod:`controller.dxl.port`: the SDK's port handler made exclusive, sleeping and bounded.
- :mod:`controller.dxl.errors`: SDK result codes → exceptions; which are worth a retry.
- :mod:`controller.dxl.transact`: the one retry loop and the one reply-ledger point.
- :mod:`controller.dxl.protocol` (:mod:`.protocol1`, :mod:`.protocol2`): one object per
  protocol, holding everything that differs between them.
- :mod:`controller.dxl.reads`: per-servo READ, 1.0 bulk read, sync read, fast read.
- :mod:`controller.dxl.serial_port`: the exclusive open of a port, "the OS says the port is
  gone", writes bounded in time.
- :mod:`controller.dxl.fast_read`: judging fast reads from their bytes (pure functions).

Callers import from here (``from controller.dxl import DynamixelBus``), so the modules
inside may be split without touching them.
"""

from controller.dxl.bus import DynamixelBus
from controller.dxl.scan import DEFAULT_SCAN_BAUDRATES, PROTOCOLS, scan

__all__ = ["DEFAULT_SCAN_BAUDRATES", "PROTOCOLS", "DynamixelBus", "scan"]
