"""SimTwo's DC motor model of one axis (spec §2.5, ``AxisTorqueModel``), one physics step at
a time.

Per step of dt seconds, with joint speed ω (rad/s) and the voltage reference V:
``V ← clamp(V, ±Vmax)``; back-EMF ``e = ω / gear · Ki``; current
``I ← a·I + (1 − a)·(V − e)/Ri`` with ``a = exp(−dt·Ri/Li)`` (``(V − e)/Ri`` when Li = 0,
``V/Ri`` for a "simple" motor), moved by at most 0.5 A a step and clamped to ±Imax; joint
torque ``T = I·Ki·gear − bv·ω − k·(θ − θ0) + T_ref``. Coulomb friction ``fc`` is not in T:
SimTwo gives it to ODE as a velocity-0 joint motor of at most fc N·m, and so does the sim.
"""

from __future__ import annotations

import math
from dataclasses import dataclass

from scenes.model import Drive

MAX_CURRENT_STEP = 0.5  # A per physics step: SimTwo's slew limit


@dataclass
class AxisState:
    """What an axis carries between steps: references set by the controller, the motor
    current, and the encoder's count and its unread remainder."""

    volts_ref: float = 0.0  # V
    torque_ref: float = 0.0  # N·m, added to the motor's
    current: float = 0.0  # A
    voltage: float = 0.0  # V applied in the last step, after clamping
    odo_counts: int = 0  # whole counts of the last control period (GetAxisOdo)
    odo_residue: float = 0.0  # counts not yet whole
    last_angle: float | None = None  # rad, joint angle at the last odometry update


def motor_torque(drive: Drive, state: AxisState, omega: float, angle: float, dt: float) -> float:
    """Advance the motor current by one step of `dt` s; returns the joint torque (N·m)
    without Coulomb friction. omega: joint speed rad/s; angle: joint angle rad."""
    motor = drive.motor
    torque = -drive.friction_bv * omega - drive.spring_k * (angle - drive.spring_zero)
    torque += state.torque_ref
    if not motor.active:
        state.current = 0.0
        state.voltage = 0.0
        return torque
    volts = min(max(state.volts_ref, -motor.vmax), motor.vmax)
    if motor.simple:
        target = volts / motor.ri
    else:
        emf = omega / drive.gear_ratio * motor.ki
        target = (volts - emf) / motor.ri
        if motor.li > 0:
            a = math.exp(-dt * motor.ri / motor.li)
            target = a * state.current + (1.0 - a) * target
    step = min(max(target - state.current, -MAX_CURRENT_STEP), MAX_CURRENT_STEP)
    state.current = min(max(state.current + step, -motor.imax), motor.imax)
    state.voltage = volts
    return torque + state.current * motor.ki * drive.gear_ratio


def update_odometry(drive: Drive, state: AxisState, angle: float) -> int:
    """Encoder counts since the last update (SimTwo's ``UpdateOdometry``): whole counts of
    `drive.encoder_ppr` per joint revolution, rounded down, the remainder kept for next time.
    angle: the joint's unwrapped angle now, rad."""
    if state.last_angle is None:
        state.last_angle = angle
    counts = (angle - state.last_angle) * drive.encoder_ppr / (2 * math.pi) + state.odo_residue
    whole = math.floor(counts)
    state.odo_residue = counts - whole
    state.odo_counts = int(whole)
    state.last_angle = angle
    return state.odo_counts


def volts_for_speed(drive: Drive, omega: float) -> float:
    """The voltage that holds a free joint at `omega` rad/s, where motor torque meets viscous
    and Coulomb friction (the steady state of `motor_torque`): the route follower's
    feed-forward. Not clamped to Vmax."""
    m = drive.motor
    if omega == 0:
        return 0.0
    friction = drive.friction_bv * omega + math.copysign(drive.friction_fc, omega)
    # torque balance: Ki·g·(V − ω·Ki/g)/Ri = friction
    return friction * m.ri / (m.ki * drive.gear_ratio) + omega * m.ki / drive.gear_ratio
