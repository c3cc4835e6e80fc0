"""RSS over time of a long run: ``python bench/soak.py --every 10 -- sitl run hover --duration 36000 ...``.

Starts the command (``sitl ...`` runs ``python -m sitl ...`` with this interpreter), samples the
resident set size of its process every ``--every`` seconds of wall time from ``/proc/PID/status``,
and prints one line per sample (wall s, RSS MB) and at the end the first/last/max and the slope of
a least-squares line through the samples after ``--settle`` seconds (MB per hour of wall time).
``--client PORT`` also runs a pymavlink ground station on udpout 127.0.0.1:PORT for a served run
(heartbeat 1 Hz, a parameter read every second, the mission list every 10 s), so the soak exercises
the endpoint. ``--wall S`` stops the run with SIGINT after S seconds.
"""

from __future__ import annotations

import argparse
import os
import signal
import subprocess
import sys
import threading
import time


def rss_mb(pid: int) -> float:
    with open(f"/proc/{pid}/status") as f:
        for line in f:
            if line.startswith("VmRSS:"):
                return int(line.split()[1]) / 1024.0
    return float("nan")


def client(port: int, stop: threading.Event) -> None:
    from pymavlink import mavutil

    os.environ.setdefault("MAVLINK20", "1")
    m = mavutil.mavlink_connection(f"udpout:127.0.0.1:{port}", source_system=245, source_component=190)
    k = 0
    while not stop.is_set():
        m.mav.heartbeat_send(6, 8, 0, 0, 0)
        m.mav.param_request_read_send(1, 1, b"MIS_TAKEOFF_ALT", -1)
        if k % 10 == 0:
            m.mav.mission_request_list_send(1, 1, 0)
        k += 1
        end = time.monotonic() + 1.0
        while time.monotonic() < end:
            m.recv_match(blocking=True, timeout=0.1)
    m.close()


def main(argv: list[str] | None = None) -> int:
    ap = argparse.ArgumentParser(description=__doc__.split("\n", 1)[0])
    ap.add_argument("--every", type=float, default=10.0, help="[s] between samples")
    ap.add_argument("--settle", type=float, default=30.0, help="[s] left out of the slope (start-up)")
    ap.add_argument("--wall", type=float, default=0.0, help="[s] stop with SIGINT after this (0: never)")
    ap.add_argument("--client", type=int, default=0, metavar="PORT")
    ap.add_argument("cmd", nargs=argparse.REMAINDER)
    args = ap.parse_args(argv)
    cmd = [c for c in args.cmd if c != "--"]
    if cmd and cmd[0] == "sitl":
        cmd = [sys.executable, "-m", "sitl", *cmd[1:]]
    proc = subprocess.Popen(cmd, stdout=subprocess.DEVNULL, stderr=subprocess.PIPE)
    stop = threading.Event()
    if args.client:
        threading.Thread(target=client, args=(args.client, stop), daemon=True).start()
    t0 = time.monotonic()
    samples: list[tuple[float, float]] = []
    try:
        while proc.poll() is None:
            t = time.monotonic() - t0
            try:
                r = rss_mb(proc.pid)
            except OSError:
                break
            samples.append((t, r))
            print(f"{t:8.0f} s  {r:7.1f} MB", flush=True)
            if args.wall and t >= args.wall:
                proc.send_signal(signal.SIGINT)
                break
            time.sleep(args.every)
    finally:
        stop.set()
        try:
            _, err = proc.communicate(timeout=600)
        except subprocess.TimeoutExpired:
            proc.kill()
            err = b""
    late = [(t, r) for t, r in samples if t >= args.settle]
    if len(late) >= 2:
        n = len(late)
        mt = sum(t for t, _ in late) / n
        mr = sum(r for _, r in late) / n
        slope = sum((t - mt) * (r - mr) for t, r in late) / sum((t - mt) ** 2 for t, _ in late)
        rs = [r for _, r in samples]
        print(f"rss first {rs[0]:.1f} MB, last {rs[-1]:.1f} MB, max {max(rs):.1f} MB; "
              f"slope after {args.settle:g} s: {slope * 3600:+.2f} MB/h; exit {proc.returncode}")  # fmt: skip
    tail = err.decode(errors="replace").strip().splitlines()[-3:] if err else []
    for line in tail:
        print("stderr:", line)
    return 0


if __name__ == "__main__":
    raise SystemExit(main())
