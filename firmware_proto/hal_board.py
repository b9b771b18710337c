"""HAL on a MicroPython board: ``machine.UART``, ``machine.PWM`` and ``time.ticks_ms``.

``machine`` is imported inside the constructors, so this module imports anywhere and fails
only when a board object is made where there is no board.

Half-duplex TTL: the Dynamixel data line is one wire. Either a direction pin drives a
tri-state buffer (74LVC2G241 / 74HC126 style: TX enabled while the pin is at ``dir_tx_level``)
or TX and RX are tied through a resistor and the node hears its own replies (harmless: the
parser ignores status packets). See firmware_proto/README.md.

MicroPython-compatible.
"""

from firmware_proto.hal import Clock, Pwm, Uart

SERVO_FRAME_HZ = 50


class BoardUart(Uart):
    """``machine.UART`` with an optional direction pin for a half-duplex buffer."""

    def __init__(self, uart_id, baudrate, tx, rx, dir_pin=None, dir_tx_level=1, rxbuf=1024):
        import machine

        self._machine = machine
        self._args = (uart_id, tx, rx, rxbuf)
        self._baudrate = baudrate
        self._uart = self._open(baudrate)
        self._dir = None
        self._tx_level = 1 if dir_tx_level else 0
        if dir_pin is not None:
            self._dir = machine.Pin(dir_pin, machine.Pin.OUT, value=1 - self._tx_level)

    def _open(self, baudrate):
        machine = self._machine
        uart_id, tx, rx, rxbuf = self._args
        return machine.UART(
            uart_id,
            baudrate=baudrate,
            bits=8,
            parity=None,
            stop=1,
            tx=machine.Pin(tx),
            rx=machine.Pin(rx),
            timeout=0,
            rxbuf=rxbuf,
        )

    def read(self):
        waiting = self._uart.any()
        if not waiting:
            return None
        return self._uart.read(waiting)

    def write(self, data):
        if self._dir is not None:
            self._dir.value(self._tx_level)
        self._uart.write(data)
        self._wait_sent(len(data))
        if self._dir is not None:
            self._dir.value(1 - self._tx_level)

    def _wait_sent(self, nbytes):
        # The direction pin may only turn once the last stop bit is out.
        if hasattr(self._uart, "flush"):
            self._uart.flush()
        elif hasattr(self._uart, "txdone"):
            while not self._uart.txdone():
                pass
        else:
            import time

            time.sleep_us(nbytes * 10 * 1000000 // self._baudrate + 20)

    def set_baudrate(self, bps):
        self._baudrate = bps
        self._uart = self._open(bps)


class BoardPwm(Pwm):
    """``machine.PWM`` at the 50 Hz servo frame rate, pulse width set with ``duty_ns``."""

    def __init__(self, pin, freq=SERVO_FRAME_HZ):
        import machine

        self._pwm = machine.PWM(machine.Pin(pin))
        self._pwm.freq(freq)
        self._pwm.duty_ns(0)

    def set_pulse_us(self, us):
        self._pwm.duty_ns(int(us * 1000))

    def release(self):
        self._pwm.duty_ns(0)


class BoardClock(Clock):
    """``time.ticks_ms`` / ``ticks_diff`` / ``sleep_us``."""

    def __init__(self):
        import time

        self._time = time

    def ticks_ms(self):
        return self._time.ticks_ms()

    def ticks_diff(self, a, b):
        return self._time.ticks_diff(a, b)

    def sleep_us(self, us):
        self._time.sleep_us(us)
