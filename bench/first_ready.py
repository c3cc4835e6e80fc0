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

``--answer-window S`` keeps asking after the first answer, for S seconds (the compiled fast path
compiles in the background meanwhile on an empty cache): a PARAM_REQUEST_READ by index every 0.1 s,
and prints how long the answers took (p50, p99, max, and how many took over 2 s or never came).

    python bench/first_ready.py [--tree DIR] [--timeout S] [--phases] [--answer-window S]
"""

from __future__ import annotations

import argparse
import collections
import glob
import json
import math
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


def answer_times(listener, window_s: float, param_count: int) -> list[float]:
    """Answer time [s] of each PARAM_REQUEST_READ sent by index every 0.1 s for ``window_s``
    (inf: no answer within 5 s of the window's end). The index walks through the ``param_count``
    parameters, so an answer names its request (an index comes round again only after
    ``param_count`` / 10 s)."""
    sent: list[float] = []
    answered: dict[int, float] = {}
    t0 = time.perf_counter()
    next_send = 0.0
    while time.perf_counter() - t0 < window_s + 5.0:
        now = time.perf_counter()
        if now >= next_send and now - t0 < window_s:
            listener.mav.param_request_read_send(1, 1, b"", len(sent) % param_count)
            sent.append(now)
            next_send = now + 0.1
        m = listener.recv_match(type="PARAM_VALUE", blocking=True, timeout=0.02)
        if m is not None:
            latest = max(k for k in range(len(sent)) if k % param_count == m.param_index % param_count)
            answered.setdefault(latest, time.perf_counter() - sent[latest])
        if len(answered) == len(sent) and now - t0 >= window_s:
            break
    return [answered.get(k, float("inf")) for k in range(len(sent))]


def measure(
    tree: Path,
    cache_dir: Path,
    timeout_s: float = 120.0,
    trace_dir: Path | None = None,
    window_s: float = 0.0,
) -> tuple[float, float, str, float, list[float]]:
    """(start -> first heartbeat [s], first heartbeat -> PARAM_VALUE [s], stderr's first line,
    the start's wall clock [s since the epoch], the answer times of ``answer_times`` over
    ``window_s`` after the first answer). ``trace_dir``: compile traces written there."""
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
    answers: list[float] = []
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
        if window_s > 0 and m is not None:
            answers = answer_times(listener, window_s, m.param_count)
    finally:
        proc.send_signal(2)
        try:
            _, err = proc.communicate(timeout=30)
        except subprocess.TimeoutExpired:
            proc.kill()
            _, err = proc.communicate()
        listener.close()
    first = next((ln for ln in err.decode(errors="replace").splitlines() if "compil" in ln.lower()), "")
    return hb_s, answer_s, first, epoch0, answers


def print_answers(answers: list[float], window_s: float) -> None:
    """The answer-time figures of ``--answer-window``."""
    ms = sorted(a * 1e3 for a in answers)
    if not ms:
        print(f"  answers over the next {window_s:.0f} s: none asked")
        return
    p = lambda q: ms[min(len(ms) - 1, int(q * len(ms)))]  # noqa: E731
    late = sum(1 for a in answers if a > 2.0)
    lost = sum(1 for a in answers if a == float("inf"))
    print(f"  answers over the next {window_s:.0f} s: {len(ms)} asked, p50 {p(0.5):.1f} ms,"
          f" p99 {p(0.99):.1f} ms, max {ms[-1]:.1f} ms; over 2 s: {late}, never: {lost}")  # fmt: skip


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
    ap.add_argument("--answer-window", type=float, default=0.0, metavar="S",
                    help="[s] keep asking after the first answer and time every answer")  # fmt: skip
    args = ap.parse_args()
    for name, value, low, high in (("--timeout", args.timeout, 1.0, 3600.0),
                                   ("--answer-window", args.answer_window, 0.0, 3600.0)):  # fmt: skip
        if not (math.isfinite(value) and low <= value <= high):
            ap.error(f"{name} must be a number of seconds in [{low:g}, {high:g}], not {value}")
    tree = Path(args.tree).resolve()
    with tempfile.TemporaryDirectory(prefix="numba-cache-") as cache, \
            tempfile.TemporaryDirectory(prefix="compile-trace-") as trace:  # fmt: skip
        for label in ("empty cache", "warm cache"):
            traced = Path(trace) if args.phases and label == "empty cache" else None
            hb, answer, notice, epoch0, answers = measure(
                tree, Path(cache), args.timeout, traced, args.answer_window
            )
            print(f"{label:<12} first heartbeat {hb:6.2f} s after start; PARAM_VALUE {answer:6.2f} s after it"
                  + (f"   ({notice.strip()})" if notice else ""))  # fmt: skip
            if args.answer_window > 0:
                print_answers(answers, args.answer_window)
            if traced is not None:
                print_phases(traced, epoch0, hb)
    print(f"tree {tree}; load average {os.getloadavg()[0]:.2f}")


if __name__ == "__main__":
    main()
