"""Servo register units <-> SI. The only module where encoder ticks and register units exist.

Conventions (ROBOTIS e-manual, MX-28 / AX-12A / XL-320 control tables):
- position: ticks 0..N-1 over the model's range; joint angle q = direction * (ticks - zero) * res;
  direction +1 means the joint's positive sense is the servo's CCW (increasing ticks).
- moving speed (write): units of 0.114 rpm (MX) / 0.111 rpm (AX, XL); 0 means "no speed
  control" (the motor's maximum), so `speed_to_units` never returns 0.
- present speed and load (read): 11 bits, bits 0..9 magnitude, bit 10 set = CW.
- load and torque limit: fraction of the maximum torque in 1/1023 steps.
- voltage in 0.1 V, temperature in whole degrees Celsius.

Inputs are made Python floats before rounding: rounding a numpy scalar costs several times more,
and the bus converts every register of every packet.
"""

from __future__ import annotations

import math
from dataclasses import dataclass
from functools import cached_property

from ..robot import SERVO_MODELS, ServoModel

__all__ = ["JointUnits", "signed11", "unsigned11"]

_CW_BIT = 1 << 10


def signed11(raw: int) -> int:
    """Present speed / load register -> signed magnitude (CCW positive)."""
    mag = raw & 0x3FF
    return -mag if raw & _CW_BIT else mag


def unsigned11(value: int) -> int:
    """Signed magnitude (CCW positive) -> present speed / load register value."""
    mag = min(abs(int(value)), 1023)
    return (mag | _CW_BIT) if value < 0 else mag


@dataclass(frozen=True)
class JointUnits:
    """Conversions for one joint: its servo model, mounting direction and zero offset."""

    model: str
    direction: int  # +1 or -1
    zero_ticks: int

    # Cached: the bus converts every register of every packet through these.
    @cached_property
    def servo(self) -> ServoModel:
        return SERVO_MODELS[self.model]

    @cached_property
    def rad_per_tick(self) -> float:
        return self.servo.range_rad / self.servo.ticks

    @cached_property
    def max_ticks(self) -> int:
        return self.servo.ticks - 1

    # --- position ---------------------------------------------------------------------
    def q_to_ticks(self, q_rad: float) -> int:
        """Joint angle [rad] -> goal position ticks, clipped to the encoder range."""
        t = self.zero_ticks + self.direction * round(float(q_rad) / self.rad_per_tick)
        return int(min(max(t, 0), self.max_ticks))

    def ticks_to_q(self, ticks: int) -> float:
        """Position ticks -> joint angle [rad]."""
        return self.direction * (int(ticks) - self.zero_ticks) * self.rad_per_tick

    def q_fits(self, q_rad: float) -> bool:
        """Whether q maps inside the encoder range (before clipping)."""
        t = self.zero_ticks + self.direction * round(float(q_rad) / self.rad_per_tick)
        return 0 <= t <= self.max_ticks

    # --- speed ------------------------------------------------------------------------
    def speed_to_units(self, speed_rad_s: float) -> int:
        """Moving-speed magnitude [rad/s] -> register units in 1..1023 (0 would mean "no limit")."""
        return int(min(max(round(abs(float(speed_rad_s)) / self.servo.speed_unit_rad_s), 1), 1023))

    def units_to_speed(self, units: int) -> float:
        """Moving-speed register -> magnitude [rad/s]; 0 ("no speed control") -> the register max."""
        u = int(units) & 0x3FF
        return (u if u else 1023) * self.servo.speed_unit_rad_s

    def present_speed(self, raw: int) -> float:
        """Present-speed register -> joint speed [rad/s] (signed, joint sense)."""
        return self.direction * signed11(raw) * self.servo.speed_unit_rad_s

    def present_speed_raw(self, speed_rad_s: float) -> int:
        """Joint speed [rad/s] -> present-speed register (virtual bus side)."""
        return unsigned11(round(self.direction * float(speed_rad_s) / self.servo.speed_unit_rad_s))

    # --- torque and load --------------------------------------------------------------
    @staticmethod
    def fraction_to_units(fraction: float) -> int:
        """Torque limit as a fraction of max torque -> register 0..1023."""
        return int(min(max(round(float(fraction) * 1023.0), 0), 1023))

    @staticmethod
    def units_to_fraction(units: int) -> float:
        return min(max(int(units), 0), 1023) / 1023.0

    def present_load(self, raw: int) -> float:
        """Present-load register -> signed fraction of max torque (joint sense)."""
        return self.direction * signed11(raw) / 1023.0

    def present_load_raw(self, fraction: float) -> int:
        return unsigned11(round(self.direction * float(fraction) * 1023.0))

    # --- telemetry --------------------------------------------------------------------
    @staticmethod
    def voltage_v(raw: int) -> float:
        return int(raw) / 10.0

    @staticmethod
    def voltage_raw(volts: float) -> int:
        return int(min(max(round(float(volts) * 10.0), 0), 255))

    @staticmethod
    def temperature_raw(celsius: float) -> int:
        return int(min(max(math.floor(celsius), 0), 255))
