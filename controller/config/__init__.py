"""The head file: typed, validated dataclasses filled from TOML (a package).

``base`` (:class:`ConfigError`, checked numbers, safe TOML), ``fields`` (each key's
metadata and the one validator), ``bus``, ``servo``, ``idle`` and ``head`` (the tables and
the whole file), ``docs`` (the README's key table, from the metadata). Everything is
importable from here, as it was from the single module ``controller/config.py``.
"""

from controller.config.base import ConfigError
from controller.config.bus import (
    EXIT_ACTIONS,
    HARDWARE_ERROR_ACTIONS,
    MAX_LATENCY_TIMER_MS,
    MIN_WATCHDOG_FRAMES,
    PROTOCOLS,
    SDK_BAUDRATES,
    BusConfig,
    ExitAction,
    HardwareErrorAction,
)
from controller.config.head import (
    TOP_LEVEL_TABLES,
    HeadConfig,
    default_head_path,
    head_from_dict,
    load_head,
)
from controller.config.idle import IdleConfig
from controller.config.servo import MAX_ACCELERATION_LIMIT, MAX_VELOCITY_LIMIT, ServoConfig

__all__ = [
    "EXIT_ACTIONS",
    "HARDWARE_ERROR_ACTIONS",
    "MAX_ACCELERATION_LIMIT",
    "MAX_LATENCY_TIMER_MS",
    "MAX_VELOCITY_LIMIT",
    "MIN_WATCHDOG_FRAMES",
    "PROTOCOLS",
    "SDK_BAUDRATES",
    "TOP_LEVEL_TABLES",
    "BusConfig",
    "ConfigError",
    "ExitAction",
    "HardwareErrorAction",
    "HeadConfig",
    "IdleConfig",
    "ServoConfig",
    "default_head_path",
    "head_from_dict",
    "load_head",
]
