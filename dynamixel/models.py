"""The Dynamixel models the project knows: name, Model Number, protocol, control table.

MicroPython-compatible. Model numbers are ROBOTIS's (each model's e-manual page, "Model
Number(0)"), except the project's PWM servo node (``firmware_proto``), which answers with
30001, far above them; its table is built from each channel's calibration
(``firmware_proto/node_table.py``), so :func:`fields` has none for it.

``MODELS``                  ``(name, model_number, protocol, family)`` rows
``find(name_or_number, protocol=None) -> row | None``  by full name, case-insensitive,
                            or by Model Number (with ``protocol`` where numbers may clash)
``fields(name) -> tuple``   the model's control table (field tuples)
``table_options(name) -> dict``  keyword arguments for :class:`ControlTable`: the EEPROM
                            lock field and the Indirect blocks
``name_of(model_number, protocol=None) -> str``  the name, or ``"unknown (N)"``
"""

from dynamixel import ax_mx, x_series

NODE_MODEL_NUMBER = 30001
NODE_MODEL_NAME = "TH-PWM-NODE"

# name, Model Number, protocol, family ("x", "ax", "mx", "node")
MODELS = (
    ("XL430-W250-T", 1060, 2, "x"),
    ("XM430-W350-T", 1020, 2, "x"),
    ("XM430-W210-T", 1030, 2, "x"),
    ("XL330-M288-T", 1200, 2, "x"),
    ("XL330-M077-T", 1190, 2, "x"),
    ("AX-12A", ax_mx.AX_12A, 1, "ax"),
    ("AX-18A", ax_mx.AX_18A, 1, "ax"),
    ("MX-28", ax_mx.MX_28, 1, "mx"),
    (NODE_MODEL_NAME, NODE_MODEL_NUMBER, 2, "node"),
)


def find(key: "str | int", protocol: "int | None" = None) -> "tuple | None":
    """The ``MODELS`` row for a name ("ax-12a") or a Model Number (12), or None."""
    if isinstance(key, int):
        for row in MODELS:
            if row[1] == key and (protocol is None or row[2] == protocol):
                return row
        return None
    wanted = str(key).strip().upper()
    for row in MODELS:
        if row[0] == wanted:
            return row
    return None


def _row(name: str) -> tuple:
    row = find(name)
    if row is None:
        raise KeyError("unknown Dynamixel model %r" % (name,))
    return row


def fields(name: str) -> tuple:
    """The control table of model ``name`` as field tuples (KeyError if it has none here)."""
    _name, number, _protocol, family = _row(name)
    if family == "x":
        return x_series.fields(number)
    if family in ("ax", "mx"):
        return ax_mx.fields(number)
    raise KeyError("model %s builds its table per device (firmware_proto/node_table.py)" % name)


def table_options(name: str) -> dict:
    """``{"lock": ..., "indirect": ...}`` for :class:`dynamixel.control_table.ControlTable`."""
    _name, number, _protocol, family = _row(name)
    if family == "x":
        return {"lock": "torque_enable", "indirect": x_series.indirect(number)}
    if family in ("ax", "mx"):
        return {"lock": ax_mx.LOCK, "indirect": ()}
    return {"lock": "torque_enable", "indirect": ()}


def name_of(model_number: int, protocol: "int | None" = None) -> str:
    """The model's name for a Model Number register value, or ``"unknown (N)"``."""
    row = find(int(model_number), protocol)
    return row[0] if row else "unknown (%d)" % model_number
