"""One hobby servo on one PWM output: a rate-limited pulse and an estimated horn position.

The pulse width moves towards the goal's pulse width no faster than the channel's rate limit
(the calibration's ``rate_us_per_s``, tightened by the Profile Velocity register when that is
non-zero) and, when Profile Acceleration is non-zero, with a trapezoidal speed profile. The
horn is estimated to follow the pulse at the servo's own slew rate; that estimate is the
present position the node reports, since a hobby servo has no feedback wire.

With torque off the output sends no pulses (most hobby servos then go limp) and the estimate
stays where the horn was last driven. Torque on starts the pulse at that estimate, so a
channel never jumps to a stale goal faster than its rate limit.

MicroPython-compatible.
"""

import math

# Below this (us) the pulse counts as arrived: under a tenth of a tick on any servo.
ARRIVED_US = 0.05


def _approach(position, target, speed, dt):
    """``position`` moved towards ``target`` by at most ``speed * dt``; returns (new, velocity)."""
    step = speed * dt
    error = target - position
    if error > step:
        return position + step, speed
    if error < -step:
        return position - step, -speed
    return target, (error / dt if dt > 0 else 0.0)


class Channel:
    """The motion state of one channel. ``pwm`` is a PWM HAL (``set_pulse_us``, ``release``)."""

    def __init__(self, calibration, pwm):
        self.calibration = calibration
        self.pwm = pwm
        self.torque = False
        self.target_us = calibration.us_from_ticks(calibration.neutral)
        self.pulse_us = None  # None: no pulses on the wire
        self.pulse_velocity = 0.0  # us/s, signed, for the acceleration limit
        # Nothing tells a hobby servo's position at power-up; assume it rests at neutral.
        self.estimate_us = self.target_us
        self.estimate_velocity = 0.0  # us/s, signed
        self.profile_velocity_us = 0.0  # us/s; 0 = only the calibrated rate limit
        self.profile_acceleration_us = 0.0  # us/s^2; 0 = unlimited
        pwm.release()

    # -- commands -------------------------------------------------------------------------

    def set_goal_ticks(self, ticks):
        """Aim at ``ticks`` (clamped to the calibrated pulse range)."""
        self.target_us = self.calibration.us_from_ticks(ticks)

    def set_profile(self, velocity_ticks_per_s, acceleration_ticks_per_s2):
        """Extra speed / acceleration limits in ticks/s and ticks/s^2 (0 = none)."""
        cal = self.calibration
        self.profile_velocity_us = cal.us_per_s_from_ticks(velocity_ticks_per_s)
        self.profile_acceleration_us = cal.us_per_s_from_ticks(acceleration_ticks_per_s2)

    def set_torque(self, on):
        """Start pulses (from the estimated horn position) or stop them."""
        if on and not self.torque:
            self.torque = True
            self.pulse_us = self.calibration.clamp_us(self.estimate_us)
            self.pulse_velocity = 0.0
            self.pwm.set_pulse_us(self.pulse_us)
        elif not on and self.torque:
            self.torque = False
            self.pulse_us = None
            self.pulse_velocity = 0.0
            self.pwm.release()

    def hold(self):
        """Stop where the pulse is now: the goal becomes the present pulse width."""
        self.target_us = self.pulse_us if self.pulse_us is not None else self.estimate_us
        self.pulse_velocity = 0.0

    def go_neutral(self):
        """Aim at the calibrated neutral; the rate limit still applies."""
        self.target_us = self.calibration.us_from_ticks(self.calibration.neutral)

    # -- time -----------------------------------------------------------------------------

    def max_rate_us(self):
        """The pulse speed limit now (us/s)."""
        rate = self.calibration.rate_us_per_s
        if 0 < self.profile_velocity_us < rate:
            rate = self.profile_velocity_us
        return rate

    def update(self, dt):
        """Advance ``dt`` seconds: move the pulse, write it out, move the horn estimate."""
        if dt <= 0:
            return
        if self.torque:
            self._advance_pulse(dt)
            self.pwm.set_pulse_us(self.pulse_us)
            self.estimate_us, self.estimate_velocity = _approach(
                self.estimate_us, self.pulse_us, self.calibration.slew_us_per_s, dt
            )
        else:
            self.estimate_velocity = 0.0

    def _advance_pulse(self, dt):
        rate = self.max_rate_us()
        accel = self.profile_acceleration_us
        if accel <= 0:
            self.pulse_us, self.pulse_velocity = _approach(self.pulse_us, self.target_us, rate, dt)
            return
        error = self.target_us - self.pulse_us
        direction = 1.0 if error > 0 else -1.0
        # The fastest speed from which the pulse can still stop at the target.
        wanted = direction * min(rate, math.sqrt(2.0 * accel * abs(error)))
        dv = accel * dt
        velocity = self.pulse_velocity
        velocity = max(velocity - dv, min(velocity + dv, wanted))
        velocity = max(-rate, min(rate, velocity))
        moved = self.pulse_us + velocity * dt
        if (self.target_us - moved) * direction <= 0 and abs(error) <= rate * dt:
            self.pulse_us, self.pulse_velocity = self.target_us, 0.0
        else:
            self.pulse_us, self.pulse_velocity = self.calibration.clamp_us(moved), velocity

    # -- readings -------------------------------------------------------------------------

    def present_ticks(self):
        """The estimated horn position in ticks."""
        return self.calibration.ticks_from_us(self.estimate_us)

    def present_velocity_ticks(self):
        """The estimated horn speed in ticks/s (signed like the ticks)."""
        return self.calibration.ticks_per_s_from_us(self.estimate_velocity)

    def moving(self):
        """True while the pulse or the estimated horn has not reached the goal."""
        if not self.torque:
            return False
        return (
            abs(self.target_us - self.pulse_us) > ARRIVED_US
            or abs(self.pulse_us - self.estimate_us) > ARRIVED_US
        )
