"""What the autopilot knows about its vehicle: geometry and a few estimates, like PX4's CA_* params.

The runner builds an :class:`AutopilotConfig` from the airframe (``sitl.embedded.config_from_airframe``);
the autopilot never sees the airframe, the motor model or the battery model itself.
"""

from __future__ import annotations

from dataclasses import dataclass

import numpy as np


@dataclass(frozen=True)
class AutopilotConfig:
    """Rotor geometry (PX4 motor order), mass/inertia estimates and the normalized-thrust model.

    ``max_thrust_per_motor_n`` is the thrust of one motor at full command and the nominal pack
    voltage; ``hover_thrust`` is the hover collective as a fraction of the total maximum thrust (the
    default of MPC_THR_HOVER); ``thrust_model_factor`` is PX4's THR_MDL_FAC.
    """

    rotor_positions_frd_m: tuple[tuple[float, float, float], ...]
    rotor_spin: tuple[int, ...]  # +1 CCW seen from above (PX4 CA_ROTORn_KM > 0), -1 CW
    moment_ratio_m: float  # [m] yaw moment per unit thrust (PX4 CA_ROTORn_KM magnitude)
    mass_kg: float
    inertia_frd_kg_m2: tuple[float, float, float]  # diagonal estimate
    max_thrust_per_motor_n: float  # [N]
    hover_thrust: float  # [-] 0..1
    thrust_model_factor: float = 0.0  # [-] 0..1
    battery_scaling: bool = True  # motor command scaled with nominal / measured pack voltage
    nominal_voltage_v: float = 11.1  # [V] pack voltage at which max_thrust_per_motor_n holds
    battery_cells: int = 3
    battery_capacity_mah: float = -1.0
    cell_v_empty: float | None = None  # [V] BAT_V_EMPTY default (None = PX4's)
    cell_v_charged: float | None = None  # [V] BAT_V_CHARGED default
    cell_r_internal_ohm: float | None = None  # [Ohm] BAT_R_INTERNAL default
    control_rate_hz: int = 250  # rate + attitude loop
    position_rate_hz: int = 50  # position + velocity loop and mode logic
    gravity_m_s2: float = 9.80665

    def __post_init__(self) -> None:
        n = len(self.rotor_positions_frd_m)
        if n < 4 or len(self.rotor_spin) != n:
            raise ValueError("AutopilotConfig: need >= 4 rotors with one spin each")
        if not (0.0 < self.hover_thrust < 1.0):
            raise ValueError(f"AutopilotConfig.hover_thrust {self.hover_thrust} must be in (0, 1)")
        if not self.max_thrust_per_motor_n > 0.0 or not self.mass_kg > 0.0:
            raise ValueError("AutopilotConfig: mass and max thrust must be positive")
        if self.control_rate_hz % self.position_rate_hz:
            raise ValueError("AutopilotConfig: position_rate_hz must divide control_rate_hz")

    @property
    def n_rotors(self) -> int:
        return len(self.rotor_positions_frd_m)

    def effectiveness(self) -> np.ndarray:
        """Rows roll/pitch/yaw torque [N m per N of max thrust] and total thrust, per motor (4 x n).

        A motor at normalized thrust u pushes Tmax u along -z_body at (x, y): torque (-y, x) Tmax u,
        and its drag gives spin KM Tmax u about z (a CCW rotor yaws the body clockwise: +z FRD).
        """
        b = np.zeros((4, self.n_rotors))
        for i, ((x, y, _z), s) in enumerate(zip(self.rotor_positions_frd_m, self.rotor_spin, strict=True)):
            b[0, i] = -y
            b[1, i] = x
            b[2, i] = s * self.moment_ratio_m
            b[3, i] = 1.0
        return b

    def allocation(self) -> np.ndarray:
        """Pseudo-inverse of :meth:`effectiveness` (n x 4), rows rounded to drop numerical dust."""
        m = np.linalg.pinv(self.effectiveness())
        m[np.abs(m) < 1e-9] = 0.0
        return np.ascontiguousarray(m)

    def param_defaults(self) -> dict[str, float]:
        """Vehicle-dependent parameter defaults (MPC_THR_HOVER, THR_MDL_FAC, BAT_*)."""
        d: dict[str, float] = {
            "MPC_THR_HOVER": round(self.hover_thrust, 4),
            "THR_MDL_FAC": round(min(max(self.thrust_model_factor, 0.0), 1.0), 4),
            "MC_BAT_SCALE_EN": 1 if self.battery_scaling else 0,
            "BAT_N_CELLS": int(self.battery_cells),
            "BAT1_CAPACITY": float(self.battery_capacity_mah),
        }
        if self.cell_v_empty is not None:
            d["BAT_V_EMPTY"] = self.cell_v_empty
        if self.cell_v_charged is not None:
            d["BAT_V_CHARGED"] = self.cell_v_charged
        if self.cell_r_internal_ohm is not None:
            d["BAT_R_INTERNAL"] = self.cell_r_internal_ohm
        return d

    @staticmethod
    def quad_x_iris_like() -> AutopilotConfig:
        """A stand-alone config of an iris-class quad-X (for tests of the autopilot in isolation)."""
        return AutopilotConfig(
            rotor_positions_frd_m=(
                (0.1515, 0.245, 0.0),
                (-0.1515, -0.1875, 0.0),
                (0.1515, -0.245, 0.0),
                (-0.1515, 0.1875, 0.0),
            ),
            rotor_spin=(1, 1, -1, -1),
            moment_ratio_m=0.0165,
            mass_kg=1.5,
            inertia_frd_kg_m2=(0.029125, 0.029125, 0.055225),
            max_thrust_per_motor_n=10.0,
            hover_thrust=1.5 * 9.80665 / 40.0,
        )
