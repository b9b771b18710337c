"""pyserial URL handlers of the simulator (``sim://NAME``); see :mod:`sim.serial_port`."""
