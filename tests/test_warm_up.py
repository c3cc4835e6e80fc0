"""Ready before it speaks (sitl/warm_up.py): the compiled ticks can be held back while they compile in
the background, the vehicle flying the plain ticks meanwhile, and the switch-over changes nothing
(the same flight bit for bit); the EKF helper's synthetic records reach the EKF's kernels."""

from __future__ import annotations

import json
import os
import subprocess
import sys

import numpy as np
import pytest

import sitl.embedded as embedded
from common.compile_cache import PROJECT_ROOT
from common.jit import JIT_ENABLED
from sitl.run_loop import Vehicle, ground_scenario
from vehicle.layout import X_POS

HOLD = {"takeoff_s": 0.2, "takeoff_alt_m": 3.0}


def _vehicle() -> Vehicle:
    v = Vehicle(ground_scenario("hover", 10.0, {"scenario.seed": 7}), flyer="embedded", script=HOLD)
    v.compose()
    v.start()
    return v


@pytest.fixture()
def counted(monkeypatch):
    """Calls of the compiled ticks (the module global run_ticks calls)."""
    calls = [0]
    real = embedded.control_ticks

    def counting(*args):
        calls[0] += 1
        return real(*args)

    monkeypatch.setattr(embedded, "control_ticks", counting)
    yield calls
    embedded.COMPILED_TICKS_READY.set()


def test_held_back_compiled_ticks_then_switching_over_flies_the_same_flight(counted) -> None:
    straight = _vehicle()
    straight.sched.run_until(2_000_000)
    assert counted[0] > 0  # the compiled ticks flew it

    switched = _vehicle()
    embedded.COMPILED_TICKS_READY.clear()  # control_ticks "still compiling"
    counted[0] = 0
    switched.sched.run_until(1_000_000)
    assert counted[0] == 0, "the compiled ticks ran while held back"
    embedded.COMPILED_TICKS_READY.set()  # compiled: the next run_ticks switches over
    switched.sched.run_until(2_000_000)
    assert counted[0] > 0
    assert -switched.sim.x[X_POS + 2] > 1.0  # it took off (a flight worth comparing)
    np.testing.assert_array_equal(switched.sim.x, straight.sim.x)
    np.testing.assert_array_equal(switched.sim.aux, straight.sim.aux)
    assert switched.sim.time_us == straight.sim.time_us


def test_the_warm_up_scratch_vehicle_is_exempt_from_the_gate(counted) -> None:
    v = _vehicle()
    assert v.embedded is not None
    v.embedded.compiled_ticks_exempt = True  # what the background compile flies
    embedded.COMPILED_TICKS_READY.clear()
    v.sched.run_until(1_000_000)
    assert counted[0] > 0


def test_the_helper_reaches_the_filter_and_control_kernels(monkeypatch) -> None:
    """compile_autopilot_kernels drives the autopilot far enough for the EKF to fuse GPS fixes (so
    the helper compiles the GPS kernels too, not only the sensor step) and runs both controllers."""
    import sitl.autopilot.estimator as est_mod
    import sitl.warm_up as warm

    seen: list[str] = []
    real = est_mod.E

    class Watched:  # the estimator's view of the EKF module (the kernels' own globals untouched)
        def __getattr__(self, name: str):
            attr = getattr(real, name)
            if name in ("ekf_sensor_step", "ekf_fuse_gps", "ekf_reset_horizontal"):
                return lambda *a: (seen.append(name), attr(*a))[1]
            return attr

    monkeypatch.setattr(est_mod, "E", Watched())
    import sitl.autopilot.autopilot as ap_mod

    controls: list[str] = []
    real_c = ap_mod.C

    class WatchedControl:
        def __getattr__(self, name: str):
            attr = getattr(real_c, name)
            if name == "control_step":
                return lambda *a: (controls.append(name), attr(*a))[1]
            return attr

    monkeypatch.setattr(ap_mod, "C", WatchedControl())
    real_pc = real_c.position_control
    monkeypatch.setattr(real_c, "position_control", lambda *a: (controls.append("position"), real_pc(*a))[1])
    warm.compile_autopilot_kernels(["ekf"])
    assert {"ekf_sensor_step", "ekf_fuse_gps", "ekf_reset_horizontal"} <= set(seen)
    assert seen.count("ekf_fuse_gps") >= 5  # fix after fix, not only the first one
    assert controls.count("control_step") == 300  # the 250 Hz step on every record
    assert "position" in controls  # and the 50 Hz one


SIGNATURES_CHILD = """
import json
import sitl.embedded as embedded
import sitl.warm_up as warm
from sitl.autopilot import control, ekf
from sitl.run_loop import Vehicle, ground_scenario
from vehicle.sensors import sense_state

kernels = {"sense_state": sense_state, "hsq_from_sample_vector": embedded.hsq_from_sample_vector,
           "control_step": control.control_step, "position_control": control.position_control,
           "ekf_sensor_step": ekf.ekf_sensor_step, "ekf_fuse_gps": ekf.ekf_fuse_gps}
warm.compile_sensor_kernels()
warm.compile_autopilot_kernels(["ekf"])
helpers = {k: sorted(map(str, d.signatures)) for k, d in kernels.items()}
embedded.COMPILED_TICKS_READY.clear()  # the plain ticks, as a served vehicle flies before the switch
v = Vehicle(ground_scenario("hover", 10.0), flyer="embedded", script={"takeoff_s": 0.0, "estimator": "ekf"})
v.compose()
v.start()
v.sched.run_until(1_500_000)
flown = {k: sorted(map(str, d.signatures)) for k, d in kernels.items()}
print(json.dumps({"helpers": helpers, "flown": flown}))
"""


@pytest.mark.skipif(not JIT_ENABLED, reason="the signatures are numba's")
def test_the_helpers_compile_the_signatures_a_served_vehicle_uses() -> None:
    """The helpers' recipes (compile_sensor_kernels by signature, compile_autopilot_kernels on a
    stand-in autopilot) give each kernel exactly the argument types a vehicle flying the plain ticks
    gives it: a mismatch would compile a second copy in the served process, on its critical path."""
    env = dict(os.environ, PYTHONPATH=os.pathsep.join([str(PROJECT_ROOT), os.environ.get("PYTHONPATH", "")]))
    out = subprocess.run([sys.executable, "-c", SIGNATURES_CHILD], env=env, capture_output=True, text=True,
                         timeout=600, check=True)  # fmt: skip
    got = json.loads(out.stdout.strip().splitlines()[-1])
    for name, sigs in got["helpers"].items():
        assert len(sigs) == 1, (name, sigs)
        assert got["flown"][name] == sigs, f"{name}: flown with {got['flown'][name]}, helper compiled {sigs}"
