"""A simulated Dynamixel bus: real Protocol 2.0 or 1.0 bytes, real control tables, dynamics.

Any Dynamixel client (dynamixel_sdk, the controller, a user's tool) talks to it over a pty
and cannot tell it from a real bus. The device side of the protocols (codecs, control
tables, dispatcher, pty) is the shared ``dynamixel`` package; the simulator adds servos
with motor physics, wire timing and fault injection. It takes a typed setup
(:class:`SimSetup`) and reads no head files. See ``sim/README.md``.

Public API::

    from sim import PtyServer, SimSetup, ServoSpec, new_servo, parse_fault_specs
    setup = SimSetup((ServoSpec(1, "AX-12A", "jaw"),), baudrate=1_000_000)
    server = PtyServer.from_setup(setup)       # or PtyServer([servo, ...], ...)
    path = server.start()        # "/dev/pts/N", for dynamixel_sdk.PortHandler
    stats = server.stop()        # dict (JSON-ready): packets, errors, faults by kind
"""

from sim.bus import SimBus
from sim.clock import RealClock, SimClock
from sim.errors import SetupError
from sim.faults import BusFaults, FaultConfig, ServoFaults, parse_fault_specs
from sim.models import get_model, model_names
from sim.pty_server import PtyServer
from sim.servo import SimServo
from sim.servo1 import SimServo1
from sim.servo_base import SimServoBase
from sim.setup import ServoSpec, SimSetup, new_servo, parse_servo_list, setup_from_servo_list

__all__ = [
    "BusFaults",
    "FaultConfig",
    "PtyServer",
    "RealClock",
    "ServoFaults",
    "ServoSpec",
    "SetupError",
    "SimBus",
    "SimClock",
    "SimServo",
    "SimServo1",
    "SimServoBase",
    "SimSetup",
    "get_model",
    "model_names",
    "new_servo",
    "parse_fault_specs",
    "parse_servo_list",
    "setup_from_servo_list",
]
