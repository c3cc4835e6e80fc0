"""The paper library's own flight controller: cascade position -> angle -> motors (reference §8).

This is ``controlModule_Synchronous`` of the Modelica DroneLibrary, re-implemented from
``../shared/reference/modelica-drone-library.md`` §8 for the replica study (``sitl study paper``).
It is deliberately *not* a good controller: no anti-windup, no derivative filter, no thrust limit,
no saturation priority. It sees only message records (HIL_STATE_QUATERNION in, HIL_ACTUATOR_CONTROLS
out) and never imports ``vehicle/`` or ``powertrain/``.

Discrete PID (``discretePID``, §8.1), velocity form with Tustin integral and backward-difference
derivative, zero history at the start, first update at t = 0, output held between samples::

    y_k = y_{k-1} + kp (e_k - e_{k-1}) + ki Ts/2 (e_k + e_{k-1}) + kd/Ts (e_k - 2 e_{k-1} + e_{k-2})

Cascade (§8.4), library frame z-up (FLU: x forward/north, y left/west, z up); angles are the
Cardan angles {1,2,3} world -> body that the library's ``Accelerometer`` sensor reports::

    T     = PID_z(z_ref - z)                                         # common motor command
    th_r  = limit(PID_x(x_ref - x), +-0.523);   P_x = PID_th(th_r - theta)
    ph_r  = limit(-PID_y(y_ref - y), +-0.523);  P_y = PID_ph(ph_r - phi)
    Psi   = limit(PID_psi(psi_ref - psi), +-0.1)
    right (0,-0.25) = T - Psi - P_y     rear  (-0.25,0) = T + Psi + P_x
    left  (0,+0.25) = T - Psi + P_y     front (+0.25,0) = T + Psi - P_x

Gains of ``controlModule_Synchronous`` (hard-coded; clock 5 ms): z 1.5/1/2, x and y 0.1/0.03/0.1,
attitude 1/2/1, yaw 0.04/0/0.08.

Frames at the edge: the message is NED/FRD. Position: north, -east, altitude (from lat/lon/alt
relative to ``home`` with the same local-tangent-plane projection as ``vehicle/world.py``).
Attitude: with ``D = diag(1, -1, -1)`` the library's world -> body matrix is ``D R^T D`` (R the
message's body FRD -> NED rotation), so ``theta = asin(-R02)``, ``phi = atan2(-R12, R22)``,
``psi = atan2(R01, R00)`` (for small angles: roll, -pitch, -yaw of the FRD/NED Euler angles).

Output units and the throttle map (:class:`OutputMap`): the library's command ``u`` is a motor
voltage [V] for its DC-motor drones and a thrust command for its ideal motor (thrust ``T = 2 u``
N, ``K_tau = 2``, §4.1). The simulator's ESC takes a throttle 0..1:

* ``voltage``: ``throttle = clamp(u, 0, V_ref) / V_ref``. The airframe's ESC (reference voltage
  ``V_ref`` = 12.1 V on ``paper``) applies ``duty = throttle V_ref / V_bus``, i.e. motor voltage
  ``u`` whatever the bus does. (The library's PowerControl applies ``u V_bat / V_ref`` instead; an
  ESC with reference voltage 0 does that, see the study's ``--replica``.)
* ``ideal_thrust``: the library's thrust ``2 u`` mapped to the ideal motor's torque command at
  steady state. The simulator's ideal motor is a torque source ``tau = throttle tau_max`` on a rotor
  with thrust ``k_T w^2`` and drag ``k_Q w^2``, so at steady state ``T = (k_T / k_Q) tau`` and
  ``throttle = 2 u k_Q / (k_T tau_max)``. Only the steady state matches: the rotor spins up with
  the time constant ``J / (2 k_Q w)`` (2.2 s at the paper's hover), where the library's thrust is
  instantaneous.
* ``locked_thrust``: the library's thrust ``2 u`` made instantaneous with the locked-shaft motor
  (``T = k_T (v / k_e)^2``): ``throttle = k_e sqrt(2 u / k_T) / V_ref``. This is the replica of the
  library's ideal motor; the kernel's energy for it is the locked winding's, not the library's.
"""

from __future__ import annotations

import math
from dataclasses import dataclass, field
from typing import Any, Protocol

from sitl.messages import HilActuatorControls, HilStateQuaternion

__all__ = [
    "LIBRARY_GAINS",
    "DiscretePID",
    "OutputMap",
    "PaperController",
    "PaperGains",
    "PidGains",
    "cardan_flu_from_quaternion",
]

MAV_MODE_FLAG_SAFETY_ARMED = 128
N_CONTROLS = 16

# WGS-84, duplicated from vehicle/world.py (layering: the autopilot must not import vehicle/)
_WGS84_A_M = 6378137.0
_WGS84_F = 1.0 / 298.257223563
_WGS84_E2 = _WGS84_F * (2.0 - _WGS84_F)


@dataclass(frozen=True)
class PidGains:
    """kp, ki, kd of one ``discretePID``."""

    kp: float
    ki: float
    kd: float


@dataclass(frozen=True)
class PaperGains:
    """The gain set and clock of ``controlModule_Synchronous`` (reference §8.5)."""

    z: PidGains = PidGains(1.5, 1.0, 2.0)
    x: PidGains = PidGains(0.1, 0.03, 0.1)
    y: PidGains = PidGains(0.1, 0.03, 0.1)
    pitch: PidGains = PidGains(1.0, 2.0, 1.0)  # gyro_x: theta_ref -> angle about y
    roll: PidGains = PidGains(1.0, 2.0, 1.0)  # gyro_y: phi_ref -> angle about x
    yaw: PidGains = PidGains(0.04, 0.0, 0.08)
    tilt_limit_rad: float = 0.523
    yaw_limit: float = 0.1
    period_s: float = 0.005  # 5 x samplePeriod (0.001 s)
    label: str = "library (controlModule_Synchronous)"


LIBRARY_GAINS = PaperGains()


class DiscretePID:
    """The library's ``discretePID`` difference equation (no filter, no anti-windup)."""

    __slots__ = ("kp", "ki", "kd", "ts", "y", "e1", "e2")

    def __init__(self, gains: PidGains, ts: float) -> None:
        self.kp, self.ki, self.kd, self.ts = gains.kp, gains.ki, gains.kd, ts
        self.y = 0.0
        self.e1 = 0.0
        self.e2 = 0.0

    def update(self, e: float) -> float:
        self.y += (
            self.kp * (e - self.e1)
            + self.ki * 0.5 * self.ts * (e + self.e1)
            + self.kd / self.ts * (e - 2.0 * self.e1 + self.e2)
        )
        self.e2 = self.e1
        self.e1 = e
        return self.y


def _limit(v: float, lim: float) -> float:
    return lim if v > lim else -lim if v < -lim else v


def cardan_flu_from_quaternion(q: Any) -> tuple[float, float, float]:
    """The library's (phi, theta, psi) [rad]: Cardan {1,2,3} angles world -> body in z-up frames.

    ``q`` is (w, x, y, z), body FRD -> NED.
    """
    w, x, y, z = (float(v) for v in q)
    r00 = 1.0 - 2.0 * (y * y + z * z)
    r01 = 2.0 * (x * y - w * z)
    r02 = 2.0 * (x * z + w * y)
    r12 = 2.0 * (y * z - w * x)
    r22 = 1.0 - 2.0 * (x * x + y * y)
    theta = math.asin(max(-1.0, min(1.0, -r02)))
    phi = math.atan2(-r12, r22)
    psi = math.atan2(r01, r00)
    return phi, theta, psi


@dataclass(frozen=True)
class OutputMap:
    """Library command ``u`` -> ESC throttle 0..1 (see the module docstring).

    kind: ``voltage`` (u in V), ``ideal_thrust`` (thrust 2u on the simulator's ideal motor) or
    ``locked_thrust`` (thrust 2u on the locked-shaft motor). ``thrust_per_command`` is K_tau = 2.
    """

    kind: str = "voltage"
    reference_voltage_v: float = 12.1
    thrust_coefficient: float = 0.0015  # k_T [N s^2/rad^2]
    torque_coefficient: float = 3.5e-6  # k_Q [N m s^2/rad^2]
    ideal_max_torque_n_m: float = 0.06
    motor_ke_v_s_rad: float = 0.041883
    thrust_per_command: float = 2.0

    def __post_init__(self) -> None:
        if self.kind not in ("voltage", "ideal_thrust", "locked_thrust"):
            raise ValueError(f"OutputMap.kind {self.kind!r} is not voltage, ideal_thrust or locked_thrust")

    def throttle(self, u: float) -> float:
        if not u > 0.0:
            return 0.0
        if self.kind == "voltage":
            t = u / self.reference_voltage_v
        elif self.kind == "ideal_thrust":
            thrust = self.thrust_per_command * u
            t = thrust * self.torque_coefficient / (self.thrust_coefficient * self.ideal_max_torque_n_m)
        else:
            thrust = self.thrust_per_command * u
            t = self.motor_ke_v_s_rad * math.sqrt(thrust / self.thrust_coefficient) / self.reference_voltage_v
        return 1.0 if t > 1.0 else t


class Reference(Protocol):
    def position_ned(self, t_s: float) -> Any: ...


@dataclass
class ControllerTrace:
    """The last update's internals, in library units (FLU, rad, command units)."""

    t_s: float = 0.0
    position_flu: tuple[float, float, float] = (0.0, 0.0, 0.0)
    reference_flu: tuple[float, float, float] = (0.0, 0.0, 0.0)
    angles_flu: tuple[float, float, float] = (0.0, 0.0, 0.0)
    angle_refs: tuple[float, float] = (0.0, 0.0)  # (phi_ref, theta_ref)
    thrust_cmd: float = 0.0
    p_x: float = 0.0
    p_y: float = 0.0
    psi_cmd: float = 0.0
    u: list[float] = field(default_factory=lambda: [0.0] * 4)  # PX4 '+' order
    throttle: list[float] = field(default_factory=lambda: [0.0] * 4)


class PaperController:
    """``controlModule_Synchronous`` flying a reference path from HIL_STATE_QUATERNION records.

    reference: any object with ``position_ned(t_s)`` (e.g. a :mod:`sitl.paths` path); the library's
        reference is position only.
    output: the :class:`OutputMap` of the vehicle's motor model.
    home: (lat [deg], lon [deg], alt [m AMSL]) of the NED origin; None = the first message's position.
    yaw_ref_rad: the library's constant yaw set-point (0), in its z-up frame.

    Call :meth:`update` every ``gains.period_s`` (the study schedules it at 200 Hz). Motor order out
    is PX4 quad '+' (0 right, 1 left, 2 front, 3 rear), as the ``paper`` airframe declares it.
    """

    def __init__(
        self,
        reference: Reference,
        output: OutputMap | None = None,
        gains: PaperGains = LIBRARY_GAINS,
        home: tuple[float, float, float] | None = None,
        yaw_ref_rad: float = 0.0,
        armed: bool = True,
    ) -> None:
        self.reference = reference
        self.output = output or OutputMap()
        self.gains = gains
        ts = gains.period_s
        self._pid_z = DiscretePID(gains.z, ts)
        self._pid_x = DiscretePID(gains.x, ts)
        self._pid_y = DiscretePID(gains.y, ts)
        self._pid_theta = DiscretePID(gains.pitch, ts)
        self._pid_phi = DiscretePID(gains.roll, ts)
        self._pid_psi = DiscretePID(gains.yaw, ts)
        self.yaw_ref_rad = yaw_ref_rad
        self.armed = armed
        self.trace = ControllerTrace()
        self._home: tuple[float, float, float] | None = None
        if home is not None:
            self._set_home(*home)

    # --- frames ---------------------------------------------------------------------------------
    def _set_home(self, lat_deg: float, lon_deg: float, alt_m: float) -> None:
        s = math.sin(math.radians(lat_deg))
        w = 1.0 - _WGS84_E2 * s * s
        self._m_per_rad_n = _WGS84_A_M * (1.0 - _WGS84_E2) / (w * math.sqrt(w))
        self._m_per_rad_e = _WGS84_A_M / math.sqrt(w) * math.cos(math.radians(lat_deg))
        self._home = (lat_deg, lon_deg, alt_m)

    def position_ned_from_message(self, msg: HilStateQuaternion) -> tuple[float, float, float]:
        """NED position [m] of the message (lat/lon degE7, alt mm) relative to home."""
        lat, lon, alt = msg.lat * 1e-7, msg.lon * 1e-7, msg.alt * 1e-3
        if self._home is None:
            self._set_home(lat, lon, alt)
        lat0, lon0, alt0 = self._home  # type: ignore[misc]
        dlon = lon - lon0
        if dlon > 180.0:
            dlon -= 360.0
        elif dlon < -180.0:
            dlon += 360.0
        return (
            math.radians(lat - lat0) * self._m_per_rad_n,
            math.radians(dlon) * self._m_per_rad_e,
            alt0 - alt,
        )

    # --- control --------------------------------------------------------------------------------
    def update(self, msg: HilStateQuaternion) -> HilActuatorControls:
        """One controller step on a HIL_STATE_QUATERNION; returns the motor commands."""
        pos = self.position_ned_from_message(msg)
        throttle = self.step(msg.time_usec * 1e-6, pos, msg.attitude_quaternion)
        controls = [0.0] * N_CONTROLS
        if self.armed:
            controls[:4] = throttle
        return HilActuatorControls(
            time_usec=msg.time_usec,
            controls=controls,
            mode=MAV_MODE_FLAG_SAFETY_ARMED if self.armed else 0,
            flags=0,
        )

    def step(self, t_s: float, position_ned_m: Any, quaternion_wxyz: Any) -> list[float]:
        """The control law on SI inputs (NED position [m], quaternion FRD -> NED); returns throttles."""
        g = self.gains
        x, y, z = float(position_ned_m[0]), -float(position_ned_m[1]), -float(position_ned_m[2])
        ref = self.reference.position_ned(t_s)
        xr, yr, zr = float(ref[0]), -float(ref[1]), -float(ref[2])
        phi, theta, psi = cardan_flu_from_quaternion(quaternion_wxyz)

        thrust = self._pid_z.update(zr - z)
        theta_ref = _limit(self._pid_x.update(xr - x), g.tilt_limit_rad)
        p_x = self._pid_theta.update(theta_ref - theta)
        phi_ref = _limit(-self._pid_y.update(yr - y), g.tilt_limit_rad)
        p_y = self._pid_phi.update(phi_ref - phi)
        psi_cmd = _limit(self._pid_psi.update(self.yaw_ref_rad - psi), g.yaw_limit)

        u_right = thrust - psi_cmd - p_y  # y1 -> frame_a1 (0, -0.25)
        u_rear = thrust + psi_cmd + p_x  # y  -> frame_a  (-0.25, 0)
        u_left = thrust - psi_cmd + p_y  # y2 -> frame_a2 (0, +0.25)
        u_front = thrust + psi_cmd - p_x  # y3 -> frame_a3 (+0.25, 0)
        u = [u_right, u_left, u_front, u_rear]  # PX4 quad '+' order
        out = [self.output.throttle(v) for v in u]

        tr = self.trace
        tr.t_s = t_s
        tr.position_flu = (x, y, z)
        tr.reference_flu = (xr, yr, zr)
        tr.angles_flu = (phi, theta, psi)
        tr.angle_refs = (phi_ref, theta_ref)
        tr.thrust_cmd = thrust
        tr.p_x, tr.p_y, tr.psi_cmd = p_x, p_y, psi_cmd
        tr.u = u
        tr.throttle = out
        return out
