"""SimTwo's script records (``ODERobotsPublished.pas``), as plain dataclasses.

Fields are in SimTwo's order: the headless host reads them off the wire in that order.
A ``Matrix`` (SimTwo's ``dynmatrix``) is a 2-D float64 numpy array.
"""

from __future__ import annotations

from dataclasses import dataclass

import numpy as np

Matrix = np.ndarray  # 2-D, float64: SimTwo's dynmatrix Matrix


@dataclass(frozen=True)
class TState2D:
    """x, y (m) and angle (rad); or (vx, vy) m/s and w rad/s for velocities."""

    x: float
    y: float
    angle: float


@dataclass(frozen=True)
class TPoint3D:
    """A point or vector, world frame unless the function says otherwise (m, m/s, N)."""

    x: float
    y: float
    z: float


@dataclass(frozen=True)
class TRGBAColor:
    """A colour, each channel 0–255."""

    red: int
    green: int
    blue: int
    alpha: int


@dataclass(frozen=True)
class TAxisState:
    """pos (rad or m), vel (rad/s or m/s), Torque (N·m or N), Vm (V), Im (A)."""

    pos: float
    vel: float
    Torque: float
    Vm: float
    Im: float


@dataclass(frozen=True)
class TMotorPars:
    """Ri Ω, Li H, Ki N·m/A, Vmax V, Imax A, GearRatio; simple, active."""

    Ri: float
    Li: float
    Ki: float
    Vmax: float
    Imax: float
    GearRatio: float
    simple: bool
    active: bool


@dataclass(frozen=True)
class TMotorControllerPars:
    """The axis PID gains, in SimTwo's order (Ki, Kd, Kp, Kf)."""

    Ki: float
    Kd: float
    Kp: float
    Kf: float


@dataclass(frozen=True)
class TFrictionDef:
    """Viscous Bv (N·m·s/rad), Coulomb Fc (N·m) and its speed limit CoulombLimit (rad/s)."""

    Bv: float
    Fc: float
    CoulombLimit: float


@dataclass(frozen=True)
class TAxisPoint:
    """A joint trajectory point: pos (rad or m), speed, final_time (s)."""

    pos: float
    speed: float
    final_time: float


@dataclass(frozen=True)
class TPoint:
    """An integer grid point (A* paths)."""

    x: int
    y: int
