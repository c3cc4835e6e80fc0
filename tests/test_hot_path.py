"""The scheduler's hot path (sitl/scheduler.py, EmbeddedAutopilotBackend.run_ticks) changes nothing.

The same flight is flown with the embedded autopilot's compiled ticks and with plain ``on_tick``
calls at every tick (the backend task without ``run_ticks``): takeoff, a mission with a speed change
and waypoints, return and landing, in gusty wind, with other tasks at their own rates (wind 50 Hz, a
10 Hz observer, a one-shot) breaking the compiled runs. Physics state, sensor state, autopilot state,
events and what the observer saw must be identical, bit for bit.
"""

from __future__ import annotations

import numpy as np
import pytest

from sitl.embedded import EmbeddedAutopilotBackend
from sitl.runner import backend_task
from sitl.scenario import scenario_from_dict
from sitl.scheduler import Scheduler
from sitl.simulation import Simulation
from vehicle.sensors import SS_NOISE_POS

TABLE = {
    "takeoff_s": 0.5,
    "takeoff_alt_m": 4.0,
    "mission": [[6.0, 0.0, 4.0], [6.0, 5.0, 6.0]],
    "mission_speed_m_s": 4.0,
    "return_after_mission": True,
}


def _scenario(estimator: str = "truth"):
    return scenario_from_dict(
        {
            "scenario": {"name": "hot", "airframe": "iris", "fidelity": 4, "seed": 3, "duration_s": 40.0},
            "initial": {"position_ned_m": [0.0, 0.0, 0.0], "on_ground": True},
            "input": {"mode": "none", "armed": False},
            "wind": {"velocity_ned_m_s": [1.0, -0.5, 0.0], "gust_std_m_s": 1.0, "gust_tau_s": 0.5},
            "autopilot": {**TABLE, "estimator": estimator},
            "params": {"RTL_RETURN_ALT": 8.0},
        }
    )


def _fly(mode: str, estimator: str = "truth") -> dict:
    sim = Simulation(_scenario(estimator))
    backend = EmbeddedAutopilotBackend(sim)
    calls = [0]
    on_tick = backend.on_tick

    def counted(time_us, sim_):
        calls[0] += 1
        on_tick(time_us, sim_)

    backend.on_tick = counted
    task = backend_task(backend, sim)
    if mode == "plain":
        del task.run_ticks
    elif mode == "refusing":  # a hot task that never runs a tick itself: the scheduler fires it
        task.run_ticks = lambda _t, _n: 0
    sched = Scheduler(sim)
    sched.every(backend.rate_hz, task, "autopilot")
    sched.every(50, lambda _t: sim.update_wind(0.02), "wind")
    seen = []
    ap = backend.autopilot
    sched.every(10, lambda t: seen.append((t, float(sim.x[2]), ap.mode, ap.armed, ap.status.estimate)))
    once = []
    sched.at(7_003_000, lambda t: once.append((t, sim.aux.copy(), ap.mode)))
    # evaluated after each firing of the other tasks and after each compiled run: a condition on
    # what a task saw stops both flights at the same tick
    sched.run_until(40_000_000, lambda: len(seen) > 50 and not seen[-1][3])
    return calls[0], {
        "time": sim.time_us,
        "x": sim.x.copy(),
        "aux": sim.aux.copy(),
        "p": sim.p.copy(),
        # all but the position in the block of pre-drawn normals (blocks are refilled at other times)
        "sensor_state": np.delete(sim.sensors.state, SS_NOISE_POS),
        "sensor_values": sim.sensors.values.copy(),
        "events": list(backend.events),
        "seen": seen,
        "once": once,
        "controls": list(backend.actuator_command().controls),
        "mode": ap.mode,
        "pos_vel": [a.copy() for a in ap.estimator.position_velocity()],
        "battery": (ap.battery.remaining, ap.battery.filtered_voltage_v),
    }


def _same(a, b) -> bool:
    if isinstance(a, np.ndarray):
        return a.shape == b.shape and bool(np.array_equal(a, b, equal_nan=True))
    if isinstance(a, (list, tuple)):
        return len(a) == len(b) and all(_same(u, v) for u, v in zip(a, b, strict=True))
    if isinstance(a, float) and a != a:
        return b != b
    return a == b


_PLAIN: dict = {}


def _plain(estimator: str) -> dict:
    if estimator not in _PLAIN:
        calls, res = _fly("plain", estimator)
        assert calls == res["time"] // 4000 + 1  # every tick
        _PLAIN[estimator] = res
    return _PLAIN[estimator]


# the EKF (sitl.autopilot.ekf) is stepped inside the compiled ticks on the HIL_SENSOR array record:
# the same flight as with the records of on_tick
@pytest.mark.parametrize(("mode", "estimator"), [("hot", "truth"), ("refusing", "truth"), ("hot", "ekf")])
def test_hot_path_flight_is_identical_to_plain_ticks(mode, estimator):
    plain = _plain(estimator)
    calls, hot = _fly(mode, estimator)
    if mode == "hot":
        assert calls <= TABLE["takeoff_s"] * 250 + 1  # only the ticks until the script has armed
    texts = [e[2] for e in plain["events"]]
    assert "Mission finished" in texts and "Mode RETURN" in texts and "Disarmed after landing" in texts
    assert plain["time"] < 40_000_000  # stopped by the condition, after landing
    for key, value in plain.items():
        assert _same(hot[key], value), key
