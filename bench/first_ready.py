"""Time to ready of a served vehicle: first HEARTBEAT, and the first PARAM_REQUEST_READ answered.

Starts ``python -m sitl run --serve`` on a free UDP port with ``NUMBA_CACHE_DIR`` at a fresh
folder (the first run after install: every kernel compiles), then again on the same folder (a warm
cache), and prints for each: seconds from the start of the process to the first HEARTBEAT, and from
that heartbeat to the PARAM_VALUE answering a PARAM_REQUEST_READ sent right after it (re-sent every
0.1 s). The source tree is the one on PYTHONPATH (or this checkout).

``--phases`` also traces the empty-cache run (``bench/compile_trace/sitecustomize.py``, numba's
compile events in every process it starts) and prints, per process: its CPU time, and each
top-level compile (what the process or thread asked for; the nested callees inside it) with its
start after the launch and its wall time, then the functions compiled in more than one process or
more than once (a wasted compile), and the slowest functions by exclusive compile time.

    python bench/first_ready.py [--tree DIR] [--timeout S] [--phases]
"""

from __future__ import annotations

import argparse
import collections
import glob
import json
import os
import socket
import subprocess
import sys
import tempfile
import time
from pathlib import Path

ROOT = Path(__file__).resolve().parent.parent


def free_port() -> int:
    with socket.socket(socket.AF_INET, socket.SOCK_DGRAM) as s:
        s.bind(("127.0.0.1", 0))
        return s.getsockname()[1]


TRACE_SITE = Path(__file__).resolve().parent / "compile_trace"


def measure(
    tree: Path, cache_dir: Path, timeout_s: float = 120.0, trace_dir: Path | None = None
) -> tuple[float, float, str, float]:
    """(start -> first heartbeat [s], first heartbeat -> PARAM_VALUE [s], stderr's first line,
    the start's wall clock [s since the epoch]). ``trace_dir``: compile traces written there."""
    from pymavlink import mavutil

    port = free_port()
    listener = mavutil.mavlink_connection(f"udpin:127.0.0.1:{port}", source_system=255)
    env = dict(os.environ, NUMBA_CACHE_DIR=str(cache_dir), PYTHONPATH=str(tree))
    if trace_dir is not None:
        env["PYTHONPATH"] = os.pathsep.join((str(TRACE_SITE), str(tree)))
        env["QUADSITL_COMPILE_TRACE"] = str(trace_dir)
    cmd = [sys.executable, "-m", "sitl", "run", "--serve", "--quiet", "--duration", "120",
           "--mavlink", f"udpout://127.0.0.1:{port}"]  # fmt: skip
    t0 = time.perf_counter()
    epoch0 = time.time()
    proc = subprocess.Popen(cmd, cwd=tree, env=env, stdout=subprocess.DEVNULL, stderr=subprocess.PIPE)
    hb_s = answer_s = float("nan")
    try:
        while time.perf_counter() - t0 < timeout_s:
            m = listener.recv_match(type="HEARTBEAT", blocking=True, timeout=0.5)
            if m is not None and m.get_srcSystem() == 1:
                hb_s = time.perf_counter() - t0
                break
        t_hb = time.perf_counter()
        next_send = 0.0
        while time.perf_counter() - t_hb < timeout_s:
            now = time.perf_counter()
            if now >= next_send:
                listener.mav.param_request_read_send(1, 1, b"MIS_TAKEOFF_ALT", -1)
                next_send = now + 0.1
            m = listener.recv_match(type="PARAM_VALUE", blocking=True, timeout=0.05)
            if m is not None:
                answer_s = time.perf_counter() - t_hb
                break
    finally:
        proc.send_signal(2)
        try:
            _, err = proc.communicate(timeout=30)
        except subprocess.TimeoutExpired:
            proc.kill()
            _, err = proc.communicate()
        listener.close()
    first = next((ln for ln in err.decode(errors="replace").splitlines() if "compil" in ln.lower()), "")
    return hb_s, answer_s, first, epoch0


def print_phases(trace_dir: Path, epoch0: float, hb_s: float) -> None:
    """The per-process breakdown of a traced run (see the module docstring)."""
    traces = sorted((json.loads(Path(f).read_text()) for f in glob.glob(str(trace_dir / "trace-*.json"))),
                    key=lambda t: t["start"])  # fmt: skip
    print(f"  phases (s after the launch; first heartbeat at {hb_s:.2f}):")
    where = collections.defaultdict(list)
    for t in traces:
        role = "sitl" if "sitl" in " ".join(t["argv"]) else "helper"
        recs = t["compiles"]
        print(f"  {role} pid {t['pid']}: {t['start'] - epoch0:6.2f} .. {t['end'] - epoch0:6.2f}, "
              f"cpu {t['cpu_s']:.1f} s, {len(recs)} compiles")  # fmt: skip
        for r in sorted((r for r in recs if r["depth"] == 0), key=lambda r: r["t0"]):
            print(f"    {r['t0'] - epoch0:6.2f} +{r['dur']:6.2f} s  {r['name']}  [{r['thread']}]")
        for r in recs:
            where[(r["name"], r["args"])].append(t["pid"])
    twice = [(name, len(pids)) for (name, _args), pids in where.items() if len(pids) > 1]
    names = collections.Counter(name for name, _args in where if not name.startswith("numba."))
    again = [n for n, k in names.items() if k > 1]
    print(f"  compiled in two processes: {', '.join(n for n, _ in twice) or 'none'}")
    print(f"  compiled for two signatures: {', '.join(again) or 'none'}")
    excl = collections.Counter()
    for t in traces:
        for r in t["compiles"]:
            excl[r["name"]] += r["excl"]
    slowest = ", ".join(f"{n.rsplit('.', 1)[-1]} {v:.1f}" for n, v in excl.most_common(8))
    print(f"  slowest (exclusive s): {slowest}")


def main() -> None:
    ap = argparse.ArgumentParser(description=__doc__.splitlines()[0])
    ap.add_argument("--tree", default=os.environ.get("PYTHONPATH", str(ROOT)).split(os.pathsep)[0])
    ap.add_argument("--timeout", type=float, default=120.0, help="[s] to wait for each (a loaded machine)")
    ap.add_argument("--phases", action="store_true", help="trace the empty-cache run's compiles")
    args = ap.parse_args()
    tree = Path(args.tree).resolve()
    with tempfile.TemporaryDirectory(prefix="numba-cache-") as cache, \
            tempfile.TemporaryDirectory(prefix="compile-trace-") as trace:  # fmt: skip
        for label in ("empty cache", "warm cache"):
            traced = Path(trace) if args.phases and label == "empty cache" else None
            hb, answer, notice, epoch0 = measure(tree, Path(cache), args.timeout, traced)
            print(f"{label:<12} first heartbeat {hb:6.2f} s after start; PARAM_VALUE {answer:6.2f} s after it"
                  + (f"   ({notice.strip()})" if notice else ""))  # fmt: skip
            if traced is not None:
                print_phases(traced, epoch0, hb)
    print(f"tree {tree}; load average {os.getloadavg()[0]:.2f}")


if __name__ == "__main__":
    main()
