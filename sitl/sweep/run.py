"""Running a sweep on Dask (``dask.distributed``): a local cluster, or an existing one.

``run_sweep(spec)`` expands the cases, skips those already in the output folder's journal, and
sends the rest to Dask workers: by default a :class:`distributed.LocalCluster` of one
single-threaded worker process per core on 127.0.0.1; with ``scheduler="tcp://HOST:8786"`` the
cluster that scheduler runs (workers started with ``dask worker tcp://HOST:8786`` on any machine
with quadsitl installed). The base scenario and airframe texts go to every worker once
(``Client.scatter(broadcast=True)``); a task carries only its case's values (~100 bytes) and
returns one row (~1 kB). Every worker flies a short warm-up flight first, so it loads the compiled
kernels once and reuses them for all its cases (numba's on-disk cache makes that a load, not a
compile, after the first run on a machine).

A case that raises is a row with ``status = "error"`` and the error's last line; the sweep goes
on. Ctrl-C cancels what is in flight, writes the table of what is done and re-raises; running the
same sweep again resumes it.
"""

from __future__ import annotations

import os
import socket
import sys
import time
import traceback
from collections.abc import Mapping, Sequence
from dataclasses import dataclass
from pathlib import Path
from typing import Any, TextIO

from sitl.sweep.cases import Case, CaseFiles, build_cases, case_files, case_scenario
from sitl.sweep.spec import SweepSpec
from sitl.sweep.store import SweepStore

WARM_UP_S = 3.0  # [s] simulated: takeoff starts at 1 s, so every compiled path (control too) runs


def _error_line(exc: BaseException) -> str:
    text = " ".join(str(exc).split()) or "(no message)"
    return f"{type(exc).__name__}: {text}"[:500]


def _worker_name() -> str:
    return f"{socket.gethostname()}:{os.getpid()}"


def run_case(files: CaseFiles, index: int, case_id: str, values: Mapping[str, Any]) -> dict[str, Any]:
    """Fly one case on this process; its journal row (never raises for a failing case)."""
    from sitl.endurance import run_endurance

    t0, c0 = time.perf_counter(), time.process_time()
    row: dict[str, Any] = {"case_id": case_id, "case_index": index, "worker": _worker_name()}
    try:
        result = run_endurance(case_scenario(files, values))
    except Exception as exc:  # a failing case is a result: recorded, and the sweep goes on
        row.update(status="error", error=_error_line(exc), wall_s=time.perf_counter() - t0)
        row["traceback_tail"] = traceback.format_exc().strip().splitlines()[-3:]
        return row
    d = result.to_dict()
    d.pop("events", None)
    for name, t in d.pop("threshold_times_s", {}).items():
        d[f"threshold_{name}_s"] = t
    d["flight_time_min"] = None if d.get("flight_time_s") is None else d["flight_time_s"] / 60.0
    d["n_events"] = len(result.events)
    row.update(d)
    wall = time.perf_counter() - t0
    row.update(
        status="ok", error=None, wall_s=wall, cpu_s=time.process_time() - c0, flight_wall_s=result.wall_s
    )
    row["real_time_factor"] = result.sim_time_s / result.wall_s if result.wall_s > 0 else None
    return row


def warm_up() -> float:
    """Load (or compile) every kernel an endurance flight uses, on this process; returns seconds."""
    from sitl.endurance import run_endurance
    from sitl.scenario import load_scenario

    t0 = time.perf_counter()
    run_endurance(load_scenario("endurance", {"duration": WARM_UP_S}))
    return time.perf_counter() - t0


class Progress:
    """One status line: cases done of the total, failures, cases per second and the ETA."""

    def __init__(self, total: int, already: int, stream: TextIO | None, min_interval_s: float = 0.5) -> None:
        self.total, self.already, self.stream = total, already, stream
        self.done = 0
        self.failed = 0
        self.t0 = time.perf_counter()
        self._last = 0.0
        self.min_interval_s = min_interval_s
        self.tty = bool(stream is not None and getattr(stream, "isatty", lambda: False)())

    def line(self) -> str:
        """The status line now."""
        n = self.already + self.done
        elapsed = time.perf_counter() - self.t0
        rate = self.done / elapsed if elapsed > 0 and self.done else 0.0
        left = self.total - n
        eta = "--:--" if rate == 0 else _hms(left / rate)
        width = 24
        fill = int(width * n / self.total) if self.total else width
        bar = "#" * fill + "." * (width - fill)
        return (
            f"sweep [{bar}] {n}/{self.total} cases  {self.failed} failed  "
            f"{rate:.2f} cases/s  ETA {eta}" + (f"  ({self.already} from before)" if self.already else "")
        )

    def update(self, failed: bool) -> None:
        """Count one finished case and redraw (a TTY: in place; otherwise a line now and then)."""
        self.done += 1
        self.failed += int(failed)
        if self.stream is None:
            return
        now = time.perf_counter()
        last = self.already + self.done == self.total
        if self.tty:
            if now - self._last >= 0.1 or last:
                self.stream.write("\r" + self.line())
                self.stream.flush()
                self._last = now
        elif now - self._last >= self.min_interval_s * 20 or last:
            self.stream.write(self.line() + "\n")
            self.stream.flush()
            self._last = now

    def finish(self) -> None:
        """End the status line."""
        if self.stream is not None and self.tty:
            self.stream.write("\n")
            self.stream.flush()


def _hms(seconds: float) -> str:
    s = int(round(seconds))
    return f"{s // 3600}:{s % 3600 // 60:02d}:{s % 60:02d}"


@dataclass
class SweepResult:
    """What a sweep run did: cases in the sweep, run now, skipped (done before), failed now."""

    total: int
    ran: int
    skipped: int
    failed: int
    table_path: Path
    rows: list[dict[str, Any]]
    workers: int
    wall_s: float
    warm_up_s: float


def start_client(scheduler: str | None, workers: int | None) -> tuple[Any, int]:
    """A Dask client: to ``scheduler`` if given, else to a new local cluster of ``workers`` processes."""
    import dask
    from distributed import Client, LocalCluster

    # no dashboard (bokeh is not a dependency) and quiet logs: the progress line is the interface
    dask.config.set({"distributed.admin.system-monitor.gil.enabled": False, "logging.distributed": "error"})
    if scheduler:
        client = Client(scheduler, timeout="20s")
        n = len(client.scheduler_info(n_workers=-1).get("workers", {}))
        return client, n
    n = workers or os.cpu_count() or 1
    cluster = LocalCluster(
        n_workers=n,
        threads_per_worker=1,  # one flight per process: numba kernels and the GIL do not share a core
        processes=True,
        host="127.0.0.1",
        dashboard_address="127.0.0.1:0",  # its HTTP server (metrics) on a free local port, never 8787
        silence_logs=40,
    )
    return Client(cluster), n


def run_sweep(
    spec: SweepSpec,
    *,
    scheduler: str | None = None,
    workers: int | None = None,
    retry_failed: bool = False,
    progress: TextIO | None = sys.stderr,
    cases: Sequence[Case] | None = None,
) -> SweepResult:
    """Run every case of ``spec`` not already done; write the table (see the module docstring)."""
    from distributed import as_completed

    t0 = time.perf_counter()
    cases = list(cases) if cases is not None else build_cases(spec)
    store = SweepStore(spec.out_dir)
    done = store.done(retry_failed)
    todo = [c for c in cases if c.id not in done]
    bar = Progress(len(cases), len(cases) - len(todo), progress)
    failed = 0
    n_workers = 0
    warm = 0.0
    if todo:
        client, n_workers = start_client(scheduler, workers)
        futures: list[Any] = []
        try:
            warm_times = client.run(warm_up)
            warm = max(warm_times.values()) if warm_times else 0.0
            files = client.scatter(case_files(spec), broadcast=True)
            bar.t0 = time.perf_counter()  # the rate and ETA count from here, not from the cluster start
            futures = [
                client.submit(run_case, files, c.index, c.id, c.values, key=f"case-{c.id}", pure=False)
                for c in todo
            ]
            for fut in as_completed(futures):
                try:
                    row = fut.result()
                except Exception as exc:  # the worker died under the case (killed, out of memory)
                    case = next(c for c in todo if f"case-{c.id}" == fut.key)
                    row = {"case_id": case.id, "case_index": case.index, "status": "error",
                           "error": _error_line(exc), "wall_s": None, "worker": None}  # fmt: skip
                store.append(row)
                is_error = row.get("status") != "ok"
                failed += int(is_error)
                bar.update(is_error)
        finally:
            for fut in futures:
                if not fut.done():
                    fut.cancel()
            store.close()
            bar.finish()
            client.close()
            cluster = getattr(client, "cluster", None)
            if cluster is not None:
                cluster.close()
            spec.out_dir.mkdir(parents=True, exist_ok=True)
            table_path, rows = store.write_table(spec, cases)
    else:
        table_path, rows = store.write_table(spec, cases)
    return SweepResult(
        total=len(cases),
        ran=len(todo),
        skipped=len(cases) - len(todo),
        failed=failed,
        table_path=table_path,
        rows=rows,
        workers=n_workers,
        wall_s=time.perf_counter() - t0,
        warm_up_s=warm,
    )
