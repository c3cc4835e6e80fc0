"""Long compiled runs past quiet tasks, and the steady 50 Hz step compiled, change nothing.

``sitl.scheduler``: a later task whose ``quiet()`` says its firing would be a no-op (the flight
monitors while the vehicle holds) does not end the embedded autopilot's compiled run; the run checks
its rows (the altitude against the set-point, the pack's cut-off) at its ticks and stops where one
trips. ``Autopilot.steady_outer_state``: in a steady HOLD the 50 Hz step runs inside
``sitl.embedded.control_ticks``. The same flights are flown with both and with neither (every
monitor fired, every 50 Hz step in Python): identical bit for bit, and the fast one leaves Python
far less often.
"""

from __future__ import annotations

import numpy as np
import pytest

import sitl.endurance as endurance
from sitl.autopilot.autopilot import Autopilot
from sitl.run_loop import Vehicle, run_vehicles
from sitl.scenario import load_scenario
from sitl.scheduler import Scheduler
from vehicle.layout import X_POS
from vehicle.sensors import SS_NOISE_POS

SHORT = {"powertrain.initial_soc": 0.25}  # ~30 s of hold, the low-battery return and the landing


def _arrays(v: Vehicle) -> dict:
    ap = v.autopilot
    return {
        "time": v.sim.time_us,
        "x": v.sim.x.copy(),
        "aux": v.sim.aux.copy(),
        "sensor_state": np.delete(v.sim.sensors.state, SS_NOISE_POS),  # the block is refilled elsewhere
        "sensor_values": v.sim.sensors.values.copy(),
        "ekf": getattr(ap.estimator, "state", np.zeros(0)).copy(),
        "pst": ap._pst.copy(),
        "st": ap._st.copy(),
        "next_outer": ap._next_outer_us,
        "thrust": ap._thrust,
        "events": list(v.embedded.events),
    }


def _same(a, b) -> bool:
    if isinstance(a, np.ndarray):
        return a.shape == b.shape and bool(np.array_equal(a, b, equal_nan=True))
    return a == b


def _slow(monkeypatch) -> None:
    """Every monitor fired at its ticks, every 50 Hz step in Python (as before both)."""
    monkeypatch.setattr(Scheduler, "watch_quiet", False)
    monkeypatch.setattr(Autopilot, "steady_outer_state", lambda self: None)


def _count_python_steps(monkeypatch) -> list[int]:
    calls = [0]
    step = Autopilot._outer_step

    def counted(self, time_us):
        calls[0] += 1
        return step(self, time_us)

    monkeypatch.setattr(Autopilot, "_outer_step", counted)
    return calls


def _endurance(monkeypatch, slow: bool) -> tuple[str, dict, int]:
    vehicles = []
    run = endurance.run_vehicles

    def keep(vs, *a, **k):
        vehicles.extend(vs)
        return run(vs, *a, **k)

    with monkeypatch.context() as m:
        if slow:
            _slow(m)
        m.setattr(endurance, "run_vehicles", keep)
        calls = _count_python_steps(m)
        res = endurance.run_endurance(load_scenario("endurance", SHORT))
    return res.to_json(), _arrays(vehicles[0]), calls[0]


def test_endurance_flight_is_the_same_with_quiet_monitors_and_the_compiled_hold(monkeypatch):
    slow_json, slow, slow_steps = _endurance(monkeypatch, slow=True)
    fast_json, fast, fast_steps = _endurance(monkeypatch, slow=False)
    assert '"landed and disarmed"' in slow_json and '"Failsafe: low battery, returning"' in slow_json
    assert fast_json == slow_json
    for key, value in slow.items():
        assert _same(fast[key], value), key
    # 50 Hz over ~42 s: all in Python before; in the hold, only where GPS or the battery report
    assert slow_steps > 2000
    assert fast_steps < 0.5 * slow_steps


class _BelowObserver:
    """A 50 Hz task that records the altitude whenever the vehicle is below 3 m (a no-op above)."""

    def __init__(self, v: Vehicle) -> None:
        self.sim = v.sim
        self.seen: list[tuple[int, float]] = []

    def __call__(self, time_us: int) -> None:
        if self.sim.x[X_POS + 2] - 0.0 > -3.0:
            self.seen.append((time_us, float(self.sim.x[X_POS + 2])))

    def quiet(self):
        return (("x", X_POS + 2, 0.0, -3.0),)  # trips where the vehicle is below 3 m


@pytest.mark.parametrize("estimator", ["ekf", "truth"])
def test_a_quiet_task_fires_exactly_where_its_row_trips(monkeypatch, estimator):
    """``sitl run``-like composition (stop when the flight is over): a watched task whose row trips
    during the climb and the landing sees the same ticks and values as when it is fired always."""

    def fly(slow: bool):
        sc = load_scenario("endurance", {**SHORT, "autopilot.estimator": estimator})
        with monkeypatch.context() as m:
            if slow:
                _slow(m)
            v = Vehicle(sc, flyer="embedded", script=sc.autopilot)
            obs = _BelowObserver(v)
            v.extra_tasks.append((50, obs))
            run_vehicles([v], sc.duration_us, display=None, stop_when="flight")
        return obs.seen, _arrays(v)

    slow_seen, slow = fly(True)
    fast_seen, fast = fly(False)
    assert slow_seen and slow_seen[0][0] < 2_000_000 and slow_seen[-1][0] > 30_000_000  # climb, landing
    assert fast_seen == slow_seen
    for key, value in slow.items():
        assert _same(fast[key], value), key
