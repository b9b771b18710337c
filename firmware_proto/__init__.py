"""Prototype MicroPython firmware: a Protocol 2.0 servo node for hobby PWM servos."""
