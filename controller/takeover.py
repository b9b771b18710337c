"""The guardian's take-over of a dead controller's head (see :mod:`controller.guardian`):
wait for the port, set the servos up, carry out ``on_exit``, confirm it by read-back.

Imported by the guardian before it starts waiting, so that after a death nothing is loaded
(importing numpy, scipy and the SDK takes a second on a busy machine).
"""

from __future__ import annotations

import logging
import os
import time
from collections.abc import Callable

import numpy as np

from controller.bus import BusDisconnected, BusError, PortGone, PortInUse
from controller.config import HeadConfig
from controller.dynamixel import DynamixelBus
from controller.exit_policy import apply_exit_policy
from controller.goalplan import GoalPlan
from controller.mapping import ServoMap
from controller.player import Player
from controller.safety import SafetyLimiter
from controller.serial_port import describe_pid

Say = Callable[[str], None]

LOCK_WAIT_S = 5.0
"""How long the guardian waits for the dead controller's lock on the port to go."""


def _alive(pid: int) -> bool:
    try:
        os.kill(pid, 0)
    except ProcessLookupError:
        return False
    except PermissionError:
        return True
    return True


def open_port(head: HeadConfig, pid: int, say: Say) -> DynamixelBus | None:
    """The bus on ``head``'s port once the dead controller ``pid`` has let go of it; None
    (said why) if another live process holds it, it stays locked, or it is gone."""
    end = time.monotonic() + LOCK_WAIT_S
    while True:
        try:
            return DynamixelBus(head, torque_off_on_close=False)
        except PortInUse as exc:
            holder = exc.holder
            if holder is not None and holder != pid and _alive(holder):
                say(
                    f"the port {head.bus.port} is held by {describe_pid(holder)}, which is in "
                    "charge of the head now; nothing done"
                )
                return None
            if time.monotonic() > end:
                say(f"the port {head.bus.port} stayed locked for {LOCK_WAIT_S:g} s; nothing done")
                return None
            time.sleep(0.005)
        except BusError as exc:  # PortGone, or a port that refuses the baud rate
            say(f"cannot open the port: {exc}; the head is left as the controller left it")
            return None


def _player(head: HeadConfig, bus: DynamixelBus, say: Say) -> Player | None:
    """A player for the move to neutral, its limiter at the present positions.

    A servo whose position or torque cannot be read, or whose torque is off, is not moved
    (marked lost: left as it is; the exit policy still reads its torque back).
    """
    states = bus.read_states()
    torque = bus.read_torque()
    still = [n for n in bus.active if n not in states or torque.get(n) is not True]
    if still:
        say(f"not moved (torque off, or not answering): {', '.join(still)}")
    quiet = logging.getLogger("controller.servo_bus")
    level = quiet.level
    quiet.setLevel(logging.ERROR)  # said once above, not a warning a servo
    try:
        for name in still:
            bus.mark_lost(name, "torque off or not answering when the guardian took over")
    except BusDisconnected:
        return None  # every servo limp or silent: nothing to move
    finally:
        quiet.setLevel(level)
    limiter = SafetyLimiter(head.servos)
    limiter.reset([states[n].position if n in states else np.nan for n in head.names])
    servo_map = ServoMap(head.servos)
    try:
        plan: GoalPlan | None = GoalPlan(head, servo_map)  # its ramp: time optimal, in limits
    except ValueError:
        plan = None  # limits too tight to plan: the limiter alone paces the move
    return Player(head, bus, servo_map, limiter, plan=plan)


def run(head: HeadConfig, pid: int, say: Say) -> int:
    """Leave ``head`` as its ``on_exit`` says after the controller ``pid`` died; 0 if every
    servo's torque state was confirmed by read-back, 1 otherwise."""
    start = time.monotonic()
    action = head.bus.on_exit
    bus = open_port(head, pid, say)
    if bus is None:
        return 1
    player = None
    try:
        bus.connect()  # also clears a Bus Watchdog that expired, so goals are taken again
        player = _player(head, bus, say) if action == "neutral" else None
    except PortGone as exc:
        say(f"the port went away ({exc}); nothing more can be done")
        bus.close(torque_off=False)
        return 1
    except BusDisconnected as exc:
        say(f"{exc}; trying {action} all the same")
    outcome = apply_exit_policy(
        bus, action, player=player, port_gone=False, deadline_s=head.bus.exit_deadline_s
    )
    servos = ", ".join(
        f"{name} {s.torque}" + ("" if s.confirmed or not s.touched else " (not confirmed)")
        for name, s in outcome.servos.items()
    )
    say(
        f"the controller (pid {pid}) ended without a clean exit; on_exit: "
        f"{outcome.summary}, {time.monotonic() - start:.2f} s after; torque: {servos}"
    )
    return 0 if outcome.confirmed else 1
