"""Issue 11: no log is lost. ``sitl run`` killed with SIGKILL keeps its logs up to the last seconds;
SIGINT/SIGTERM, including a second signal during the final flush, lose nothing.

The runs are real ``python -m sitl run`` processes at real time (so a kill lands mid-run); the logs
are read back with their own readers (pyarrow, csv, rerun's RrdReader, pymavlink).
"""

from __future__ import annotations

import os
import signal
import subprocess
import sys
import time
from pathlib import Path

import pytest

from bridges.logs.columnar import ColumnarLog, journal_path, read_log, recover
from common import shutdown

ROOT = Path(__file__).resolve().parents[1]


def _start(tmp_path: Path, *extra: str) -> subprocess.Popen:
    env = dict(os.environ, PYTHONPATH=str(ROOT) + os.pathsep + os.environ.get("PYTHONPATH", ""))
    cmd = [sys.executable, "-m", "sitl", "run", "hover", "--duration", "600", "--realtime", "--quiet", *extra]
    return subprocess.Popen(cmd, cwd=tmp_path, env=env, stdout=subprocess.PIPE, stderr=subprocess.PIPE)


def _wait_for_rows(path: Path, reader, rows: int, timeout: float = 120.0) -> None:
    end = time.monotonic() + timeout
    while time.monotonic() < end:
        try:
            if reader(path) >= rows:
                return
        except Exception:  # noqa: BLE001  (not written yet)
            pass
        time.sleep(0.2)
    raise AssertionError(f"{path}: fewer than {rows} rows after {timeout} s")


def _journal_rows(p: Path) -> int:
    return len(read_log(p)["time_s"])


@pytest.mark.long
@pytest.mark.timeout(300)
def test_sigkill_loses_only_the_last_seconds_of_parquet_csv_and_rerun(tmp_path):
    pq_path, csv_path, rrd = tmp_path / "f.parquet", tmp_path / "f.csv", tmp_path / "f.rrd"
    p1 = _start(tmp_path, "--log", str(pq_path), "--rerun", str(rrd))
    p2 = _start(tmp_path, "--log", str(csv_path))
    try:
        _wait_for_rows(pq_path, _journal_rows, 400)  # 8 s of sim at the 50 Hz log rate in the journal
        _wait_for_rows(csv_path, _journal_rows, 400)
        seen_pq, seen_csv = _journal_rows(pq_path), _journal_rows(csv_path)
        # a block more on disk (200 rows, 4 s at real time) before the kill, instead of a fixed 8 s
        _wait_for_rows(pq_path, _journal_rows, seen_pq + 1)
        _wait_for_rows(csv_path, _journal_rows, seen_csv + 1)
    finally:
        p1.send_signal(signal.SIGKILL)
        p2.send_signal(signal.SIGKILL)
        p1.wait(10)
        p2.wait(10)
    assert not pq_path.exists() and journal_path(pq_path).exists()  # never closed: the journal holds it
    log = read_log(pq_path)  # read_log falls back to the journal of a killed run
    t = log["time_s"]
    # what was on disk a block before the kill is still there, and the block after it: written a
    # block (200 rows, 4 s at 50 Hz) at a time, so the kill lost at most the last one; no row missing
    assert len(t) > seen_pq and t[0] == 0.0
    assert max(abs(d - 0.02) for d in (t[1:] - t[:-1])) < 1e-9
    n = recover(pq_path)  # the journal becomes the Parquet file
    assert n == len(log["time_s"]) and pq_path.exists() and not journal_path(pq_path).exists()
    assert len(read_log(pq_path)["time_s"]) == n
    assert len(read_log(csv_path)["time_s"]) > seen_csv
    from bridges.rerun.recorder import recording_summary

    rows = recording_summary(rrd)  # loads without the footer a clean close adds
    assert rows["/vehicle/position"]["sim_time"] >= len(t) - 100  # flushed every wall second


@pytest.mark.timeout(300)
@pytest.mark.parametrize("sig", [signal.SIGINT, signal.SIGTERM])
def test_stop_signal_then_a_second_one_during_the_flush_loses_nothing(tmp_path, sig):
    pq_path, js = tmp_path / "f.parquet", tmp_path / "f.json"
    p = _start(tmp_path, "--log", str(pq_path), "--json", str(js))
    try:
        _wait_for_rows(pq_path, _journal_rows, 300)
        p.send_signal(sig)
        time.sleep(0.05)  # the run is closing its logs: hit it again
        p.send_signal(sig)
        out, err = p.communicate(timeout=60)
    finally:
        if p.poll() is None:
            p.kill()
    assert p.returncode == 130, err.decode()
    assert pq_path.exists() and not journal_path(pq_path).exists()
    import json

    doc = json.loads(js.read_text())
    assert doc["interrupted"] is True
    log = read_log(pq_path)
    assert float(log["time_s"][-1]) == pytest.approx(doc["sim_time_s"], abs=0.02)  # every row, to the end


def test_parquet_log_holds_no_rows_in_memory_and_writes_row_groups(tmp_path):
    import numpy as np
    import pyarrow.parquet as pq

    from bridges.logs import columnar

    path = tmp_path / "big.parquet"
    log = ColumnarLog(path, flush_every=100)
    block = np.zeros((1000, len(log.columns)))
    for k in range(200):  # 200 000 rows
        block[:, 0] = np.arange(k * 1000, (k + 1) * 1000) * 0.01
        log.write_block(block)
    assert log._buffer == [] and journal_path(path).stat().st_size > 200_000 * 8 * len(log.columns) * 0.9
    log.close()
    f = pq.ParquetFile(path)
    assert f.metadata.num_rows == 200_000
    assert f.metadata.num_row_groups == -(-200_000 // columnar.PARQUET_ROW_GROUP_ROWS)
    assert f.schema_arrow.metadata[b"unit:time_s"] == b"s"


def test_second_signal_during_final_flush_is_ignored():
    shutdown.reset()
    try:
        with shutdown.final_flush():
            shutdown.on_stop_signal(signal.SIGINT, None)  # during a flush: ignored, no exception
        with pytest.raises(KeyboardInterrupt):
            shutdown.on_stop_signal(signal.SIGINT, None)  # the first stop
        shutdown.on_stop_signal(signal.SIGTERM, None)  # a second one: ignored
        assert shutdown.stopping()
    finally:
        shutdown.reset()


@pytest.mark.parametrize("suffix", [".csv", ".parquet"])
def test_a_stop_during_a_block_write_ends_the_run_once_the_block_is_written_and_counted(tmp_path, suffix):
    """A stop signal raises where the main thread is. Landing between a block's write and its count
    (the test_cli_json flake under load: the summary said 0 rows of a log that had 200), the rows
    were in the file and not in ``rows_written``; now the block ends whole and the stop follows."""
    import numpy as np

    path = tmp_path / f"f{suffix}"
    log = ColumnarLog(path)
    stream = log._journal_file if suffix == ".parquet" else log._file
    flush = stream.flush

    def flush_then_stop() -> None:
        flush()  # the rows are on disk: a Ctrl-C now
        shutdown.on_stop_signal(signal.SIGINT, None)

    shutdown.reset()
    stream.flush = flush_then_stop
    try:
        block = np.zeros((200, len(log.columns)))
        block[:, 0] = np.arange(200) * 0.02
        with pytest.raises(KeyboardInterrupt):
            log.write_block(block)
        assert log.rows_written == 200
        stream.flush = flush
        log.close()
    finally:
        shutdown.reset()
    assert len(read_log(path)["time_s"]) == log.rows_written


@pytest.mark.timeout(300)
def test_a_burst_of_stop_signals_until_exit_still_ends_with_130_and_whole_logs(tmp_path):
    """Signals every 3 ms from the first until the process is gone: the later ones hit the log
    close, the JSON write and Python's finalization (which restores the default handlers: a
    signal there killed the process with -15). Exactly one 'ignored' line, not one per signal."""
    pq_path, js = tmp_path / "f.parquet", tmp_path / "f.json"
    p = _start(tmp_path, "--log", str(pq_path), "--json", str(js))
    try:
        _wait_for_rows(pq_path, _journal_rows, 300)
        while p.poll() is None:
            try:
                p.send_signal(signal.SIGTERM)
            except ProcessLookupError:
                break
            time.sleep(0.003)
        _out, err = p.communicate(timeout=60)
    finally:
        if p.poll() is None:
            p.kill()
    assert p.returncode == 130, err.decode()
    assert err.decode().count("ignored") <= 1
    import json

    doc = json.loads(js.read_text())
    log = read_log(pq_path)
    assert doc["interrupted"] is True
    assert float(log["time_s"][-1]) == pytest.approx(doc["sim_time_s"], abs=0.02)
