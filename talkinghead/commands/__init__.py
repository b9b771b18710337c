"""Subcommands of ``talkinghead``: each module has ``register(subparsers)``.

A module's ``register`` adds its parser and sets ``func`` to a callable taking the parsed
namespace and returning an exit status.
"""

COMMAND_MODULES: tuple[str, ...] = (
    "phones",
    "say",
    "scan",
    "calibrate",
    "torque",
    "sim",
    "trajectory",
    "train",
    "evaluate",
    "render",
    "align",
    "capture",
    "templates",
    "corpus",
    "mimic",
    "serve",
    "export",
)
