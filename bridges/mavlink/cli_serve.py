"""``sitl run --mavlink/--mission/--instance/--serve`` and ``sitl fly FILE`` (issue 4 item 9).

``sitl run --serve`` (implied by ``--mavlink`` or ``--mission``) serves the vehicle
over MAVLink in real time (``--speedup N`` for N x) with a live one-line status on stderr (mode,
armed, altitude, battery V/A/%) until Ctrl-C or the scenario duration (default one hour).
``--mission FILE`` (QGC ``.plan`` or ``QGC WPL 110``) is loaded and flown on its own (arm when
armable, start the mission). ``--instance N`` shifts the default ports by N (14540+N; QGC's 14550
stays, each vehicle sends from its own port) and the sysid to 1+N.
``sitl fly FILE`` flies a mission file headless, as fast as possible, and prints the flight summary.
``--tlog PATH`` (both) records every MAVLink frame in and out of the endpoint, on all links, with
wall-clock stamps; ``sitl fly --tlog`` without ``--mavlink`` runs the endpoint without links, so
the tlog holds what the vehicle would have sent (heartbeats, streams, STATUSTEXT events).
"""

from __future__ import annotations

import argparse
import sys
import time
from pathlib import Path
from typing import Any

SERVE_DURATION_S = 3600.0
STATUS_RATE_HZ = 2


def add_run_arguments(run: argparse.ArgumentParser) -> None:
    g = run.add_argument_group("MAVLink (embedded autopilot served to MAVSDK / QGroundControl / MAVProxy)")
    g.add_argument("--serve", action="store_true", help="serve the vehicle over MAVLink (real time); "
                   "the default when the embedded autopilot flies the scenario")  # fmt: skip
    g.add_argument("--no-serve", action="store_true",
                   help="fly an autopilot scenario headless, no MAVLink (as fast as possible)")  # fmt: skip
    g.add_argument("--mavlink", action="append", metavar="URL", default=None,
                   help="link URL (repeatable): udpout://host:port, udpin://host:port, tcpin://host:port "
                        "(default udpout://127.0.0.1:14540 and :14550)")  # fmt: skip
    g.add_argument("--mission", metavar="FILE", help="fly this QGC .plan / QGC WPL 110 mission on its own")
    if "--instance" not in run._option_string_actions:  # the PX4 backend may already define it (same meaning)
        g.add_argument("--instance", type=int, default=0, metavar="N", help="vehicle N: ports +N, sysid 1+N")
    g.add_argument("--vehicles", type=int, default=1, metavar="N",
                   help="serve N vehicles (sysid 1..N, or 1+instance..): vehicle i sends to the first link's "
                        "port + i (14540+i), the other links are shared (the GCS on 14550)")  # fmt: skip


def wants_serve(args: argparse.Namespace) -> bool:
    """Serve over MAVLink when asked to, or by default when the embedded autopilot flies the scenario.

    An open-loop scenario (no ``[autopilot]`` table: a fixed hover command or a throttle schedule)
    has nothing a ground station could command, so it runs headless; ``--no-serve`` runs an
    autopilot scenario headless too (as fast as possible unless paced).
    """
    if getattr(args, "autopilot", "embedded") != "embedded" or getattr(args, "no_serve", False):
        return False
    if getattr(args, "serve", False) or getattr(args, "mavlink", None) or getattr(args, "mission", None):
        return True
    from sitl.embedded import autopilot_enabled
    from sitl.scenario import load_scenario

    # a scenario error is reported by the normal run path, with its field and range
    try:
        return autopilot_enabled(load_scenario(getattr(args, "scenario", None) or "hold"))
    except ValueError:
        return False


def _urls(args: argparse.Namespace, vehicle: int = 0) -> list[str]:
    """The link URLs of vehicle ``vehicle`` (0-based, of ``--vehicles``): the first (API) link's port
    is shifted by the vehicle's index, the other links are shared by all vehicles (PX4's multi-vehicle
    SITL: the MAVSDK / API link of instance i on 14540+i, every vehicle to the GCS on 14550)."""
    from bridges.mavlink.links import DEFAULT_URLS, parse_url

    n = args.instance or 0
    if args.mavlink:
        urls = [parse_url(u) for u in args.mavlink]
        return [str(urls[0].shifted(vehicle))] + [str(u) for u in urls[1:]]
    return [str(parse_url(DEFAULT_URLS[0]).shifted(n + vehicle)), DEFAULT_URLS[1]]


def _mission_items(path: str | None) -> list[Any]:
    if not path:
        return []
    from bridges.mavlink.mission_files import load_mission
    from sitl.autopilot.types import MissionItem

    return [MissionItem(**f) for f in load_mission(path)]


def _attach_tlog(args: argparse.Namespace, backend: Any) -> Any:
    """``--tlog PATH``: a TlogWriter on the backend's endpoint (None without the option)."""
    path = getattr(args, "tlog", None)
    if not path:
        return None
    from bridges.logs.tlog import TlogWriter

    tlog = TlogWriter(path)
    backend.endpoint.tlog = tlog
    return tlog


def _close_tlog(tlog: Any) -> None:
    if tlog is not None:
        tlog.close()
        print(f"tlog          {tlog.path} ({tlog.frames_written} frames)")


def status_line(ap: Any, sim: Any) -> str:
    s = ap.status
    t = sim.truth()
    rem = s.battery_remaining_pct
    return (
        f"t {sim.time_us * 1e-6:8.1f} s  {s.mode_name:<8} {'ARMED   ' if s.armed else 'disarmed'}  "
        f"alt {-t.position_ned_m[2]:6.1f} m  "
        f"battery {t.battery_voltage_v:5.2f} V {t.battery_current_a:6.2f} A {rem:5.1f} %"
    )


def _scenario(args: argparse.Namespace, duration_s: float) -> Any:
    from bridges.mavlink.backend import ground_scenario
    from sitl.cli import scenario_overrides  # --set, --airframe, --payload-kg, --seed

    overrides: dict[str, Any] = scenario_overrides(args)
    overrides.pop("duration", None)  # ground_scenario's duration below
    name = getattr(args, "scenario", None) or "hover"
    if getattr(args, "duration", None) is None:
        from sitl.embedded import autopilot_enabled
        from sitl.scenario import load_scenario

        # a scenario the autopilot flies (e.g. the default `hold`) runs for its own duration; an
        # open-loop scenario served on request becomes a vehicle waiting on the ground for an hour
        own = load_scenario(name, {k: v for k, v in overrides.items() if k != "duration"})
        if autopilot_enabled(own):
            duration_s = own.meta.duration_s
    return ground_scenario(name, getattr(args, "duration", None) or duration_s, overrides)


VEHICLE_SPACING_M = 5.0  # [m] east between the vehicles of --vehicles N (vehicle 1 at home)
FLIGHT_MONITOR_HZ = 50


def _vehicle_scenario(scenario: Any, index: int) -> Any:
    """Vehicle ``index`` (0-based) of ``--vehicles``: the scenario, ``index`` x 5 m east, seed + index."""
    if index == 0:
        return scenario
    from sitl.scenario import scenario_from_dict

    doc = scenario.to_dict()
    doc["initial"]["position_ned_m"] = [0.0, VEHICLE_SPACING_M * index, 0.0]
    doc["scenario"]["seed"] = int(doc["scenario"].get("seed", 0)) + index
    doc["scenario"]["airframe"] = str(scenario.airframe_path)
    return scenario_from_dict(doc, source_path=getattr(scenario, "source_path", None))


def _vehicle_log_path(log_path: str | None, sysid: int, vehicles: int) -> str | None:
    """``--log PATH``: PATH for one vehicle; ``<stem>.vehicle<sysid><suffix>`` for each of several."""
    if not log_path or vehicles <= 1:
        return log_path
    from pathlib import Path

    p = Path(log_path)
    return str(p.with_name(f"{p.stem}.vehicle{sysid}{p.suffix}"))


class _FlightMonitor:
    """Takeoff, touchdown and the state of charge at touchdown of one vehicle (for the summary)."""

    def __init__(self, backend: Any) -> None:
        self.backend = backend
        self.takeoff_us: int | None = None
        self.touchdown_us: int | None = None
        self.landing_soc: float | None = None

    def __call__(self, time_us: int) -> None:
        ap = self.backend.ap
        if self.takeoff_us is None:
            if ap.armed and not ap.landed:
                self.takeoff_us = time_us
        elif ap.landed and self.touchdown_us is None:
            self.touchdown_us = time_us
            self.landing_soc = float(self.backend.sim.soc)
        elif not ap.landed and self.touchdown_us is not None:  # took off again: the last landing counts
            self.touchdown_us = None
            self.landing_soc = None

    def figures(self, end_us: int) -> dict[str, Any]:
        """``flight_time_s`` (takeoff to touchdown, or to the end) and ``landing_soc`` when it landed."""
        if self.takeoff_us is None:  # landing_soc None: "not measured" (never final_soc, on the ground)
            return {"flight_time_s": 0.0, "landing_soc": None, "flight_end": "never took off"}
        end = self.touchdown_us if self.touchdown_us is not None else end_us
        out: dict[str, Any] = {"flight_time_s": (end - self.takeoff_us) * 1e-6,
                               "takeoff_time_s": self.takeoff_us * 1e-6}  # fmt: skip
        if self.touchdown_us is not None:
            out["touchdown_time_s"] = self.touchdown_us * 1e-6
            out["landing_soc"] = self.landing_soc
            out["flight_end"] = "landed"
        else:
            out["landing_soc"] = None
            out["flight_end"] = f"still flying at t = {end_us * 1e-6:.1f} s"
        return out


def _vehicle_tasks(sched: Any, scenario: Any, backend: Any, log_path: str | None) -> Any:
    """The runner's payload events and columnar log (with the autopilot columns) for a served vehicle."""
    sim = backend.sim
    pl = scenario.payload
    if pl.mass_kg > 0.0:
        if pl.attach_s == 0.0:
            sim.set_payload(True)
        else:
            sched.at(round(pl.attach_s * 1e6), lambda _t: sim.set_payload(True), "payload attach")
        if pl.release_s is not None:
            sched.at(round(pl.release_s * 1e6), lambda _t: sim.set_payload(False), "payload release")
    if not log_path:
        return None
    from bridges.logs import columnar as col

    log = col.ColumnarLog(log_path, extra_columns=col.AUTOPILOT_COLUMNS)

    def write_row(_t: int) -> None:
        e = sim.energies()
        row = col.row_from_truth(sim.truth(), sim.aux_throttle(), e["motor_input_j"], e["loads_j"])
        st = backend.ap.status
        row.extend(col.flight_values(col.FlightState(bool(st.armed), str(st.mode_name))))
        log.write(row)

    sched.every(scenario.log.rate_hz, write_row, "log")
    return log


def _fly(
    scenario: Any,
    backend: Any,
    speed: float | None,
    quiet: bool,
    stop_when_done: bool,
    log_path: str | None = None,
) -> Any:
    """One served vehicle; see :func:`_fly_vehicles`."""
    return _fly_vehicles([scenario], [backend], speed, quiet, stop_when_done, [log_path])[0]


def _fly_vehicles(
    scenarios: list[Any],
    backends: list[Any],
    speed: float | None,
    quiet: bool,
    stop_when_done: bool,
    log_paths: list[str | None] | None = None,
) -> list[Any]:
    """Fly the vehicles (one simulation and scheduler each, stepped in turn 20 ms at a time when there
    are several) until the duration, Ctrl-C, or (``stop_when_done``) every vehicle flew and disarmed.

    The links open inside the ``try``: a Ctrl-C at any moment after the simulations exist ends the
    run with its summaries, logs closed. One RunResult per vehicle, its summary with
    ``flight_time_s`` (and ``landing_soc`` when it landed).
    """
    from sitl.clock import Pacer
    from sitl.runner import RunResult, backend_task
    from sitl.scheduler import Scheduler

    log_paths = list(log_paths or [None] * len(backends))
    scheds, logs, monitors = [], [], []
    pacer = Pacer(speed)
    for i, backend in enumerate(backends):
        sim = backend.sim
        sched = Scheduler(sim)
        sched.every(backend.rate_hz, backend_task(backend, sim), "mavlink autopilot")
        sched.every(50, lambda _t, sim=sim: sim.update_wind(1.0 / 50), "wind")
        monitor = _FlightMonitor(backend)
        sched.every(FLIGHT_MONITOR_HZ, monitor, "flight monitor")
        if i == 0 and speed is not None:
            sched.every(250, pacer.wait, "pacer")
        if i == 0 and not quiet:

            def show(_t: int) -> None:
                line = " | ".join(status_line(b.ap, b.sim) for b in backends)
                sys.stderr.write("\r" + line + " ")
                sys.stderr.flush()

            sched.every(STATUS_RATE_HZ, show, "status")
        scheds.append(sched)
        monitors.append(monitor)
    flown = [False] * len(backends)

    def done() -> bool:
        if not stop_when_done:
            return False
        for i, b in enumerate(backends):
            flown[i] = flown[i] or b.ap.armed
        return all(f and not b.ap.armed for f, b in zip(flown, backends, strict=True))

    end_us = min(sc.duration_us for sc in scenarios)
    interrupted = False
    t0 = time.perf_counter()
    try:
        for sched, scenario, backend, path in zip(scheds, scenarios, backends, log_paths, strict=True):
            logs.append(_vehicle_tasks(sched, scenario, backend, path))
        for backend in backends:
            backend.start()
        if len(scheds) == 1:
            scheds[0].run_until(end_us, should_stop=done)
        else:
            t_us = 0
            while t_us < end_us and not done():
                t_us = min(end_us, t_us + 20_000)
                for sched in scheds:
                    sched.run_until(t_us)
    except KeyboardInterrupt:
        interrupted = True
    finally:
        wall = time.perf_counter() - t0
        for backend in backends:
            backend.stop()
        for log in logs:
            if log is not None:
                log.close()
        if not quiet:
            sys.stderr.write("\n")
    results = []
    logs += [None] * (len(backends) - len(logs))  # a Ctrl-C while they were being opened
    for backend, monitor, log, path in zip(backends, monitors, logs, log_paths, strict=True):
        summary = {**backend.sim.summary(), **monitor.figures(backend.sim.time_us)}
        results.append(RunResult(summary=summary, wall_s=wall, interrupted=interrupted,
                                 lateness_ms=pacer.lateness_percentiles_ms(),
                                 log_path=None if log is None else Path(path),
                                 log_rows=0 if log is None else log.rows_written))  # fmt: skip
    return results


def serve(args: argparse.Namespace) -> int:
    """``sitl run`` with MAVLink: real time (or ``--speedup N``), live status, until Ctrl-C."""
    from bridges.mavlink.backend import MavlinkAutopilotBackend, autopilot_for, scale_link_timeouts
    from sitl.cli import format_summary, run_json, write_json
    from sitl.simulation import Simulation

    count = getattr(args, "vehicles", 1) or 1
    if not 1 <= count <= 250:
        print(f"sitl: --vehicles {count}: must be 1..250", file=sys.stderr)
        return 2
    base = _scenario(args, SERVE_DURATION_S)
    speed = args.speedup if getattr(args, "speedup", None) else 1.0
    items = _mission_items(args.mission)
    n = args.instance or 0
    scenarios, backends, tlog = [], [], None
    for i in range(count):
        scenario = _vehicle_scenario(base, i)
        sim = Simulation(scenario)
        ap = autopilot_for(sim)
        scale_link_timeouts(ap, speed)
        backend = MavlinkAutopilotBackend(
            ap,
            urls=_urls(args, i),
            sysid=1 + n + i,
            mission_items=items,
            auto_start=bool(items),
            script=None if items else scenario.autopilot,  # e.g. `hold`: take off, hold 5 m
        )
        backend.sim = sim
        if i == 0:
            tlog = _attach_tlog(args, backend)
        elif tlog is not None:
            backend.endpoint.tlog = tlog  # one tlog of every vehicle's frames
        scenarios.append(scenario)
        backends.append(backend)
        print(f"sitl: vehicle sysid {1 + n + i} on {', '.join(backend.endpoint.urls)} at {speed:g}x real "
              "time (Ctrl-C to stop)", file=sys.stderr)  # fmt: skip
    log_paths = [_vehicle_log_path(getattr(args, "log", None), b.endpoint.sysid, count) for b in backends]
    try:
        results = _fly_vehicles(scenarios, backends, speed, bool(getattr(args, "quiet", False)),
                                stop_when_done=False, log_paths=log_paths)  # fmt: skip
    finally:
        _close_tlog(tlog)
    docs = [
        run_json(sc, r, sysid=b.endpoint.sysid, urls=list(b.endpoint.urls))
        for sc, r, b in zip(scenarios, results, backends, strict=True)
    ]
    if getattr(args, "json", None):  # vehicle 1 at the top level; every vehicle under "vehicles"
        write_json(args.json, {**docs[0], "vehicles": docs} if count > 1 else docs[0])
    for sc, r, b in zip(scenarios, results, backends, strict=True):
        if count > 1:
            print(f"vehicle       sysid {b.endpoint.sysid}")
        print(format_summary(sc, r))
    return 130 if results[0].interrupted else 0


def cmd_fly(args: argparse.Namespace) -> int:
    """``sitl fly FILE``: the mission flown headless, as fast as possible, then the flight summary."""
    from bridges.mavlink.backend import MavlinkAutopilotBackend, autopilot_for
    from bridges.mavlink.mission_files import MissionFileError
    from sitl.cli import format_summary, report_requirements, requirement_limits, run_json, write_json
    from sitl.simulation import Simulation

    try:
        items = _mission_items(args.file)
    except MissionFileError as exc:
        print(f"sitl: {exc}", file=sys.stderr)
        return 2
    if not items:
        print(f"sitl: {args.file}: the mission is empty", file=sys.stderr)
        return 2
    scenario = _scenario(args, args.duration or 1800.0)
    sim = Simulation(scenario)
    ap = autopilot_for(sim)
    urls = list(args.mavlink or [])
    backend = MavlinkAutopilotBackend(
        ap, urls=urls or [], mission_items=items, auto_start=True, serve=bool(urls) or bool(args.tlog)
    )
    backend.sim = sim
    tlog = _attach_tlog(args, backend)
    try:
        result = _fly(scenario, backend, None, True, stop_when_done=True, log_path=getattr(args, "log", None))
    finally:
        _close_tlog(tlog)
    if getattr(args, "json", None):
        events = [[t * 1e-6, sev, text] for t, sev, text in backend.events]
        write_json(args.json, run_json(scenario, result, mission=str(args.file), events=events))
    print(format_summary(scenario, result))
    for t_us, _sev, text in backend.events:
        print(f"event         {t_us * 1e-6:8.2f} s  {text}")
    if result.interrupted:
        return 130
    from sitl.requirements import annotate_unmet, standard_requirements

    reqs = standard_requirements(result.summary, **requirement_limits(args))
    reqs = annotate_unmet(reqs, str(result.summary.get("flight_end", "")))
    return report_requirements(args, "fly", scenario, reqs, result.wall_s)


def add_fly_command(sub: Any) -> None:
    fly = sub.add_parser(
        "fly", help="fly a mission file (QGC .plan / QGC WPL 110) headless, print the summary"
    )
    fly.add_argument("file", help="mission file")
    fly.add_argument(
        "--scenario", default="hover", help="bundled scenario or .toml (vehicle starts on the ground)"
    )
    fly.add_argument("--seed", type=int, help="override scenario.seed")
    fly.add_argument("--duration", type=float, help="time limit [s] (default 1800)")
    fly.add_argument("--mavlink", action="append", metavar="URL", default=None, help="also serve on URL")
    fly.add_argument("--tlog", metavar="PATH", help="MAVLink telemetry log of every frame in and out")
    from sitl.cli import add_requirement_arguments, add_scenario_arguments

    fly.add_argument("--log", metavar="PATH", help="columnar log (.csv, or .parquet with pyarrow)")
    fly.add_argument("--json", metavar="PATH", help="write the summary as JSON (flight time, landing SoC)")
    add_scenario_arguments(fly)
    add_requirement_arguments(fly)
    fly.set_defaults(func=cmd_fly)
