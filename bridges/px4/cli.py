"""The ``sitl run --autopilot px4`` options (kept here so ``sitl/cli.py`` only wires them in).

Importing this module is cheap (no pymavlink); :func:`backend_from_args` imports the backend.
"""

from __future__ import annotations

import argparse
import math
from typing import Any

# `sitl run --autopilot px4` without --duration runs until Ctrl-C (the scenario's longest duration)
PX4_RUN_DURATION_S = 86400.0


def speed_factor_arg(text: str) -> float:
    """``--speed-factor`` value: a finite number > 0 (argparse reports anything else, exit 2)."""
    try:
        value = float(text)
    except ValueError:
        raise argparse.ArgumentTypeError(f"must be a number > 0, got {text!r}") from None
    if not (math.isfinite(value) and value > 0.0):
        raise argparse.ArgumentTypeError(f"must be a finite number > 0, got {text!r}")
    return value


def add_px4_arguments(run: argparse.ArgumentParser) -> None:
    """Add the PX4 backend's options to the ``run`` sub-command."""
    g = run.add_argument_group("PX4 SITL (--autopilot px4)")
    if "--instance" not in run._option_string_actions:  # the MAVLink endpoint may define it (same meaning)
        g.add_argument(
            "--instance",
            type=int,
            default=0,
            metavar="N",
            help="vehicle instance N (PX4's -i N: TCP 4560+N, payload UDP 14030+N -> 14280+N, sysid 1+N)",
        )
    g.add_argument("--px4-host", default="127.0.0.1", metavar="ADDR", help="TCP bind address (127.0.0.1)")
    g.add_argument(
        "--px4-sensor-rate", type=int, default=250, metavar="HZ", help="HIL_SENSOR rate = step (250)"
    )
    g.add_argument(
        "--speed-factor",
        type=speed_factor_arg,
        metavar="F",
        help="pace the lockstep at F x real time (default 1, as Gazebo; start PX4 with the "
        "PX4_SIM_SPEED_FACTOR=F the simulator prints)",
    )
    g.add_argument(
        "--px4-battery",
        action=argparse.BooleanOptionalAction,
        default=True,
        help="send the simulated pack's BATTERY_STATUS to PX4's onboard payload link (UDP 14030+N -> "
        "14280+N, compid 180) and set the PX4 parameters that needs over it (default: on)",
    )
    g.add_argument("--px4-sysid", type=int, metavar="ID", help="PX4's MAV_SYS_ID (default 1+N)")


def backend_from_args(args: argparse.Namespace, scenario: Any) -> Any:
    """The :class:`~bridges.px4.Px4Backend` the options describe.

    Lockstep pacing: ``--speed-factor``, else ``--realtime`` / ``--speedup N``, else the scenario's
    [clock] when it is paced, else real time (PX4's link timeouts run in wall time, so an unpaced
    lockstep makes its links flap). The runner's own pacer must then be off (the backend paces,
    free-run included). With ``--vehicles N`` the run composes one backend per vehicle with
    ``instance`` + i (``bin/px4 -i instance+i``: TCP 4560+instance+i, its own payload link, sysid).
    """
    from bridges.px4.backend import Px4Backend, Px4Config
    from sitl.clock import speed_factor

    speed = args.speed_factor
    if speed is None and getattr(args, "realtime", False):
        speed = 1.0
    if speed is None and getattr(args, "speedup", None) is not None:
        speed = args.speedup
    if speed is None:
        speed = speed_factor(scenario.clock.mode, scenario.clock.speedup)
    if speed is None:
        speed = 1.0
    return Px4Backend(
        Px4Config(
            instance=args.instance or 0,
            host=args.px4_host,
            sensor_rate_hz=args.px4_sensor_rate,
            speed_factor=speed,
            battery=args.px4_battery,
            px4_sysid=args.px4_sysid,
        )
    )
