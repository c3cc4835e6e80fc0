"""The embedded autopilot as a Backend of the runner, and its configuration from the airframe.

This module may import ``vehicle`` (the autopilot may not): :func:`config_from_airframe` derives
what PX4 would be told through its CA_ROTOR* / MPC_THR_HOVER / THR_MDL_FAC / BAT_* parameters
from the airframe file and the model choice, by solving the static hover point of the powertrain
model for a range of thrusts. :class:`EmbeddedAutopilotBackend` samples the sensors, builds the
message records, calls :meth:`Autopilot.update` and applies the motor commands.

The scenario's ``[autopilot]`` table (all keys optional; a non-empty table selects the embedded
autopilot, ``enabled = true`` alone flies with defaults)::

    enabled = true
    takeoff_s = 1.0            # arm and take off at this time [s] (absent: stay on the ground)
    takeoff_alt_m = 5.0        # takeoff altitude above home [m] (absent: MIS_TAKEOFF_ALT)
    mission = [[n, e, alt], ...]   # waypoints [m] north/east of home and above home, flown after takeoff
    mission_hold_s = 0.0       # hold time at each waypoint [s]
    mission_speed_m_s = 5.0    # DO_CHANGE_SPEED before the first waypoint (absent: MPC_XY_CRUISE)
    return_after_mission = false   # a NAV_RETURN_TO_LAUNCH item at the end
    estimator = "ekf"          # the default: fly on the sensors (EKF); "truth": on HIL_STATE_QUATERNION
"""

from __future__ import annotations

import math
import threading
from collections.abc import Mapping
from typing import Any

import numpy as np

from common.jit import njit
from common.layout import Layout
from sitl.autopilot import (
    Autopilot,
    AutopilotConfig,
    MissionItem,
    MissionPlan,
    ParameterError,
    ParameterStore,
)
from sitl.autopilot.control import control_step, position_control
from sitl.autopilot.ekf import (
    E_LAST_POS_T,
    E_ORIGIN_SET,
    E_POS,
    E_VEL,
    HIL_ACCEL_GYRO,
    HIL_BARO,
    HIL_MAG,
    HS_ACCEL,
    HS_FIELDS,
    HS_GYRO,
    HS_MAG,
    HS_PRESSURE_ALT,
    HS_SIZE,
    HS_TIME,
    ekf_sensor_step,
)
from sitl.autopilot.estimator import DEFAULT_ESTIMATOR, ESTIMATORS, attitude_rates_from_hsq
from sitl.autopilot.types import (
    MAV_CMD_DO_CHANGE_SPEED,
    MAV_CMD_NAV_RETURN_TO_LAUNCH,
    MAV_CMD_NAV_WAYPOINT,
    MAV_FRAME_LOCAL_NED,
    MAV_FRAME_MISSION,
)
from sitl.messages import (
    BAT_FIELDS,
    GPS_FIELDS,
    HSQ_SIZE,
    HilActuatorControls,
    battery_status_fields,
    battery_status_record,
    build_battery_status,
    build_hil_gps,
    build_hil_sensor,
    build_messages,
    hil_gps_fields,
    hil_gps_record,
    hil_state_quaternion_into,
    hil_state_quaternion_record,
)
from sitl.scenario import ScenarioError
from sitl.scheduler import W_ALWAYS, W_X
from sitl.simulation import throttle_command
from vehicle.airframe import Airframe
from vehicle.fuel_gauge import LOAD_MARGIN
from vehicle.kernel import step_many
from vehicle.layout import A_THROTTLE, MOTOR_MODELS, N_ROTORS, P_ESC_VREF, P_MOTOR_MODEL, R_KQ, R_KT1, R_KT2
from vehicle.model import hover_point
from vehicle.sensors import (
    NOISE_PER_SAMPLE,
    SS_MAG_NED,
    SS_NOISE_POS,
    SV_ACCEL,
    SV_ACCEL_GYRO_NEW,
    SV_BARO_NEW,
    SV_BAT_CONSUMED_MAH,
    SV_BAT_ENERGY_J,
    SV_BAT_FAILED_CELL_V,
    SV_BAT_I,
    SV_BAT_REMAINING,
    SV_BAT_V,
    SV_BATTERY_NEW,
    SV_GPS_ALT,
    SV_GPS_COG,
    SV_GPS_LAT,
    SV_GPS_LON,
    SV_GPS_NEW,
    SV_GPS_SPEED,
    SV_GPS_VEL,
    SV_GYRO,
    SV_MAG,
    SV_MAG_NEW,
    SV_PRESSURE_ALT,
    SV_TRUTH_ACCEL,
    SV_TRUTH_ALT,
    SV_TRUTH_IAS,
    SV_TRUTH_LAT,
    SV_TRUTH_LON,
    SV_TRUTH_QUAT,
    SV_TRUTH_RATES,
    SV_TRUTH_TAS,
    SV_TRUTH_VEL,
    TV_CELLS,
    TV_CUT,
    TV_FAILED_CELL,
    TV_TEMP,
    sense_state,
)

MAV_MODE_FLAG_SAFETY_ARMED = 128  # HIL_ACTUATOR_CONTROLS.mode: armed (as the runner applies it)
NOISE_CHUNK_TICKS = 2500  # a long run refills the noise block every this many ticks (10 s at 250 Hz)
SCRIPT_CONVERGE_WAIT_S = 30.0  # [s] the script waits this long past takeoff_s for the EKF to converge

AUTOPILOT_KEYS = (
    "enabled",
    "takeoff_s",
    "takeoff_alt_m",
    "mission",
    "mission_hold_s",
    "mission_speed_m_s",
    "return_after_mission",
    "estimator",
)


def _motor_command(
    p: np.ndarray, rot: np.ndarray, thrust_per_rotor_n: float, v_nom: float, emf: float
) -> float:
    """Steady motor command [0..] for a thrust per rotor, relative to the nominal voltage ``v_nom``."""
    hp = hover_point(p, rot, emf, vertical_force_n=rot.shape[0] * thrust_per_rotor_n)
    if int(p[P_MOTOR_MODEL]) == MOTOR_MODELS["ideal"]:
        return hp.throttle
    return hp.motor_voltage_v / v_nom


def config_from_airframe(
    airframe: Airframe, p: np.ndarray, rot: np.ndarray, battery_model: str
) -> AutopilotConfig:
    """The autopilot's view of the vehicle (geometry, thrust model, battery parameters)."""
    n = len(airframe.rotors)
    bat = airframe.battery
    model = int(p[P_MOTOR_MODEL])
    v_ref = float(p[P_ESC_VREF])
    if battery_model == "ideal":
        v_nom = bat.ideal_voltage_v
    else:
        v_nom = 3.7 * bat.cells_series
    scaling = model != MOTOR_MODELS["ideal"] and v_ref <= 0.0
    if v_ref > 0.0:
        v_nom = v_ref
    emf = v_nom
    # max thrust per motor: the thrust at command 1 (bisection on the static curve)
    lo, hi = 0.0, 1.0
    while _motor_command(p, rot, hi, v_nom, emf) < 1.0 and hi < 1e5:
        hi *= 2.0
    for _ in range(60):
        mid = 0.5 * (lo + hi)
        if _motor_command(p, rot, mid, v_nom, emf) < 1.0:
            lo = mid
        else:
            hi = mid
    t_max = 0.5 * (lo + hi)
    # THR_MDL_FAC: least squares of f = (1 - k) c + k c^2 over the thrust range
    fr = np.linspace(0.05, 1.0, 20)
    c = np.array([_motor_command(p, rot, f * t_max, v_nom, emf) for f in fr])
    basis = c * c - c
    k = float(np.dot(fr - c, basis) / np.dot(basis, basis)) if np.dot(basis, basis) > 0 else 0.0
    weight = airframe.body.mass_kg * 9.80665
    inertia = np.diag(airframe.body.inertia_cm_kg_m2)
    kt = rot[0, R_KT2] if rot[0, R_KT2] > 0 else rot[0, R_KT1]
    km = float(rot[0, R_KQ] / kt) if kt > 0 else 0.0
    # battery parameters the user would set for this pack: a line through the OCV table over the
    # low state-of-charge range where the thresholds act (5..30 %)
    soc_tab, v_tab = np.asarray(bat.ocv_soc), np.asarray(bat.ocv_cell_v)
    sel = (soc_tab >= 0.05) & (soc_tab <= 0.3)
    v_empty = v_full = None
    if battery_model != "ideal" and sel.sum() >= 2:
        slope, icpt = np.polyfit(soc_tab[sel], v_tab[sel], 1)
        v_empty, v_full = float(icpt), float(icpt + slope)
    # BAT_R_INTERNAL compensates the ohmic drop (R0): the RC branches' share of R_dc under-reads once
    # the pack is warm (R0 follows Arrhenius), and over-compensating reads the loaded pack as fuller
    # than it is (a full 0.5 kg hover cut off at 9 % true SoC while the estimate said 24 %).
    if battery_model == "thevenin":
        r_cell = bat.r0_ohm / bat.cells_series
    elif battery_model == "shepherd":
        r_cell = bat.shepherd_resistance_ohm / bat.cells_series
    else:
        r_cell = 0.0
    # BAT_V_EMPTY is the empty voltage under load (PX4): 0 % where the loaded pack reaches the
    # protection cut-off at hover. In compensated terms that is v_min + R I at the hover current at
    # the cut-off voltage (constant power), with the fuel gauge's LOAD_MARGIN for the climb and the
    # return; never below the OCV line's own zero.
    if v_empty is not None and r_cell > 0.0:
        hp = hover_point(p, rot, float(bat.cells_series * bat.cell_min_voltage_v))
        i_cut = LOAD_MARGIN * hp.electrical_power_w / (bat.cells_series * bat.cell_min_voltage_v)
        v_empty = max(v_empty, bat.cell_min_voltage_v + r_cell * i_cut)
    return AutopilotConfig(
        rotor_positions_frd_m=tuple(tuple(float(v) for v in r.position_frd_m) for r in airframe.rotors),
        rotor_spin=tuple(int(r.spin) for r in airframe.rotors),
        moment_ratio_m=km,
        mass_kg=airframe.body.mass_kg,
        inertia_frd_kg_m2=(float(inertia[0]), float(inertia[1]), float(inertia[2])),
        max_thrust_per_motor_n=t_max,
        hover_thrust=weight / (n * t_max),
        thrust_model_factor=min(max(k, 0.0), 1.0),
        battery_scaling=scaling,
        nominal_voltage_v=v_nom,
        battery_cells=bat.cells_series,
        battery_capacity_mah=bat.capacity_c / 3.6,
        cell_v_empty=None if v_empty is None else round(min(max(v_empty, 2.5), 4.4), 3),
        cell_v_charged=None if v_full is None else round(min(max(v_full, 3.0), 4.5), 3),
        cell_r_internal_ohm=round(min(r_cell, 0.2), 5),
    )


def make_autopilot(
    sim: Any, config: AutopilotConfig, params: ParameterStore, table: Mapping[str, Any]
) -> Autopilot:
    """The Autopilot of a simulation with the estimator its ``[autopilot]`` table names; an EKF gets
    the site's earth magnetic field (PX4 looks it up in its WMM tables at the GPS position)."""
    ap = Autopilot(config, params, table.get("estimator", DEFAULT_ESTIMATOR))
    if hasattr(ap.estimator, "set_earth_field"):
        ap.estimator.set_earth_field(sim.sensors.state[SS_MAG_NED : SS_MAG_NED + 3])
    return ap


def autopilot_enabled(scenario: Any) -> bool:
    """True when the scenario asks for the embedded autopilot (a non-empty [autopilot] table)."""
    ap = scenario.autopilot
    return bool(ap) and ap.get("enabled", True) is not False


def check_autopilot_table(table: Mapping[str, Any]) -> list[str]:
    """Problems of a scenario's [autopilot] table, one line each."""
    errors = []
    for key in table:
        if key not in AUTOPILOT_KEYS:
            errors.append(f"autopilot.{key}: unknown key (known: {', '.join(AUTOPILOT_KEYS)})")
    for key in ("takeoff_s", "takeoff_alt_m", "mission_hold_s", "mission_speed_m_s"):
        v = table.get(key)
        if v is not None and (isinstance(v, bool) or not isinstance(v, (int, float)) or not v >= 0):
            errors.append(f"autopilot.{key} = {v!r}: must be a number >= 0")
    mission = table.get("mission", [])
    if not isinstance(mission, list):
        errors.append("autopilot.mission must be a list of [north, east, alt] triples")
    else:
        for i, wp in enumerate(mission):
            if (
                not isinstance(wp, list)
                or len(wp) != 3
                or not all(isinstance(v, (int, float)) and not isinstance(v, bool) for v in wp)
            ):
                errors.append(f"autopilot.mission[{i}] = {wp!r}: must be [north_m, east_m, alt_m]")
    est = table.get("estimator", DEFAULT_ESTIMATOR)
    if est not in ESTIMATORS:
        errors.append(f"autopilot.estimator = {est!r}: must be one of {', '.join(ESTIMATORS)}")
    for key in ("enabled", "return_after_mission"):
        if key in table and not isinstance(table[key], bool):
            errors.append(f"autopilot.{key} = {table[key]!r}: must be true or false")
    return errors


def local_mission(
    waypoints: list[list[float]],
    home_down_m: float,
    hold_s: float = 0.0,
    speed_m_s: float | None = None,
    rtl: bool = False,
    acceptance_m: float = 0.0,
) -> list[MissionItem]:
    """MissionItems in MAV_FRAME_LOCAL_NED from [north, east, alt above home] waypoints."""
    items: list[MissionItem] = []
    if speed_m_s is not None:
        items.append(
            MissionItem(
                seq=0,
                command=MAV_CMD_DO_CHANGE_SPEED,
                frame=MAV_FRAME_MISSION,
                param1=1.0,
                param2=float(speed_m_s),
                param3=-1.0,
                param4=0.0,
                z=math.nan,
            )
        )
    for n, e, alt in waypoints:
        items.append(
            MissionItem(
                seq=len(items),
                command=MAV_CMD_NAV_WAYPOINT,
                frame=MAV_FRAME_LOCAL_NED,
                param1=float(hold_s),
                param2=float(acceptance_m),
                x=float(n),
                y=float(e),
                z=home_down_m - float(alt),
            )
        )
    if rtl:
        items.append(
            MissionItem(seq=len(items), command=MAV_CMD_NAV_RETURN_TO_LAUNCH, frame=MAV_FRAME_MISSION)
        )
    return items


@njit
def hsq_from_sample_vector(t_us: int, sv: np.ndarray, hsq: np.ndarray) -> None:
    """HIL_STATE_QUATERNION array record (``sitl.messages.HSQ_*``) from a sensor sample vector (``SV_*``).

    The same as ``build_hil_state_quaternion(sample)`` of the SensorSample of ``sv``.
    """
    hil_state_quaternion_into(
        hsq,
        t_us,
        sv[SV_TRUTH_QUAT : SV_TRUTH_QUAT + 4],
        sv[SV_TRUTH_RATES : SV_TRUTH_RATES + 3],
        sv[SV_TRUTH_LAT],
        sv[SV_TRUTH_LON],
        sv[SV_TRUTH_ALT],
        sv[SV_TRUTH_VEL : SV_TRUTH_VEL + 3],
        sv[SV_TRUTH_ACCEL : SV_TRUTH_ACCEL + 3],
        sv[SV_TRUTH_TAS],
        sv[SV_TRUTH_IAS],
    )


@njit
def hil_sensor_from_sample_vector(t_us: int, sv: np.ndarray, hs: np.ndarray) -> None:
    """The EKF's HIL_SENSOR array record (``sitl.autopilot.ekf.HS_*``) from a sensor sample vector.

    The same fields and HIL_SENSOR_UPDATED_FLAGS as ``build_hil_sensor(sample)``.
    """
    hs[HS_TIME] = t_us
    for i in range(3):
        hs[HS_ACCEL + i] = sv[SV_ACCEL + i]
        hs[HS_GYRO + i] = sv[SV_GYRO + i]
        hs[HS_MAG + i] = sv[SV_MAG + i]
    hs[HS_PRESSURE_ALT] = sv[SV_PRESSURE_ALT]
    flags = 0
    if sv[SV_ACCEL_GYRO_NEW] > 0.5:
        flags |= HIL_ACCEL_GYRO
    if sv[SV_MAG_NEW] > 0.5:
        flags |= HIL_MAG
    if sv[SV_BARO_NEW] > 0.5:
        flags |= HIL_BARO
    hs[HS_FIELDS] = flags


@njit
def gps_battery_fields(
    sv: np.ndarray, tv: np.ndarray, eph_m: float, epv_m: float, gps: np.ndarray, bat: np.ndarray
) -> bool:
    """The fields of HIL_GPS (into ``gps``, when the sample vector ``sv`` has a new reading) and of
    BATTERY_STATUS (into ``bat``, likewise) in one compiled call: what ``build_hil_gps`` and
    ``build_battery_status`` make of ``SensorSuite.current_sample`` (the same field functions of
    ``sitl.messages``). False when the GPS position is not finite (those builders then say why)."""
    ok = True
    if sv[SV_GPS_NEW] > 0.5:
        v = SV_GPS_VEL
        ok = hil_gps_fields(gps, sv[SV_GPS_LAT], sv[SV_GPS_LON], sv[SV_GPS_ALT], eph_m, epv_m,
                            sv[SV_GPS_SPEED], sv[v], sv[v + 1], sv[v + 2], sv[SV_GPS_COG])  # fmt: skip
    if sv[SV_BATTERY_NEW] > 0.5:
        cut = tv[TV_CUT] > 0.5
        battery_status_fields(bat, int(tv[TV_CELLS]), sv[SV_BAT_V], int(tv[TV_FAILED_CELL]),
                              sv[SV_BAT_FAILED_CELL_V], sv[SV_BAT_I], sv[SV_BAT_CONSUMED_MAH],
                              sv[SV_BAT_ENERGY_J], sv[SV_BAT_REMAINING], tv[TV_TEMP], cut)  # fmt: skip
    return ok


@njit
def control_tick(
    fly: bool,
    idle: float,
    yaw_rate_ff: float,
    thrust: float,
    q: np.ndarray,
    rates: np.ndarray,
    q_sp: np.ndarray,
    rate_sp_in: np.ndarray,
    g: np.ndarray,
    st: np.ndarray,
    alloc: np.ndarray,
    dt: float,
    motors: np.ndarray,
    ekf: np.ndarray,
    hsq: np.ndarray,
    aux: np.ndarray,
    failed: np.ndarray,
) -> None:
    """The control part of one tick of :func:`control_ticks` (sensed, the estimator stepped): the
    attitude from ``hsq`` (no EKF), the 250 Hz control step, the motor commands onto ``aux``.
    Arguments as ``Autopilot.control_tick_state()[1:]``, then the record and the simulation's arrays."""
    if ekf.shape[0] == 0:
        attitude_rates_from_hsq(hsq, q, rates)
    control_step(fly, idle, q, rates, q_sp, yaw_rate_ff, thrust, rate_sp_in, g, st, alloc, dt, motors)
    for k in range(N_ROTORS):
        aux[A_THROTTLE + k] = throttle_command(motors[k], failed[k])


# Set while the compiled ticks may run: a served run clears it while control_ticks compiles in the
# background (sitl.warm_up) and serves on the plain ticks meanwhile; they are the same flight bit for
# bit (tests/test_hot_path.py), so the switch changes nothing but the speed. Headless runs never clear it.
COMPILED_TICKS_READY = threading.Event()
COMPILED_TICKS_READY.set()

# why control_ticks stopped (its third result)
TICKS_DONE = 0  # all n ticks done (no physics after the last)
TICKS_PYTHON = 1  # at a tick that needs Python: sensed, its HIL_STATE_QUATERNION built, not controlled
TICKS_STOPPED = 2  # before sensing a tick (noise block short, time went backwards): physics at that tick
TICKS_WATCH = 3  # at a tick where a watched task is not quiet: the tick done, the task due there

# the steady 50 Hz step's array (control_ticks' ``outer``): Autopilot.steady_outer_state, and what
# control_ticks writes back at every return (the next 50 Hz time and the thrust set-point)
OUTER_LAYOUT = Layout(
    (
        ("steady", 1, "-"),  # 1: the 50 Hz step may run compiled
        ("next_us", 1, "us"),
        ("thrust", 1, "-"),
        ("period_us", 1, "us"),
        ("landed_thrust", 1, "-"),  # below it the land detector would start its timer
        ("pos_timeout_us", 1, "us"),  # the EKF's position is valid this long after a GPS fusion
        ("sp_yaw", 1, "rad"),
        ("dt", 1, "s"),  # the position controller's step
        ("sp_pos", 3, "m"),
        ("sp_vel", 3, "m/s"),
    )
)
O_STEADY = OUTER_LAYOUT["steady"]
O_NEXT_US = OUTER_LAYOUT["next_us"]
O_THRUST = OUTER_LAYOUT["thrust"]
O_PERIOD_US = OUTER_LAYOUT["period_us"]
O_LANDED_THRUST = OUTER_LAYOUT["landed_thrust"]
O_POS_TIMEOUT_US = OUTER_LAYOUT["pos_timeout_us"]
O_SP_YAW = OUTER_LAYOUT["sp_yaw"]
O_DT = OUTER_LAYOUT["dt"]
O_SP_POS = OUTER_LAYOUT["sp_pos"]
O_SP_VEL = OUTER_LAYOUT["sp_vel"]
OUTER_SIZE = OUTER_LAYOUT.size
# the compiled step leaves it to Python this long before the position estimate would time out
# (conservative: Python then decides, with its own clock, exactly as before)
OUTER_POS_MARGIN_US = 200_000

# no watched tasks (sitl.scheduler.Watch)
NO_WATCH_NEXT = np.zeros(0, dtype=np.int64)
NO_WATCH_ROWS = np.zeros((0, 5))


@njit
def _steady_outer_ok(t_us: int, thrust: float, ekf: np.ndarray, outer: np.ndarray) -> bool:
    """The guards Autopilot.steady_outer_state leaves to the tick: declared steady, the thrust
    set-point not below the land detector's threshold, GPS fused well within the position timeout,
    a finite position."""
    if outer[O_STEADY] < 0.5 or ekf.shape[0] == 0 or thrust < outer[O_LANDED_THRUST]:
        return False
    if ekf[E_ORIGIN_SET] < 0.5 or t_us - ekf[E_LAST_POS_T] > outer[O_POS_TIMEOUT_US] - OUTER_POS_MARGIN_US:
        return False
    for i in range(3):
        if not math.isfinite(ekf[E_POS + i]):
            return False
    return True


@njit
def _watch_trips(
    t_us: int, x: np.ndarray, aux: np.ndarray, w_next: np.ndarray, w_period: np.ndarray, w_rows: np.ndarray
) -> bool:
    """At tick ``t_us``: does a row of a watched task due now trip? If not, those tasks move on."""
    due = False
    for k in range(w_next.shape[0]):
        if w_next[k] == t_us:
            due = True
    if not due:
        return False
    for r in range(w_rows.shape[0]):
        k = int(w_rows[r, 0])
        if w_next[k] != t_us:
            continue
        a = int(w_rows[r, 1])
        if a == W_ALWAYS:
            return True
        v = x[int(w_rows[r, 2])] if a == W_X else aux[int(w_rows[r, 2])]
        if v - w_rows[r, 3] > w_rows[r, 4]:
            return True
    for k in range(w_next.shape[0]):
        if w_next[k] == t_us:
            w_next[k] += w_period[k]
    return False


# numba's on-disk cache keys control_ticks on this file only: a change of a compiled callee in
# another file (ekf_sensor_step, control_step, sense_state, step_many and the vehicle/kernel.py
# physics it runs) is not seen by a cached control_ticks until this file changes too or
# sitl/__pycache__/embedded.*.nbi is removed
@njit
def control_ticks(
    n: int,
    t_us: int,
    lead_steps: int,
    resume: bool,
    tick_steps: int,
    dt_us: int,
    x: np.ndarray,
    aux: np.ndarray,
    p: np.ndarray,
    rot: np.ndarray,
    ocv_soc: np.ndarray,
    ocv_v: np.ndarray,
    tv: np.ndarray,
    ss: np.ndarray,
    sv: np.ndarray,
    noise: np.ndarray,
    hsq: np.ndarray,
    failed: np.ndarray,
    next_outer_us: int,
    fly: bool,
    idle: float,
    yaw_rate_ff: float,
    thrust: float,
    q: np.ndarray,
    rates: np.ndarray,
    q_sp: np.ndarray,
    rate_sp_in: np.ndarray,
    g: np.ndarray,
    st: np.ndarray,
    alloc: np.ndarray,
    dt: float,
    motors: np.ndarray,
    ekf: np.ndarray,
    hs: np.ndarray,
    outer: np.ndarray,
    pst: np.ndarray,
    w_next: np.ndarray,
    w_period: np.ndarray,
    w_rows: np.ndarray,
) -> tuple[int, int, int]:
    """Up to ``n`` backend ticks, the first after ``lead_steps`` physics steps from ``t_us`` [µs] and
    ``tick_steps`` physics steps between two of them.

    One tick is what ``on_tick`` + ``apply_actuator_command`` do: sample the sensors
    (:func:`~vehicle.sensors.sense_state`), build the HIL_STATE_QUATERNION array record, the
    autopilot's estimator and 250 Hz control step on it (``Autopilot.control_tick_state``), the motor
    commands onto the actuators (``Simulation.set_actuators``). With an EKF (``ekf`` not empty) the
    estimator step is :func:`~sitl.autopilot.ekf.ekf_sensor_step` on the tick's HIL_SENSOR array
    record ``hs`` instead (at the sensing, so a ``TICKS_PYTHON`` tick has it done too).
    A tick at which the autopilot needs Python (its 50 Hz step is due at ``next_outer_us``, or GPS or
    the battery monitor has a new reading: their records are built in Python) is sensed and its record
    built, then it returns ``TICKS_PYTHON``; the caller does ``Autopilot.update_before_control`` and
    calls again with ``resume``, which starts with that tick's control step. It returns
    ``TICKS_STOPPED`` before sensing a tick when the noise block could run short (or the sensor time
    would go backwards).

    The 50 Hz step itself runs here when the autopilot has declared it steady (``outer``, from
    ``Autopilot.steady_outer_state``: :data:`OUTER_LAYOUT`; ``pst`` its position-controller state)
    and the tick has no GPS or battery reading and passes the guards the declaration leaves to it
    (thrust set-point not below the land detector's, GPS fused recently, a finite position); its
    next time and thrust are written back to ``outer`` at every return.

    Watched tasks (``sitl.scheduler``: other tasks the run goes past while firing them would change
    nothing): task ``k`` is due at ``w_next[k]`` [µs] every ``w_period[k]``; at each of its ticks,
    after the control step, its rows of ``w_rows`` (task, array: ``W_X`` / ``W_AUX`` / ``W_ALWAYS``,
    index, offset, threshold) are checked: one with ``array[index] - offset > threshold`` (or
    ``W_ALWAYS``) ends the run at that tick with ``TICKS_WATCH`` (the tick done, its tasks left due
    at it); else ``w_next[k]`` moves on one period.
    No physics after the n-th tick.
    Returns (ticks done, time [µs] of the simulation then, why it stopped: ``TICKS_*``).
    """
    done = 0
    if lead_steps > 0:
        t_us = step_many(x, aux, p, rot, ocv_soc, ocv_v, t_us, dt_us, lead_steps)
    while True:
        if resume:
            resume = False
        else:
            if ss[SS_NOISE_POS] + NOISE_PER_SAMPLE > noise.shape[0] or sense_state(
                t_us, x, aux, p, tv, ss, sv, noise
            ):
                outer[O_NEXT_US] = next_outer_us
                outer[O_THRUST] = thrust
                return done, t_us, TICKS_STOPPED
            hsq_from_sample_vector(t_us, sv, hsq)
            if ekf.shape[0] > 0:  # the EKF on this tick's HIL_SENSOR record (writes q, rates)
                hil_sensor_from_sample_vector(t_us, sv, hs)
                ekf_sensor_step(ekf, hs)
            if t_us >= next_outer_us or sv[SV_GPS_NEW] > 0.5 or sv[SV_BATTERY_NEW] > 0.5:
                if (
                    t_us < next_outer_us
                    or sv[SV_GPS_NEW] > 0.5
                    or sv[SV_BATTERY_NEW] > 0.5
                    or not _steady_outer_ok(t_us, thrust, ekf, outer)
                ):
                    outer[O_NEXT_US] = next_outer_us
                    outer[O_THRUST] = thrust
                    return done, t_us, TICKS_PYTHON
                # the autopilot's 50 Hz step, steady (Autopilot.steady_outer_state): the position
                # controller on the EKF's estimate, nothing else
                period = int(outer[O_PERIOD_US])
                next_outer_us = t_us + period - period // 10
                thrust = position_control(
                    ekf[E_POS : E_POS + 3],
                    ekf[E_VEL : E_VEL + 3],
                    outer[O_SP_POS : O_SP_POS + 3],
                    outer[O_SP_VEL : O_SP_VEL + 3],
                    outer[O_SP_YAW],
                    g,
                    pst,
                    outer[O_DT],
                    q_sp,
                )
        control_tick(
            fly,
            idle,
            yaw_rate_ff,
            thrust,
            q,
            rates,
            q_sp,
            rate_sp_in,
            g,
            st,
            alloc,
            dt,
            motors,
            ekf,
            hsq,
            aux,
            failed,
        )
        done += 1
        if w_next.shape[0] > 0 and _watch_trips(t_us, x, aux, w_next, w_period, w_rows):
            outer[O_NEXT_US] = next_outer_us
            outer[O_THRUST] = thrust
            return done, t_us, TICKS_WATCH
        if done == n:
            outer[O_NEXT_US] = next_outer_us
            outer[O_THRUST] = thrust
            return done, t_us, TICKS_DONE
        t_us = step_many(x, aux, p, rot, ocv_soc, ocv_v, t_us, dt_us, tick_steps)


def run_scenario_script(table: Mapping[str, Any], ap: Autopilot, time_us: int) -> tuple[bool, str]:
    """One step of a scenario's ``[autopilot]`` script: at ``takeoff_s`` arm, then take off to
    ``takeoff_alt_m`` (or fly its ``mission`` of local waypoints). Returns ``(done, refusal)``: done
    once it has acted (or has nothing to do), with the arming refusal's reason if arming failed.
    Waits for a position estimate and a battery reading first, as a pilot would, and for the
    estimate to converge (at most ``SCRIPT_CONVERGE_WAIT_S``; then the arming refusal is reported)."""
    takeoff_s = table.get("takeoff_s")
    if takeoff_s is None:
        return True, ""
    if (
        time_us < round(takeoff_s * 1e6)
        or ap.estimator.projection is None
        or not math.isfinite(ap.battery.remaining)
    ):
        return False, ""
    health = getattr(ap.estimator, "prearm_failure", None)  # the EKF: wait for it to converge
    if (
        health is not None
        and "not converged" in health()
        and time_us < round((takeoff_s + SCRIPT_CONVERGE_WAIT_S) * 1e6)
    ):
        return False, ""
    res = ap.arm()
    if not res.accepted:
        return True, res.reason
    mission = table.get("mission", [])
    if mission:
        items = local_mission(
            mission,
            float(ap.home_ned()[2]),
            table.get("mission_hold_s", 0.0),
            table.get("mission_speed_m_s"),
            bool(table.get("return_after_mission", False)),
        )
        ap.set_mission(items)
        if "takeoff_alt_m" in table:
            ap.params.set("MIS_TAKEOFF_ALT", float(table["takeoff_alt_m"]))
        ap.start_mission()
    else:
        ap.takeoff(table.get("takeoff_alt_m"))
    return True, ""


class EmbeddedAutopilotBackend:
    """Backend protocol (docs/ARCHITECTURE.md): the embedded autopilot flying a Simulation.

    Each tick samples the sensors once and hands the records to the autopilot; the bridges that
    attach to the vehicle (the MAVLink endpoint) read the latest ones with :meth:`latest_records`
    and get the autopilot's events through :attr:`event_sinks` (``sink(time_us, severity, text)``).
    ``mission`` (a :class:`~sitl.autopilot.types.MissionPlan`: ``--mission FILE``, ``sitl fly``) is
    loaded before the first tick: its mission items, geofence and rally points, as the three MAVLink
    mission types would be uploaded; with ``auto_start`` the vehicle arms as soon as it is armable
    and flies the mission.
    """

    def __init__(
        self,
        sim: Any,
        params: Mapping[str, float] | None = None,
        table: Mapping[str, Any] | None = None,
        mission: MissionPlan | None = None,
        auto_start: bool = False,
    ) -> None:
        self.sim = sim
        scenario = sim.scenario
        table = dict(scenario.autopilot if table is None else table)
        errors = check_autopilot_table(table)
        if errors:
            raise ScenarioError(errors)
        self.config = config_from_airframe(sim.airframe, sim.p, sim.rot, sim.choice.battery)
        overrides = dict(scenario.params if params is None else params)
        try:
            self.params = ParameterStore.for_config(self.config, overrides)
        except ParameterError as exc:
            raise ScenarioError([f"params: {msg}" for msg in str(exc).split("; ")]) from None
        self.autopilot = make_autopilot(sim, self.config, self.params, table)
        self.table = table
        self.rate_hz = self.config.control_rate_hz  # runner Backend protocol
        self._last: HilActuatorControls | None = None
        self._hsq = np.zeros(HSQ_SIZE)  # HIL_STATE_QUATERNION array record of the compiled ticks
        self.compiled_ticks_exempt = False  # True: the warm-up's scratch vehicle compiling control_ticks
        self._hs = np.zeros(HS_SIZE)  # HIL_SENSOR array record of the compiled ticks (EKF)
        self._outer = np.zeros(OUTER_SIZE)  # control_ticks' steady 50 Hz step (_outer_state)
        self._no_pst = np.zeros(0)
        self._gps_rec = np.zeros(GPS_FIELDS, dtype=np.int64)  # HIL_GPS / BATTERY_STATUS fields (_python_part)
        self._bat_rec = np.zeros(BAT_FIELDS, dtype=np.int64)
        self._failed_list: list[bool] | None = None  # sim.motor_failed as _failed was made from
        self._failed = np.zeros(0, dtype=np.bool_)
        self._script_done = False
        self.events: list[tuple[int, int, str]] = []  # (time_us, severity, text), kept for reports
        self.keep_events = True  # False: events stay in the autopilot for its owner to pop
        self.event_sinks: list[Any] = []  # bridges: sink(time_us, severity, text) for each event
        # bridges that need every control tick (a stream above the endpoint's rate): objects with
        # wants_ticks() -> bool (while True, the compiled path is off) and control_tick(time_us)
        self.tick_bridges: list[Any] = []
        self.mission = mission if mission is not None else MissionPlan()
        self.mission_items = list(self.mission.items)
        self._auto_phase = "arm" if auto_start and self.mission_items else ""
        # the latest records of the sensors (for the bridges): HIL_SENSOR is built on demand
        # after compiled ticks (they do not build it), from the sample of the last tick
        self._hil_sensor: Any = None
        self._hil_sensor_us = -1  # the tick of _hil_sensor; != _sensed_us: stale
        self._sensed_us = -1  # the last tick whose sensors were sampled
        self._hil_gps: Any = None
        self._battery: Any = None

    # --- Backend protocol
    def start(self) -> None:
        """Load the mission, geofence and rally points (a refusal is a one-line ScenarioError)."""
        ap = self.autopilot
        for what, items, load in (("mission", self.mission_items, ap.set_mission),
                                  ("geofence", self.mission.fence, ap.set_geofence),
                                  ("rally points", self.mission.rally, ap.set_rally_points)):  # fmt: skip
            if items:
                r = load(list(items))
                if getattr(r, "result", 0) != 0:
                    raise ScenarioError([f"{what} refused by the autopilot: {r.reason}"])

    def stop(self) -> None:
        pass

    def reset(self) -> None:
        pass

    def on_tick(self, time_us: int, sim: Any) -> None:
        """Sample the sensors, build the messages, run the autopilot (the runner applies the command)."""
        sample = sim.sample_sensors()
        hil_sensor, hil_gps, battery = build_messages(sample)
        # = build_hil_state_quaternion(sample), from the sample's vector in one compiled call
        hsq_from_sample_vector(sample.time_us, sim.sensors.values, self._hsq)
        hsq = hil_state_quaternion_record(self._hsq)
        ap = self.autopilot
        cmd = ap.update(time_us, hil_sensor, hil_gps, hsq, battery)
        self._keep_records(time_us, hil_sensor, hil_gps, battery)
        if not self._script_done:
            self._script(time_us)
        if self._auto_phase:
            self._auto_fly()
        self._last = cmd
        if self.keep_events and ap.has_events:  # keep_events False: the owner pops them
            self._emit(time_us, ap.pop_events())
        for bridge in self.tick_bridges:
            bridge.control_tick(time_us)

    def actuator_command(self) -> HilActuatorControls | None:
        return self._last

    # --- what the bridges read
    def latest_records(self) -> tuple[Any, Any, Any]:
        """(HIL_SENSOR, HIL_GPS, BATTERY_STATUS): the latest record of each the autopilot got (None
        before the first), the HIL_SENSOR of the last tick's sample."""
        if self._hil_sensor_us != self._sensed_us and self._sensed_us >= 0:
            self._hil_sensor = build_hil_sensor(self.sim.sensors.current_sample(self._sensed_us))
            self._hil_sensor_us = self._sensed_us
        return self._hil_sensor, self._hil_gps, self._battery

    def _keep_records(self, time_us: int, hil_sensor: Any, hil_gps: Any, battery: Any) -> None:
        self._sensed_us = time_us
        if hil_sensor is not None:
            self._hil_sensor, self._hil_sensor_us = hil_sensor, time_us
        if hil_gps is not None:
            self._hil_gps = hil_gps
        if battery is not None:
            self._battery = battery

    def _emit(self, time_us: int, events: list[tuple[int, str]]) -> None:
        for sev, text in events:
            if self.keep_events:
                self.events.append((time_us, sev, text))
            for sink in self.event_sinks:
                sink(time_us, sev, text)

    def run_ticks(self, time_us: int, n: int, watch: Any = None) -> int:
        """The scheduler's hot path: up to ``n`` ticks at ``rate_hz`` from ``time_us``, physics between.

        The simulation may be behind ``time_us`` (whole physics steps): it is advanced there first.
        Each tick equals ``on_tick`` followed by the runner's ``apply_actuator_command``, with the
        physics steps between the ticks, all in :func:`control_ticks` (compiled, several ticks in one
        call) except the autopilot's Python part at the ticks that need it (its 50 Hz step unless it
        is steady, a new GPS or battery reading: :meth:`_python_part`). The HIL_SENSOR record is not
        built on this path (the estimator that runs on HIL_STATE_QUATERNION arrays reads nothing else
        but HIL_GPS for its fix); HIL_GPS and BATTERY_STATUS are, at the ticks with a new reading.
        ``watch`` (a :class:`sitl.scheduler.Watch`): other tasks the run may go past while they are
        quiet; it stops at the first tick of one that is not (their next ticks are left in
        ``watch.next_us``), and asks them again after each Python part.
        Returns the ticks done (0 when the next tick needs the full ``on_tick``: script pending, no
        compiled estimator; fewer than ``n`` when the sensor time went backwards or a watched task is
        due).
        """
        sim = self.sim
        dt_us = sim.physics_dt_us
        lead = (time_us - sim.time_us) // dt_us  # physics steps to the first tick
        if not self._script_done or self._auto_phase or self._last is None or n <= 0 or lead < 0:
            return 0
        if not (self.compiled_ticks_exempt or COMPILED_TICKS_READY.is_set()):
            return 0  # control_ticks still compiling (sitl.warm_up): the plain ticks meanwhile
        if sim.external_battery is not None:  # every physics step couples an imported battery FMU
            return 0
        if self.tick_bridges and any(b.wants_ticks() for b in self.tick_bridges):
            return 0  # a bridge reads every tick's records (e.g. HIGHRES_IMU asked for at 200 Hz)
        ap = self.autopilot
        state = ap.control_tick_state()
        if state is None:
            return 0
        sensors = sim.sensors
        noise = sensors.ensure_noise(NOISE_PER_SAMPLE * min(n, NOISE_CHUNK_TICKS))
        steps = 1_000_000 // self.rate_hz // dt_us
        if sim.motor_failed != self._failed_list:  # the kernels' copy of the failed motors
            self._failed_list = list(sim.motor_failed)
            self._failed = np.array(self._failed_list, dtype=np.bool_)
        failed = self._failed
        hsq = self._hsq
        outer, pst = self._outer_state(state)
        if watch is None:
            w_next, w_period, w_rows = NO_WATCH_NEXT, NO_WATCH_NEXT, NO_WATCH_ROWS
        else:
            w_next, w_period, w_rows = watch.next_us, watch.period_us, watch.rows
        done = 0
        last_us = -1  # the last tick done
        t = sim.time_us
        resume = False  # control_ticks resumes at a tick it has sensed (after the Python part)
        while True:
            k, t, why = control_ticks(
                n - done,
                t,
                lead,
                resume,
                steps,
                dt_us,
                sim.x,
                sim.aux,
                sim.p,
                sim.rot,
                sim.ocv_soc,
                sim.ocv_v,
                sensors.truth_values,
                sensors.state,
                sensors.values,
                noise,
                hsq,
                failed,
                *state,
                self._hs,
                outer,
                pst,
                w_next,
                w_period,
                w_rows,
            )
            done += k
            if k:
                last_us = t if why in (TICKS_DONE, TICKS_WATCH) else t - steps * dt_us
            sim.time_us = t
            lead = 0
            steady = outer[O_STEADY] > 0.5
            if steady:  # compiled 50 Hz steps may have run: their result to the autopilot
                ap.set_outer_result(int(outer[O_NEXT_US]), float(outer[O_THRUST]))
            if why == TICKS_STOPPED and sensors.state[SS_NOISE_POS] + NOISE_PER_SAMPLE > noise.shape[0]:
                noise = sensors.ensure_noise(NOISE_PER_SAMPLE * min(n - done, NOISE_CHUNK_TICKS))
                resume = False
                if steady:  # the next 50 Hz time and the thrust have moved on
                    state = ap.control_tick_state()
                continue
            if why != TICKS_PYTHON:
                break
            self._python_part(t)
            resume = True
            state = ap.control_tick_state()
            outer, pst = self._outer_state(state)
            if watch is not None:
                watch.refresh()  # what the Python part changed may make a watched task fire
                w_rows = watch.rows
            elif done + 1 == n:  # only this tick's control is left: = control_ticks(1, .., resume)
                control_tick(*state[1:], hsq, sim.aux, failed)
                done, last_us = n, t
                break
        if done:
            self._sensed_us = last_us
            # the record of the last tick (a resumed one's: control_ticks does not sense it again)
            ap.finish_control_ticks(last_us, hsq)
        return done

    def _outer_state(self, state: tuple) -> tuple[np.ndarray, np.ndarray]:
        """``control_ticks``' ``outer`` and ``pst`` arrays from ``Autopilot.steady_outer_state``
        (not steady: the step stays in Python), with the autopilot's next 50 Hz time and thrust."""
        outer = self._outer
        outer[O_NEXT_US] = state[0]
        outer[O_THRUST] = state[4]
        steady = self.autopilot.steady_outer_state()
        if steady is None:
            outer[O_STEADY] = 0.0
            return outer, self._no_pst
        sp_pos, sp_vel, sp_yaw, pst, dt, period_us, landed_thrust, pos_timeout_us = steady
        outer[O_STEADY] = 1.0
        outer[O_PERIOD_US] = period_us
        outer[O_LANDED_THRUST] = landed_thrust
        outer[O_POS_TIMEOUT_US] = pos_timeout_us
        outer[O_SP_YAW] = sp_yaw
        outer[O_DT] = dt
        outer[O_SP_POS : O_SP_POS + 3] = sp_pos
        outer[O_SP_VEL : O_SP_VEL + 3] = sp_vel
        return outer, pst

    def _python_part(self, time_us: int) -> None:
        """The autopilot's part of ``on_tick`` at a tick :func:`control_ticks` has sensed, up to the
        control step (``Autopilot.update_before_control``, HIL_STATE_QUATERNION as its array record),
        and the arming state onto the simulation.
        """
        sim = self.sim
        sensors = sim.sensors
        sv = sensors.values
        hil_gps = battery = None
        gps_new, battery_new = sv[SV_GPS_NEW] > 0.5, sv[SV_BATTERY_NEW] > 0.5
        if gps_new or battery_new:
            p = sensors.params
            if gps_battery_fields(sv, sensors.truth_values, p.gps_eph_m, p.gps_epv_m, self._gps_rec,
                                  self._bat_rec):  # fmt: skip
                if gps_new:
                    hil_gps = hil_gps_record(time_us, p.gps_fix_type, p.gps_satellites, self._gps_rec)
                if battery_new:
                    battery = battery_status_record(self._bat_rec)
            else:  # = build_*(current_sample), which refuse a position that is not finite
                sample = sensors.current_sample(time_us)
                hil_gps, battery = build_hil_gps(sample), build_battery_status(sample)
        ap = self.autopilot
        ap.update_before_control(time_us, None, hil_gps, None, battery, self._hsq)
        self._sensed_us = time_us
        if hil_gps is not None:
            self._hil_gps = hil_gps
        if battery is not None:
            self._battery = battery
        if self.keep_events and ap.has_events:  # keep_events False: the owner pops them
            self._emit(time_us, ap.pop_events())
        sim.set_armed(bool(self._last.mode & MAV_MODE_FLAG_SAFETY_ARMED))

    # --- the scenario's script, the mission file's auto start
    def _script(self, time_us: int) -> None:
        done, refusal = run_scenario_script(self.table, self.autopilot, time_us)
        self._script_done = done
        if refusal:
            self._emit(time_us, [(2, refusal)])

    def _auto_fly(self) -> None:
        """``--mission``: arm as soon as the pre-arm checks pass, then start the mission."""
        ap = self.autopilot
        if self._auto_phase == "arm":
            if ap.arm().result == 0:
                self._auto_phase = "start"
        elif self._auto_phase == "start":
            r = ap.start_mission(0)
            self._auto_phase = "" if r.result == 0 else "start"


def scale_link_timeouts(autopilot: Autopilot, speedup: float | None) -> None:
    """At a speed-up of N, client set-point streams (wall-clock rates) arrive N times sparser in sim time:
    raise the link-loss timeouts COM_OF_LOSS_T, COM_RC_LOSS_T, COM_DL_LOSS_T to N x their values."""
    if speedup is None or speedup <= 1.0:
        return
    params = autopilot.params
    for name in ("COM_OF_LOSS_T", "COM_RC_LOSS_T", "COM_DL_LOSS_T"):  # offboard, stick, GCS heartbeat
        if name in params:
            d = params.definition(name)
            value = min(d.hi, params.get(name) * speedup)
            params.set(name, round(value) if d.type == 6 else value)  # COM_DL_LOSS_T is INT32
