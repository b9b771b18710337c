"""Motor dynamics of one simulated servo: profile, position loop, load, heat, obstacles.

The model, per operating mode (all positions in raw encoder ticks, velocities in ticks/s):

- **Position modes** (3, 4, 5). A profile generator turns Goal Position into a position
  trajectory as the e-manual's "What is the Profile" describes: Profile Velocity caps the
  speed, Profile Acceleration the acceleration (trapezoid, or triangle when the move is too
  short), both 0 = a step; a new goal mid-move keeps the velocity continuous ("velocity
  override"). The horn follows the trajectory through a first-order position loop with
  time constant ``tau`` (the model's constant scaled by default P gain / P gain) and can
  never exceed Velocity Limit(44) nor the no-load speed.
- **Velocity mode** (1): the velocity ramps to Goal Velocity at Profile Acceleration.
- **PWM mode** (16) and **current mode** (0): the steady speed is the command's fraction of
  the no-load speed, reached with time constant ``tau``.
- **Torque off**: the horn is limp; it settles to ``rest_position`` (gravity or a spring)
  with the model's limp time constant, or stays where it is if there is none.
- **Obstacle**: a hard stop at a position the horn cannot pass from the side it started.
  Held against it, the position loop saturates: load goes to 100 %.
- **Load** is the output the loop asks for beyond what the speed needs: the position
  error over the saturation error (``tau`` x no-load speed) minus the back-EMF share
  (velocity / no-load speed), plus a little friction; it is a fraction in [-1, 1].
- **Heat**: first order, ``dT/dt = (T_ambient + rise * load^2 - T) / tau_thermal``, plus
  any injected heating (the overheat fault) in degC/s.

:meth:`Motor.advance` integrates in steps of at most 1 ms while anything moves and in
closed form while at rest, and stops early when an overload or overheating condition
trips, so the servo can shut down at the right instant.
"""

from __future__ import annotations

import math
from dataclasses import dataclass

from sim.models.spec import ServoModel

MAX_STEP_S = 0.001
FRICTION = 0.02  # load fraction that moving against friction costs (assumption)
SATURATED = 0.95  # |load| at or above this counts as "persistent load exceeds output"

MODE_CURRENT = 0
MODE_VELOCITY = 1
MODE_POSITION = 3
MODE_EXTENDED_POSITION = 4
MODE_CURRENT_POSITION = 5
MODE_PWM = 16
POSITION_MODES = (MODE_POSITION, MODE_EXTENDED_POSITION, MODE_CURRENT_POSITION)


@dataclass(frozen=True)
class Command:
    """What the control table asks of the motor, in physical units."""

    torque: bool
    mode: int
    goal_position: float  # ticks (raw frame)
    goal_velocity: float  # ticks/s, velocity mode
    effort: float  # -1..1: PWM (or current) command as a fraction of the maximum
    profile_velocity: float  # ticks/s; 0 = no profile (step)
    profile_acceleration: float  # ticks/s^2; 0 = unlimited
    speed_cap: float  # ticks/s: Velocity Limit and the no-load speed, whichever is lower
    time_constant: float  # s, position loop


@dataclass(frozen=True)
class Limits:
    """When to stop integrating: the conditions the servo shuts down on (None = off)."""

    overload_after_s: float | None = None
    temperature_limit_c: float | None = None


class Motor:
    """The physical state of one servo and its integration."""

    def __init__(self, model: ServoModel, position: float, ambient_c: float = 25.0) -> None:
        self.model = model
        self.position = float(position)
        self.velocity = 0.0
        self.traj_position = float(position)
        self.traj_velocity = 0.0
        self.load = 0.0
        self.effort = 0.0
        self.ambient_c = float(ambient_c)
        self.temperature = float(ambient_c)
        self.saturated_for = 0.0
        self.extra_heat_c_per_s = 0.0
        self.rest_position: float | None = None
        self._obstacle: float | None = None
        self._obstacle_side = 0.0

    # -- configuration ------------------------------------------------------------------

    @property
    def obstacle(self) -> float | None:
        """The hard stop's position, or None."""
        return self._obstacle

    def set_obstacle(self, position: float | None) -> None:
        """Put a hard stop at ``position`` on the side of it the horn is now (None = remove)."""
        self._obstacle = None if position is None else float(position)
        if self._obstacle is not None:
            self._obstacle_side = 1.0 if self.position >= self._obstacle else -1.0

    def jam(self) -> None:
        """The horn jams where it is (a stall): a hard stop on both sides."""
        self.set_obstacle(self.position)
        self._obstacle_side = 0.0

    def hold_trajectory(self) -> None:
        """Restart the profile from where the horn is (torque on, mode change, reboot)."""
        self.traj_position = self.position
        self.traj_velocity = 0.0

    # -- integration --------------------------------------------------------------------

    def advance(self, dt: float, cmd: Command, limits: Limits) -> tuple[float, str | None]:
        """Integrate ``dt`` seconds; returns (seconds done, "overload"/"overheating"/None)."""
        done = 0.0
        while dt - done > 1e-9:
            remaining = dt - done
            if self._at_rest(cmd):
                step = remaining if self.extra_heat_c_per_s == 0.0 else min(remaining, 0.01)
                self._coast(step, cmd)
            else:
                step = min(remaining, MAX_STEP_S)
                self._step(step, cmd)
            done += step
            self._heat(step)
            event = self._tripped(limits)
            if event is not None:
                return done, event
        return done, None

    def _at_rest(self, cmd: Command) -> bool:
        if not cmd.torque:
            return True
        if cmd.mode not in POSITION_MODES:
            return False
        return (
            self.traj_position == cmd.goal_position
            and self.traj_velocity == 0.0
            and abs(self.position - cmd.goal_position) < 1e-3
            and self.velocity == 0.0
        )

    def _coast(self, dt: float, cmd: Command) -> None:
        """Closed form for a limp horn or one resting on its goal."""
        before = self.position
        if not cmd.torque and self.rest_position is not None:
            decay = math.exp(-dt / self.model.limp_time_constant_s)
            self.position = self.rest_position + (self.position - self.rest_position) * decay
            self.position = self._blocked(self.position)
        elif cmd.torque:
            self.position = cmd.goal_position
        self.velocity = (self.position - before) / dt if dt > 0 else 0.0
        if abs(self.velocity) < 1e-6:
            self.velocity = 0.0
        self.traj_position = self.position if not cmd.torque else cmd.goal_position
        self.traj_velocity = 0.0
        self.effort = 0.0
        self.load = 0.0

    def _step(self, dt: float, cmd: Command) -> None:
        vmax = self.model.max_speed_ticks
        if cmd.mode in POSITION_MODES:
            start = self.traj_position
            self._profile(dt, cmd)
            self._follow(start, self.traj_position, dt, cmd.time_constant, cmd.speed_cap)
            error = self.traj_position - self.position
            self.effort = _clamp(error / (cmd.time_constant * vmax))
        elif cmd.mode == MODE_VELOCITY:
            target = _clamp(cmd.goal_velocity, cmd.speed_cap)
            self.traj_velocity = _approach(
                self.traj_velocity, target, cmd.profile_acceleration * dt
            )
            start = self.traj_position
            self.traj_position += self.traj_velocity * dt
            self._follow(start, self.traj_position, dt, cmd.time_constant, cmd.speed_cap)
            self.effort = _clamp(
                self.traj_velocity / vmax
                + (self.traj_position - self.position) / (cmd.time_constant * vmax)
            )
        else:  # PWM and current modes: speed proportional to the effort command
            target_velocity = cmd.effort * vmax
            alpha = 1.0 - math.exp(-dt / cmd.time_constant)
            velocity = self.velocity + (target_velocity - self.velocity) * alpha
            before = self.position
            self.position = self._blocked(self.position + velocity * dt)
            self.velocity = (self.position - before) / dt
            self.traj_position = self.position
            self.traj_velocity = self.velocity
            self.effort = cmd.effort
        friction = FRICTION if self.velocity > 0 else -FRICTION if self.velocity < 0 else 0.0
        self.load = _clamp(self.effort - self.velocity / vmax + friction)

    def _profile(self, dt: float, cmd: Command) -> None:
        goal = cmd.goal_position
        vmax = cmd.profile_velocity
        if vmax <= 0.0:
            self.traj_position = goal
            self.traj_velocity = 0.0
            return
        vmax = min(vmax, cmd.speed_cap)
        x, v = self.traj_position, self.traj_velocity
        distance = goal - x
        if distance == 0.0 and v == 0.0:
            return
        sign = 1.0 if distance > 0 else -1.0
        amax = cmd.profile_acceleration
        if amax > 0.0:
            desired = sign * min(vmax, math.sqrt(2.0 * amax * abs(distance)))
            new_v = _approach(v, desired, amax * dt)
        else:
            new_v = sign * min(vmax, abs(distance) / dt)
        new_x = x + 0.5 * (v + new_v) * dt
        # Arrived (or passed the goal slowly enough to stop within this step): at rest on
        # it. Passing it fast (a new goal too close to brake for) keeps the velocity
        # continuous: the profile brakes at Profile Acceleration, overshoots and comes back
        # (velocity override), never stopping harder than it may.
        slow = amax <= 0.0 or abs(new_v) <= amax * dt
        overshoot = (goal - new_x) * sign <= 0.0 and slow
        if overshoot or (abs(goal - new_x) < 0.5 and abs(new_v) <= max(amax * dt, 1.0)):
            new_x, new_v = goal, 0.0
        self.traj_position, self.traj_velocity = new_x, new_v

    def _follow(self, start: float, target: float, dt: float, tau: float, vmax: float) -> None:
        """First-order lag driven by a reference ramping from ``start`` to ``target``.

        Exact for a ramp, x(t) = r(t) - v tau + (x0 - r0 + v tau) exp(-t / tau), so the
        lag at cruise is v tau whatever the step size.
        """
        before = self.position
        ramp = (target - start) / dt
        lag = ramp * tau
        new = target - lag + (self.position - start + lag) * math.exp(-dt / tau)
        step = _clamp(new - self.position, vmax * dt)
        self.position = self._blocked(self.position + step)
        if abs(target - self.position) < 1e-6:
            self.position = target
        self.velocity = (self.position - before) / dt

    def _blocked(self, position: float) -> float:
        """Clamp a new position at the hard stop, if there is one."""
        stop = self._obstacle
        if stop is None:
            return position
        if self._obstacle_side > 0:
            return max(position, stop)
        if self._obstacle_side < 0:
            return min(position, stop)
        return stop  # jammed

    def _heat(self, dt: float) -> None:
        model = self.model
        target = self.ambient_c + model.thermal_rise_at_stall_c * self.load * self.load
        decay = math.exp(-dt / model.thermal_time_constant_s)
        self.temperature = target + (self.temperature - target) * decay
        self.temperature += self.extra_heat_c_per_s * dt
        self.saturated_for = self.saturated_for + dt if abs(self.load) >= SATURATED else 0.0

    def _tripped(self, limits: Limits) -> str | None:
        if limits.overload_after_s is not None and self.saturated_for >= limits.overload_after_s:
            return "overload"
        if limits.temperature_limit_c is not None and self.temperature > limits.temperature_limit_c:
            return "overheating"
        return None


def _clamp(value: float, bound: float = 1.0) -> float:
    return max(-bound, min(bound, value))


def _approach(value: float, target: float, max_step: float) -> float:
    if max_step <= 0.0:
        return target
    return value + _clamp(target - value, max_step)
