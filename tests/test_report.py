"""The HTML flight report (sitl/report/): plot primitives, phases, verdicts, the CLI's --report."""

from __future__ import annotations

import json
import re
from html.parser import HTMLParser
from pathlib import Path

import numpy as np
import pytest

from sitl.report import build_report, write_report
from sitl.report.flight import Event, merge_events, phases, read_events
from sitl.report.svg import envelope, nice_ticks
from sitl.requirements import standard_requirements


def test_nice_ticks_are_round_and_cover_the_range():
    ticks = nice_ticks(0.3, 117.0, 6)
    steps = np.diff(ticks)
    assert np.allclose(steps, steps[0]) and steps[0] in (10.0, 20.0, 25.0, 50.0)
    assert ticks[0] >= 0.3 and ticks[0] - steps[0] < 0.3  # the first tick inside, the next one down outside
    assert ticks[-1] <= 117.0 < ticks[-1] + steps[0]
    assert nice_ticks(11.9, 12.4, 5) == [11.9, 12.0, 12.1, 12.2, 12.3, 12.4]  # exact: no 12.3999999


def test_envelope_keeps_a_one_sample_spike_and_thins_the_rest():
    t = np.arange(100_000) * 0.01
    y = np.sin(t)
    y[43_210] = 50.0  # one sample of 10 ms in 1000 s
    y[77_777] = -30.0
    x2, y2 = envelope(t, y, buckets=300)
    assert len(x2) <= 600
    assert y2.max() == 50.0 and y2.min() == -30.0
    assert x2[np.argmax(y2)] == t[43_210]
    assert np.all(np.diff(x2) >= 0)  # still in time order: a line, not a scribble


def _log(n: int = 1001, modes: list[str] | None = None) -> dict[str, np.ndarray]:
    t = np.linspace(0.0, 100.0, n)
    power = np.where(t < 50.0, 150.0, 200.0)  # [W]
    e = np.concatenate([[0.0], np.cumsum(0.5 * (power[1:] + power[:-1]) * np.diff(t))])
    log = {
        "time_s": t,
        "x_m": np.sin(t / 10),
        "y_m": np.cos(t / 10),
        "z_m": -np.minimum(t, 10.0),
        "on_ground": (t < 1.0).astype(float),
        "bus_voltage_v": 12.6 - t / 100,
        "battery_ocv_v": 12.7 - t / 100,
        "battery_current_a": power / 12.0,
        "battery_soc": 1.0 - t / 1000,
        "battery_energy_j": e,
        "energy_motors_j": 0.9 * e,
    }
    for k in range(4):
        log[f"motor_current_{k}_a"] = np.full(n, 3.0 + k)
        log[f"rotor_speed_{k}_rad_s"] = np.full(n, 500.0 + k)
    if modes is not None:
        log["mode"] = np.array(modes, dtype=object)
        log["armed"] = np.ones(n)
    return log


def test_phase_energies_add_up_to_the_flight_and_split_at_the_mode_changes():
    n = 1001
    t = np.linspace(0.0, 100.0, n)
    modes = ["AUTO.TAKEOFF" if x < 20 else "AUTO.LOITER" if x < 70 else "AUTO.LAND" for x in t]
    log = _log(n, modes)
    ph = phases(log)
    assert [p.name for p in ph] == ["AUTO.TAKEOFF", "AUTO.LOITER", "AUTO.LAND"]
    assert [p.t0_s for p in ph] == pytest.approx([0.0, 20.0, 70.0])
    assert ph[-1].t1_s == pytest.approx(100.0)
    total = sum(p.energy_battery_j for p in ph)
    assert total == pytest.approx(log["battery_energy_j"][-1])
    # the take-off phase at 150 W for 20 s: 3000 J
    assert ph[0].energy_battery_j == pytest.approx(3000.0, rel=1e-6)
    assert ph[0].mean_power_w == pytest.approx(150.0, rel=1e-6)


def test_open_loop_phases_are_ground_and_air():
    ph = phases(_log())
    assert [p.name for p in ph] == ["on ground", "in air"]


def test_events_sidecar_is_read_and_merged_without_duplicates(tmp_path):
    p = tmp_path / "x.events.csv"
    p.write_text('time_s,severity,text\n1.0,6,Armed\n5.5,4,"low, battery"\n7.0,6,torn', encoding="utf-8")
    ev = read_events(p)
    assert ev[:2] == [Event(1.0, 6, "Armed"), Event(5.5, 4, "low, battery")]
    merged = merge_events(ev, [(1.0, 6, "Armed"), (0.5, 6, "Mode HOLD")])
    assert [e.text for e in merged] == ["Mode HOLD", "Armed", "low, battery", "torn"]


class _Collect(HTMLParser):
    """Every tag with its attributes, and the text of the JSON summary element."""

    def __init__(self) -> None:
        super().__init__()
        self.tags: list[tuple[str, dict[str, str | None]]] = []
        self.json_text = ""
        self._in_json = False

    def handle_starttag(self, tag, attrs):
        a = dict(attrs)
        self.tags.append((tag, a))
        self._in_json = tag == "script" and a.get("id") == "sitl-summary"

    def handle_endtag(self, tag):
        self._in_json = False

    def handle_data(self, data):
        if self._in_json:
            self.json_text += data


SUMMARY = {
    "scenario": "unit",
    "seed": 3,
    "airframe": "iris",
    "sim_time_s": 100.0,
    "flight_time_s": 780.0,  # 13 min
    "final_soc": 0.12,
    "min_bus_voltage_v": 10.9,
    "impact_speed_m_s": 0.4,
    "battery_cut_off": False,
    "end_reason": "landed </script> and disarmed",  # a hostile text must not end the JSON element
}


def test_report_is_one_self_contained_file_with_the_summary_embedded():
    reqs = standard_requirements(SUMMARY, flight_time_min=12.0, landing_soc_pct=15.0)
    page = build_report(summary=SUMMARY, requirements=reqs, log=_log(), events=[Event(3.0, 2, "cut-off")])
    p = _Collect()
    p.feed(page)
    # nothing to fetch: no src/href/url(), no external script or style sheet
    for tag, attrs in p.tags:
        assert "src" not in attrs and "href" not in attrs, (tag, attrs)
    assert "url(" not in page and "@import" not in page
    assert re.findall(r"https?://[^\s\"'<]+", page) == ["http://www.w3.org/2000/svg"] * page.count("<svg ")
    assert json.loads(p.json_text) == SUMMARY
    kinds = {a.get("data-plot") for t, a in p.tags if t == "svg"}
    assert {"altitude", "track", "battery_voltage", "battery_current", "battery_soc", "motor_current",
            "motor_speed", "energy_per_phase", "timeline"} <= kinds  # fmt: skip


def test_a_missed_requirement_is_red_with_its_shortfall():
    reqs = standard_requirements(SUMMARY, flight_time_min=12.0, landing_soc_pct=15.0)
    page = build_report(summary=SUMMARY, requirements=reqs, log=None)
    assert 'id="verdict" data-verdict="fail"' in page
    row = re.search(r'<tr data-requirement="landing_soc" data-met="false">(.*?)</tr>', page).group(1)
    assert '<span class="verdict fail">FAIL</span>' in row
    assert ">-3.0 %<" in row  # 12 % against 15 %: short by 3.0 %
    assert "landing state of charge 12.0 % &lt; required 15.0 % (short by 3.0 %)" in row
    ok = re.search(r'<tr data-requirement="flight_time" data-met="true">(.*?)</tr>', page).group(1)
    assert '<span class="verdict pass">PASS</span>' in ok and ">+1.0 min<" in ok
    assert ">+-" not in page


def test_all_met_is_a_green_banner(tmp_path):
    reqs = standard_requirements(SUMMARY, flight_time_min=10.0)
    out = write_report(tmp_path / "r" / "x.html", summary=SUMMARY, requirements=reqs)
    page = out.read_text(encoding="utf-8")
    assert 'data-verdict="pass"' in page and "PASS: all 2 requirements met" in page
    assert "No log: no plots." in page


def test_sitl_run_report_from_the_command_line(tmp_path, capsys):
    from sitl.cli import main

    report, js = tmp_path / "run.html", tmp_path / "run.json"
    code = main(["run", "hover", "--duration", "3", "--quiet", "--report", str(report), "--json", str(js)])
    assert code == 0
    out = capsys.readouterr().out
    assert f"report        {report}" in out
    assert "\nlog " not in out  # the report's temporary log is not announced as the run's log
    for kind in ("battery_temperature", "motor_temperature", "esc_temperature"):  # the thermal columns
        assert f'data-plot="{kind}"' in report.read_text(encoding="utf-8")
    page = report.read_text(encoding="utf-8")
    p = _Collect()
    p.feed(page)
    doc = json.loads(js.read_text(encoding="utf-8"))
    assert json.loads(p.json_text) == doc
    # the altitude line has the log's samples (3 s at 50 Hz)
    alt = re.search(r'data-plot="altitude".*?<polyline points="([^"]+)"', page, re.S).group(1)
    assert len(alt.split()) >= 100
    assert not list(Path(tmp_path).glob("*.csv"))  # nothing left behind beside the report


def test_sitl_endurance_report_says_what_the_exit_line_says(tmp_path, capsys):
    from sitl.cli import main

    report = tmp_path / "endu.html"
    code = main(["endurance", "--duration", "20", "--require-flight-time", "12", "--report", str(report)])
    assert code == 1
    err = capsys.readouterr().err
    line = err.strip().splitlines()[-1].removeprefix("sitl endurance: ")
    page = report.read_text(encoding="utf-8")
    banner = re.search(r'<div class="banner fail" id="verdict" data-verdict="fail">FAIL: (.*?)</div>', page)
    from html import unescape

    assert unescape(banner.group(1)) == line
    assert "AUTO.TAKEOFF" in page or "TAKEOFF" in page  # phases from the autopilot's mode column
