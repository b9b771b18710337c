"""The device side of the Dynamixel bus, shared by the simulator, the firmware node and the
controller: both protocols' codecs, the control-table engine, the dispatcher, the control
tables as data, the model numbers and the pty transport.

MicroPython-compatible except :mod:`dynamixel.pty`; it depends on no other package of the
project and on nothing outside the standard library. See ``dynamixel/README.md``.

Modules: ``packet`` (shared packet type, integers, streaming parser), ``protocol2``,
``protocol1`` (codecs), ``control_table`` (register file), ``device`` (the hooks),
``dispatch`` (instructions), ``x_series``, ``ax_mx`` (tables), ``models`` (names,
numbers, protocols), ``pty``.
"""
