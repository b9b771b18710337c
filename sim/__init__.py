"""A simulated Dynamixel Protocol 2.0 bus: real bytes, real control tables, motor dynamics.

Any Dynamixel client (dynamixel_sdk, the controller, a user's tool) talks to it over a pty
and cannot tell it from a real bus. See ``sim/README.md`` for the head-file ``[sim]`` table,
the fault options and the statistics format.

Public API::

    from sim import PtyServer, SimServo, SimBus, load_servos_from_head, load_setup
    server = PtyServer(servos, wire_timing=False, baudrate=1_000_000, faults=None, seed=0)
    server = PtyServer.from_head("my_head.toml")     # or None: the default head
    path = server.start()        # "/dev/pts/N", for dynamixel_sdk.PortHandler
    stats = server.stop()        # dict (JSON-ready): packets, errors, faults by kind
"""

from sim.bus import SimBus
from sim.clock import RealClock, SimClock
from sim.faults import BusFaults, FaultConfig, ServoFaults, parse_fault_specs
from sim.head import (
    ServoSpec,
    SimSetup,
    default_head_path,
    load_servos_from_head,
    load_setup,
    parse_servo_list,
    setup_from_dict,
    setup_from_servo_list,
)
from sim.models import get_model, model_names
from sim.pty_server import PtyServer
from sim.servo import SimServo

__all__ = [
    "BusFaults",
    "FaultConfig",
    "PtyServer",
    "RealClock",
    "ServoFaults",
    "ServoSpec",
    "SimBus",
    "SimClock",
    "SimServo",
    "SimSetup",
    "default_head_path",
    "get_model",
    "load_servos_from_head",
    "load_setup",
    "model_names",
    "parse_fault_specs",
    "parse_servo_list",
    "setup_from_dict",
    "setup_from_servo_list",
]
