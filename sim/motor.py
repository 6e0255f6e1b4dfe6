"""SimTwo's axis model (spec §2.5, ``Viewer.pas: AxisTorqueModel``), one physics step at a
time: the axis controller, the DC motor, the encoder and the filtered speed.

Per step of dt seconds, with joint speed ω (rad/s or m/s) and joint position θ:

* the filtered speed ``f ← 0.05·ω + 0.95·f`` (``TAxis.GetSpeed``, λ = 0.95): what
  GetAxisSpeed returns and what the controllers see;
* if the motor and its controller are active, every ``period`` seconds the controller writes
  the voltage reference (`run_controller`): ``pidspeed`` u = PID(ref.w − f),
  ``pidposition`` u = PID(ref.θ − θ) (the shortest angle for an unlimited wrapping hinge),
  ``state`` u = Ki·Σe + Kp·(ref.θ − θ) + Kd·(ref.w − f) + Kf·ref.θ;
* the motor (`motor_torque`): ``V = clamp(ref.volts, ±Vmax)``; back-EMF ``e = ω / gear · Ki``;
  current ``I ← a·I + (1 − a)·(V − e)/Ri`` with ``a = exp(−dt·Ri/Li)`` (``(V − e)/Ri`` when
  Li = 0, ``V/Ri`` for a "simple" motor), moved by at most 0.5 A a step and clamped to
  ±Imax; joint torque ``T = I·Ki·gear − bv·ω − k·(θ − θ0) + ref.Torque``. Coulomb friction
  ``fc`` is not in T: SimTwo gives it to ODE as a velocity-0 joint motor of at most fc N·m
  when the joint is made, and so does the sim.

Parameters live in the axis' `scenes.model.Drive` (replaced, never mutated, when a script
changes them); what changes every step lives in `AxisState`.
"""

from __future__ import annotations

import math
from dataclasses import dataclass, field

from scenes.model import Controller, Drive
from scenes.transforms import diff_angle

MAX_CURRENT_STEP = 0.5  # A per physics step: SimTwo's slew limit
SPEED_LAMBDA = 0.95  # SimTwo's speed filter: f ← (1 − λ)·ω + λ·f every step
TICK_EPS = 1e-9  # s: the controller's clock ignores float noise in summed steps

# SetMotorControllerMode's names (lower-cased, as SimTwo compares them) and
# GetMotorControllerMode's answers (``ODERobots.pas: ControlModeNames``).
MODES = {
    "pidposition": "pidposition",
    "pidspeed": "pidspeed",
    "state": "state",
    "statefeedback": "state",
}
MODE_NAMES = {"pidposition": "PIDPosition", "pidspeed": "PIDSpeed", "state": "State"}


@dataclass
class PIDState:
    """The controller's memory (``TMotController``): the error sum Σe, the last error, the
    time since its last output (s) and its output limit (V)."""

    error_sum: float = 0.0
    last_error: float = 0.0
    ticks: float = 0.0  # s since the last controller output
    saturation: float = 24.0  # V: ``y_sat``, SimTwo's Vmax when the <motor> tag was read


@dataclass
class AxisState:
    """What an axis carries between steps: the references a script or the controller sets,
    the motor current, the encoder's count and remainder, the filtered speed and the energy.

    References are SimTwo's ``ref``: volts_ref (V), speed_ref (rad/s or m/s), pos_ref (rad
    or m), torque_ref (N·m or N, added to the motor's).
    """

    volts_ref: float = 0.0  # V
    speed_ref: float = 0.0  # rad/s (m/s for sliders)
    pos_ref: float = 0.0  # rad (m for sliders); SimTwo keeps it across script calls
    torque_ref: float = 0.0  # N·m, added to the motor's
    current: float = 0.0  # A
    voltage: float = 0.0  # V applied in the last step, after clamping
    torque: float = 0.0  # N·m: SimTwo's ``TAxis.torque``, the last torque added (see below)
    filt_speed: float = 0.0  # rad/s: the filtered joint speed
    power: float = 0.0  # J: I·V·dt of the last step (SimTwo's ``PowerDrain``)
    energy: float = 0.0  # J: the positive ``power`` summed since the last reset
    odo_counts: int = 0  # whole counts of the last control period (GetAxisOdo)
    odo_residue: float = 0.0  # counts not yet whole
    last_angle: float | None = None  # rad, joint position at the last odometry update
    pid: PIDState = field(default_factory=PIDState)


def new_state(drive: Drive) -> AxisState:
    """An axis at rest with its controller's limit set to the drive's Vmax, as SimTwo sets
    ``y_sat`` when it reads the ``<motor>`` tag."""
    return AxisState(pid=PIDState(saturation=drive.motor.vmax))


def filter_speed(state: AxisState, omega: float) -> None:
    """One step of SimTwo's speed filter with the joint speed `omega` (rad/s or m/s) into
    ``state.filt_speed``."""
    state.filt_speed = (1.0 - SPEED_LAMBDA) * omega + SPEED_LAMBDA * state.filt_speed


def pid_output(ctrl: Controller, pid: PIDState, ref: float, error: float) -> float:
    """SimTwo's discrete PID (``CalcPID``) on `error`: Σe += e;
    u = Kp·e + Ki·Σe + Kd·(e − e_last) + Kf·ref; when |u| reaches the limit the error is taken
    back out of Σe (anti-windup) and u is clamped to ±limit. Returns u (V)."""
    pid.error_sum += error
    u = (ctrl.kp * error + ctrl.ki * pid.error_sum + ctrl.kd * (error - pid.last_error)
         + ctrl.kf * ref)  # fmt: skip
    if abs(u) >= pid.saturation:
        pid.error_sum -= error
        u = min(max(u, -pid.saturation), pid.saturation)
    pid.last_error = error
    return u


def state_output(ctrl: Controller, pid: PIDState, state: AxisState, theta: float) -> float:
    """SimTwo's state feedback (``CalcPD``): Σe += ref.θ − θ;
    u = Ki·Σe + Kp·(ref.θ − θ) + Kd·(ref.w − f) + Kf·ref.θ, with the filtered speed f, no
    anti-windup and no clamp (the motor clamps to Vmax). Returns u (V)."""
    error = state.pos_ref - theta
    pid.error_sum += error
    return (ctrl.ki * pid.error_sum + ctrl.kp * error
            + ctrl.kd * (state.speed_ref - state.filt_speed) + ctrl.kf * state.pos_ref)  # fmt: skip


def run_controller(drive: Drive, state: AxisState, theta: float, dt: float,
                   shortest: bool) -> None:  # fmt: skip
    """Advance the controller's clock by one step of `dt` s; when a period has passed,
    write its output to ``state.volts_ref``. Runs only for an active motor with an active
    controller (the caller's check, as in SimTwo). theta: the joint position GetAxisPos
    reports; shortest: the position error is the shortest angle (an unlimited wrapping
    hinge)."""
    ctrl, pid = drive.controller, state.pid
    pid.ticks += dt
    if pid.ticks < ctrl.period - TICK_EPS:
        return
    pid.ticks -= ctrl.period
    if ctrl.mode == "pidposition":
        error = diff_angle(state.pos_ref, theta) if shortest else state.pos_ref - theta
        state.volts_ref = pid_output(ctrl, pid, state.pos_ref, error)
    elif ctrl.mode == "pidspeed":
        state.volts_ref = pid_output(ctrl, pid, state.speed_ref,
                                     state.speed_ref - state.filt_speed)  # fmt: skip
    else:
        state.volts_ref = state_output(ctrl, pid, state, theta)


def motor_torque(drive: Drive, state: AxisState, omega: float, angle: float, dt: float) -> float:
    """Advance the motor current by one step of `dt` s; returns the joint torque (N·m)
    without Coulomb friction. omega: joint speed rad/s; angle: joint angle rad.

    Also records the step's voltage, I·V·dt and energy, and ``state.torque``: SimTwo adds
    the motor's torque and then ``ref.Torque`` to the joint, and its ``TAxis.torque`` (what
    GetAxisTorque reads) keeps the last one added, ``ref.Torque``."""
    motor = drive.motor
    torque = -drive.friction_bv * omega - drive.spring_k * (angle - drive.spring_zero)
    torque += state.torque_ref
    state.torque = state.torque_ref
    if not motor.active:
        # SimTwo leaves the last voltage in place and zeroes the current.
        state.current = 0.0
        state.power = 0.0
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
    state.power = state.current * volts * dt
    if state.power > 0:
        state.energy += state.power
    return torque + state.current * motor.ki * drive.gear_ratio


def update_odometry(drive: Drive, state: AxisState, angle: float) -> int:
    """Encoder counts since the last update (SimTwo's ``UpdateOdometry``): the rotation since
    then, taken into (−π, π) as SimTwo takes it (so a hinge angle that wraps at ±π keeps
    counting), in whole counts of `drive.encoder_ppr` per revolution, rounded down, the
    remainder kept for next time. angle: the joint position now as GetAxisPos reports it
    (rad, or m for a slider, which SimTwo counts the same way)."""
    if state.last_angle is None:
        state.last_angle = angle
    rot = angle - state.last_angle
    if rot >= math.pi:
        rot -= math.tau
    if rot <= -math.pi:
        rot += math.tau
    counts = rot * drive.encoder_ppr / math.tau + state.odo_residue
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
