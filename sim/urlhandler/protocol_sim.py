"""pyserial looks up ``sim://`` URLs here: the class must be called ``Serial``."""

from sim.serial_port import SimSerial as Serial

__all__ = ["Serial"]
