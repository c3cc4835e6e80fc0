"""The embedded autopilot: PX4-like modes and commands over the compiled cascade of ``control``.

``Autopilot.update`` is called with the message records at the control rate (250 Hz): it runs the
attitude + rate + mixer step every call and the mode logic + position/velocity step every
``control_rate_hz // position_rate_hz`` calls (50 Hz). State comes from the estimator (see
``sitl.autopilot.estimator``): by default the :class:`~sitl.autopilot.estimator.EkfEstimator` on
HIL_SENSOR and HIL_GPS, or the ground truth of HIL_STATE_QUATERNION (``estimator="truth"``).
Commands follow docs/ARCHITECTURE.md "Embedded autopilot command API" and return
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
- RETURN (4/5): climb to RTL_RETURN_ALT (unless within RTL_MIN_DIST of home), fly home (or to the
  closest rally point) at MPC_XY_CRUISE, land; with RTL_LAND_DELAY != 0 first descend to
  RTL_DESCEND_ALT above it and loiter RTL_LAND_DELAY s (-1: until another mode), as PX4's RtlDirect.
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

The parts, one job each, share a :class:`~sitl.autopilot.state.FlightState` and are wired here:
``commander.py`` (arming, which mode may be entered), ``navigator.py`` (mode entry and the auto modes:
takeoff, mission, RETURN, land, orbit), ``land_detector.py``, ``failsafe.py`` (battery, offboard
loss), ``offboard.py`` (streamed set-points). This module keeps the command API and the control
loop: the compiled attitude/rate/mixer step at 250 Hz, the position step after the mode logic.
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
    BatteryMonitor,
)
from sitl.autopilot.commander import Commander
from sitl.autopilot.config import AutopilotConfig
from sitl.autopilot.estimator import DEFAULT_ESTIMATOR, POS_TIMEOUT_US, LocalProjection, make_estimator
from sitl.autopilot.failsafe import Failsafe
from sitl.autopilot.failure_detector import FailureDetector
from sitl.autopilot.follow import FOLLOW_TARGET, FollowMe
from sitl.autopilot.geofence import Geofence
from sitl.autopilot.land_detector import LANDED_THRUST, LandDetector
from sitl.autopilot.manual import ALTCTL, MANUAL_MODES, STABILIZED, ManualControl
from sitl.autopilot.modes import HOLD, LAND, MISSION, OFFBOARD, READY, RTL, TAKEOFF, Mode
from sitl.autopilot.navigator import Navigator
from sitl.autopilot.offboard import Offboard
from sitl.autopilot.params import ParameterStore
from sitl.autopilot.position_loss import PositionLossFailsafe
from sitl.autopilot.state import FlightState, Setpoint
from sitl.autopilot.types import (
    ACCEPTED,
    MAV_LANDED_STATE_IN_AIR,
    MAV_LANDED_STATE_LANDING,
    MAV_LANDED_STATE_ON_GROUND,
    MAV_LANDED_STATE_TAKEOFF,
    MAV_RESULT_DENIED,
    MAV_RESULT_TEMPORARILY_REJECTED,
    MAV_SEVERITY_CRITICAL,
    MAV_SEVERITY_EMERGENCY,
    MAV_STATE_ACTIVE,
    MAV_STATE_CRITICAL,
    MAV_STATE_EMERGENCY,
    MAV_STATE_STANDBY,
    MODE_NAMES,
    AutopilotStatus,
    CommandResult,
    MissionItem,
    custom_mode,
)
from sitl.messages import INT16_MAX, BatteryStatus, HilActuatorControls, HilGps, HilSensor, HilStateQuaternion

HIL_CONTROLS_LEN = 16
MAV_MODE_FLAG_CUSTOM_MODE_ENABLED = 1
MAV_MODE_FLAG_SAFETY_ARMED = 128
HIL_ACTUATOR_CONTROLS_FLAGS_LOCKSTEP = 1

_DTERM_CUTOFF_HZ = 30.0  # rate-loop D-term low-pass


class Autopilot:
    """One embedded autopilot (see the module docstring for modes and failsafes)."""

    def __init__(
        self,
        config: AutopilotConfig,
        params: ParameterStore | None = None,
        estimator: str = DEFAULT_ESTIMATOR,
    ) -> None:
        self.config = config
        self.params = params if params is not None else ParameterStore.for_config(config)
        self.estimator = make_estimator(estimator, self.params)  # "ekf" (EKF2_* params) or "truth"
        self._no_ekf = np.zeros(0)
        self._tick_arrays: tuple | None = None  # control_tick_state's arrays, built at its first call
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
        # the parts (module docstring) around their shared state
        self.state = FlightState(self.params, self.estimator)
        self.land_detector = LandDetector(self.state)
        self.failsafe_monitor = Failsafe(self.state)
        self.failsafe = self.failsafe_monitor.flags  # AutopilotStatus.failsafe
        self.position_loss = PositionLossFailsafe(self.state)  # the EKF's position lost (position_loss.py)
        self.failsafe["position_loss"] = False
        self.offboard = Offboard()
        self.navigator = Navigator(self.state)
        self.manual = ManualControl(self.state)  # MANUAL_CONTROL sticks, RC / data-link loss (manual.py)
        self.failure_detector = FailureDetector(self.state)  # motor failure from the ESC reports
        self.geofence = Geofence(self.state)  # MISSION_TYPE_FENCE / RALLY, GF_* (geofence.py)
        self.follow = FollowMe(self.state)  # FOLLOW_TARGET (follow.py)
        self.navigator.rtl_destination = self.geofence.rtl_destination
        self.commander = Commander(
            self.state,
            self.failsafe_monitor,
            self.battery,
            self.land_detector,
            self.navigator,
            self.offboard,
            self._enter_mode,
        )
        # control loop
        self._next_outer_us = 0
        self._thrust = 0.0
        self._fly = False  # controllers active (else idle / stopped motors)
        self._spool_t0_us: int | None = None

    # ------------------------------------------------------------------ shared state, read-only
    @property
    def time_us(self) -> int:
        """Time of the last update [µs]."""
        return self.state.time_us

    @property
    def armed(self) -> bool:
        return self.state.armed

    @property
    def mode(self) -> Mode:
        """Current (main, sub) PX4 custom mode."""
        return self.state.mode

    @property
    def landed(self) -> bool:
        """The land detector's verdict."""
        return self.state.landed

    @property
    def setpoint(self) -> Setpoint:
        """Position-controller set-point of the current mode (local NED)."""
        return self.state.sp

    @property
    def gains(self) -> np.ndarray:
        """The controllers' gain vector (``control.G_*`` layout), as the parameters set it."""
        return self._g

    def home_ned(self) -> np.ndarray:
        """Home in the estimator's local NED frame [m] (the current position before home is set)."""
        return self.state.home_ned()

    @property
    def has_events(self) -> bool:
        """Events are waiting for :meth:`pop_events`."""
        return bool(self.state.events)

    @property
    def attitude_setpoint(self) -> tuple[np.ndarray, float]:
        """(q_sp (w, x, y, z) body -> NED, collective thrust 0..1) the attitude controller tracks."""
        return self._q_sp, self._thrust

    @property
    def motor_commands(self) -> np.ndarray:
        """The last motor commands 0..1 (PX4 order)."""
        return self._motors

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
        armed = self.state.armed
        C.control_step(
            armed and self._fly,
            float(self._g[C.G_IDLE]) if armed else 0.0,
            q,
            rates,
            self._q_sp,
            self.state.sp.yaw_rate_ff,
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
        hsq_array: np.ndarray | None = None,
    ) -> None:
        """What :meth:`update` does before its 250 Hz control step: estimator, battery, the 50 Hz step
        when due, and the armed flag of the returned record. A compiled caller that runs that control
        step itself (:meth:`control_tick_state`) follows with :meth:`finish_control_ticks`; it may pass
        HIL_STATE_QUATERNION as its array record ``hsq_array`` (``sitl.messages.HSQ_*``, with no
        HIL_SENSOR and ``hil_state_quaternion`` None): the same as the record.
        """
        self.state.time_us = time_us
        if hsq_array is not None:
            self.estimator.update_arrays(time_us, hil_gps, hsq_array)
        else:
            self.estimator.update(time_us, hil_sensor, hil_gps, hil_state_quaternion)
        if battery_status is not None:
            self._battery_update(time_us, battery_status)
        if time_us >= self._next_outer_us:
            self._next_outer_us = time_us + self._outer_period_us - self._outer_period_us // 10
            self._outer_step(time_us)
        self._controls.mode = MAV_MODE_FLAG_CUSTOM_MODE_ENABLED | (
            MAV_MODE_FLAG_SAFETY_ARMED if self.state.armed else 0
        )

    # ------------------------------------------------------------------ compiled control ticks
    def control_tick_state(self) -> tuple | None:
        """For a compiled caller that runs the 250 Hz ticks itself (``sitl.embedded``), or None.

        A call of :meth:`update` at a time before ``next_outer_us`` with only HIL_SENSOR and
        HIL_STATE_QUATERNION (no GPS, no BATTERY_STATUS) does exactly this: the estimator takes the
        attitude from the record (``estimator.from_hsq_array``), then
        ``control.control_step(fly, idle, q, rates, q_sp, yaw_rate_ff, thrust, rate_sp_in, g, st,
        alloc, dt, motors)``. Returns ``(next_outer_us, fly, idle, yaw_rate_ff, thrust, q, rates,
        q_sp, rate_sp_in, g, st, alloc, dt, motors, ekf)``, or None when the estimator has no compiled
        form; ``ekf`` is the EKF's array (``sitl.autopilot.ekf``, stepped on each tick's HIL_SENSOR
        record instead of taking the attitude from HIL_STATE_QUATERNION; it writes q and rates) or
        empty. After such ticks call :meth:`finish_control_ticks`. At a tick with GPS, BATTERY_STATUS
        or the 50 Hz step, :meth:`update_before_control` followed by that control step is the same.
        """
        tail = self._tick_arrays
        if tail is None:
            est = self.estimator
            ekf = getattr(est, "state", None)  # the EKF's array: the compiled ticks step it
            if ekf is None and getattr(est, "from_hsq_array", None) is None:
                return None
            q, rates = est.attitude_rates()
            # the same arrays for the autopilot's life (they are written in place)
            tail = self._tick_arrays = (
                q,
                rates,
                self._q_sp,
                self._rate_sp_in,
                self._g,
                self._st,
                self._alloc,
                self._dt,
                self._motors,
                self._no_ekf if ekf is None else ekf,
            )
        armed = self.state.armed
        return (
            self._next_outer_us,
            armed and self._fly,
            float(self._g[C.G_IDLE]) if armed else 0.0,
            self.state.sp.yaw_rate_ff,
            self._thrust,
            *tail,
        )

    def steady_outer_state(self) -> tuple | None:
        """For a compiled caller that also runs the 50 Hz step (``sitl.embedded.control_ticks``): the
        arguments of ``control.position_control`` when the next 50 Hz step would do nothing else, or None.

        That is a steady HOLD in the air on the EKF (armed, not landed, flying, home set, set-point
        unchanged since the last step, no geofence, no stick or ground-station link to lose, no
        position-loss failsafe, no land-detector timer running, the gains already as the step sets
        them, no spool-up). Then, at a tick with no GPS and no BATTERY_STATUS reading, where the
        thrust set-point is not below ``landed_thrust`` (the land detector's "low thrust") and the
        EKF fused GPS less than ``pos_timeout_us`` ago with a finite position, :meth:`update` before
        its control step would do exactly: ``next_outer_us = t + period_us - period_us // 10`` and
        ``thrust = position_control(pos, vel, sp_pos, sp_vel, sp_yaw, g, pst, outer_dt, q_sp)`` on
        the EKF's position and velocity; ``time_us`` and the estimator's time are left for
        :meth:`finish_control_ticks`. The caller writes the new ``next_outer_us`` and thrust back
        with :meth:`set_outer_result`. Returns ``(sp_pos, sp_vel, sp_yaw, pst, outer_dt, period_us,
        landed_thrust, pos_timeout_us)``.
        """
        s, est = self.state, self.estimator
        if (
            s.mode != HOLD
            or not s.armed
            or s.landed
            or not self._fly
            or getattr(est, "state", None) is None
            or est.projection is None
            or not est.valid
            or s.home.ned is None
            or self._spool_t0_us is not None
            or self.land_detector._maybe_landed_us is not None
            or self.position_loss.active
            or self.failsafe["position_loss"]
            or s.events
        ):
            return None
        sp, p, g = s.sp, self.params, self._g
        if sp.climb_max is not None or not math.isnan(sp.yaw_rate_ff):
            return None
        fence = self.geofence  # its check a no-op: no areas, no distance limits, not breached
        if (fence.fence_items or fence.breached or fence._inside_since_us is None
                or p["GF_MAX_HOR_DIST"] > 0 or p["GF_MAX_VER_DIST"] > 0):  # fmt: skip
            return None
        m = self.manual  # no link whose loss check_links could report
        if not (m.rc_lost or m.time_us is None or p["COM_RC_IN_MODE"] == 4):
            return None
        if not (m.link_lost or m.gcs_time_us is None):
            return None
        xy = p["MPC_XY_VEL_MAX"]
        if self.failsafe["battery_over_temperature"]:
            xy = p["MPC_XY_VEL_MAX"] * p["BAT_T_DERATE"]
        if (g[C.G_VEL_XY_MAX] != min(xy, sp.speed_xy) or g[C.G_VEL_UP_MAX] != p["MPC_Z_VEL_MAX_UP"]
                or g[C.G_VEL_DN_MAX] != p["MPC_Z_VEL_MAX_DN"]):  # fmt: skip
            return None
        return (sp.pos, sp.vel, float(sp.yaw), self._pst, self._outer_dt, self._outer_period_us,
                LANDED_THRUST * p["MPC_THR_HOVER"], POS_TIMEOUT_US)  # fmt: skip

    def set_outer_result(self, next_outer_us: int, thrust: float) -> None:
        """After compiled 50 Hz steps (:meth:`steady_outer_state`): the time of the next one [µs] and
        the thrust set-point of the last."""
        self._next_outer_us = next_outer_us
        self._thrust = thrust

    def position_control_state(self) -> tuple:
        """The arguments of ``control.position_control`` after the 50 Hz mode logic (for benches):
        ``(sp_pos, sp_vel, sp_yaw, g, pst, dt, q_sp_out)``."""
        sp = self.state.sp
        return (sp.pos, sp.vel, sp.yaw, self._g, self._pst, self._outer_dt, self._q_sp)

    def finish_control_ticks(self, time_us: int, hsq_array: np.ndarray) -> None:
        """After compiled ticks (:meth:`control_tick_state`), the last at ``time_us`` with this
        HIL_STATE_QUATERNION array record (``sitl.messages.HSQ_*``).

        Leaves the autopilot as :meth:`update` would have: estimator state and the reused
        HilActuatorControls record (the motors of the last tick).
        """
        self.state.time_us = time_us
        self.estimator.update_arrays(time_us, None, hsq_array)
        out = self._controls
        out.controls[: self._n] = self._motors.tolist()
        out.time_usec = time_us

    def _battery_update(self, time_us: int, msg: BatteryStatus) -> None:
        b = self.battery
        level = b.update(time_us, msg)
        if (
            self.params["MC_BAT_SCALE_EN"]
            and math.isfinite(b.filtered_voltage_v)
            and b.filtered_voltage_v > 1.0
        ):
            self._g[C.G_VSCALE] = min(max(self.config.nominal_voltage_v / b.filtered_voltage_v, 0.5), 2.0)
        else:
            self._g[C.G_VSCALE] = 1.0
        switch_to = self.failsafe_monitor.on_battery_level(level, 100.0 * b.remaining)
        if switch_to is not None:
            self._enter_mode(switch_to)
        # BATTERY_STATUS.temperature [cdegC], INT16_MAX = unknown
        t_c = msg.temperature / 100.0 if msg.temperature != INT16_MAX else math.nan
        switch_to = self.failsafe_monitor.on_battery_temperature(t_c)
        if switch_to is not None:
            self._enter_mode(switch_to)

    def _reset_integrators(self) -> None:
        self._st[C.S_RATE_INT : C.S_RATE_INT + 3] = 0.0
        self._pst[C.P_VEL_INT : C.P_VEL_INT + 3] = 0.0

    # ------------------------------------------------------------------ modes
    def _enter_mode(self, mode: Mode) -> None:
        """Enter ``mode`` (the commander or a failsafe has decided)."""
        if mode == OFFBOARD:
            self.failsafe["offboard_loss"] = False
        self.navigator.enter(mode)
        if mode in MANUAL_MODES:
            self.manual.enter(mode)
        elif mode == FOLLOW_TARGET:
            self.follow.enter()

    def _outer_step(self, time_us: int) -> None:
        s = self.state
        est = self.estimator
        pos, vel = est.position_velocity()  # = s.pos_vel()
        if not est.valid or not (
            math.isfinite(pos[0]) and math.isfinite(pos[1]) and math.isfinite(pos[2])
        ):
            self._fly = False
            return
        if self.land_detector.update(time_us, vel, self._fly, self._thrust):
            self.commander.has_flown = True
        if s.home.ned is None:
            s.set_home_here(pos)  # PX4: home at the first valid position
        if not s.armed:
            self._fly = False
            self._thrust = 0.0
            if self.position_loss.active:  # disarmed: the failsafe is over
                self.position_loss.rearm()
                self.failsafe["position_loss"] = False
            return
        fence_mode, fence_terminate = self.geofence.check(pos, flying=not s.landed)
        if fence_terminate:
            self.commander.disarm("Disarmed (geofence: flight termination)")
            self._fly = False
            self._thrust = 0.0
            return
        if fence_mode is not None and s.mode != fence_mode:
            self.failsafe["geofence"] = True
            self._enter_mode(fence_mode)
        link_loss = self.manual.check_links(flying=not s.landed)
        if link_loss is not None:
            self._link_failsafe(*link_loss)
            if not s.armed:
                self._fly = False
                self._thrust = 0.0
                return
        switch = self.position_loss.step(time_us, self.manual.alive())
        self.failsafe["position_loss"] = self.position_loss.active
        if switch is not None:
            self._enter_mode(switch)
            self.position_loss.after_enter()
        g, p, sp = self._g, self.params, s.sp
        g[C.G_VEL_XY_MAX] = p["MPC_XY_VEL_MAX"]
        if self.failsafe["battery_over_temperature"]:  # derated: a hot pack flies slower legs
            g[C.G_VEL_XY_MAX] = p["MPC_XY_VEL_MAX"] * p["BAT_T_DERATE"]
        g[C.G_VEL_UP_MAX] = p["MPC_Z_VEL_MAX_UP"]
        g[C.G_VEL_DN_MAX] = p["MPC_Z_VEL_MAX_DN"]
        sp.yaw_rate_ff = math.nan
        sp.climb_max = None
        fly = not s.landed
        mode = s.mode
        if mode == OFFBOARD:
            fly = self._offboard_step(time_us) or fly
        elif mode in MANUAL_MODES:
            fly = self.manual.step(mode, pos, self._outer_dt) or fly
        elif mode == FOLLOW_TARGET:
            self.follow.step(pos, self._outer_dt)
        else:
            fly = self.navigator.step(time_us, pos, vel) or fly
        if sp.climb_max is not None:
            g[C.G_VEL_UP_MAX] = sp.climb_max
        if s.landed and mode in (LAND, HOLD, READY) or (mode == RTL and s.landed):
            fly = False
        if s.landed:
            self._reset_integrators()
            if self.commander.has_flown and not fly:
                self.commander.auto_disarm()
                if not s.armed:
                    self._fly = False
                    self._thrust = 0.0
                    return
        self._fly = fly
        if not fly:
            self._thrust = 0.0
            self._spool_t0_us = None
            return
        if mode == OFFBOARD and self.offboard.kind == "attitude":
            self._q_sp[:] = self.offboard.q
            self._thrust = self.offboard.thrust
            return
        g[C.G_VEL_XY_MAX] = min(g[C.G_VEL_XY_MAX], sp.speed_xy)
        self._thrust = C.position_control(
            pos, vel, sp.pos, sp.vel, sp.yaw, g, self._pst, self._outer_dt, self._q_sp
        )
        if mode in (ALTCTL, STABILIZED):  # the sticks set the tilt (and in STABILIZED the thrust)
            self._thrust = self.manual.attitude(mode, self._q_sp, self._thrust)
        self._spool_up(time_us)

    def _link_failsafe(self, action: int, text: str) -> None:
        """NAV_RCL_ACT / NAV_DLL_ACT in flight: hold, return, land, or terminate / disarm (motors off)."""
        key = "rc_loss" if "manual" in text else "datalink_loss"
        self.failsafe[key] = True
        mode = self.manual.action_mode(action)
        if mode is not None:
            self.state.event(MAV_SEVERITY_CRITICAL, f"{text}, {MODE_NAMES[mode].lower()}")
            self._enter_mode(mode)
        elif action in (5, 6):  # PX4: flight termination / disarm both stop the motors
            what = "flight termination" if action == 5 else "disarm"
            self.state.event(MAV_SEVERITY_EMERGENCY, f"{text}, {what}")
            self.commander.disarm("Disarmed (failsafe)")

    # --- stick input and ground-station heartbeats (MANUAL_CONTROL, HEARTBEAT) --------------------
    def manual_input(self, x: float, y: float, z: float, r: float) -> CommandResult:
        """Sticks: x pitch forward, y roll right, r yaw right in -1..1; z throttle 0..1."""
        vals = (x, y, z, r)
        if not all(isinstance(v, (int, float)) and math.isfinite(v) for v in vals):
            return CommandResult(MAV_RESULT_DENIED, "Manual control refused: non-finite stick value")
        self.manual.input(x, y, z, r)
        return ACCEPTED

    def esc_report(self, currents_a: Sequence[float]) -> None:
        """ESC telemetry: input current per motor [A] (PX4 order): the motor failure detector's input."""
        failed = self.failure_detector.update(currents_a, self._motors.tolist())
        if not failed:
            return
        self.failsafe["motor_failure"] = True
        flying = self.state.armed and not self.state.landed
        mode, terminate = self.failure_detector.reaction(failed, flying=flying)
        if terminate:
            self.commander.disarm("Disarmed (flight termination)")
        elif mode is not None:
            self._enter_mode(mode)

    # --- geofence and rally points (MISSION_TYPE_FENCE / MISSION_TYPE_RALLY) ----------------------
    def set_geofence(self, items: Sequence[MissionItem]) -> CommandResult:
        """Replace the geofence (NAV_FENCE_* items); see ``geofence.py``."""
        return self.geofence.set_fence(items)

    def set_rally_points(self, items: Sequence[MissionItem]) -> CommandResult:
        """Replace the rally points (NAV_RALLY_POINT items): RETURN goes to the closest safe point."""
        return self.geofence.set_rally(items)

    def gcs_heartbeat(self) -> None:
        """A ground station's HEARTBEAT arrived (the data-link loss failsafe watches them)."""
        self.manual.gcs_heartbeat()

    def _offboard_step(self, time_us: int) -> bool:
        """OFFBOARD at 50 Hz: the streamed set-point, or HOLD when the stream is lost."""
        if not self.offboard.alive(time_us, self.params["COM_OF_LOSS_T"]):
            self.failsafe_monitor.offboard_lost()
            self._enter_mode(HOLD)
            return False
        sp = self.state.sp
        self.offboard.apply(sp)
        sp.speed_xy = self.params["MPC_XY_VEL_MAX"]
        return True

    def _spool_up(self, time_us: int) -> None:
        """Leaving the ground: ramp the collective from idle over COM_SPOOLUP_TIME (no stall spike)."""
        if not self.state.landed:
            self._spool_t0_us = None
            return
        if self._spool_t0_us is None:
            self._spool_t0_us = time_us
        ramp = self.params["COM_SPOOLUP_TIME"]
        if ramp > 0.0:
            idle = self.params["MC_IDLE_THR"]
            frac = min(1.0, (time_us - self._spool_t0_us) / (ramp * 1e6))
            self._thrust = min(self._thrust, idle + frac * (1.0 - idle))

    # ------------------------------------------------------------------ commands
    def arm(self, force: bool = False) -> CommandResult:
        """Arm after the pre-arm checks (``force`` skips them)."""
        if self.state.armed:
            return ACCEPTED
        res = self.commander.arm(force)
        if res.accepted:
            self.position_loss.rearm()
            self._reset_integrators()
            self._st[C.S_INIT] = 0.0
            self._pst[C.P_INIT] = 0.0
            self._next_outer_us = self.state.time_us
        return res

    def disarm(self, force: bool = False) -> CommandResult:
        """Disarm; refused in the air unless ``force`` (kill)."""
        if not self.state.armed:
            return ACCEPTED
        if not force and not self.state.landed:
            return CommandResult(MAV_RESULT_DENIED, "Disarming denied: not landed")
        self.commander.disarm("Disarmed")
        self._fly = False
        self._thrust = 0.0
        return ACCEPTED

    def follow_target(
        self, lat_deg: float, lon_deg: float, alt_amsl_m: float, vel_ned_m_s: tuple[float, float, float]
    ) -> CommandResult:
        """A FOLLOW_TARGET report (lat/lon [deg], alt [m AMSL], velocity NED [m/s]) for follow-me."""
        if not self.follow.on_target(lat_deg, lon_deg, alt_amsl_m, vel_ned_m_s):
            return CommandResult(MAV_RESULT_TEMPORARILY_REJECTED, "Follow target: no position estimate yet")
        return ACCEPTED

    def set_mode(self, main_mode: int, sub_mode: int) -> CommandResult:
        """Switch to a PX4 (main, sub) mode (the stick modes need MANUAL_CONTROL input)."""
        if (int(main_mode), int(sub_mode)) == FOLLOW_TARGET and (not self.state.armed or self.state.landed):
            return CommandResult(MAV_RESULT_DENIED, "Follow target denied: not flying")
        if (int(main_mode), 0) in MANUAL_MODES and not self.manual.alive():
            name = MODE_NAMES[(int(main_mode), 0)]
            return CommandResult(MAV_RESULT_DENIED, f"{name} denied: no manual control input")
        return self.commander.set_mode(main_mode, sub_mode)

    def takeoff(self, altitude_rel_m: float | None = None) -> CommandResult:
        """Take off to ``altitude_rel_m`` above home (None/NaN -> MIS_TAKEOFF_ALT)."""
        if altitude_rel_m is not None and math.isfinite(altitude_rel_m):
            if not 0.0 < altitude_rel_m <= 500.0:
                return CommandResult(MAV_RESULT_DENIED, f"Takeoff denied: altitude {altitude_rel_m} m")
            self.navigator.takeoff_alt_rel = float(altitude_rel_m)
        else:
            self.navigator.takeoff_alt_rel = None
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
        denied = self.commander.flying_refusal("Reposition")
        if denied:
            return denied
        if self.estimator.projection is None:
            return CommandResult(MAV_RESULT_TEMPORARILY_REJECTED, "Reposition denied: no position")
        res = self.set_mode(*HOLD) if self.state.mode != HOLD else ACCEPTED
        if not res.accepted:
            return res
        self.navigator.reposition(lat_deg, lon_deg, alt_amsl_m, yaw_rad)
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
        """Horizontal speed of the auto modes [m/s] (DO_CHANGE_SPEED)."""
        return self.navigator.change_speed(ground_speed_m_s)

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
        denied = self.commander.flying_refusal("Orbit")
        if denied:
            return denied
        if self.failsafe_monitor.battery_critical:
            return CommandResult(MAV_RESULT_DENIED, "Orbit denied: battery failsafe")
        return self.navigator.start_orbit(radius_m, velocity_m_s, lat_deg, lon_deg, alt_amsl_m, yaw_behaviour)

    @property
    def orbit_state(self) -> orbit_geom.Orbit | None:
        """The orbit being flown (``orbit.Orbit``; None outside ORBIT before the first DO_ORBIT)."""
        return self.navigator.orbit

    @property
    def orbit_joined(self) -> bool:
        """ORBIT: on the circle (False while flying to its start point)."""
        return self.navigator.orbit_t0_us is not None

    # --- mission
    def set_mission(self, items: Sequence[MissionItem]) -> CommandResult:
        """Replace the mission (items in seq order); refuses commands the autopilot does not fly."""
        return self.navigator.set_mission(items)

    @property
    def mission(self) -> list[MissionItem]:
        return list(self.navigator.mission)

    def set_mission_current(self, seq: int) -> CommandResult:
        return self.navigator.set_mission_current(seq)

    def start_mission(self, first_seq: int = 0) -> CommandResult:
        res = self.set_mission_current(first_seq)
        if not res.accepted:
            return res
        if self.state.mode == MISSION:
            self._enter_mode(MISSION)
            return ACCEPTED
        return self.set_mode(*MISSION)

    def pop_mission_reached(self) -> list[int]:
        return self.navigator.pop_mission_reached()

    # --- home
    def set_home(self, lat_deg: float, lon_deg: float, alt_amsl_m: float) -> CommandResult:
        proj = self.estimator.projection
        if proj is None:
            return CommandResult(MAV_RESULT_TEMPORARILY_REJECTED, "Set home denied: no position yet")
        home = self.state.home
        home.ned = np.array(proj.to_ned(lat_deg, lon_deg, alt_amsl_m))
        home.geo = (float(lat_deg), float(lon_deg), float(alt_amsl_m))
        home.user = True
        return ACCEPTED

    @property
    def home(self) -> tuple[float, float, float] | None:
        return self.state.home.geo

    # --- offboard
    def offboard_position_ned(
        self, north_m: float, east_m: float, down_m: float, yaw_rad: float = math.nan
    ) -> CommandResult:
        refusal = self.offboard.position_ned(self.state.time_us, north_m, east_m, down_m, yaw_rad)
        return CommandResult(MAV_RESULT_DENIED, refusal) if refusal else ACCEPTED

    def offboard_velocity_ned(
        self, vn_m_s: float, ve_m_s: float, vd_m_s: float, yaw_rad: float = math.nan
    ) -> CommandResult:
        refusal = self.offboard.velocity_ned(self.state.time_us, vn_m_s, ve_m_s, vd_m_s, yaw_rad)
        return CommandResult(MAV_RESULT_DENIED, refusal) if refusal else ACCEPTED

    def offboard_attitude(self, q_wxyz: Sequence[float], thrust: float) -> CommandResult:
        refusal = self.offboard.attitude(self.state.time_us, q_wxyz, thrust)
        return CommandResult(MAV_RESULT_DENIED, refusal) if refusal else ACCEPTED

    # ------------------------------------------------------------------ status
    @property
    def landed_state(self) -> int:
        s = self.state
        if s.landed:
            return MAV_LANDED_STATE_ON_GROUND
        if s.mode == LAND or (s.mode == RTL and self.navigator.phase == "land"):
            return MAV_LANDED_STATE_LANDING
        if s.mode == TAKEOFF:
            return MAV_LANDED_STATE_TAKEOFF
        return MAV_LANDED_STATE_IN_AIR

    @property
    def status(self) -> AutopilotStatus:
        b, s, nav = self.battery, self.state, self.navigator
        if self.failsafe["battery_emergency"]:
            sys_status = MAV_STATE_EMERGENCY
        elif self.failsafe["battery_critical"] or self.failsafe["offboard_loss"]:
            sys_status = MAV_STATE_CRITICAL
        else:
            sys_status = MAV_STATE_ACTIVE if s.armed else MAV_STATE_STANDBY
        return AutopilotStatus(
            time_us=s.time_us,
            armed=s.armed,
            main_mode=s.mode[0],
            sub_mode=s.mode[1],
            custom_mode=custom_mode(*s.mode),
            mode_name=MODE_NAMES[s.mode],
            landed_state=self.landed_state,
            system_status=sys_status,
            mission_seq=nav.mission_seq,
            mission_total=len(nav.mission),
            mission_state=nav.mission_state,
            estimate=self.estimator.estimate(),
            battery_remaining_pct=100.0 * b.remaining if math.isfinite(b.remaining) else math.nan,
            battery_voltage_v=b.voltage_v,
            battery_current_a=b.current_a,
            battery_warning=b.warning,
            failsafe=dict(self.failsafe),
            home=s.home.geo,
            gps_fix_type=self.estimator.gps_fix_type,
            thrust_setpoint=self._thrust,
        )

    def note_event(self, severity: int, text: str) -> None:
        """An event from outside the autopilot (a failure injected over MAVLink): queued with its own
        events, so it reaches the run's log and every client as STATUSTEXT (MAV_SEVERITY ``severity``)."""
        self.state.event(severity, text)

    def pop_events(self) -> list[tuple[int, str]]:
        """STATUSTEXT-worthy events since the last call, as (MAV_SEVERITY, text)."""
        s = self.state
        out, s.events = s.events, []
        return out

    @property
    def battery_warning_name(self) -> str:
        return WARNING_NAMES[self.battery.warning]

    def projection(self) -> LocalProjection | None:
        """The estimator's local frame (NED origin), once the first position has arrived."""
        return self.estimator.projection


__all__ = ["Autopilot", "WARNING_CRITICAL", "WARNING_EMERGENCY", "WARNING_LOW"]
