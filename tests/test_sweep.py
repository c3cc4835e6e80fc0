"""``sitl sweep``: the sweep file's validation, the cases, and tiny sweeps on real Dask clusters.

The sweeps here fly 3 s of the endurance scenario per case (takeoff at 1 s), on one local worker
process, so each takes seconds; the full-pack example is ``examples/sweeps/``.
"""

from __future__ import annotations

import json
import subprocess
import sys
from pathlib import Path

import numpy as np
import pytest

from sitl.sweep.cases import build_cases, case_scenario, latin_hypercube, load_sweep
from sitl.sweep.spec import SweepError
from sitl.sweep.store import SweepStore
from vehicle.airframe import load_airframe

pytest.importorskip("distributed")
pq = pytest.importorskip("pyarrow.parquet")

BASE = """
[sweep]
scenario = "endurance"
out = "out"
[set]
"scenario.duration_s" = 3.0
"""


def _write(tmp_path: Path, body: str, name: str = "s.toml") -> Path:
    p = tmp_path / name
    p.write_text(BASE + body, encoding="utf-8")
    return p


@pytest.mark.parametrize(
    ("body", "words"),
    [
        ('[vary]\n"payload.mas_kg" = [0.5]\n', ['vary."payload.mas_kg"', "unknown field", "payload.mass_kg"]),
        ('[vary]\n"payload.mass_kg" = []\n', ['vary."payload.mass_kg"', "empty list"]),
        ('[vary]\n"payload.mass_kg" = { start = 1, stop = 1, num = 3 }\n', ["empty range"]),
        ('[vary]\n"payload.mass_kg" = { start = 0, stop = 1, num = 0 }\n', ["num", "empty range"]),
        ('[vary]\n"payload.mass_kg" = [0.5, 60.0]\n', ["payload.mass_kg = 60", "out of range", "50 kg"]),
        ('[vary]\n"airframe.battery.capacity" = [3.0]\n', ["unknown airframe field", "cell_capacity"]),
        ('[vary]\n"airframe.battery.cell_capacity" = [0.0]\n', ["battery.cell_capacity = 0", "out of range"]),
        ('[vary]\n"wind.velocity_ned_m_s[3]" = [1.0]\n', ["index 3 is out of range", "3 elements"]),
        ('[sample]\nn = 4\nfields = { "wind.gust_std_m_s" = { lo = 2.0, hi = 1.0 } }\n', ["empty range"]),
        ("[vary]\n", ["nothing to vary"]),
        ('[varry]\n"payload.mass_kg" = [1]\n', ["varry", "unknown table"]),
        ('[vary]\n"payload.mass_kg" = [1]\n[requirements]\nflight_time = 3\n', ["requirements.flight_time"]),
        (
            '[vary]\n"payload.mass_kg" = [0.1]\n[outputs]\nx = "wind.gust_std_m_s"\n',
            ["outputs.x", "not a varied"],
        ),
    ],
)
def test_bad_sweep_files_are_one_line_errors_naming_the_field(tmp_path, body, words):
    with pytest.raises(SweepError) as info:
        load_sweep(_write(tmp_path, body))
    text = str(info.value)
    assert "\n" not in text and text.startswith("s.toml: ")
    for w in words:
        assert w in text, (w, text)


def test_malformed_toml_and_missing_file(tmp_path):
    p = tmp_path / "broken.toml"
    p.write_text("[sweep\nscenario = ", encoding="utf-8")
    with pytest.raises(SweepError, match="broken.toml: invalid TOML"):
        load_sweep(p)
    with pytest.raises(SweepError, match="no such sweep file"):
        load_sweep(tmp_path / "absent.toml")


def test_cli_bad_input_exits_2_with_one_line_before_anything_runs(tmp_path):
    p = _write(tmp_path, '[vary]\n"payload.mass_kg" = [0.5]\n"wind.gust_sdt_m_s" = [1.0]\n')
    proc = subprocess.run(
        [sys.executable, "-m", "sitl", "sweep", str(p)], capture_output=True, text=True, timeout=120
    )
    assert proc.returncode == 2
    lines = proc.stderr.strip().splitlines()
    assert len(lines) == 1 and "wind.gust_sdt_m_s" in lines[0] and "Traceback" not in proc.stderr, proc.stderr
    assert not (tmp_path / "out").exists()  # nothing ran, nothing written


def test_grid_lists_and_element_fields_expand_to_every_combination(tmp_path):
    spec = load_sweep(
        _write(
            tmp_path,
            '[vary]\n"payload.mass_kg" = { start = 0.0, stop = 0.3, num = 4 }\n'
            '"wind.velocity_ned_m_s[1]" = [0.0, 4.0]\n"airframe.battery.cell_capacity" = [3.0, 6.0]\n',
        )
    )
    cases = build_cases(spec)
    assert len(cases) == spec.n_cases == 16
    assert [c.values["payload.mass_kg"] for c in cases[::4]] == [
        0.0,
        0.1,
        0.2,
        0.3,
    ]  # as written, no 0.30000000000000004
    assert len({c.id for c in cases}) == 16
    last = case_scenario(spec, cases[-1].values)
    assert last.payload.mass_kg == 0.3 and last.wind.velocity_ned_m_s == (0.0, 4.0, 0.0)
    assert load_airframe(last.airframe_path).battery.capacity_c == pytest.approx(6.0 * 3600)
    # the ids are a pure function of the inputs: the same file read again gives the same ids
    assert [c.id for c in build_cases(load_sweep(spec.path))] == [c.id for c in cases]


def test_latin_hypercube_one_point_per_stratum_and_seeded(tmp_path):
    u = latin_hypercube(10, 3, seed=5)
    assert u.shape == (10, 3) and np.all((u >= 0) & (u < 1))
    for j in range(3):
        assert sorted(np.floor(u[:, j] * 10).astype(int)) == list(range(10))
    assert np.array_equal(u, latin_hypercube(10, 3, seed=5))
    assert not np.array_equal(u, latin_hypercube(10, 3, seed=6))
    spec = load_sweep(
        _write(
            tmp_path,
            '[vary]\n"payload.mass_kg" = [0.0, 0.5]\n'
            '[sample]\nn = 5\nseed = 2\nfields = { "wind.gust_std_m_s" = { lo = 0.5, hi = 1.5 } }\n',
        )
    )
    cases = build_cases(spec)
    assert len(cases) == 10  # the hypercube crossed with the grid
    gusts = [c.values["wind.gust_std_m_s"] for c in cases[:5]]
    assert all(0.5 <= g < 1.5 for g in gusts) and len(set(gusts)) == 5
    assert gusts == [c.values["wind.gust_std_m_s"] for c in cases[5:]]


@pytest.mark.long
def test_sweep_runs_records_failures_and_resumes(tmp_path):
    """A local cluster runs it; a failing case is a row; the table is a row per case; a re-run on an
    existing scheduler (``--scheduler``) skips what is done and runs only what an interruption lost."""
    from distributed import LocalCluster

    from sitl.sweep.run import run_sweep

    # attach_s = 2 with release_s = 1 passes each value alone but not together: that case raises on the worker
    p = _write(
        tmp_path,
        '"payload.mass_kg" = 0.3\n'  # still in [set]
        '[vary]\n"payload.attach_s" = [0.0, 2.0]\n"payload.release_s" = [1.0, 2.5]\n'
        "[requirements]\nflight_time_min = 0.01\n",
    )
    spec = load_sweep(p)
    first = run_sweep(spec, workers=1, progress=None)
    assert (first.total, first.ran, first.skipped, first.failed) == (4, 4, 0, 1)
    table = pq.read_table(first.table_path).to_pylist()
    assert [r["case_index"] for r in table] == [0, 1, 2, 3]
    by = {(r["payload.attach_s"], r["payload.release_s"]): r for r in table}
    bad = by[(2.0, 1.0)]
    assert bad["status"] == "error" and "release_s" in bad["error"] and bad["pass"] is False
    assert by[(2.0, 2.5)]["status"] == "ok"  # the sweep went on past the failure
    good = by[(0.0, 2.5)]
    assert good["status"] == "ok" and good["sim_time_s"] == pytest.approx(3.0)
    assert good["flight_time_s"] > 1.0 and good["req.flight_time"] is True and good["pass"] is True
    assert good["wall_s"] > 0 and good["worker"]
    assert (spec.out_dir / "endurance.png").exists() is False  # figures are the CLI's, not run_sweep's

    # an interruption: the last case's line never made it (and a half-written line is left behind)
    journal = SweepStore(spec.out_dir).journal
    lines = journal.read_text().splitlines()
    kept = [ln for ln in lines if json.loads(ln)["case_index"] != 1]
    journal.write_text("\n".join(kept) + '\n{"case_id": "trunc', encoding="utf-8")
    cluster = LocalCluster(n_workers=1, threads_per_worker=1, processes=True, host="127.0.0.1",
                           dashboard_address="127.0.0.1:0")  # fmt: skip
    try:
        again = run_sweep(spec, scheduler=cluster.scheduler_address, progress=None)
    finally:
        cluster.close()
    assert (again.ran, again.skipped, again.workers) == (1, 3, 1)
    rerun = pq.read_table(again.table_path).to_pylist()
    assert len(rerun) == 4 and rerun[1]["status"] == "ok"
    keys = ("flight_time_s", "min_voltage_v", "energy_battery_j")
    assert {k: rerun[0][k] for k in keys} == {k: table[0][k] for k in keys}  # same case, same figures


@pytest.mark.long
def test_cli_sweep_writes_table_and_figures(tmp_path):
    p = _write(tmp_path, '[vary]\n"payload.mass_kg" = [0.0, 0.4]\n[requirements]\nflight_time_min = 10\n')
    report = tmp_path / "sweep.html"
    proc = subprocess.run(
        [sys.executable, "-m", "sitl", "sweep", str(p), "--workers", "1", "--quiet", "--report", str(report)],
        capture_output=True,
        text=True,
        timeout=300,
    )
    assert proc.returncode == 1, proc.stderr  # 3 s flights never fly 10 minutes: every case fails it
    assert "0 pass, 2 fail a requirement, 0 raised" in proc.stdout
    for name in ("results.parquet", "endurance.png", "pass_fail.png"):
        assert (tmp_path / "out" / name).stat().st_size > 0
    page = report.read_text(encoding="utf-8")  # the HTML report: every case red, with the reason
    assert 'data-verdict="fail">FAIL: 2 of 2 cases (2 failed a requirement, 0 raised)' in page
    assert page.count('data-verdict="fail"><td') == 2 and "flight time" in page
    assert page.count('src="data:image/png;base64,') == 2  # the two figures, inlined
    rows = pq.read_table(tmp_path / "out" / "results.parquet").to_pylist()
    assert [r["req.flight_time"] for r in rows] == [False, False]
    assert all("flight time" in r["unmet"] for r in rows)
    # the same sweep with a requirement it meets: nothing is flown again, the verdicts change
    proc = subprocess.run(
        [
            sys.executable,
            "-m",
            "sitl",
            "sweep",
            str(p),
            "--quiet",
            "--no-plots",
            "--require-flight-time",
            "0.01",
        ],
        capture_output=True,
        text=True,
        timeout=120,
    )
    assert proc.returncode == 0, proc.stderr
    assert "0 run now" in proc.stdout and "2 pass" in proc.stdout


def test_figure_axes_place_numbers_and_names():
    """A varied name (a battery model, an airframe) gets a labelled position, not a lost NaN point."""
    from sitl.sweep.plots import _Axis

    rows = [{"b": "thevenin", "m": 0.5}, {"b": "shepherd", "m": 1.0}, {"b": "thevenin", "m": 1.5}]
    names, numbers = _Axis("b", rows), _Axis("m", rows)
    assert [names(r["b"]) for r in rows] == [0.0, 1.0, 0.0] and names.labels == ["thevenin", "shepherd"]
    assert [numbers(r["m"]) for r in rows] == [0.5, 1.0, 1.5] and numbers.labels == []
