"""The Dynamixel models the project knows: name, Model Number, protocol, control table.

MicroPython-compatible. Model numbers are ROBOTIS's (each model's e-manual page, "Model
Number(0)"), except the project's PWM servo node (``firmware_proto``), which answers with
30001, far above them; its table is built from each channel's calibration
(``firmware_proto/node_table.py``), so :func:`fields` has none for it.

This is THE registry of models: the controller (``controller/control_table.py``,
``model_info``), the head file (``controller.config``), the simulator (``sim/models``,
``get_model``) and the firmware node all resolve a model through it, so a name that works
in one works in all.

``MODELS``                  ``(name, model_number, protocol, family)`` rows
``ALIASES``                 name -> the short names and other spellings it answers to
``find(key, protocol=None) -> row | None``  by full name or alias, case-insensitive, or
                            by Model Number (an int or a string of digits; with
                            ``protocol`` where numbers may clash)
``canonical(key, protocol=None) -> str``  the full name; ValueError naming the known ones
``aliases(name) -> tuple``  the aliases of a full name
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

# Short names and other spellings (the e-manual's model pages, "Model" and the names of the
# R and F variants, which share the table): what `sim --servos 1:XL430` and a head file's
# `model = "XL430"` may write. An alias belongs to one model only.
ALIASES = {
    "XL430-W250-T": ("XL430", "XL430-W250"),
    "XM430-W350-T": ("XM430", "XM430-W350", "XM430-W350-R"),
    "XM430-W210-T": ("XM430-W210", "XM430-W210-R"),
    "XL330-M288-T": ("XL330", "XL330-M288"),
    "XL330-M077-T": ("XL330-M077",),
    "AX-12A": ("AX12", "AX-12", "AX12A", "AX-12+"),
    "AX-18A": ("AX18", "AX-18", "AX18A", "AX-18F"),
    "MX-28": ("MX28", "MX-28T", "MX-28AT", "MX-28R", "MX-28AR"),
    NODE_MODEL_NAME: (),
}

_BY_NAME = {}
for _row_ in MODELS:
    for _key_ in (_row_[0],) + ALIASES[_row_[0]]:
        if _key_ in _BY_NAME:
            raise ValueError("model alias %r is given twice" % (_key_,))
        _BY_NAME[_key_] = _row_


def find(key: "str | int", protocol: "int | None" = None) -> "tuple | None":
    """The ``MODELS`` row for a name ("ax-12a"), an alias ("XL430", "mx-28at") or a Model
    Number (12, "1060"), or None. A bool is no Model Number."""
    if isinstance(key, bool) or not isinstance(key, (int, str)):
        return None
    if isinstance(key, str):
        wanted = key.strip().upper()
        if not wanted.isdigit():
            row = _BY_NAME.get(wanted)
            return row if row is not None and (protocol is None or row[2] == protocol) else None
        key = int(wanted)
    for row in MODELS:
        if row[1] == key and (protocol is None or row[2] == protocol):
            return row
    return None


def canonical(key: "str | int", protocol: "int | None" = None) -> str:
    """The full name of the model ``key`` names (see :func:`find`); ValueError if none."""
    row = find(key, protocol)
    if row is None:
        raise ValueError(
            "unknown Dynamixel model %r; use one of %s, an alias such as XL430 or AX12, or a "
            "Model Number" % (key, ", ".join(r[0] for r in MODELS))
        )
    return row[0]


def aliases(name: str) -> tuple:
    """The aliases of model ``name`` (any spelling :func:`find` takes)."""
    return ALIASES[canonical(name)]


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
