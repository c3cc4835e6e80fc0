"""The embedded autopilot: PX4-like modes and commands over the compiled cascade of ``control``.

``Autopilot.update`` is called with the message records at the control rate (250 Hz): it runs the
attitude + rate + mixer step every call and the mode logic + position/velocity step every
``control_rate_hz // position_rate_hz`` calls (50 Hz). State comes from the
:class:`~sitl.autopilot.estimator.GroundTruthEstimator` (HIL_STATE_QUATERNION, i.e. ground truth;
see that module). Commands follow docs/ARCHITECTURE.md "Embedded autopilot command API" and return
:class:`~sitl.autopilot.types.CommandResult`.

Mode semantics (PX4 custom modes, mavlink-protocol.md A.b):

- HOLD (4/3): hold the position where the mode was entered (or a reposition target). On the ground
  an armed vehicle idles. READY (4/1) behaves the same.
- TAKEOFF (4/2): climb at MPC_TKO_SPEED to MIS_TAKEOFF_ALT (or the commanded altitude) above home,
  then HOLD.
- MISSION (4/4): NAV_WAYPOINT (acceptance radius = param2 or NAV_ACC_RAD, vertical NAV_MC_ALT_RAD,
  hold time param1), DO_CHANGE_SPEED (param2), NAV_DELAY (param1), NAV_TAKEOFF, NAV_LAND,
  NAV_RETURN_TO_LAUNCH (switches to RETURN). Started on the ground, it first climbs to
  MIS_TAKEOFF_ALT. At the end it holds at the last waypoint (mission state COMPLETE).
- RETURN (4/5): climb to RTL_RETURN_ALT (unless within RTL_MIN_DIST of home), fly home at
  MPC_XY_CRUISE, land.
- LAND (4/6): descend (MPC_Z_VEL_MAX_DN above MPC_LAND_ALT1, MPC_LAND_SPEED below) holding the
  horizontal position; on touchdown disarm after COM_DISARM_LAND.
- OFFBOARD (6/0): position, velocity or attitude setpoints; entering needs a setpoint younger than
  COM_OF_LOSS_T; when they stop for COM_OF_LOSS_T the vehicle holds.
- ORBIT (3/1, PX4's POSCTL sub-mode ORBIT; entered by :meth:`Autopilot.orbit` / DO_ORBIT only):
  fly to the nearest point of the circle, then around it (geometry in ``orbit.py``); any other
  mode command leaves it.

Home is set at the first valid position estimate and again at arming on the ground (unless set by
:meth:`Autopilot.set_home`), as PX4 does.

Battery failsafe (COM_LOW_BAT_ACT, default 1): low -> warning + RETURN; critical -> LAND;
emergency -> LAND now (then only LAND is accepted). Events go to :meth:`pop_events`.
"""

from __future__ import annotations

import math
from collections.abc import Sequence

import numpy as np

from sitl.autopilot import control as C
from sitl.autopilot import orbit as orbit_geom
from sitl.autopilot.battery import (
    WARNING_CRITICAL,
    WARNING_EMERGENCY,
    WARNING_LOW,
    WARNING_NAMES,
    WARNING_NONE,
    BatteryMonitor,
)
from sitl.autopilot.config import AutopilotConfig
from sitl.autopilot.estimator import GroundTruthEstimator, LocalProjection
from sitl.autopilot.params import ParameterStore
from sitl.autopilot.types import (
    ACCEPTED,
    GLOBAL_FRAMES,
    MAIN_AUTO,
    MAIN_OFFBOARD,
    MAIN_POSCTL,
    MAV_CMD_DO_CHANGE_SPEED,
    MAV_CMD_NAV_DELAY,
    MAV_CMD_NAV_LAND,
    MAV_CMD_NAV_RETURN_TO_LAUNCH,
    MAV_CMD_NAV_TAKEOFF,
    MAV_CMD_NAV_WAYPOINT,
    MAV_FRAME_LOCAL_NED,
    MAV_FRAME_MISSION,
    MAV_LANDED_STATE_IN_AIR,
    MAV_LANDED_STATE_LANDING,
    MAV_LANDED_STATE_ON_GROUND,
    MAV_LANDED_STATE_TAKEOFF,
    MAV_RESULT_DENIED,
    MAV_RESULT_TEMPORARILY_REJECTED,
    MAV_RESULT_UNSUPPORTED,
    MAV_SEVERITY_CRITICAL,
    MAV_SEVERITY_EMERGENCY,
    MAV_SEVERITY_INFO,
    MAV_SEVERITY_WARNING,
    MAV_STATE_ACTIVE,
    MAV_STATE_CRITICAL,
    MAV_STATE_EMERGENCY,
    MAV_STATE_STANDBY,
    MISSION_COMMANDS,
    MISSION_STATE_ACTIVE,
    MISSION_STATE_COMPLETE,
    MISSION_STATE_NO_MISSION,
    MISSION_STATE_NOT_STARTED,
    MISSION_STATE_PAUSED,
    MODE_NAMES,
    RELATIVE_FRAMES,
    SUB_LAND,
    SUB_LOITER,
    SUB_MISSION,
    SUB_ORBIT,
    SUB_READY,
    SUB_RTL,
    SUB_TAKEOFF,
    AutopilotStatus,
    CommandResult,
    MissionItem,
    custom_mode,
)
from sitl.messages import BatteryStatus, HilActuatorControls, HilGps, HilSensor, HilStateQuaternion

HIL_CONTROLS_LEN = 16
MAV_MODE_FLAG_CUSTOM_MODE_ENABLED = 1
MAV_MODE_FLAG_SAFETY_ARMED = 128
HIL_ACTUATOR_CONTROLS_FLAGS_LOCKSTEP = 1

HOLD = (MAIN_AUTO, SUB_LOITER)
READY = (MAIN_AUTO, SUB_READY)
TAKEOFF = (MAIN_AUTO, SUB_TAKEOFF)
MISSION = (MAIN_AUTO, SUB_MISSION)
RTL = (MAIN_AUTO, SUB_RTL)
LAND = (MAIN_AUTO, SUB_LAND)
OFFBOARD = (MAIN_OFFBOARD, 0)
ORBIT = (MAIN_POSCTL, SUB_ORBIT)

_LANDED_VZ = 0.3  # [m/s] land detector: vertical speed below this ...
_LANDED_VXY = 0.5  # [m/s] ... horizontal speed below this ...
_LANDED_THRUST = 0.7  # [-] ... and collective below this fraction of the hover thrust ...
_LANDED_TIME_S = 1.0  # [s] ... for this long
_TAKEOFF_ACC_M = 0.3  # [m] takeoff altitude reached
_RTL_HOME_ACC_M = 0.5  # [m] RETURN starts descending when this close to home
_DTERM_CUTOFF_HZ = 30.0  # rate-loop D-term low-pass


def _nan3() -> np.ndarray:
    return np.full(3, math.nan)


class Autopilot:
    """One embedded autopilot (see the module docstring for modes and failsafes)."""

    def __init__(self, config: AutopilotConfig, params: ParameterStore | None = None) -> None:
        self.config = config
        self.params = params if params is not None else ParameterStore.for_config(config)
        self.estimator = GroundTruthEstimator()
        self.battery = BatteryMonitor(self.params)
        n = config.n_rotors
        self._n = n
        self._alloc = config.allocation()
        self._g = np.zeros(C.G_SIZE)
        self._st = np.zeros(C.S_SIZE)
        self._pst = np.zeros(C.P_SIZE)
        self._q_sp = np.array([1.0, 0.0, 0.0, 0.0])
        self._rate_sp_in = np.zeros(3)
        self._motors = np.zeros(n)
        self._dt = 1.0 / config.control_rate_hz
        self._outer_dt = 1.0 / config.position_rate_hz
        self._outer_every = config.control_rate_hz // config.position_rate_hz
        self._outer_period_us = 1_000_000 // config.position_rate_hz
        self._refresh_gains()
        self.params.on_change(lambda _n, _v: self._refresh_gains())
        self._controls = HilActuatorControls(
            0,
            [0.0] * HIL_CONTROLS_LEN,
            MAV_MODE_FLAG_CUSTOM_MODE_ENABLED,
            HIL_ACTUATOR_CONTROLS_FLAGS_LOCKSTEP,
        )
        # commander state
        self.time_us = 0
        self.armed = False
        self.mode: tuple[int, int] = HOLD
        self.landed = True
        self._landed_since_us: int | None = None
        self._maybe_landed_us: int | None = None
        self._home_ned: np.ndarray | None = None
        self._home_geo: tuple[float, float, float] | None = None
        self._home_user = False
        self._next_outer_us = 0
        self._thrust = 0.0
        self._yaw_rate_ff = math.nan
        self._fly = False  # controllers active (else idle / stopped motors)
        self._has_flown = False  # since arming: auto-disarm after landing (COM_DISARM_LAND)
        self._spool_t0_us: int | None = None
        # setpoints of the current mode
        self._sp_pos = _nan3()
        self._sp_vel = _nan3()
        self._sp_yaw = 0.0
        self._speed_xy = self.params["MPC_XY_CRUISE"]
        self._speed_override: float | None = None
        self._takeoff_alt_rel: float | None = None
        self._phase = ""
        self._phase_t0_us = 0
        # mission
        self._mission: list[MissionItem] = []
        self._mission_seq = 0
        self._mission_state = MISSION_STATE_NO_MISSION
        self._mission_reached: list[int] = []
        self._wp_target: np.ndarray | None = None
        self._hold_until_us: int | None = None
        # offboard
        self._ob_kind = ""
        self._ob_pos = _nan3()
        self._ob_vel = _nan3()
        self._ob_yaw = math.nan
        self._ob_q = np.array([1.0, 0.0, 0.0, 0.0])
        self._ob_thrust = 0.0
        self._ob_time_us: int | None = None
        # orbit (sitl.autopilot.orbit); _orbit_t0_us None = still flying to the circle
        self._orbit: orbit_geom.Orbit | None = None
        self._orbit_t0_us: int | None = None
        # failsafes and events
        self._events: list[tuple[int, str]] = []
        self.failsafe = {
            "battery_low": False,
            "battery_critical": False,
            "battery_emergency": False,
            "offboard_loss": False,
        }
        self._battery_level_acted = WARNING_NONE

    # ------------------------------------------------------------------ gains
    def _refresh_gains(self) -> None:
        p, g, cfg = self.params, self._g, self.config
        yaw_w = 0.4  # PX4 MC_YAW_WEIGHT
        g[C.G_ROLL_P] = p["MC_ROLL_P"]
        g[C.G_PITCH_P] = p["MC_PITCH_P"]
        g[C.G_YAW_P] = p["MC_YAW_P"] / yaw_w
        g[C.G_YAW_W] = yaw_w
        g[C.G_RATE_MAX : C.G_RATE_MAX + 3] = np.radians(
            [p["MC_ROLLRATE_MAX"], p["MC_PITCHRATE_MAX"], p["MC_YAWRATE_MAX"]]
        )
        for k, ax in enumerate(("ROLL", "PITCH", "YAW")):
            g[C.G_RATE_P + k] = p[f"MC_{ax}RATE_P"]
            g[C.G_RATE_I + k] = p[f"MC_{ax}RATE_I"]
            g[C.G_RATE_D + k] = p[f"MC_{ax}RATE_D"]
        g[C.G_RATE_ILIM : C.G_RATE_ILIM + 3] = [p["MC_RR_INT_LIM"], p["MC_PR_INT_LIM"], p["MC_YR_INT_LIM"]]
        g[C.G_INERTIA : C.G_INERTIA + 3] = cfg.inertia_frd_kg_m2
        g[C.G_TMAX] = cfg.max_thrust_per_motor_n
        g[C.G_THR_MDL] = p["THR_MDL_FAC"]
        g[C.G_DTERM_ALPHA] = 1.0 - math.exp(-2.0 * math.pi * _DTERM_CUTOFF_HZ * self._dt)
        g[C.G_IDLE] = p["MC_IDLE_THR"]
        g[C.G_XY_P] = p["MPC_XY_P"]
        g[C.G_Z_P] = p["MPC_Z_P"]
        g[C.G_XY_VEL_P] = p["MPC_XY_VEL_P_ACC"]
        g[C.G_XY_VEL_I] = p["MPC_XY_VEL_I_ACC"]
        g[C.G_XY_VEL_D] = p["MPC_XY_VEL_D_ACC"]
        g[C.G_Z_VEL_P] = p["MPC_Z_VEL_P_ACC"]
        g[C.G_Z_VEL_I] = p["MPC_Z_VEL_I_ACC"]
        g[C.G_Z_VEL_D] = p["MPC_Z_VEL_D_ACC"]
        g[C.G_VEL_XY_MAX] = p["MPC_XY_VEL_MAX"]
        g[C.G_VEL_UP_MAX] = p["MPC_Z_VEL_MAX_UP"]
        g[C.G_VEL_DN_MAX] = p["MPC_Z_VEL_MAX_DN"]
        g[C.G_TILT_MAX] = math.radians(p["MPC_TILTMAX_AIR"])
        g[C.G_THR_HOVER] = p["MPC_THR_HOVER"]
        g[C.G_THR_MIN] = p["MPC_THR_MIN"]
        g[C.G_THR_MAX] = p["MPC_THR_MAX"]
        g[C.G_GRAVITY] = cfg.gravity_m_s2
        if not math.isfinite(g[C.G_VSCALE]) or g[C.G_VSCALE] <= 0.0:
            g[C.G_VSCALE] = 1.0

    # ------------------------------------------------------------------ the control step
    def update(
        self,
        time_us: int,
        hil_sensor: HilSensor | None,
        hil_gps: HilGps | None,
        hil_state_quaternion: HilStateQuaternion | None,
        battery_status: BatteryStatus | None,
    ) -> HilActuatorControls:
        """One control step at ``time_us``; returns the motor commands.

        The returned record is reused by the next call (copy ``controls`` if you keep it).
        """
        self.update_before_control(time_us, hil_sensor, hil_gps, hil_state_quaternion, battery_status)
        q, rates = self.estimator.attitude_rates()
        C.control_step(
            self.armed and self._fly,
            float(self._g[C.G_IDLE]) if self.armed else 0.0,
            q,
            rates,
            self._q_sp,
            self._yaw_rate_ff,
            self._thrust,
            self._rate_sp_in,
            self._g,
            self._st,
            self._alloc,
            self._dt,
            self._motors,
        )
        out = self._controls
        out.controls[: self._n] = self._motors.tolist()
        out.time_usec = time_us
        return out

    def update_before_control(
        self,
        time_us: int,
        hil_sensor: HilSensor | None,
        hil_gps: HilGps | None,
        hil_state_quaternion: HilStateQuaternion | None,
        battery_status: BatteryStatus | None,
    ) -> None:
        """What :meth:`update` does before its 250 Hz control step: estimator, battery, the 50 Hz step
        when due, and the armed flag of the returned record. A compiled caller that runs that control
        step itself (:meth:`control_tick_state`) follows with :meth:`finish_control_ticks`.
        """
        self.time_us = time_us
        self.estimator.update(time_us, hil_sensor, hil_gps, hil_state_quaternion)
        if battery_status is not None:
            self._battery_update(time_us, battery_status)
        if time_us >= self._next_outer_us:
            self._next_outer_us = time_us + self._outer_period_us - self._outer_period_us // 10
            self._outer_step(time_us)
        self._controls.mode = MAV_MODE_FLAG_CUSTOM_MODE_ENABLED | (
            MAV_MODE_FLAG_SAFETY_ARMED if self.armed else 0
        )

    # ------------------------------------------------------------------ compiled control ticks
    def control_tick_state(self) -> tuple | None:
        """For a compiled caller that runs the 250 Hz ticks itself (``sitl.embedded``), or None.

        A call of :meth:`update` at a time before ``next_outer_us`` with only HIL_SENSOR and
        HIL_STATE_QUATERNION (no GPS, no BATTERY_STATUS) does exactly this: the estimator takes the
        attitude from the record (``estimator.from_hsq_array``), then
        ``control.control_step(fly, idle, q, rates, q_sp, yaw_rate_ff, thrust, rate_sp_in, g, st,
        alloc, dt, motors)``. Returns ``(next_outer_us, fly, idle, yaw_rate_ff, thrust, q, rates,
        q_sp, rate_sp_in, g, st, alloc, dt, motors)``, or None when the estimator has no compiled
        form. After such ticks call :meth:`finish_control_ticks`. At a tick with GPS, BATTERY_STATUS
        or the 50 Hz step, :meth:`update_before_control` followed by that control step is the same.
        """
        est = self.estimator
        if getattr(est, "from_hsq_array", None) is None:
            return None
        q, rates = est.attitude_rates()
        return (
            self._next_outer_us,
            self.armed and self._fly,
            float(self._g[C.G_IDLE]) if self.armed else 0.0,
            self._yaw_rate_ff,
            self._thrust,
            q,
            rates,
            self._q_sp,
            self._rate_sp_in,
            self._g,
            self._st,
            self._alloc,
            self._dt,
            self._motors,
        )

    def finish_control_ticks(self, time_us: int, hil_state_quaternion: HilStateQuaternion) -> None:
        """After compiled ticks (:meth:`control_tick_state`), the last at ``time_us`` with this record.

        Leaves the autopilot as :meth:`update` would have: estimator state and the reused
        HilActuatorControls record (the motors of the last tick).
        """
        self.time_us = time_us
        self.estimator.update(time_us, None, None, hil_state_quaternion)
        out = self._controls
        out.controls[: self._n] = self._motors.tolist()
        out.time_usec = time_us

    def _battery_update(self, time_us: int, msg: BatteryStatus) -> None:
        b = self.battery
        level = b.update(time_us, msg)
        p = self.params
        if (
            self.params["MC_BAT_SCALE_EN"]
            and math.isfinite(b.filtered_voltage_v)
            and b.filtered_voltage_v > 1.0
        ):
            self._g[C.G_VSCALE] = min(max(self.config.nominal_voltage_v / b.filtered_voltage_v, 0.5), 2.0)
        else:
            self._g[C.G_VSCALE] = 1.0
        if level <= self._battery_level_acted:
            return
        self._battery_level_acted = level
        pct = 100.0 * b.remaining
        act = p["COM_LOW_BAT_ACT"]
        in_air = self.armed and not self.landed
        if level == WARNING_LOW:
            self.failsafe["battery_low"] = True
            self._event(MAV_SEVERITY_WARNING, f"Low battery level: {pct:.0f} % remaining")
            if act == 1 and in_air and self.mode not in (RTL, LAND):
                self._event(MAV_SEVERITY_WARNING, "Failsafe: low battery, returning")
                self._enter_mode(RTL)
        elif level == WARNING_CRITICAL:
            self.failsafe["battery_low"] = self.failsafe["battery_critical"] = True
            self._event(MAV_SEVERITY_CRITICAL, f"Critical battery level: {pct:.0f} % remaining")
            if in_air and act in (1, 2) and self.mode != LAND:
                self._event(MAV_SEVERITY_CRITICAL, "Failsafe: critical battery, landing")
                self._enter_mode(LAND)
            elif in_air and act == 3 and self.mode not in (RTL, LAND):
                self._event(MAV_SEVERITY_CRITICAL, "Failsafe: critical battery, returning")
                self._enter_mode(RTL)
        elif level == WARNING_EMERGENCY:
            self.failsafe["battery_low"] = self.failsafe["battery_critical"] = True
            self.failsafe["battery_emergency"] = True
            self._event(MAV_SEVERITY_EMERGENCY, f"Emergency battery level: {pct:.0f} % remaining, land now")
            if in_air and act != 0 and self.mode != LAND:
                self._enter_mode(LAND)

    # ------------------------------------------------------------------ helpers
    def _event(self, severity: int, text: str) -> None:
        self._events.append((severity, text))

    def _pos_vel(self) -> tuple[np.ndarray, np.ndarray]:
        return self.estimator.position_velocity()

    def _yaw(self) -> float:
        q, _ = self.estimator.attitude_rates()
        w, x, y, z = q
        return math.atan2(2.0 * (w * z + x * y), 1.0 - 2.0 * (y * y + z * z))

    def _home(self) -> np.ndarray:
        if self._home_ned is None:
            pos, _ = self._pos_vel()
            return pos.copy() if np.all(np.isfinite(pos)) else np.zeros(3)
        return self._home_ned

    def _set_home_here(self, pos: np.ndarray) -> None:
        proj = self.estimator.projection
        if proj is not None and np.all(np.isfinite(pos)):
            self._home_ned = pos.copy()
            lat, lon, alt = proj.to_geodetic(*pos)
            self._home_geo = (float(lat), float(lon), float(alt))

    def _alt_rel(self) -> float:
        pos, _ = self._pos_vel()
        return float(self._home()[2] - pos[2])

    def _set_hold_here(self) -> None:
        pos, _ = self._pos_vel()
        self._sp_pos = pos.copy()
        self._sp_vel = _nan3()
        self._sp_yaw = self._yaw()

    def _reset_integrators(self) -> None:
        self._st[C.S_RATE_INT : C.S_RATE_INT + 3] = 0.0
        self._pst[C.P_VEL_INT : C.P_VEL_INT + 3] = 0.0

    def _xy_speed(self) -> float:
        v = self._speed_override if self._speed_override is not None else self.params["MPC_XY_CRUISE"]
        return min(v, self.params["MPC_XY_VEL_MAX"])

    # ------------------------------------------------------------------ modes
    def _enter_mode(self, mode: tuple[int, int]) -> None:
        prev = self.mode
        self.mode = mode
        self._phase = ""
        self._phase_t0_us = self.time_us
        if mode != MISSION and prev == MISSION and self._mission_state == MISSION_STATE_ACTIVE:
            self._mission_state = MISSION_STATE_PAUSED
        if mode in (HOLD, READY):
            self._set_hold_here()
        elif mode == TAKEOFF:
            pos, _ = self._pos_vel()
            alt = (
                self._takeoff_alt_rel if self._takeoff_alt_rel is not None else self.params["MIS_TAKEOFF_ALT"]
            )
            self._sp_pos = np.array([pos[0], pos[1], self._home()[2] - alt])
            self._sp_yaw = self._yaw()
        elif mode == LAND:
            self._set_hold_here()
            self._sp_pos[2] = math.nan
        elif mode == RTL:
            self._set_hold_here()
            home = self._home()
            pos, _ = self._pos_vel()
            far = math.hypot(pos[0] - home[0], pos[1] - home[1]) > self.params["RTL_MIN_DIST"]
            ret_alt = max(self._alt_rel(), self.params["RTL_RETURN_ALT"]) if far else self._alt_rel()
            self._rtl_alt_d = float(home[2] - ret_alt)
            self._phase = "climb"
        elif mode == MISSION:
            self._mission_state = MISSION_STATE_ACTIVE
            self._wp_target = None
            self._hold_until_us = None
            self._phase = "takeoff" if self.landed else ""
            self._set_hold_here()
        elif mode == OFFBOARD:
            self.failsafe["offboard_loss"] = False
        self._event(MAV_SEVERITY_INFO, f"Mode {MODE_NAMES.get(mode, str(mode))}")

    def _outer_step(self, time_us: int) -> None:
        pos, vel = self._pos_vel()
        if not self.estimator.valid or not (
            math.isfinite(pos[0]) and math.isfinite(pos[1]) and math.isfinite(pos[2])
        ):
            self._fly = False
            return
        self._land_detector(time_us, vel)
        if self._home_ned is None:
            self._set_home_here(pos)  # PX4: home at the first valid position
        if not self.armed:
            self._fly = False
            self._thrust = 0.0
            return
        self._g[C.G_VEL_XY_MAX] = self.params["MPC_XY_VEL_MAX"]
        self._g[C.G_VEL_UP_MAX] = self.params["MPC_Z_VEL_MAX_UP"]
        self._g[C.G_VEL_DN_MAX] = self.params["MPC_Z_VEL_MAX_DN"]
        self._yaw_rate_ff = math.nan
        fly = not self.landed
        mode = self.mode
        if mode in (HOLD, READY):
            pass
        elif mode == TAKEOFF:
            fly = True
            self._g[C.G_VEL_UP_MAX] = self.params["MPC_TKO_SPEED"]
            if abs(pos[2] - self._sp_pos[2]) < _TAKEOFF_ACC_M:
                target = self._sp_pos.copy()
                self._event(MAV_SEVERITY_INFO, "Takeoff complete")
                self._enter_mode(HOLD)
                self._sp_pos = target
        elif mode == LAND:
            self._land_setpoint(pos)
        elif mode == RTL:
            self._rtl_step(pos)
        elif mode == MISSION:
            fly = self._mission_step(time_us, pos) or fly
        elif mode == OFFBOARD:
            fly = self._offboard_step(time_us, pos) or fly
        elif mode == ORBIT:
            self._orbit_step(time_us, pos, vel)
        if self.landed and mode in (LAND, HOLD, READY) or (mode == RTL and self.landed):
            fly = False
        if self.landed:
            self._reset_integrators()
            if self._has_flown and not fly:
                self._auto_disarm()
                if not self.armed:
                    return
        self._fly = fly
        if not fly:
            self._thrust = 0.0
            self._spool_t0_us = None
            return
        if mode == OFFBOARD and self._ob_kind == "attitude":
            self._q_sp[:] = self._ob_q
            self._thrust = self._ob_thrust
            return
        self._g[C.G_VEL_XY_MAX] = min(self._g[C.G_VEL_XY_MAX], self._speed_xy)
        self._thrust = C.position_control(
            pos, vel, self._sp_pos, self._sp_vel, self._sp_yaw, self._g, self._pst, self._outer_dt, self._q_sp
        )
        self._spool_up(time_us)

    def _spool_up(self, time_us: int) -> None:
        """Leaving the ground: ramp the collective from idle over COM_SPOOLUP_TIME (no stall spike)."""
        if not self.landed:
            self._spool_t0_us = None
            return
        if self._spool_t0_us is None:
            self._spool_t0_us = time_us
        ramp = self.params["COM_SPOOLUP_TIME"]
        if ramp > 0.0:
            idle = self.params["MC_IDLE_THR"]
            frac = min(1.0, (time_us - self._spool_t0_us) / (ramp * 1e6))
            self._thrust = min(self._thrust, idle + frac * (1.0 - idle))

    def _land_detector(self, time_us: int, vel: np.ndarray) -> None:
        if not self.armed:
            if not self.landed and abs(vel[2]) < _LANDED_VZ and math.hypot(vel[0], vel[1]) < _LANDED_VXY:
                self.landed = True
                self._landed_since_us = time_us
            return
        hover = self.params["MPC_THR_HOVER"]
        if self.landed:
            if self._fly and (self._alt_rel() > 0.5 or vel[2] < -0.5):
                self.landed = False
                self._has_flown = True
                self._maybe_landed_us = None
                self._landed_since_us = None
            return
        low_thrust = self._thrust < _LANDED_THRUST * hover
        still = abs(vel[2]) < _LANDED_VZ and math.hypot(vel[0], vel[1]) < _LANDED_VXY
        if low_thrust and still:
            if self._maybe_landed_us is None:
                self._maybe_landed_us = time_us
            elif time_us - self._maybe_landed_us >= _LANDED_TIME_S * 1e6:
                self.landed = True
                self._landed_since_us = time_us
                self._event(MAV_SEVERITY_INFO, "Landing detected")
        else:
            self._maybe_landed_us = None

    def _land_setpoint(self, pos: np.ndarray) -> None:
        p = self.params
        alt = self._alt_rel()
        v = p["MPC_Z_VEL_MAX_DN"] if alt > p["MPC_LAND_ALT1"] else p["MPC_LAND_SPEED"]
        self._sp_pos[2] = math.nan
        self._sp_vel = np.array([math.nan, math.nan, v])

    def _auto_disarm(self) -> None:
        delay = self.params["COM_DISARM_LAND"]
        if delay < 0 or self._landed_since_us is None:
            return
        if self.time_us - self._landed_since_us >= delay * 1e6:
            self._disarm_now("Disarmed after landing")

    def _rtl_step(self, pos: np.ndarray) -> None:
        home = self._home()
        if self._phase == "climb":
            self._sp_pos[2] = self._rtl_alt_d
            if pos[2] - self._rtl_alt_d < 0.5:
                self._phase = "return"
                self._sp_pos = np.array([home[0], home[1], self._rtl_alt_d])
        elif self._phase == "return":
            self._speed_xy = self._xy_speed()
            self._sp_pos = np.array([home[0], home[1], self._rtl_alt_d])
            if math.hypot(pos[0] - home[0], pos[1] - home[1]) < _RTL_HOME_ACC_M:
                self._phase = "land"
        elif self._phase == "land":
            self._sp_pos = np.array([home[0], home[1], math.nan])
            self._land_setpoint(pos)
            self._sp_pos[0], self._sp_pos[1] = home[0], home[1]

    # ------------------------------------------------------------------ mission
    def _item_target(self, item: MissionItem, pos: np.ndarray) -> np.ndarray:
        """NED target [m] of a mission item (NaN/zero lat-lon keeps the current horizontal position)."""
        home = self._home()
        proj = self.estimator.projection
        t = pos.copy()
        if item.frame == MAV_FRAME_LOCAL_NED:
            t[0], t[1] = float(item.x), float(item.y)
            if math.isfinite(item.z):
                t[2] = float(item.z)
            return t
        if (
            proj is not None
            and (item.x != 0 or item.y != 0)
            and math.isfinite(item.x)
            and math.isfinite(item.y)
        ):
            n, e, _ = proj.to_ned(item.x * 1e-7, item.y * 1e-7, proj.alt_m)
            t[0], t[1] = n, e
        if math.isfinite(item.z):
            if item.frame in GLOBAL_FRAMES and proj is not None:
                t[2] = proj.alt_m - item.z
            elif item.frame in RELATIVE_FRAMES or item.frame == MAV_FRAME_MISSION:
                t[2] = home[2] - item.z
        return t

    def _mission_advance(self) -> None:
        self._mission_reached.append(self._mission_seq)
        self._mission_seq += 1
        self._wp_target = None
        self._hold_until_us = None
        if self._mission_seq >= len(self._mission):
            self._mission_state = MISSION_STATE_COMPLETE
            self._event(MAV_SEVERITY_INFO, "Mission finished")
            self._set_hold_here()

    def _mission_step(self, time_us: int, pos: np.ndarray) -> bool:
        """Advance the mission; returns True if the vehicle should fly even when landed."""
        p = self.params
        if self._mission_state != MISSION_STATE_ACTIVE:
            return False
        if self._phase == "takeoff":
            cur = self._mission[self._mission_seq] if self._mission_seq < len(self._mission) else None
            if cur is not None and cur.command == MAV_CMD_NAV_TAKEOFF:
                self._phase = ""
            else:
                self._g[C.G_VEL_UP_MAX] = p["MPC_TKO_SPEED"]
                target = self._home()[2] - p["MIS_TAKEOFF_ALT"]
                self._sp_pos[2] = target
                if abs(pos[2] - target) < _TAKEOFF_ACC_M:
                    self._phase = ""
                return True
        for _ in range(len(self._mission) + 1):  # several non-nav items may run in one step
            if self._mission_seq >= len(self._mission):
                return False
            item = self._mission[self._mission_seq]
            cmd = item.command
            if cmd == MAV_CMD_DO_CHANGE_SPEED:
                if math.isfinite(item.param2) and item.param2 > 0:
                    self._speed_override = float(item.param2)
                self._mission_advance()
                continue
            if cmd == MAV_CMD_NAV_RETURN_TO_LAUNCH:
                self._mission_advance()
                self._enter_mode(RTL)
                return False
            if cmd == MAV_CMD_NAV_DELAY:
                if self._hold_until_us is None:
                    self._set_hold_here()
                    delay = item.param1 if math.isfinite(item.param1) else 0.0
                    self._hold_until_us = time_us + round(max(delay, 0.0) * 1e6)
                if time_us >= self._hold_until_us:
                    self._mission_advance()
                    continue
                return False
            if cmd == MAV_CMD_NAV_TAKEOFF:
                if self._wp_target is None:
                    alt = item.z if math.isfinite(item.z) else p["MIS_TAKEOFF_ALT"]
                    self._wp_target = np.array([pos[0], pos[1], self._home()[2] - alt])
                    if item.frame in GLOBAL_FRAMES:
                        self._wp_target = self._item_target(item, pos)
                        self._wp_target[0], self._wp_target[1] = pos[0], pos[1]
                self._g[C.G_VEL_UP_MAX] = p["MPC_TKO_SPEED"]
                self._sp_pos = self._wp_target.copy()
                self._sp_vel = _nan3()
                if abs(pos[2] - self._wp_target[2]) < _TAKEOFF_ACC_M:
                    self._mission_advance()
                    continue
                return True
            if cmd == MAV_CMD_NAV_LAND:
                if self._wp_target is None:
                    self._wp_target = self._item_target(item, pos)
                    self._phase = "approach"
                t = self._wp_target
                if self._phase == "approach":
                    self._speed_xy = self._xy_speed()
                    self._sp_pos = np.array(
                        [t[0], t[1], pos[2] if not math.isfinite(self._sp_pos[2]) else self._sp_pos[2]]
                    )
                    self._sp_vel = _nan3()
                    if math.hypot(pos[0] - t[0], pos[1] - t[1]) < _RTL_HOME_ACC_M:
                        self._phase = "land"
                else:
                    self._land_setpoint(pos)
                    self._sp_pos[0], self._sp_pos[1] = t[0], t[1]
                    if self.landed:
                        self._mission_advance()
                return False
            if cmd == MAV_CMD_NAV_WAYPOINT:
                if self._wp_target is None:
                    self._wp_target = self._item_target(item, pos)
                t = self._wp_target
                self._speed_xy = self._xy_speed()
                self._sp_pos = t.copy()
                self._sp_vel = _nan3()
                if math.isfinite(item.param4):
                    self._sp_yaw = math.radians(item.param4)
                acc = item.param2 if math.isfinite(item.param2) and item.param2 > 0 else p["NAV_ACC_RAD"]
                if self._hold_until_us is None:
                    if (
                        math.hypot(pos[0] - t[0], pos[1] - t[1]) < acc
                        and abs(pos[2] - t[2]) < p["NAV_MC_ALT_RAD"]
                    ):
                        hold = item.param1 if math.isfinite(item.param1) else 0.0
                        self._hold_until_us = time_us + round(max(hold, 0.0) * 1e6)
                if self._hold_until_us is not None and time_us >= self._hold_until_us:
                    self._mission_advance()
                    continue
                return False
            # unknown items were refused by set_mission; skip defensively
            self._mission_advance()
        return False

    # ------------------------------------------------------------------ offboard
    def _offboard_step(self, time_us: int, pos: np.ndarray) -> bool:
        timeout = self.params["COM_OF_LOSS_T"]
        if self._ob_time_us is None or time_us - self._ob_time_us > timeout * 1e6:
            self.failsafe["offboard_loss"] = True
            self._event(MAV_SEVERITY_WARNING, "Failsafe: offboard setpoints lost, holding")
            self._enter_mode(HOLD)
            return False
        if self._ob_kind == "position":
            self._sp_pos = self._ob_pos.copy()
            self._sp_vel = _nan3()
        elif self._ob_kind == "velocity":
            self._sp_pos = _nan3()
            self._sp_vel = self._ob_vel.copy()
        if math.isfinite(self._ob_yaw):
            self._sp_yaw = self._ob_yaw
        self._speed_xy = self.params["MPC_XY_VEL_MAX"]
        return True

    # ------------------------------------------------------------------ commands
    def arm(self, force: bool = False) -> CommandResult:
        """Arm after the pre-arm checks (``force`` skips them)."""
        if self.armed:
            return ACCEPTED
        if not force:
            reason = self._prearm_failure()
            if reason:
                self._event(MAV_SEVERITY_CRITICAL, f"Arming denied: {reason}")
                return CommandResult(MAV_RESULT_DENIED, f"Arming denied: {reason}")
        self.armed = True
        self._has_flown = False
        self._battery_level_acted = self.battery.warning
        if self._home_ned is None or (self.landed and not self._home_user):
            self._set_home_here(self._pos_vel()[0])  # PX4 re-homes at arming on the ground
        self._reset_integrators()
        self._st[C.S_INIT] = 0.0
        self._pst[C.P_INIT] = 0.0
        self._next_outer_us = self.time_us
        self._event(MAV_SEVERITY_INFO, "Armed")
        self._enter_mode(self.mode)
        return ACCEPTED

    def _prearm_failure(self) -> str:
        p = self.params
        if not self.estimator.valid:
            return "no state estimate"
        if not p["COM_ARM_WO_GPS"] and self.estimator.gps_fix_type < 3:
            return f"no 3D GPS fix (fix type {self.estimator.gps_fix_type})"
        if not self.landed:
            return "vehicle not landed"
        rem = self.battery.remaining
        if not math.isfinite(rem):
            return "no battery status"
        if rem < p["BAT_CRIT_THR"]:
            return f"battery {100 * rem:.0f} % below critical threshold {100 * p['BAT_CRIT_THR']:.0f} %"
        return ""

    def disarm(self, force: bool = False) -> CommandResult:
        """Disarm; refused in the air unless ``force`` (kill)."""
        if not self.armed:
            return ACCEPTED
        if not force and not self.landed:
            return CommandResult(MAV_RESULT_DENIED, "Disarming denied: not landed")
        self._disarm_now("Disarmed")
        return ACCEPTED

    def _disarm_now(self, text: str) -> None:
        self.armed = False
        self._fly = False
        self._thrust = 0.0
        self._event(MAV_SEVERITY_INFO, text)

    def set_mode(self, main_mode: int, sub_mode: int) -> CommandResult:
        """Switch to a PX4 (main, sub) mode."""
        mode = (int(main_mode), int(sub_mode) if main_mode == MAIN_AUTO else 0)
        if mode not in MODE_NAMES:
            return CommandResult(MAV_RESULT_UNSUPPORTED, f"Mode {main_mode}/{sub_mode} not supported")
        name = MODE_NAMES[mode]
        if self.failsafe["battery_emergency"] and mode != LAND and self.armed and not self.landed:
            return CommandResult(MAV_RESULT_DENIED, f"{name} denied: battery emergency, landing")
        if self.failsafe["battery_critical"] and mode in (TAKEOFF, MISSION, OFFBOARD) and self.armed:
            return CommandResult(MAV_RESULT_DENIED, f"{name} denied: battery critical")
        if mode == TAKEOFF and not self.armed:
            return CommandResult(MAV_RESULT_DENIED, "Takeoff denied: not armed")
        if mode == MISSION and not self._mission:
            return CommandResult(MAV_RESULT_DENIED, "Mission denied: no mission")
        if mode in (RTL, LAND) and (not self.armed or self.landed):
            return CommandResult(MAV_RESULT_DENIED, f"{name} denied: not flying")
        if mode == OFFBOARD and (
            self._ob_time_us is None or self.time_us - self._ob_time_us > self.params["COM_OF_LOSS_T"] * 1e6
        ):
            return CommandResult(MAV_RESULT_DENIED, "Offboard denied: no setpoint stream")
        if mode == MISSION and self._mission_state == MISSION_STATE_COMPLETE:
            self._mission_seq = 0
        if mode == self.mode and mode in (HOLD, READY) and self.armed:
            return ACCEPTED
        self._enter_mode(mode)
        return ACCEPTED

    def takeoff(self, altitude_rel_m: float | None = None) -> CommandResult:
        """Take off to ``altitude_rel_m`` above home (None/NaN -> MIS_TAKEOFF_ALT)."""
        if altitude_rel_m is not None and math.isfinite(altitude_rel_m):
            if not 0.0 < altitude_rel_m <= 500.0:
                return CommandResult(MAV_RESULT_DENIED, f"Takeoff denied: altitude {altitude_rel_m} m")
            self._takeoff_alt_rel = float(altitude_rel_m)
        else:
            self._takeoff_alt_rel = None
        return self.set_mode(*TAKEOFF)

    def land(self) -> CommandResult:
        return self.set_mode(*LAND)

    def return_to_launch(self) -> CommandResult:
        return self.set_mode(*RTL)

    def hold(self) -> CommandResult:
        return self.set_mode(*HOLD)

    def reposition(
        self, lat_deg: float, lon_deg: float, alt_amsl_m: float, yaw_rad: float | None = None
    ) -> CommandResult:
        """Hold at a new position (NaN fields keep the current value); needs to be flying."""
        if not self.armed or self.landed:
            return CommandResult(MAV_RESULT_DENIED, "Reposition denied: not flying")
        proj = self.estimator.projection
        if proj is None:
            return CommandResult(MAV_RESULT_TEMPORARILY_REJECTED, "Reposition denied: no position")
        res = self.set_mode(*HOLD) if self.mode != HOLD else ACCEPTED
        if not res.accepted:
            return res
        pos, _ = self._pos_vel()
        lat = lat_deg if lat_deg is not None and math.isfinite(lat_deg) else None
        lon = lon_deg if lon_deg is not None and math.isfinite(lon_deg) else None
        n, e, d = proj.to_ned(
            lat if lat is not None else proj.lat_deg,
            lon if lon is not None else proj.lon_deg,
            alt_amsl_m if alt_amsl_m is not None and math.isfinite(alt_amsl_m) else proj.alt_m,
        )
        sp = self._sp_pos
        if lat is not None and lon is not None:
            sp[0], sp[1] = n, e
        if alt_amsl_m is not None and math.isfinite(alt_amsl_m):
            sp[2] = d
        if yaw_rad is not None and math.isfinite(yaw_rad):
            self._sp_yaw = float(yaw_rad)
        self._speed_xy = self._xy_speed()
        return ACCEPTED

    def reposition_ned(
        self, north_m: float, east_m: float, down_m: float, yaw_rad: float | None = None
    ) -> CommandResult:
        """Like :meth:`reposition` in the local NED frame of the estimator (convenience for scripts)."""
        proj = self.estimator.projection
        if proj is None:
            return CommandResult(MAV_RESULT_TEMPORARILY_REJECTED, "Reposition denied: no position")
        lat, lon, alt = proj.to_geodetic(north_m, east_m, down_m)
        return self.reposition(lat, lon, alt, yaw_rad)

    def change_speed(self, ground_speed_m_s: float) -> CommandResult:
        if not math.isfinite(ground_speed_m_s) or ground_speed_m_s <= 0.0:
            return CommandResult(MAV_RESULT_DENIED, f"Speed {ground_speed_m_s} m/s refused")
        self._speed_override = min(float(ground_speed_m_s), self.params["MPC_XY_VEL_MAX"])
        self._speed_xy = self._xy_speed()
        return ACCEPTED

    def orbit(
        self,
        radius_m: float | None,
        velocity_m_s: float | None,
        lat_deg: float | None,
        lon_deg: float | None,
        alt_amsl_m: float | None,
        yaw_behaviour: int | float | None = 0,
    ) -> CommandResult:
        """Orbit the centre (MAV_CMD_DO_ORBIT); needs to be flying.

        NaN/None: radius and velocity -> the current orbit's, else MC_ORBIT_RAD_DEF /
        MC_ORBIT_VEL_DEF; centre -> the current orbit's, else the current position; altitude -> the
        current altitude; ``yaw_behaviour`` (ORBIT_YAW_BEHAVIOUR) -> MC_ORBIT_YAW_MOD. A negative
        radius or velocity orbits counter-clockwise seen from above. The speed is limited to
        MPC_XY_VEL_MAX and sqrt(3 m/s^2 * radius).
        """
        p, cur = self.params, (self._orbit if self.mode == ORBIT else None)

        def given(v: float | None) -> bool:
            return v is not None and math.isfinite(v)

        if not self.armed or self.landed:
            return CommandResult(MAV_RESULT_DENIED, "Orbit denied: not flying")
        if self.failsafe["battery_critical"] or self.failsafe["battery_emergency"]:
            return CommandResult(MAV_RESULT_DENIED, "Orbit denied: battery failsafe")
        proj = self.estimator.projection
        if proj is None:
            return CommandResult(MAV_RESULT_TEMPORARILY_REJECTED, "Orbit denied: no position")
        if given(radius_m):
            radius = float(radius_m)
        else:
            radius = math.copysign(cur.radius, cur.speed) if cur else p["MC_ORBIT_RAD_DEF"]
        if not orbit_geom.RADIUS_MIN_M <= abs(radius) <= p["MC_ORBIT_RAD_MAX"]:
            return CommandResult(
                MAV_RESULT_DENIED,
                f"Orbit denied: radius {abs(radius):g} m outside {orbit_geom.RADIUS_MIN_M:g}.."
                f"{p['MC_ORBIT_RAD_MAX']:g} m (MC_ORBIT_RAD_MAX)",
            )
        if given(velocity_m_s):
            velocity = float(velocity_m_s)
        else:
            velocity = abs(cur.speed) if cur else p["MC_ORBIT_VEL_DEF"]
        yb = int(yaw_behaviour) if given(yaw_behaviour) else int(p["MC_ORBIT_YAW_MOD"])  # type: ignore[arg-type]
        if yb not in orbit_geom.YAW_BEHAVIOURS:
            return CommandResult(MAV_RESULT_DENIED, f"Orbit denied: yaw behaviour {yb} unknown")
        if yb == orbit_geom.YAW_UNCHANGED:
            yb = cur.yaw_behaviour if cur else int(p["MC_ORBIT_YAW_MOD"])
        pos, vel = self._pos_vel()
        if given(lat_deg) and given(lon_deg):
            cn, ce, _ = proj.to_ned(float(lat_deg), float(lon_deg), proj.alt_m)  # type: ignore[arg-type]
        elif cur:
            cn, ce = cur.centre_n, cur.centre_e
        else:
            cn, ce = float(pos[0]), float(pos[1])
        down = proj.alt_m - float(alt_amsl_m) if given(alt_amsl_m) else float(pos[2])  # type: ignore[arg-type]
        speed = orbit_geom.signed_speed(radius, velocity)
        vmax = orbit_geom.speed_limit(radius, p["MPC_XY_VEL_MAX"])
        speed = max(-vmax, min(vmax, speed))
        yaw = self._yaw()
        theta0 = orbit_geom.start_angle(cn, ce, float(pos[0]), float(pos[1]), yaw)
        self._orbit = orbit_geom.Orbit(
            cn, ce, down, abs(radius), speed, yb, theta0,
            v0=0.0, initial_yaw=cur.initial_yaw if cur else yaw,
        )  # fmt: skip
        self._orbit_t0_us = None
        if self.mode != ORBIT:
            self._enter_mode(ORBIT)
        return ACCEPTED

    def _orbit_step(self, time_us: int, pos: np.ndarray, vel: np.ndarray) -> None:
        """ORBIT at 50 Hz: fly to the start point, then follow ``orbit.setpoint`` in time."""
        o = self._orbit
        if o is None:
            self._enter_mode(HOLD)
            return
        if self._orbit_t0_us is None:
            dxy, dz = orbit_geom.distance_to_start(o, float(pos[0]), float(pos[1]), float(pos[2]))
            if dxy > 0.3 or dz > 0.5:
                n, e = orbit_geom.point(o, o.theta0)
                self._sp_pos = np.array([n, e, o.down])
                self._sp_vel = _nan3()
                self._sp_yaw = orbit_geom.approach_yaw(o)
                self._speed_xy = self._xy_speed()
                return
            v0 = orbit_geom.tangential_speed(o.theta0, float(vel[0]), float(vel[1]))
            self._orbit = o = orbit_geom.with_start_speed(o, v0)
            self._orbit_t0_us = time_us
        t = (time_us - self._orbit_t0_us) * 1e-6
        sp = orbit_geom.setpoint(o, t, self.params["MPC_XY_VEL_P_ACC"], self.params["MPC_XY_VEL_D_ACC"])
        self._sp_pos = np.array([sp.pos_n, sp.pos_e, sp.pos_d])
        self._sp_vel = np.array([sp.vel_n, sp.vel_e, math.nan])
        self._sp_yaw = sp.yaw
        self._yaw_rate_ff = sp.yaw_rate
        self._speed_xy = self.params["MPC_XY_VEL_MAX"]

    # --- mission
    def set_mission(self, items: Sequence[MissionItem]) -> CommandResult:
        """Replace the mission (items in seq order); refuses commands the autopilot does not fly."""
        for k, it in enumerate(items):
            if it.seq != k:
                return CommandResult(MAV_RESULT_DENIED, f"Mission item {k} has seq {it.seq}")
            if it.command not in MISSION_COMMANDS:
                return CommandResult(
                    MAV_RESULT_UNSUPPORTED, f"Mission item {k}: command {it.command} unsupported"
                )
        if self.mode == MISSION and self._mission_state == MISSION_STATE_ACTIVE:
            self._enter_mode(HOLD)
        self._mission = list(items)
        self._mission_seq = 0
        self._mission_state = MISSION_STATE_NOT_STARTED if items else MISSION_STATE_NO_MISSION
        self._wp_target = None
        self._hold_until_us = None
        return ACCEPTED

    @property
    def mission(self) -> list[MissionItem]:
        return list(self._mission)

    def set_mission_current(self, seq: int) -> CommandResult:
        if not 0 <= seq < len(self._mission):
            return CommandResult(
                MAV_RESULT_DENIED, f"Mission seq {seq} out of range 0..{len(self._mission) - 1}"
            )
        self._mission_seq = int(seq)
        self._wp_target = None
        self._hold_until_us = None
        if self._mission_state == MISSION_STATE_COMPLETE:
            self._mission_state = MISSION_STATE_PAUSED
        return ACCEPTED

    def start_mission(self, first_seq: int = 0) -> CommandResult:
        res = self.set_mission_current(first_seq)
        if not res.accepted:
            return res
        if self.mode == MISSION:
            self._enter_mode(MISSION)
            return ACCEPTED
        return self.set_mode(*MISSION)

    def pop_mission_reached(self) -> list[int]:
        out, self._mission_reached = self._mission_reached, []
        return out

    # --- home
    def set_home(self, lat_deg: float, lon_deg: float, alt_amsl_m: float) -> CommandResult:
        proj = self.estimator.projection
        if proj is None:
            return CommandResult(MAV_RESULT_TEMPORARILY_REJECTED, "Set home denied: no position yet")
        self._home_ned = np.array(proj.to_ned(lat_deg, lon_deg, alt_amsl_m))
        self._home_geo = (float(lat_deg), float(lon_deg), float(alt_amsl_m))
        self._home_user = True
        return ACCEPTED

    @property
    def home(self) -> tuple[float, float, float] | None:
        return self._home_geo

    # --- offboard
    def _offboard_touch(self) -> None:
        self._ob_time_us = self.time_us

    def offboard_position_ned(
        self, north_m: float, east_m: float, down_m: float, yaw_rad: float = math.nan
    ) -> CommandResult:
        self._ob_kind = "position"
        self._ob_pos = np.array([north_m, east_m, down_m], dtype=float)
        self._ob_yaw = yaw_rad
        self._offboard_touch()
        return ACCEPTED

    def offboard_velocity_ned(
        self, vn_m_s: float, ve_m_s: float, vd_m_s: float, yaw_rad: float = math.nan
    ) -> CommandResult:
        self._ob_kind = "velocity"
        self._ob_vel = np.array([vn_m_s, ve_m_s, vd_m_s], dtype=float)
        self._ob_yaw = yaw_rad
        self._offboard_touch()
        return ACCEPTED

    def offboard_attitude(self, q_wxyz: Sequence[float], thrust: float) -> CommandResult:
        q = np.asarray(q_wxyz, dtype=float)
        nq = float(np.linalg.norm(q))
        if q.shape != (4,) or not nq > 0.0 or not 0.0 <= thrust <= 1.0:
            return CommandResult(
                MAV_RESULT_DENIED, "Attitude setpoint refused: q must be 4 numbers, thrust 0..1"
            )
        self._ob_kind = "attitude"
        self._ob_q = q / nq
        self._ob_thrust = float(thrust)
        self._offboard_touch()
        return ACCEPTED

    # ------------------------------------------------------------------ status
    @property
    def landed_state(self) -> int:
        if self.landed:
            return MAV_LANDED_STATE_ON_GROUND
        if self.mode == LAND or (self.mode == RTL and self._phase == "land"):
            return MAV_LANDED_STATE_LANDING
        if self.mode == TAKEOFF:
            return MAV_LANDED_STATE_TAKEOFF
        return MAV_LANDED_STATE_IN_AIR

    @property
    def status(self) -> AutopilotStatus:
        b = self.battery
        if self.failsafe["battery_emergency"]:
            sys_status = MAV_STATE_EMERGENCY
        elif self.failsafe["battery_critical"] or self.failsafe["offboard_loss"]:
            sys_status = MAV_STATE_CRITICAL
        else:
            sys_status = MAV_STATE_ACTIVE if self.armed else MAV_STATE_STANDBY
        return AutopilotStatus(
            time_us=self.time_us,
            armed=self.armed,
            main_mode=self.mode[0],
            sub_mode=self.mode[1],
            custom_mode=custom_mode(*self.mode),
            mode_name=MODE_NAMES[self.mode],
            landed_state=self.landed_state,
            system_status=sys_status,
            mission_seq=self._mission_seq,
            mission_total=len(self._mission),
            mission_state=self._mission_state,
            estimate=self.estimator.estimate(),
            battery_remaining_pct=100.0 * b.remaining if math.isfinite(b.remaining) else math.nan,
            battery_voltage_v=b.voltage_v,
            battery_current_a=b.current_a,
            battery_warning=b.warning,
            failsafe=dict(self.failsafe),
            home=self._home_geo,
            gps_fix_type=self.estimator.gps_fix_type,
            thrust_setpoint=self._thrust,
        )

    def pop_events(self) -> list[tuple[int, str]]:
        """STATUSTEXT-worthy events since the last call, as (MAV_SEVERITY, text)."""
        out, self._events = self._events, []
        return out

    @property
    def battery_warning_name(self) -> str:
        return WARNING_NAMES[self.battery.warning]

    def projection(self) -> LocalProjection | None:
        """The estimator's local frame (NED origin), once the first position has arrived."""
        return self.estimator.projection


__all__ = ["Autopilot", "WARNING_CRITICAL", "WARNING_EMERGENCY", "WARNING_LOW"]
