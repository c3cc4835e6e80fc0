"""The embedded autopilot served over MAVLink: a runner Backend (``sitl.runner.Backend``).

Each tick (``rate_hz``, the IMU rate) samples the sensors once, builds the HIL records
(:mod:`sitl.messages`), runs :meth:`Autopilot.update` and keeps its motor command for the runner;
every ``1 / ON_TICK_RATE_HZ`` of simulation time it lets the :class:`MavlinkEndpoint` dispatch the
client messages and send the due streams. ``mission_items`` (from ``--mission FILE``) are loaded
into the autopilot before the first tick, and with ``auto_start`` the vehicle arms and flies the
mission on its own as soon as it is armable.
"""

from __future__ import annotations

from collections.abc import Mapping, Sequence
from typing import Any

from bridges.mavlink.endpoint import ON_TICK_RATE_HZ, MavlinkEndpoint
from sitl.messages import build_hil_state_quaternion, build_messages

SENSOR_RATE_HZ = 250


def autopilot_for(sim: Any) -> Any:
    """An embedded Autopilot configured for the simulation's airframe and the scenario's [params]."""
    from sitl.autopilot.params import ParameterStore
    from sitl.embedded import config_from_airframe, make_autopilot

    config = config_from_airframe(sim.airframe, sim.p, sim.rot, sim.choice.battery)
    overrides = dict(getattr(sim.scenario, "params", None) or {})
    table = getattr(sim.scenario, "autopilot", None) or {}  # its estimator = "ekf" | "truth"
    return make_autopilot(sim, config, ParameterStore.for_config(config, overrides), table)


class MavlinkAutopilotBackend:
    """Backend: the embedded autopilot flies the vehicle; the endpoint serves it over MAVLink."""

    rate_hz = SENSOR_RATE_HZ

    def __init__(
        self,
        autopilot: Any,
        urls: Sequence[str] | None = None,
        sysid: int = 1,
        mission_items: Sequence[Any] | None = None,
        auto_start: bool = False,
        endpoint: MavlinkEndpoint | None = None,
        serve: bool = True,
        script: Mapping[str, Any] | None = None,
    ) -> None:
        """``script``: a scenario's ``[autopilot]`` table, flown on its own as headless runs do (e.g.
        the default ``hold``: arm at 1 s, take off to 5 m, hold); a ground station can take over."""
        self.ap = autopilot
        self.script = dict(script or {})
        self._script_done = not self.script
        self.serve = serve
        self.endpoint = endpoint or MavlinkEndpoint(autopilot, urls=urls, sysid=sysid)
        self.mission_items = list(mission_items or [])
        self.auto_start = auto_start
        self._cmd: Any = None
        self._next_endpoint_us = 0
        self._period_us = 1_000_000 // ON_TICK_RATE_HZ
        self._auto_phase = "arm" if auto_start and self.mission_items else ""
        self.events: list[tuple[int, int, str]] = []  # (time_us, severity, text) when not serving

    def start(self) -> None:
        if self.mission_items:
            r = self.ap.set_mission(self.mission_items)
            if getattr(r, "result", 0) != 0:
                raise ValueError(f"mission refused by the autopilot: {r.reason}")
        if self.serve:
            self.endpoint.start()

    def stop(self) -> None:
        if self.serve:
            self.endpoint.stop()

    def reset(self) -> None:
        self.endpoint.reset()

    def actuator_command(self) -> Any:
        return self._cmd

    def on_tick(self, time_us: int, sim: Any) -> None:
        sample = sim.sample_sensors()
        hil_sensor, hil_gps, battery = build_messages(sample)
        self._cmd = self.ap.update(time_us, hil_sensor, hil_gps, build_hil_state_quaternion(sample), battery)
        self.endpoint.feed(hil_sensor, hil_gps, battery)
        if not self._script_done:
            from sitl.embedded import run_scenario_script

            self._script_done, refusal = run_scenario_script(self.script, self.ap, time_us)
            if refusal:
                self.events.append((time_us, 2, refusal))
        if self._auto_phase:
            self._auto_fly()
        if time_us >= self._next_endpoint_us:
            self._next_endpoint_us = time_us + self._period_us
            esc_report = getattr(self.ap, "esc_report", None)  # ESC telemetry at 50 Hz: failure detector
            if esc_report is not None:
                esc_report([float(a) for a in sim.truth().esc_input_current_a])
            if self.serve:
                self.endpoint.on_tick(time_us, sim)
            else:
                for severity, text in self.ap.pop_events():
                    self.events.append((time_us, severity, text))
                self.ap.pop_mission_reached()
        elif self.serve:
            self.endpoint.fast_streams(time_us)  # streams asked for above 50 Hz (HIGHRES_IMU <= 250 Hz)

    def _auto_fly(self) -> None:
        """``--mission``: arm as soon as the pre-arm checks pass, then start the mission."""
        if self._auto_phase == "arm":
            if self.ap.arm().result == 0:
                self._auto_phase = "start"
        elif self._auto_phase == "start":
            r = self.ap.start_mission(0)
            self._auto_phase = "" if r.result == 0 else "start"


def scale_link_timeouts(autopilot: Any, speedup: float | None) -> None:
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


def ground_scenario(
    name: str = "hover", duration_s: float = 3600.0, overrides: dict[str, Any] | None = None
) -> Any:
    """A bundled scenario with the vehicle on the ground at home and the embedded autopilot flying it."""
    from sitl.scenario import load_scenario

    o: dict[str, Any] = {
        "initial.position_ned_m": [0.0, 0.0, 0.0],
        "initial.on_ground": True,
        "scenario.duration_s": duration_s,
    }
    o.update(overrides or {})
    return load_scenario(name, o)


class ServedVehicle:
    """A simulated vehicle served over MAVLink from a background thread (tests, examples, notebooks).

    ``with ServedVehicle(["udpin://127.0.0.1:24560"], speedup=5) as v: ...`` starts the simulation
    paced at ``speedup`` x real time; ``v.endpoint`` is its MAVLink endpoint, ``v.sim`` the physics.
    """

    def __init__(
        self,
        urls: Sequence[str],
        speedup: float | None = 5.0,
        sysid: int = 1,
        scenario: Any = None,
        mission_items: Sequence[Any] | None = None,
        auto_start: bool = False,
    ) -> None:
        from sitl.simulation import Simulation

        self.scenario = scenario if scenario is not None else ground_scenario()
        self.sim = Simulation(self.scenario)
        self.autopilot = autopilot_for(self.sim)
        self.backend = MavlinkAutopilotBackend(
            self.autopilot, urls=urls, sysid=sysid, mission_items=mission_items, auto_start=auto_start
        )
        self.endpoint = self.backend.endpoint
        self.speedup = speedup
        scale_link_timeouts(self.autopilot, speedup)
        self._thread: Any = None
        self._stop = False
        self.error: BaseException | None = None

    def __enter__(self) -> ServedVehicle:
        import threading

        from sitl.backend import backend_task
        from sitl.clock import Pacer
        from sitl.scheduler import Scheduler

        sched = Scheduler(self.sim)
        sched.every(self.backend.rate_hz, backend_task(self.backend, self.sim), "mavlink autopilot")
        sched.every(50, lambda _t: self.sim.update_wind(1.0 / 50), "wind")
        pacer = self.pacer = Pacer(self.speedup)  # its lateness: bench/flood.py
        if self.speedup is not None:
            sched.every(250, pacer.wait, "pacer")
        self.backend.start()

        def run() -> None:
            try:
                sched.run_until(self.scenario.duration_us, should_stop=lambda: self._stop)
            except BaseException as exc:  # noqa: BLE001  (reported by the owner of the thread)
                self.error = exc

        self._thread = threading.Thread(target=run, name="sitl-vehicle", daemon=True)
        self._thread.start()
        return self

    def __exit__(self, *exc: object) -> None:
        self._stop = True
        if self._thread is not None:
            self._thread.join(timeout=10.0)
        self.backend.stop()
