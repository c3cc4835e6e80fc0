"""Flood a served vehicle at x1 from another process and measure what the flood costs it (issue 11).

``python bench/flood.py --rate 50000 --seconds 20 --kind all`` serves the vehicle in this process
(udpin on a free loopback port, real time x1, on the ground or ``--flying`` at 10 m), starts a
flooder *process* sending ``--rate`` datagrams/s of one kind (``heartbeat``, ``param_list``,
``mission_list``, ``command``, ``garbage``, or ``all`` mixed) from ``--sockets`` source ports,
and a probe peer in this process asking PARAM_REQUEST_READ every 0.25 s. It prints, before and
during the flood: the pacer's step lateness p50/p99/max [ms], the probe's answer time p50/p99/max
[ms] and misses (no answer within 0.5 s), the sim time advanced per wall second, the process RSS
[MB], and the endpoint's flood counters.
"""

from __future__ import annotations

import argparse
import math
import multiprocessing as mp
import os
import socket
import sys
import time
from pathlib import Path
from typing import Any

import numpy as np

if __package__ in (None, ""):
    sys.path.insert(0, str(Path(__file__).resolve().parents[1]))

from pymavlink.dialects.v20 import common as mavlink2  # noqa: E402

from bench.fuzz import Probe, _fly_to_hold, _rss_mb  # noqa: E402

KINDS = ("heartbeat", "param_list", "mission_list", "command", "garbage")


def _frames(kind: str) -> list[bytes]:
    link = mavlink2.MAVLink(None, srcSystem=245, srcComponent=190)
    msgs = {
        "heartbeat": [mavlink2.MAVLink_heartbeat_message(6, 8, 0, 0, 0, 3)],
        "param_list": [mavlink2.MAVLink_param_request_list_message(1, 1)],
        "mission_list": [mavlink2.MAVLink_mission_request_list_message(1, 1, 0)],
        "command": [mavlink2.MAVLink_command_long_message(1, 1, 512, 0, 148, 0, 0, 0, 0, 0, 0)],
    }
    if kind == "garbage":
        return [bytes(range(256))[:120], b"\xfd" + b"\xff" * 60]
    if kind == "all":
        return [f for k in KINDS for f in _frames(k)]
    return [m.pack(link) for m in msgs[kind]]


def flooder(port: int, kind: str, rate: float, seconds: float, sockets: int, counter: Any) -> None:
    """Child process: ``rate`` datagrams/s for ``seconds`` (paced in 1 ms slices). Niced: a flood
    comes from another machine; here it must not take the vehicle's core (2-core CI boxes)."""
    os.nice(19)
    frames = _frames(kind)
    socks = [socket.socket(socket.AF_INET, socket.SOCK_DGRAM) for _ in range(sockets)]
    for s in socks:
        s.setblocking(False)
    dest = ("127.0.0.1", port)
    t0 = time.perf_counter()
    n = 0
    nf, ns = len(frames), len(socks)
    while True:
        el = time.perf_counter() - t0
        if el >= seconds:
            break
        due = int(el * rate)
        while n < due:
            try:
                socks[n % ns].sendto(frames[n % nf], dest)
            except OSError:
                pass
            n += 1
        time.sleep(0.0005)
    counter.value = n


def _window(v: Any, probe: Probe, seconds: float) -> dict[str, Any]:
    hist = v.pacer.lateness
    c0 = hist.counts.copy()
    p0 = len(probe.latencies)
    miss0 = probe.unanswered
    retried0 = probe.first_try_misses
    sim0, t0 = v.sim.time_us, time.monotonic()
    rss = [_rss_mb()]
    end = t0 + seconds
    while time.monotonic() < end:
        time.sleep(min(1.0, end - time.monotonic()))
        rss.append(_rss_mb())
    wall = time.monotonic() - t0
    late = hist.percentiles_ms(hist.counts - c0)
    lat = np.asarray(probe.latencies[p0:]) * 1e3

    def pct(a: np.ndarray, q: float) -> float:
        return round(float(np.percentile(a, q)), 2) if len(a) else float("nan")

    return {
        "lateness_p50_ms": round(late.get("p50", math.nan), 2),
        "lateness_p99_ms": round(late.get("p99", math.nan), 2),
        "lateness_max_ms": round(late.get("max", math.nan), 2),
        "probe_p50_ms": pct(lat, 50), "probe_p99_ms": pct(lat, 99),
        "probe_max_ms": round(float(lat.max()), 1) if len(lat) else float("nan"),
        "probes": len(lat), "probes_over_0.5s": probe.unanswered - miss0,
        "probes_retried": probe.first_try_misses - retried0,
        "sim_s_per_wall_s": round((v.sim.time_us - sim0) * 1e-6 / wall, 3),
        "rss_mb_first_last_max": (round(rss[0], 1), round(rss[-1], 1), round(max(rss), 1)),
    }  # fmt: skip


def main(argv: list[str] | None = None) -> int:
    from sitl.run_loop import ServedVehicle, ground_scenario

    ap = argparse.ArgumentParser(description=__doc__.split("\n", 1)[0])
    ap.add_argument("--rate", type=float, default=50_000.0, help="datagrams/s")
    ap.add_argument("--seconds", type=float, default=20.0)
    ap.add_argument("--kind", choices=(*KINDS, "all"), default="all")
    ap.add_argument("--sockets", type=int, default=1, help="flooder source ports (peers)")
    ap.add_argument("--flying", action="store_true", help="hold at 10 m during the flood")
    ap.add_argument("--baseline", type=float, default=10.0, help="[s] measured before the flood")
    args = ap.parse_args(argv)
    with socket.socket(socket.AF_INET, socket.SOCK_DGRAM) as s:
        s.bind(("127.0.0.1", 0))
        port = s.getsockname()[1]
    print(f"flood: {args.rate:g}/s of {args.kind} for {args.seconds:g} s from {args.sockets} port(s), "
          f"x1, load {os.getloadavg()[0]:.1f}", flush=True)  # fmt: skip
    scenario = ground_scenario(duration_s=3600.0)
    with ServedVehicle([f"udpin://127.0.0.1:{port}"], speedup=1.0, scenario=scenario) as v:
        probe = Probe(port, 0.5)
        probe.send(mavlink2.MAVLink_heartbeat_message(6, 8, 0, 0, 0, 3))
        if not probe.ready():
            raise SystemExit("flood: the vehicle never answered")
        if args.flying:
            _fly_to_hold(v, probe, 10.0)
        probe.start()
        time.sleep(2.0)
        base = _window(v, probe, args.baseline)
        print("before:", base, flush=True)
        counter = mp.get_context("spawn").Value("q", 0)
        child = mp.get_context("spawn").Process(
            target=flooder, args=(port, args.kind, args.rate, args.seconds, args.sockets, counter)
        )
        child.start()
        time.sleep(0.5)
        during = _window(v, probe, args.seconds - 1.0)
        child.join()
        print("during:", during, flush=True)
        st = v.endpoint.stats
        sent = counter.value
        print(f"flooder sent {sent} datagrams ({sent / args.seconds:.0f}/s); endpoint: rx_messages "
              f"{st.rx_messages}, flood dropped {st.rx_flood_dropped}, bad frames {st.rx_bad_frames}, "
              f"handler errors {st.handler_errors}", flush=True)  # fmt: skip
        time.sleep(3.0)
        after = _window(v, probe, 5.0)
        print("after: ", after, flush=True)
        probe.stop.set()
        alt = -float(v.sim.truth().position_ned_m[2])
        print(f"altitude at the end {alt:.2f} m; vehicle thread alive {v._thread.is_alive()}")
    return 0


if __name__ == "__main__":
    raise SystemExit(main())
