"""Hot-loop cost of each telemetry tap: the default hover, 60 s of simulated time, with and without.

Each configuration runs ``--rounds`` times, interleaved (so a busy neighbour on the machine hurts
all alike); the figure is the wall time of the scheduler loop (``RunResult.wall_s``: the hot loop,
without opening and closing the sinks) and its slowdown against the bare run, by median and by
best run. The tlog has no MAVLink link in this loop: its cost is measured per frame. "rerun live"
streams to a rerun gRPC server started in this process (what a viewer connects to), so the
server's work competes for the same cores, as a local viewer would. The load average of the
machine is printed before the first and after the last round (2 cores, shared: read the best
column when the load is high).

    python bench/taps.py [--sim-seconds 60] [--rounds 5]
"""

from __future__ import annotations

import argparse
import statistics
import sys
import tempfile
import time
import uuid
from pathlib import Path

sys.path.insert(0, str(Path(__file__).resolve().parent.parent))

from bench.machine import machine_line  # noqa: E402
from sitl.runner import run_scenario  # noqa: E402
from sitl.scenario import load_scenario  # noqa: E402


def main() -> int:
    parser = argparse.ArgumentParser(description=__doc__.splitlines()[0])
    parser.add_argument("--sim-seconds", type=float, default=60.0)
    parser.add_argument("--rounds", type=int, default=5)
    parser.add_argument("--grpc-port", type=int, default=29_876, help="port of the in-process rerun server")
    args = parser.parse_args()
    import rerun as rr

    from bridges.can import DroneCanNode
    from bridges.logs.tlog import TlogWriter
    from bridges.rerun import RerunRecorder

    sc = load_scenario("hover", {"duration": args.sim_seconds})
    tmp = Path(tempfile.mkdtemp(prefix="taps-"))
    server = rr.RecordingStream("quadsitl-bench-server")
    live_url = rr.serve_grpc(grpc_port=args.grpc_port, server_memory_limit="200MB", recording=server)
    configs = {
        "bare": lambda: {},
        "csv log 50 Hz": lambda: {"log_path": tmp / "log.csv"},
        "parquet log 50 Hz": lambda: {"log_path": tmp / "log.parquet"},
        "rerun file 50 Hz": lambda: {"taps": [RerunRecorder(tmp / "r.rrd")]},
        "rerun live 50 Hz (gRPC, in-process)": lambda: {"taps": [RerunRecorder(live=live_url)]},
        "rerun file 50 Hz, 1 s flushes": lambda: {"taps": [RerunRecorder(tmp / "r2.rrd", flush_every=50)]},
        "dronecan virtual": lambda: {"taps": [DroneCanNode(f"virtual:bench-{uuid.uuid4().hex[:6]}")]},
    }
    try:
        import pyarrow  # noqa: F401
    except ImportError:
        del configs["parquet log 50 Hz"]
    load_before = Path("/proc/loadavg").read_text().split()[:3]
    run_scenario(load_scenario("hover", {"duration": 1.0}), progress=False)  # compile / warm caches
    walls: dict[str, list[float]] = {k: [] for k in configs}
    totals: dict[str, list[float]] = {k: [] for k in configs}
    for _ in range(args.rounds):
        for name, make in configs.items():
            t0 = time.perf_counter()
            res = run_scenario(sc, progress=False, **make())
            totals[name].append(time.perf_counter() - t0)
            walls[name].append(res.wall_s)
    load_after = Path("/proc/loadavg").read_text().split()[:3]
    print(machine_line())
    print(f"default hover, {args.sim_seconds:g} s simulated, {args.rounds} interleaved rounds")
    print(f"load average before {' '.join(load_before)}, after {' '.join(load_after)}")
    print(
        f"{'configuration':<38} {'loop med':>9} {'slowdown':>9} {'loop best':>10} {'slowdown':>9} "
        f"{'total med':>10}"
    )
    base_med, base_min = statistics.median(walls["bare"]), min(walls["bare"])
    for name in configs:
        med, best = statistics.median(walls[name]), min(walls[name])
        print(
            f"{name:<38} {med:8.3f}s {100 * (med / base_med - 1):+8.1f}% {best:9.3f}s "
            f"{100 * (best / base_min - 1):+8.1f}% {statistics.median(totals[name]):9.3f}s"
        )
    frame = bytes(range(40))
    with TlogWriter(tmp / "x.tlog") as tlog:
        n = 20000
        t0 = time.perf_counter()
        for _ in range(n):
            tlog.write(frame)
        per = (time.perf_counter() - t0) / n
    print(
        f"tlog write: {per * 1e6:.2f} us per frame "
        f"(a 250 Hz HIL link in and out: ~{500 * per * 100:.2f} % of a core)"
    )
    return 0


if __name__ == "__main__":
    sys.exit(main())
