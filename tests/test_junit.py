"""Requirements, verdict lines and the JUnit XML report (sitl/requirements.py, sitl/junit.py).

The report is validated with a real XSD validator (lxml's, present because pymavlink, a core
dependency, requires lxml) against the schema shipped in tests/data/junit-10.xsd; the counts
and the cross-references that a schema cannot express (failures = failed cases, tests = cases)
are checked with ElementTree.
"""

from __future__ import annotations

import datetime as dt
import math
import xml.etree.ElementTree as ET
from pathlib import Path

import pytest
from lxml import etree as lxml_etree

from sitl.junit import FAILURE_TYPE, junit_xml, write_junit
from sitl.requirements import (
    EXIT_REQUIREMENT_NOT_MET,
    Requirement,
    exit_code_and_line,
    flight_time,
    landing_soc,
    min_voltage,
    no_crash,
    standard_requirements,
)

XSD = Path(__file__).parent / "data" / "junit-10.xsd"
STANDARD = ["flight_time", "landing_soc", "min_voltage", "no_crash"]


@pytest.fixture(scope="module")
def schema() -> lxml_etree.XMLSchema:
    return lxml_etree.XMLSchema(lxml_etree.parse(str(XSD)))


def _validate(schema: lxml_etree.XMLSchema, text: str) -> None:
    doc = lxml_etree.fromstring(text.encode("utf-8"))
    if not schema.validate(doc):
        raise AssertionError("JUnit XML does not validate:\n" + str(schema.error_log))


def _summary(**kw: object) -> dict[str, object]:
    s: dict[str, object] = {
        "sim_time_s": 672.0,
        "final_soc": 0.18,
        "min_bus_voltage_v": 10.2,
        "impact_speed_m_s": 0.4,
        "battery_cut_off": False,
    }
    s.update(kw)
    return s


# --- requirements ---------------------------------------------------------------------------


def test_reason_short_by() -> None:
    r = flight_time(11.2 * 60, 12.0)
    assert not r.met
    assert r.reason == "flight time 11.2 min < required 12.0 min (short by 0.8 min)"


def test_reason_met_and_over_by() -> None:
    assert flight_time(12.5 * 60, 12.0).met
    assert flight_time(12.5 * 60, 12.0).reason == "flight time 12.5 min >= required 12.0 min"
    crash = no_crash(5.3)
    assert not crash.met
    assert crash.reason == "touchdown speed 5.30 m/s > allowed 2.00 m/s (over by 3.30 m/s)"


def test_boundary_is_met_and_near_miss_shows_enough_digits() -> None:
    assert flight_time(12.0 * 60, 12.0).met
    r = flight_time(11.96 * 60, 12.0)
    assert not r.met
    assert r.reason == "flight time 11.96 min < required 12.00 min (short by 0.04 min)"


def test_ungated_and_unmeasured() -> None:
    r = min_voltage(10.2)
    assert r.met and not r.gated
    assert r.reason == "minimum voltage 10.20 V (no requirement)"
    for missing in (None, math.nan):
        r = landing_soc(missing, 20.0)
        assert not r.met
        assert r.reason == "landing state of charge not measured (required 20.0 %)"


def test_battery_cut_off_is_a_crash_whatever_the_speed() -> None:
    r = no_crash(0.3, battery_cut_off=True)
    assert not r.met
    assert "battery cut off in flight" in r.reason


def test_unknown_comparison_is_refused() -> None:
    with pytest.raises(ValueError, match="comparison"):
        Requirement("x", "x", 1.0, 2.0, comparison="=>")


def test_standard_requirements_read_the_summary_keys() -> None:
    reqs = standard_requirements(_summary(), flight_time_min=12.0, landing_soc_pct=20.0, min_voltage_v=9.9)
    assert [r.name for r in reqs] == STANDARD
    assert [r.met for r in reqs] == [False, False, True, True]
    assert reqs[0].measured == pytest.approx(11.2)
    assert reqs[1].measured == pytest.approx(18.0)
    # flight_time_s / landing_soc win over sim_time_s / final_soc when present
    reqs = standard_requirements(_summary(flight_time_s=780.0, landing_soc=0.25), flight_time_min=12.0)
    assert reqs[0].met and reqs[1].measured == pytest.approx(25.0)


def test_standard_requirements_of_an_endurance_report() -> None:
    """sitl.endurance.EnduranceResult.to_dict() names: soc_at_touchdown (None: it never landed)."""
    report = {"flight_time_s": 700.0, "soc_at_touchdown": None, "final_soc": 0.3, "min_voltage_v": 9.8}
    reqs = standard_requirements(report, landing_soc_pct=20.0, min_voltage_v=10.0)
    assert reqs[1].reason == "landing state of charge not measured (required 20.0 %)"
    assert reqs[2].reason == "minimum voltage 9.80 V < required 10.00 V (short by 0.20 V)"
    # no impact figure in the report: "no crash" cannot pass by default
    assert reqs[3].reason == "touchdown speed not measured (allowed 2.00 m/s)"
    assert not reqs[3].met
    assert standard_requirements(report, max_impact_m_s=None)[3].met  # unless not gated


def test_exit_code_and_line() -> None:
    ok = standard_requirements(_summary(), flight_time_min=10.0)
    assert exit_code_and_line(ok) == (0, "all 2 requirements met")
    assert exit_code_and_line([min_voltage(10.0)]) == (0, "no requirement to check")
    bad = standard_requirements(_summary(), flight_time_min=12.0, landing_soc_pct=20.0)
    code, line = exit_code_and_line(bad)
    assert code == EXIT_REQUIREMENT_NOT_MET != 0
    assert "\n" not in line
    assert line == (
        "requirement not met: flight time 11.2 min < required 12.0 min (short by 0.8 min); "
        "landing state of charge 18.0 % < required 20.0 % (short by 2.0 %)"
    )


def test_summary_of_a_real_simulation_has_the_keys() -> None:
    from sitl.scenario import load_scenario
    from sitl.simulation import Simulation

    summary = Simulation(load_scenario("hover", {"duration": 0.1})).summary()
    reqs = standard_requirements(summary, flight_time_min=0.0, landing_soc_pct=0.0, min_voltage_v=0.0)
    assert all(r.measurable for r in reqs), [r.reason for r in reqs]
    assert exit_code_and_line(reqs)[0] == 0


# --- JUnit XML ------------------------------------------------------------------------------


def test_report_validates_and_has_one_case_per_requirement(schema: lxml_etree.XMLSchema) -> None:
    reqs = standard_requirements(_summary(), flight_time_min=12.0, landing_soc_pct=20.0)
    start = dt.datetime(2024, 5, 6, 7, 8, 9, tzinfo=dt.UTC)
    text = junit_xml("endurance hover", reqs, 3.25, timestamp=start, properties={"seed": 1})
    _validate(schema, text)

    root = ET.fromstring(text)
    assert root.tag == "testsuites"
    suites = root.findall("testsuite")
    assert len(suites) == 1
    suite = suites[0]
    cases = suite.findall("testcase")
    assert [c.get("name") for c in cases] == STANDARD
    assert {c.get("classname") for c in cases} == {"sitl.endurance_hover"}
    for node in (root, suite):
        assert node.get("tests") == "4"
        assert node.get("failures") == "2"
        assert node.get("errors") == "0" and node.get("skipped") == "0"
        assert node.get("time") == "3.250"
        assert node.get("timestamp") == "2024-05-06T07:08:09"
    failed = {c.get("name"): c.find("failure") for c in cases if c.find("failure") is not None}
    assert set(failed) == {"flight_time", "landing_soc"}
    assert failed["flight_time"].get("message") == reqs[0].reason
    assert failed["flight_time"].get("type") == FAILURE_TYPE
    assert "margin: -0.8 min" in (failed["flight_time"].text or "")
    props = {p.get("name"): p.get("value") for p in suite.iter("property")}
    assert props["seed"] == "1"
    assert float(props["flight_time.measured"]) == pytest.approx(11.2)
    assert props["flight_time.limit"] == "12.0" and props["flight_time.unit"] == "min"
    assert props["min_voltage.limit"] == "" and props["min_voltage.met"] == "true"
    assert float(props["no_crash.measured"]) == pytest.approx(0.4)
    assert reqs[0].reason in (suite.findtext("system-out") or "")


def test_passing_report_validates(schema: lxml_etree.XMLSchema, tmp_path: Path) -> None:
    reqs = standard_requirements(_summary(), flight_time_min=10.0)
    path = write_junit(tmp_path / "deep" / "dir" / "junit.xml", "fly", reqs, 0.0)
    text = path.read_text(encoding="utf-8")
    assert text.startswith('<?xml version="1.0" encoding="UTF-8"?>')
    _validate(schema, text)
    suite = ET.parse(path).getroot().find("testsuite")
    assert suite is not None and suite.get("failures") == "0"
    assert not list(suite.iter("failure"))
    # default timestamp: the start of the check, in UTC without a zone
    stamp = dt.datetime.strptime(suite.get("timestamp", ""), "%Y-%m-%dT%H:%M:%S")
    now = dt.datetime.now(dt.UTC).replace(tzinfo=None)
    assert abs((now - stamp).total_seconds()) < 60


def test_special_characters_are_escaped(schema: lxml_etree.XMLSchema) -> None:
    r = Requirement("odd", 'a "quoted" <thing> & more', 1.0, 2.0, unit="m")
    text = junit_xml("suite <&>", [r], 1.0)
    _validate(schema, text)
    failure = ET.fromstring(text).find("testsuite/testcase/failure")
    assert failure is not None and failure.get("message") == r.reason


@pytest.mark.parametrize(
    "mutation",
    [
        ('classname="sitl.fly" ', ""),  # testcase without classname
        ('<testsuite name="fly" tests="1"', '<testsuite name="fly"'),  # suite without tests
        ("</testcase>", "<system-out>x</system-out></testcase>"),  # output inside a testcase
        ('time="0.000"', 'time="soon"'),  # time not a number
    ],
)
def test_schema_rejects_broken_reports(schema: lxml_etree.XMLSchema, mutation: tuple[str, str]) -> None:
    """The validator is not vacuous: each rule of the schema that the writer relies on can fail."""
    text = junit_xml("fly", [flight_time(60.0, 2.0)], 1.0, timestamp=dt.datetime(2024, 1, 1))
    _validate(schema, text)
    old, new = mutation
    assert old in text
    broken = text.replace(old, new, 1)
    with pytest.raises(AssertionError, match="does not validate"):
        _validate(schema, broken)


def test_zoned_timestamp_is_rejected_by_the_schema(schema: lxml_etree.XMLSchema) -> None:
    text = junit_xml("fly", [], 1.0, timestamp=dt.datetime(2024, 1, 1))
    assert 'timestamp="2024-01-01T00:00:00"' in text
    with pytest.raises(AssertionError, match="does not validate"):
        _validate(schema, text.replace("2024-01-01T00:00:00", "2024-01-01T00:00:00+00:00"))
