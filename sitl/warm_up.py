"""Ready before it speaks: the compiled kernels a served vehicle runs, loaded or compiled before its
first HEARTBEAT, in as little wall time as the machine allows.

On an empty compile cache (the first run after install or an update) the kernels take tens of
seconds to compile. :func:`warm_up` cuts the wait before the first heartbeat three ways:

- **Only the plain path in the foreground.** A scratch vehicle flies 0.2 s on the plain ticks
  (``on_tick``: the sensors, the estimators the served vehicles use, the controllers, the physics),
  which is all a vehicle needs to answer. ``control_ticks``, the compiled hot path that runs several
  ticks in one call, compiles afterwards on a background thread while the vehicles are served on the
  plain ticks; they switch over once it is ready (:data:`sitl.embedded.COMPILED_TICKS_READY`). The
  two paths fly the same flight bit for bit (``tests/test_hot_path.py``): the switch changes only the
  speed.
- **Three processes, each compiling a part.** On a cold cache two helper processes compile into the
  same cache: the autopilot's kernels (:func:`compile_autopilot_kernels`: the estimator and both
  controllers, an ``Autopilot`` of a stand-in x-quad fed a still vehicle's records) and the sensors'
  (:func:`compile_sensor_kernels`: ``sense_state`` and the HIL_STATE_QUATERNION builder, compiled by
  signature), started by the command as soon as it knows it will serve (:func:`start_helpers`,
  before it builds its vehicles). Meanwhile this process builds its vehicles and compiles the
  physics (:func:`compile_vehicle_kernels`), then waits for the helpers; the scratch flight loads
  their kernels from the cache. numba compiles one function at a time per process (a global lock),
  so processes are the only way to use more cores; the parts are unequal (physics and autopilot
  about 20 s of CPU each, the sensors 10 s), so on two cores three processes finish sooner than
  two, and on four all run at once. ``tests/test_warm_up.py`` checks that the helpers compile the
  argument types a served vehicle uses (a mismatch would compile a second copy here).
- **"compiling" said once**, by :func:`common.compile_cache.compiling_notice` around the foreground
  part.

Entry point: ``sitl.run_loop.warm_up(estimators, background=True)`` (it passes this module its scratch
vehicle); ``wait_for_compiled_ticks(timeout_s)`` (benches, tests).
"""

from __future__ import annotations

import atexit
import glob
import os
import subprocess
import sys
import threading
import time
from collections.abc import Callable, Iterable

from common.compile_cache import PROJECT_ROOT, compiling_notice
from common.jit import JIT_ENABLED
from sitl.autopilot.estimator import DEFAULT_ESTIMATOR
from sitl.embedded import COMPILED_TICKS_READY

WARM_SIM_US = 200_000  # [µs] of flight of a scratch vehicle: takeoff, every tick kind once
HELPER_TIMEOUT_S = 300.0  # [s] after which the helper is abandoned (this process compiles instead)

_warm: set[str] = set()  # the estimators whose plain path is ready in this process
_lock = threading.Lock()
_background: threading.Thread | None = None
_workers: list[subprocess.Popen[bytes]] = []  # the helper processes running
_helper_lock = threading.Lock()
_helper_started = False


# a generic x-quad: what the helper's autopilot needs to exist (the kernels' argument types do not
# depend on the numbers)
_STAND_IN_ROTORS = ((0.12, 0.12, 0.0), (-0.12, -0.12, 0.0), (0.12, -0.12, 0.0), (-0.12, 0.12, 0.0))


def compile_autopilot_kernels(estimators: Iterable[str] = (DEFAULT_ESTIMATOR,)) -> None:
    """Compile (or load) the autopilot's kernels, its estimator and its controllers, without a
    simulation: for each estimator an :class:`~sitl.autopilot.autopilot.Autopilot` of a stand-in
    x-quad fed 1.2 s of a still, level vehicle's records through ``Autopilot.update`` (the call the
    plain ticks make, so the kernels get the argument types a served vehicle gives them), then its
    50 Hz position control once (``position_control_state``). The helper process's job."""
    import numpy as np

    from sitl.autopilot import control
    from sitl.autopilot.autopilot import Autopilot
    from sitl.autopilot.config import AutopilotConfig
    from sitl.messages import BatteryStatus, HilGps, HilSensor, HilStateQuaternion

    config = AutopilotConfig(rotor_positions_frd_m=_STAND_IN_ROTORS, rotor_spin=(1, 1, -1, -1),
                             moment_ratio_m=0.016, mass_kg=1.0, inertia_frd_kg_m2=(0.01, 0.01, 0.02),
                             max_thrust_per_motor_n=8.0, hover_thrust=0.4)  # fmt: skip
    for name in sorted(set(estimators)):
        ap = Autopilot(config, estimator=name)
        if hasattr(ap.estimator, "set_earth_field"):
            ap.estimator.set_earth_field(np.array([0.21, 0.01, 0.43]))  # [gauss] NED, about Zurich's
        for k in range(300):
            t_us = 4_000 * (k + 1)
            hs = HilSensor(t_us, 0.0, 0.0, -9.81, 0.0, 0.0, 0.0, 0.21, 0.01, 0.43, 1013.25, 0.0, 0.0, 15.0,
                           0x1FFF)  # fmt: skip
            hsq = HilStateQuaternion(t_us, [1.0, 0.0, 0.0, 0.0], 0.0, 0.0, 0.0, 473_977_420, 85_455_940,
                                     488_000, 0, 0, 0, 0, 0, 0, 0, -1000)  # fmt: skip
            gps = bat = None
            if k % 25 == 24:
                gps = HilGps(t_us, 3, 473_977_420, 85_455_940, 488_000, 80, 120, 0, 0, 0, 0, 65535, 12)
            if k % 250 == 0:
                bat = BatteryStatus(0, 0, 1, 2_000, [4_000] * 3 + [65535] * 7, 100, 0, 0, 95)
            ap.update(t_us, hs, gps, hsq, bat)
        pos, vel = ap.estimator.position_velocity()
        control.position_control(pos, vel, *ap.position_control_state())


def compile_sensor_kernels() -> None:
    """Compile (or load) the sensor model and the HIL_STATE_QUATERNION record builder for the
    argument types the plain ticks give them (``sense_state(t_us, x, aux, p, truth, state, sample,
    noise)``, ``hsq_from_sample_vector(t_us, sample, record)``: an int and float64 C arrays) with
    numba's ``Dispatcher.compile``, without a simulation and without running them. A helper's job."""
    if not JIT_ENABLED:
        return
    import numpy as np
    from numba import typeof

    from sitl.embedded import hsq_from_sample_vector
    from vehicle.sensors import sense_state

    t_us, array = typeof(0), typeof(np.zeros(1))
    sense_state.compile((t_us,) + (array,) * 7)
    hsq_from_sample_vector.compile((t_us, array, array))


def compile_vehicle_kernels() -> None:
    """Compile (or load) the vehicle's kernels: a scratch simulation on the ground at home (its
    thermal and battery laws) and its hover point, its motors at 30 % for 0.2 s of physics
    (``Simulation.step``, as the plain ticks call it). This process's part while the helpers
    compile the autopilot's and the sensors'."""
    from sitl.embedded import config_from_airframe
    from sitl.scenario import load_scenario
    from sitl.simulation import Simulation

    scenario = load_scenario("hover", {"initial.position_ned_m": [0.0, 0.0, 0.0], "initial.on_ground": True})
    sim = Simulation(scenario)
    config_from_airframe(sim.airframe, sim.p, sim.rot, sim.choice.battery)  # its hover point solve
    sim.set_actuators([0.3] * len(sim.airframe.rotors), True)
    for _ in range(50):
        sim.step(4_000 // sim.physics_dt_us)


def _cached(*names: str) -> bool:
    """Whether numba's index file of each ``module.function`` is under ``NUMBA_CACHE_DIR`` (True when
    it is numba's own default location: not looked into)."""
    cache = os.environ.get("NUMBA_CACHE_DIR")
    if not cache:
        return True
    return all(glob.glob(os.path.join(glob.escape(cache), "**", f"{n}-*.nbi"), recursive=True) for n in names)


def _helper_jobs(estimators: list[str]) -> list[str]:
    """The helpers' code for what the cache lacks: the autopilot's kernels, the sensors'."""
    jobs = []
    if not _cached("control.control_step", *(["ekf.ekf_sensor_step"] if "ekf" in estimators else [])):
        jobs.append(f"compile_autopilot_kernels({estimators!r})")
    if not _cached("sensors.sense_state"):
        jobs.append("compile_sensor_kernels()")
    return jobs


def start_helpers(estimators: Iterable[str] = (DEFAULT_ESTIMATOR,)) -> None:
    """Start the helper processes compiling the autopilot's and the sensors' kernels into the cache
    (once per process; not what is cached, not on a single core, not without the jit). Call it as
    early as a command knows it will serve: they run while this process builds its vehicles.
    Two helpers and this process on two cores beat one helper: the three halves are unequal (this
    process's physics about as much as the autopilot, the sensors half of either), and a machine
    with more cores runs all three at once."""
    global _helper_started
    with _helper_lock:
        if _helper_started:
            return
        _helper_started = True
        if not JIT_ENABLED or (os.cpu_count() or 1) < 2:
            return
        env = dict(os.environ)
        env["PYTHONPATH"] = os.pathsep.join(p for p in (str(PROJECT_ROOT), env.get("PYTHONPATH", "")) if p)
        for job in _helper_jobs(sorted(set(estimators))):
            cmd = [sys.executable, "-c", f"import sitl.warm_up as w; w.{job}"]
            try:
                quiet = subprocess.DEVNULL
                _workers.append(subprocess.Popen(cmd, env=env, cwd=str(PROJECT_ROOT), stdin=quiet,
                                                 stdout=quiet, stderr=quiet))  # fmt: skip
            except OSError:
                pass  # no helper: this process compiles those itself


@atexit.register
def _stop_helpers() -> None:
    """Helpers nobody waited for (the command failed before its warm-up, e.g. a bad scenario) are
    stopped with it, not left compiling (numba writes each cache entry whole, by rename)."""
    for w in _workers:
        if w.poll() is None:
            w.kill()


def _join_helpers() -> None:
    while _workers:
        w = _workers.pop()
        try:
            w.wait(timeout=HELPER_TIMEOUT_S)
        except subprocess.TimeoutExpired:
            w.kill()
            w.wait()


FlyScratch = Callable[[str, bool], None]  # (estimator, compiled_ticks): a scratch vehicle flown


def _compile_ticks(fly_scratch: FlyScratch, estimator: str) -> None:
    """The background thread: ``control_ticks`` compiled (its callees loaded), then the gate opened."""
    try:
        _join_helpers()
        fly_scratch(estimator, True)
    finally:
        COMPILED_TICKS_READY.set()  # even after an error: the compiled ticks then compile on first use


def warm_up_with(
    fly_scratch: FlyScratch, estimators: Iterable[str] = (DEFAULT_ESTIMATOR,), background: bool = True
) -> None:
    """Compile (or load from the cache) every kernel the served vehicles run before they speak
    (see the module docstring); ``estimators``: those of the vehicles ("truth", "ekf").
    ``fly_scratch(estimator, compiled_ticks)`` flies a scratch vehicle (``sitl.run_loop.warm_up``
    passes its own: this module sits below the run loop).
    ``background`` False: ``control_ticks`` too, in the foreground (the vehicles start on it).
    Once per process and estimator; returns as soon as the plain ticks are ready."""
    global _background
    wanted = sorted(set(estimators))
    with _lock:
        todo = [e for e in wanted if e not in _warm]
        first = _background is None
        if not todo and not first:
            return
        with compiling_notice():
            try:
                if first:
                    start_helpers(wanted)  # a no-op when the command started them already
                    COMPILED_TICKS_READY.clear()  # the vehicles fly the plain ticks until it is set
                    if _workers:  # this process's part while the helpers do theirs
                        compile_vehicle_kernels()
                _join_helpers()
                for est in todo:
                    fly_scratch(est, False)  # what is left, the helper's kernels loaded from the cache
                    _warm.add(est)
            except BaseException:
                COMPILED_TICKS_READY.set()
                raise
            if first:
                ticks_estimator = "ekf" if "ekf" in wanted else "truth"
                _background = threading.Thread(target=_compile_ticks, args=(fly_scratch, ticks_estimator),
                                               name="sitl-compile-ticks", daemon=True)  # fmt: skip
                _background.start()
                if not background:
                    _background.join()


def wait_for_compiled_ticks(timeout_s: float | None = None) -> bool:
    """Block until the served vehicles run on the compiled ticks (True), or ``timeout_s`` [s] passes."""
    t_end = None if timeout_s is None else time.monotonic() + timeout_s
    while not COMPILED_TICKS_READY.wait(0.05):
        if t_end is not None and time.monotonic() >= t_end:
            return False
    return True
