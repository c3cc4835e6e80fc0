"""``sitl run --mavlink/--mission/--instance/--serve`` and ``sitl fly FILE`` (issue 4 item 9).

``sitl run --serve`` (implied by ``--mavlink`` or ``--mission``) serves the vehicle
over MAVLink in real time (``--speedup N`` for N x) with a live one-line status on stderr (mode,
armed, altitude, battery V/A/%) until Ctrl-C or the scenario duration (default one hour).
``--mission FILE`` (QGC ``.plan`` or ``QGC WPL 110``) is loaded and flown on its own (arm when
armable, start the mission). ``--instance N`` shifts the default ports by N (14540+N; QGC's 14550
stays, each vehicle sends from its own port) and the sysid to 1+N.
``sitl fly FILE`` flies a mission file headless, as fast as possible, and prints the flight summary.
"""

from __future__ import annotations

import argparse
import sys
import time
from typing import Any

SERVE_DURATION_S = 3600.0
STATUS_RATE_HZ = 2


def add_run_arguments(run: argparse.ArgumentParser) -> None:
    g = run.add_argument_group("MAVLink (embedded autopilot served to MAVSDK / QGroundControl / MAVProxy)")
    g.add_argument("--serve", action="store_true", help="serve the vehicle over MAVLink (real time)")
    g.add_argument("--mavlink", action="append", metavar="URL", default=None,
                   help="link URL (repeatable): udpout://host:port, udpin://host:port, tcpin://host:port "
                        "(default udpout://127.0.0.1:14540 and :14550)")  # fmt: skip
    g.add_argument("--mission", metavar="FILE", help="fly this QGC .plan / QGC WPL 110 mission on its own")
    if "--instance" not in run._option_string_actions:  # the PX4 backend may already define it (same meaning)
        g.add_argument("--instance", type=int, default=0, metavar="N", help="vehicle N: ports +N, sysid 1+N")


def wants_serve(args: argparse.Namespace) -> bool:
    if getattr(args, "autopilot", "embedded") != "embedded":
        return False
    return bool(
        getattr(args, "serve", False) or getattr(args, "mavlink", None) or getattr(args, "mission", None)
    )


def _urls(args: argparse.Namespace) -> list[str]:
    from bridges.mavlink.links import DEFAULT_URLS, parse_url

    n = args.instance or 0
    if args.mavlink:
        return [str(parse_url(u)) for u in args.mavlink]
    return [str(parse_url(DEFAULT_URLS[0]).shifted(n)), DEFAULT_URLS[1]]


def _mission_items(path: str | None) -> list[Any]:
    if not path:
        return []
    from bridges.mavlink.mission_files import load_mission
    from sitl.autopilot.types import MissionItem

    return [MissionItem(**f) for f in load_mission(path)]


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

    overrides: dict[str, Any] = {}
    if getattr(args, "seed", None) is not None:
        overrides["scenario.seed"] = args.seed
    name = getattr(args, "scenario", None) or "hover"
    return ground_scenario(name, getattr(args, "duration", None) or duration_s, overrides)


def _fly(scenario: Any, backend: Any, speed: float | None, quiet: bool, stop_when_done: bool) -> Any:
    from sitl.clock import Pacer
    from sitl.runner import RunResult, backend_task
    from sitl.scheduler import Scheduler

    sim = backend.sim
    sched = Scheduler(sim)
    sched.every(backend.rate_hz, backend_task(backend, sim), "mavlink autopilot")
    sched.every(50, lambda _t: sim.update_wind(1.0 / 50), "wind")
    pacer = Pacer(speed)
    if speed is not None:
        sched.every(250, pacer.wait, "pacer")
    if not quiet:

        def show(_t: int) -> None:
            sys.stderr.write("\r" + status_line(backend.ap, sim) + " ")
            sys.stderr.flush()

        sched.every(STATUS_RATE_HZ, show, "status")
    state = {"flown": False}

    def done() -> bool:
        if not stop_when_done:
            return False
        ap = backend.ap
        state["flown"] = state["flown"] or ap.armed
        return state["flown"] and not ap.armed

    interrupted = False
    t0 = time.perf_counter()
    backend.start()
    try:
        sched.run_until(scenario.duration_us, should_stop=done)
    except KeyboardInterrupt:
        interrupted = True
    finally:
        wall = time.perf_counter() - t0
        backend.stop()
        if not quiet:
            sys.stderr.write("\n")
    return RunResult(summary=sim.summary(), wall_s=wall, interrupted=interrupted,
                     lateness_ms=pacer.lateness_percentiles_ms())  # fmt: skip


def serve(args: argparse.Namespace) -> int:
    """``sitl run`` with MAVLink: real time (or ``--speedup N``), live status, until Ctrl-C."""
    from bridges.mavlink.backend import MavlinkAutopilotBackend, autopilot_for, scale_link_timeouts
    from sitl.cli import format_summary
    from sitl.simulation import Simulation

    scenario = _scenario(args, SERVE_DURATION_S)
    sim = Simulation(scenario)
    ap = autopilot_for(sim)
    speed = args.speedup if getattr(args, "speedup", None) else 1.0
    scale_link_timeouts(ap, speed)
    items = _mission_items(args.mission)
    n = args.instance or 0
    backend = MavlinkAutopilotBackend(
        ap, urls=_urls(args), sysid=1 + n, mission_items=items, auto_start=bool(items)
    )
    backend.sim = sim
    print(f"sitl: vehicle sysid {1 + n} on {', '.join(backend.endpoint.urls)} at {speed:g}x real time "
          "(Ctrl-C to stop)", file=sys.stderr)  # fmt: skip
    result = _fly(scenario, backend, speed, bool(getattr(args, "quiet", False)), stop_when_done=False)
    print(format_summary(scenario, result))
    return 130 if result.interrupted else 0


def cmd_fly(args: argparse.Namespace) -> int:
    """``sitl fly FILE``: the mission flown headless, as fast as possible, then the flight summary."""
    from bridges.mavlink.backend import MavlinkAutopilotBackend, autopilot_for
    from bridges.mavlink.mission_files import MissionFileError
    from sitl.cli import format_summary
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
        ap, urls=urls or [], mission_items=items, auto_start=True, serve=bool(urls)
    )
    backend.sim = sim
    result = _fly(scenario, backend, None, True, stop_when_done=True)
    print(format_summary(scenario, result))
    for t_us, _sev, text in backend.events:
        print(f"event         {t_us * 1e-6:8.2f} s  {text}")
    return 130 if result.interrupted else 0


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
    fly.set_defaults(func=cmd_fly)
