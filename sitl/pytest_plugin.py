"""pytest plugin: a ``sitl`` fixture that flies the simulator for a test, in a subprocess.

Registered through the ``pytest11`` entry point ``sitl`` (pyproject.toml), so ``pip install
quadsitl`` is enough; disable it with ``-p no:sitl``. Importing it is cheap: nothing of the
simulator is imported until a test asks for the fixture.

A test::

    import asyncio
    import pytest

    @pytest.mark.sitl(scenario="hover", seed=1, speedup=10, payload_kg=0.5)
    def test_mission_lands_with_reserve(sitl):
        asyncio.run(fly_my_mission(sitl.mavsdk_url))   # your MAVSDK script, unchanged but the URL
        result = sitl.stop()                           # Ctrl-C the simulator, read its summary
        assert result.final_soc > 0.20
        result.assert_requirements(landing_soc_pct=20.0, min_voltage_v=10.5)

    @pytest.mark.sitl(scenario="hover", duration=5.0, serve=False)   # no MAVLink: the scenario
    def test_open_loop_hover(sitl):                                  # alone, as fast as it goes
        assert sitl.result().min_bus_voltage_v > 10.5

The fixture starts ``python -m sitl run SCENARIO --quiet ...`` on free UDP ports and hands back a
:class:`SitlInstance`: ``mavsdk_url`` / ``gcs_url`` (what a MAVSDK script / a ground station
connects to), ``mavsdk_port`` / ``gcs_port``, ``log_dir`` (stdout.txt, stderr.txt, scenario.toml,
log.csv, summary.json, report.html), ``cmd``, ``pid``, ``stop()`` (Ctrl-C the run now, keeping its
summary), ``result(timeout=None) -> SitlResult``. The result's ``report_path`` is the HTML flight
report of the run (:mod:`sitl.report`: verdicts, plots, events; one file that opens offline),
rewritten by ``assert_requirements`` with the verdicts of the limits the test asked for. At
teardown, pass or fail, a still-running simulator gets SIGINT (it flushes its log and prints its
summary), then SIGKILL after ``--sitl-grace`` seconds; a failing test's report shows the command,
the exit status, the log folder and the end of the simulator's stderr.

Settings, the marker first, then the command-line option, then the default:

=================  ==========================  ====================================================
marker keyword     option                      meaning
=================  ==========================  ====================================================
``scenario``       ``--sitl-scenario``         bundled name or path to a .toml (default ``hover``)
``seed``           ``--sitl-seed``             scenario seed
``duration``       ``--sitl-duration``         scenario duration [s]
``speedup``        ``--sitl-speedup``          pace at N x real time (default: the scenario's
                                               clock; the bundled ones run as fast as possible)
``realtime``                                   ``True``: pace at real time
``airframe``       ``--sitl-airframe``         bundled airframe name or path (``scenario.airframe``)
``payload_kg``     ``--sitl-payload-kg``       payload mass [kg] (``payload.mass_kg``)
``battery``        ``--sitl-battery``          battery model (``powertrain.battery``)
``overrides``                                  dict of any dotted scenario field -> value
``timeout``        ``--sitl-timeout``          seconds ``result()`` waits (default 120)
``serve``                                      ``False``: do not serve MAVLink; fly the scenario
                                               as plain ``sitl run`` does (open-loop input, the
                                               scenario's clock, a CSV log). Default ``True``:
                                               serve MAVLink on the test's ports, the vehicle on
                                               the ground waiting for a client (real time unless
                                               ``speedup``)
                   ``--sitl-log-dir``          keep each test's files in DIR/<test id>/ (for CI
                                               artifacts; default: the test's tmp_path)
                   ``--sitl-grace``            seconds between SIGINT and SIGKILL (default 10)
=================  ==========================  ====================================================

The scenario (with the overrides) is validated in the test process, so a bad value fails the
test's setup with the scenario loader's message (field, value, allowed range) before anything
starts. Overrides other than seed and duration are written into ``log_dir/scenario.toml``
(``sitl run`` has no generic override flag); paths in it are made absolute.

Where the simulator's own flags go: :func:`mavlink_args` (the MAVLink URL flags, ``--mavlink
udpout://127.0.0.1:PORT`` twice) and :func:`summary_args` (``--json PATH``, used as soon as
``sitl run`` has it; until then the printed summary is parsed by :func:`parse_summary`). Both look
at ``sitl.cli.build_parser()``, so nothing here has to change when flags land.

A served run's summary (``--json``) also has ``flight_time_s`` (takeoff to touchdown),
``landing_soc`` (state of charge at the last touchdown; ``None`` when it never landed, which
fails a landing-SoC requirement as "not measured") and ``flight_end`` ("landed", "never took
off", "still flying at t = ..."), so ``assert_requirements`` judges the flight, not the idle end.
Wait for the vehicle to be flying before ``stop()``: its first heartbeat comes from the link's I/O
thread before the simulation has stepped (a stream message with ``time_boot_ms > 0`` proves it).
"""

from __future__ import annotations

import json
import os
import re
import shlex
import signal
import socket
import subprocess
import sys
import warnings
from collections.abc import Iterator, Mapping
from dataclasses import dataclass, field
from pathlib import Path
from typing import Any

import pytest

__all__ = [
    "SitlError",
    "SitlInstance",
    "SitlResult",
    "SitlSettings",
    "SitlSettingsError",
    "free_udp_ports",
    "mavlink_args",
    "parse_summary",
    "run_flags",
    "stop_process",
    "summary_args",
]

DEFAULT_SCENARIO = "hover"
DEFAULT_TIMEOUT_S = 120.0
DEFAULT_GRACE_S = 10.0
LOCALHOST = "127.0.0.1"
REPORT_NAME = "report.html"  # the HTML flight report in each test's log_dir (SitlResult.report_path)

# marker keyword -> (command-line option dest, dotted scenario field or None for a run setting)
_SETTINGS: dict[str, tuple[str | None, str | None]] = {
    "scenario": ("sitl_scenario", None),
    "seed": ("sitl_seed", None),
    "duration": ("sitl_duration", None),
    "speedup": ("sitl_speedup", None),
    "realtime": (None, None),
    "airframe": ("sitl_airframe", "scenario.airframe"),
    "payload_kg": ("sitl_payload_kg", "payload.mass_kg"),
    "battery": ("sitl_battery", "powertrain.battery"),
    "overrides": (None, None),
    "timeout": ("sitl_timeout", None),
    "serve": (None, None),
}


class SitlError(RuntimeError):
    """The simulator did not produce a result (bad exit, timeout, no summary)."""


class SitlSettingsError(ValueError):
    """A marker or option the fixture cannot use (the test's setup fails with this message)."""


# --- the simulator's command line -----------------------------------------------------------


def run_flags() -> frozenset[str]:
    """The option strings ``sitl run`` accepts today (read from ``sitl.cli.build_parser()``)."""
    import argparse

    from sitl.cli import build_parser

    parser = build_parser()
    for action in parser._actions:  # argparse keeps sub-parsers here; no public accessor
        if isinstance(action, argparse._SubParsersAction) and "run" in action.choices:
            return frozenset(action.choices["run"]._option_string_actions)
    raise SitlError("sitl.cli.build_parser() has no 'run' command")


def mavlink_args(flags: frozenset[str], mavsdk_port: int, gcs_port: int) -> list[str]:
    """THE MAVLINK URL FLAGS of the simulator, pointed at this test's ports.

    The vehicle sends first to the MAVSDK port and the ground-station port on 127.0.0.1
    (``udpout://``), and the clients listen there (``SitlInstance.mavsdk_url`` / ``gcs_url``).
    The explicit URLs replace the default 14540/14550 endpoints, so that tests run side by side.
    Empty when ``sitl run`` has no ``--mavlink`` (a simulator from before issue 4).
    """
    if "--mavlink" not in flags:
        return []
    return [  # `sitl run --mavlink URL` (bridges/mavlink/cli.py) replaces the defaults
        "--mavlink",
        f"udpout://{LOCALHOST}:{mavsdk_port}",
        "--mavlink",
        f"udpout://{LOCALHOST}:{gcs_port}",
    ]


def summary_args(flags: frozenset[str], json_path: Path) -> list[str]:
    """``--json PATH`` when ``sitl run`` has it (a machine-readable summary), else nothing."""
    return ["--json", str(json_path)] if "--json" in flags else []


def free_udp_ports(n: int) -> list[int]:
    """``n`` distinct UDP ports on 127.0.0.1 that are free now (the OS picks them)."""
    socks = []
    try:
        for _ in range(n):
            s = socket.socket(socket.AF_INET, socket.SOCK_DGRAM)
            s.bind((LOCALHOST, 0))
            socks.append(s)
        return [s.getsockname()[1] for s in socks]
    finally:
        for s in socks:
            s.close()


# --- reading the summary --------------------------------------------------------------------

_NUM = r"(-?\d+(?:\.\d+)?|inf|nan)"
_SUMMARY_PATTERNS: dict[str, tuple[str, str, float]] = {
    # key: (line label, regex within that line, factor to SI); the lines of sitl.cli.format_summary
    "sim_time_s": ("sim time", rf"^sim time\s+{_NUM} s", 1.0),
    "wall_s": ("sim time", rf"wall time {_NUM} s", 1.0),
    "real_time_factor": ("sim time", rf"real-time factor {_NUM}x", 1.0),
    "energy_motors_j": ("energy", rf"^energy\s+motors {_NUM} kJ", 1000.0),
    "energy_loads_j": ("energy", rf"\] +loads {_NUM} kJ", 1000.0),
    "energy_battery_j": ("energy", rf"kJ +battery {_NUM} kJ", 1000.0),
    "min_bus_voltage_v": ("battery", rf"min bus voltage {_NUM} V", 1.0),
    "final_soc": ("battery", rf"final state of charge {_NUM} %", 0.01),
    "max_altitude_m": ("flight", rf"max altitude {_NUM} m", 1.0),
    "final_altitude_m": ("flight", rf"final altitude {_NUM} m", 1.0),
}


def _summary_lines(text: str) -> dict[str, str]:
    """The last line of each label ("sim time", "energy", ...) in the printed summary."""
    lines: dict[str, str] = {}
    for line in text.splitlines():
        for label in ("scenario", "sim time", "energy", "battery", "flight", "log"):
            if re.match(rf"{label}\s{{2,}}", line):
                lines[label] = line
    return lines


def parse_summary(text: str) -> dict[str, Any]:
    """The figures of the summary that ``sitl run`` prints, with ``Simulation.summary()`` keys.

    Energies come in kJ with two decimals (10 J resolution) and the state of charge in % with two;
    ``--json`` gives full precision once it exists. Raises :class:`SitlError` when the text holds
    no summary (the run died before printing it).
    """
    lines = _summary_lines(text)
    out: dict[str, Any] = {}
    for key, (label, pattern, factor) in _SUMMARY_PATTERNS.items():
        m = re.search(pattern, lines.get(label, ""))
        if m:
            out[key] = float(m.group(1)) * factor
    if "sim_time_s" not in out or "final_soc" not in out:
        raise SitlError("no flight summary in the simulator's output")
    per_motor = re.search(r"\[([^\]]*)\]", lines.get("energy", ""))
    if per_motor:
        out["energy_per_motor_j"] = [1000.0 * float(v) for v in re.findall(_NUM + " kJ", per_motor.group(1))]
    cut = re.search(r"cut-off (YES|no)", lines["battery"])
    out["battery_cut_off"] = bool(cut and cut.group(1) == "YES")
    impact = re.search(rf"impact speed {_NUM} m/s", lines.get("flight", ""))
    out["impact_speed_m_s"] = float(impact.group(1)) if impact else None
    out["touchdowns"] = 1 if impact else 0  # at least one; the text does not count them
    out["interrupted"] = "(interrupted)" in lines["sim time"]
    scen = re.match(r"scenario\s+(\S+)", lines.get("scenario", ""))
    if scen:
        out["scenario"] = scen.group(1)
    return out


def _read_json_summary(path: Path) -> dict[str, Any] | None:
    try:
        data = json.loads(path.read_text(encoding="utf-8"))
    except (OSError, ValueError):
        return None
    if not isinstance(data, dict):
        return None
    if isinstance(data.get("summary"), dict):  # {"summary": {...}, "wall_s": ..., ...}
        merged = {k: v for k, v in data.items() if k != "summary"}
        merged.update(data["summary"])
        return merged
    return data


@dataclass
class SitlResult:
    """How a run ended: the summary (``Simulation.summary()`` keys, SI) and the process status."""

    summary: dict[str, Any]
    returncode: int
    log_dir: Path
    source: str  # "json" or "stdout": where the summary was read from
    log_path: Path | None = None  # the run's columnar log (the report's plots)
    report_path: Path | None = None  # log_dir/report.html: the HTML flight report (None: not written)

    def __getitem__(self, key: str) -> Any:
        return self.summary[key]

    @property
    def interrupted(self) -> bool:
        return bool(self.summary.get("interrupted")) or self.returncode in (130, -signal.SIGINT)

    @property
    def sim_time_s(self) -> float:
        return float(self.summary["sim_time_s"])

    @property
    def final_soc(self) -> float:
        """State of charge at the end, 0..1."""
        return float(self.summary["final_soc"])

    @property
    def min_bus_voltage_v(self) -> float:
        return float(self.summary["min_bus_voltage_v"])

    @property
    def energy_battery_j(self) -> float:
        return float(self.summary["energy_battery_j"])

    @property
    def energy_motors_j(self) -> float:
        return float(self.summary["energy_motors_j"])

    @property
    def impact_speed_m_s(self) -> float | None:
        v = self.summary.get("impact_speed_m_s")
        return None if v is None else float(v)

    def requirements(self, **limits: float | None) -> list[Any]:
        """The standard requirements of this flight (see ``sitl.requirements.standard_requirements``;
        keywords ``flight_time_min``, ``landing_soc_pct``, ``min_voltage_v``, ``max_impact_m_s``)."""
        from sitl.requirements import annotate_unmet, standard_requirements

        # a served run's summary says how the flight ended ("never took off", "landed", ...)
        return annotate_unmet(
            standard_requirements(self.summary, **limits), str(self.summary.get("flight_end", ""))
        )

    def assert_requirements(self, **limits: float | None) -> None:
        """Fail the test with the one-line reason when a requirement is not met."""
        from sitl.requirements import exit_code_and_line

        __tracebackhide__ = True
        reqs = self.requirements(**limits)
        self.write_report(reqs)  # the report shows the verdicts of the limits the test asked for
        code, line = exit_code_and_line(reqs)
        if code:
            raise AssertionError(line)

    def write_report(self, requirements: list[Any] | None = None) -> Path | None:
        """(Re)write ``log_dir/report.html`` (:mod:`sitl.report`) with ``requirements`` (default:
        :meth:`requirements` with no limits); sets and returns :attr:`report_path`. A report that
        cannot be written is a warning, never the test's failure."""
        try:
            from sitl.report import write_report

            log = self.log_path if self.log_path is not None and self.log_path.is_file() else None
            self.report_path = write_report(
                self.log_dir / REPORT_NAME,
                summary=self.summary,
                requirements=self.requirements() if requirements is None else requirements,
                log_path=log,
                command="pytest sitl fixture",
            )
        except Exception as exc:  # noqa: BLE001  (a broken report must not hide the test's verdict)
            warnings.warn(f"sitl: no flight report in {self.log_dir}: {exc}", stacklevel=2)
            self.report_path = None
        return self.report_path


# --- the process ----------------------------------------------------------------------------


def stop_process(proc: subprocess.Popen[Any], grace_s: float = DEFAULT_GRACE_S) -> str:
    """Stop ``proc``: SIGINT (a clean Ctrl-C: the log is flushed), then SIGKILL after ``grace_s``.

    Returns how it ended: ``"exited"`` (already), ``"interrupted"`` or ``"killed"``.
    """
    if proc.poll() is not None:
        return "exited"
    try:
        if os.name == "posix":
            proc.send_signal(signal.SIGINT)
        else:  # pragma: no cover - no Ctrl-C to a child on Windows without a console group
            proc.terminate()
        proc.wait(timeout=grace_s)
        return "interrupted"
    except subprocess.TimeoutExpired:
        proc.kill()
        proc.wait(timeout=30)
        return "killed"
    except ProcessLookupError:
        proc.wait(timeout=30)
        return "exited"


@dataclass
class SitlSettings:
    """What to fly, resolved from the marker and the command-line options."""

    scenario: str = DEFAULT_SCENARIO
    seed: int | None = None
    duration: float | None = None
    speedup: float | None = None
    realtime: bool = False
    overrides: dict[str, object] = field(default_factory=dict)
    timeout: float = DEFAULT_TIMEOUT_S
    serve: bool = True  # serve MAVLink on this test's ports (when `sitl run` can)

    @classmethod
    def resolve(cls, marker_kwargs: Mapping[str, Any], options: Mapping[str, Any]) -> SitlSettings:
        unknown = sorted(set(marker_kwargs) - set(_SETTINGS))
        if unknown:
            raise SitlSettingsError(
                f"@pytest.mark.sitl: unknown keyword(s) {', '.join(unknown)} (known: {', '.join(_SETTINGS)})"
            )

        def pick(key: str) -> Any:
            if key in marker_kwargs:
                return marker_kwargs[key]
            dest = _SETTINGS[key][0]
            return options.get(dest) if dest else None

        s = cls()
        s.scenario = str(pick("scenario") or DEFAULT_SCENARIO)
        s.seed = pick("seed")
        s.duration = pick("duration")
        # the pace is one setting: a marker's speedup or realtime wins over --sitl-speedup
        if "speedup" in marker_kwargs or "realtime" in marker_kwargs:
            s.speedup = marker_kwargs.get("speedup")
            s.realtime = bool(marker_kwargs.get("realtime"))
            if s.realtime and s.speedup is not None:
                raise SitlSettingsError("@pytest.mark.sitl: give speedup or realtime, not both")
        else:
            s.speedup = options.get("sitl_speedup")
        timeout = pick("timeout")
        s.timeout = float(timeout) if timeout is not None else DEFAULT_TIMEOUT_S
        overrides = dict(marker_kwargs.get("overrides") or {})
        for key, (_dest, dotted) in _SETTINGS.items():
            value = pick(key)
            if dotted is not None and value is not None:
                overrides.setdefault(dotted, value)
        s.overrides = overrides
        s.serve = bool(marker_kwargs.get("serve", True))
        return s


class SitlInstance:
    """One simulator run for one test (see the module docstring)."""

    def __init__(self, settings: SitlSettings, log_dir: Path, grace_s: float = DEFAULT_GRACE_S) -> None:
        self.settings = settings
        self.log_dir = Path(log_dir)
        self.grace_s = grace_s
        self.mavsdk_port, self.gcs_port = free_udp_ports(2)
        self.stdout_path = self.log_dir / "stdout.txt"
        self.stderr_path = self.log_dir / "stderr.txt"
        self.log_path = self.log_dir / "log.csv"
        self.json_path = self.log_dir / "summary.json"
        self.scenario_path: Path | None = None
        self.cmd: list[str] = []
        self.mavlink_served = False
        self.ended_by: str | None = None
        self._proc: subprocess.Popen[bytes] | None = None
        self._files: list[Any] = []
        self._result: SitlResult | None = None

    # the URLs a client uses; the vehicle sends to them (see mavlink_args)
    @property
    def mavsdk_url(self) -> str:
        """Where a MAVSDK script connects: ``System().connect(system_address=sitl.mavsdk_url)``."""
        return f"udpin://{LOCALHOST}:{self.mavsdk_port}"

    @property
    def gcs_url(self) -> str:
        """Where a ground station (QGroundControl, MAVProxy ``--master``) listens."""
        return f"udpin://{LOCALHOST}:{self.gcs_port}"

    @property
    def pymavlink_url(self) -> str:
        """The ground-station port in pymavlink's spelling (``mavutil.mavlink_connection``)."""
        return f"udpin:{LOCALHOST}:{self.gcs_port}"

    @property
    def pid(self) -> int | None:
        return self._proc.pid if self._proc is not None else None

    @property
    def running(self) -> bool:
        return self._proc is not None and self._proc.poll() is None

    @property
    def returncode(self) -> int | None:
        return self._proc.poll() if self._proc is not None else None

    def _scenario_source(self) -> str:
        """Validate the scenario with its overrides here; write scenario.toml when needed."""
        from sitl.scenario import load_scenario

        s = self.settings
        quick: dict[str, object] = {}
        if s.seed is not None:
            quick["seed"] = s.seed
        if s.duration is not None:
            quick["duration"] = s.duration
        scenario = load_scenario(s.scenario, {**s.overrides, **quick})  # ScenarioError: readable
        if not s.overrides:
            return s.scenario
        import tomli_w

        doc = scenario.to_dict()
        airframe = str(doc["scenario"]["airframe"])
        if "/" in airframe or "\\" in airframe or airframe.endswith(".toml"):
            doc["scenario"]["airframe"] = str(scenario.airframe_path)  # resolved, absolute
        log = doc.get("log", {})
        if isinstance(log, dict):
            log.pop("path", None)  # the fixture's --log wins
        self.scenario_path = self.log_dir / "scenario.toml"
        self.scenario_path.write_text(tomli_w.dumps(doc), encoding="utf-8")
        return str(self.scenario_path)

    def start(self) -> None:
        """Validate the scenario and start ``python -m sitl run`` (its own session, files for output)."""
        s = self.settings
        self.log_dir.mkdir(parents=True, exist_ok=True)
        source = self._scenario_source()
        flags = run_flags()
        cmd = [sys.executable, "-m", "sitl", "run", source, "--quiet", "--log", str(self.log_path)]
        if s.seed is not None:
            cmd += ["--seed", str(s.seed)]
        if s.duration is not None:
            cmd += ["--duration", str(s.duration)]
        if s.realtime:
            cmd += ["--realtime"]
        elif s.speedup is not None:
            cmd += ["--speedup", str(s.speedup)]
        served = mavlink_args(flags, self.mavsdk_port, self.gcs_port) if s.serve else []
        self.mavlink_served = bool(served)
        cmd += served
        if not s.serve and "--no-serve" in flags:
            # an [autopilot] scenario is served by default: never on the default 14540/14550 in a test
            cmd += ["--no-serve"]
        cmd += summary_args(flags, self.json_path)
        self.cmd = cmd
        out = open(self.stdout_path, "wb")  # closed in close()
        err = open(self.stderr_path, "wb")
        self._files = [out, err]
        env = dict(os.environ, PYTHONUNBUFFERED="1")
        self._proc = subprocess.Popen(
            cmd,
            stdin=subprocess.DEVNULL,
            stdout=out,
            stderr=err,
            env=env,
            start_new_session=True,  # a Ctrl-C at the terminal reaches pytest, which stops us in order
        )

    def stop(self) -> SitlResult:
        """End the run now (SIGINT, like Ctrl-C: the log is flushed, the summary printed) and
        return its result."""
        if self._proc is not None and self.ended_by is None:
            self.ended_by = stop_process(self._proc, self.grace_s)
        return self.result()

    def result(self, timeout: float | None = None) -> SitlResult:
        """Wait for the run to end (at most ``timeout`` s, default the marker's / ``--sitl-timeout``)
        and return its summary. Raises :class:`SitlError` on timeout or when the run left no
        summary (the message has the exit status and the end of its stderr)."""
        if self._result is not None:
            return self._result
        if self._proc is None:
            raise SitlError("the simulator was not started")
        wait = self.settings.timeout if timeout is None else timeout
        try:
            self._proc.wait(timeout=wait)
        except subprocess.TimeoutExpired:
            raise SitlError(f"the simulator was still running after {wait:g} s ({self.describe()})") from None
        code = self._proc.returncode
        summary = _read_json_summary(self.json_path)
        source = "json"
        if summary is None:
            text = self.stdout_path.read_text(encoding="utf-8", errors="replace")
            try:
                summary = parse_summary(text)
            except SitlError:
                raise SitlError(
                    f"the simulator exited with status {code} without a summary ({self.describe()})"
                ) from None
            source = "stdout"
            self.json_path.write_text(json.dumps(summary, indent=2, allow_nan=True), encoding="utf-8")
        if code not in (0, 130, -signal.SIGINT):
            raise SitlError(f"the simulator exited with status {code} ({self.describe()})")
        self._result = SitlResult(summary, code, self.log_dir, source, log_path=self.log_path)
        self._result.write_report()
        return self._result

    def stderr_tail(self, lines: int = 15) -> str:
        try:
            text = self.stderr_path.read_text(encoding="utf-8", errors="replace")
        except OSError:
            return ""
        return "\n".join(text.rstrip().splitlines()[-lines:])

    def describe(self) -> str:
        tail = self.stderr_tail()
        text = f"command: {shlex.join(self.cmd)}; files: {self.log_dir}"
        return text + (f"; stderr:\n{tail}" if tail else "")

    def close(self) -> None:
        """Stop the run if it is still going (SIGINT, then SIGKILL) and close the output files."""
        try:
            if self._proc is not None and self.ended_by is None:
                self.ended_by = stop_process(self._proc, self.grace_s)
        finally:
            for f in self._files:
                f.close()
        if self._result is None and self._proc is not None:
            try:  # keep summary.json in the folder for the CI artifacts, when there is a summary
                self.result(timeout=0)
            except SitlError:
                pass

    def report(self) -> str:
        """The lines a failing test's report shows about its simulator."""
        lines = [
            f"command    {shlex.join(self.cmd)}",
            f"files      {self.log_dir}",
            f"ended      {self.ended_by or 'not started'} (exit status {self.returncode})",
            f"mavlink    {'served' if self.mavlink_served else 'not served (sitl run has no --mavlink yet)'}"
            f"  mavsdk {self.mavsdk_url}  gcs {self.gcs_url}",
        ]
        tail = self.stderr_tail()
        if tail:
            lines += ["stderr (end):", tail]
        return "\n".join(lines)


# --- pytest hooks and the fixture -----------------------------------------------------------


def pytest_addoption(parser: pytest.Parser) -> None:
    group = parser.getgroup("sitl", "quadsitl simulator fixture (sitl.pytest_plugin)")
    group.addoption("--sitl-scenario", metavar="NAME|PATH", help="scenario (default: hover)")
    group.addoption("--sitl-seed", type=int, metavar="N", help="scenario seed")
    group.addoption("--sitl-duration", type=float, metavar="S", help="scenario duration [s]")
    group.addoption("--sitl-speedup", type=float, metavar="N", help="pace the runs at N x real time")
    group.addoption("--sitl-airframe", metavar="NAME|PATH", help="airframe")
    group.addoption("--sitl-payload-kg", type=float, metavar="KG", help="payload mass [kg]")
    group.addoption("--sitl-battery", metavar="MODEL", help="battery model (ideal, shepherd, thevenin)")
    group.addoption(
        "--sitl-timeout", type=float, metavar="S", help=f"result() wait [s] (default {DEFAULT_TIMEOUT_S:g})"
    )
    group.addoption(
        "--sitl-grace",
        type=float,
        default=DEFAULT_GRACE_S,
        metavar="S",
        help=f"seconds between SIGINT and SIGKILL at teardown (default {DEFAULT_GRACE_S:g})",
    )
    group.addoption(
        "--sitl-log-dir", metavar="DIR", help="keep each test's simulator files in DIR/<test id>/"
    )


def pytest_configure(config: pytest.Config) -> None:
    config.addinivalue_line(
        "markers",
        "sitl(scenario='hover', seed=None, duration=None, speedup=None, realtime=False, airframe=None, "
        "payload_kg=None, battery=None, overrides=None, timeout=None, serve=True): settings of the sitl "
        "fixture",
    )


_CALL_FAILED = pytest.StashKey[bool]()


@pytest.hookimpl(wrapper=True, tryfirst=True)
def pytest_runtest_makereport(item: pytest.Item, call: pytest.CallInfo[None]) -> Iterator[None]:
    rep = yield
    if rep.when == "call":
        item.stash[_CALL_FAILED] = rep.failed
    return rep


def _safe_node_dir(nodeid: str) -> str:
    name = re.sub(r"[^A-Za-z0-9_.-]+", "_", nodeid).strip("_")
    return name[-120:] or "test"


@pytest.fixture
def sitl(request: pytest.FixtureRequest, tmp_path: Path) -> Iterator[SitlInstance]:
    """A simulator flying for this test; see ``sitl.pytest_plugin``."""
    marker = request.node.get_closest_marker("sitl")
    kwargs = dict(marker.kwargs) if marker else {}
    if marker and marker.args:
        kwargs.setdefault("scenario", marker.args[0])
    opts = {dest: request.config.getoption(dest) for dest, _ in _SETTINGS.values() if dest}
    from sitl.scenario import ScenarioError
    from vehicle.airframe import AirframeError

    problem = ""
    try:
        settings = SitlSettings.resolve(kwargs, opts)
    except SitlSettingsError as exc:
        problem = str(exc)
    if problem:
        pytest.fail(problem, pytrace=False)
    log_root = request.config.getoption("sitl_log_dir")
    log_dir = Path(log_root) / _safe_node_dir(request.node.nodeid) if log_root else tmp_path / "sitl"
    instance = SitlInstance(settings, log_dir, grace_s=request.config.getoption("sitl_grace"))
    try:
        try:
            instance.start()
        except (ScenarioError, AirframeError) as exc:
            problem = f"sitl fixture: {exc}"
        if problem:
            pytest.fail(problem, pytrace=False)
        yield instance
    finally:
        instance.close()
        if request.node.stash.get(_CALL_FAILED, False) or (
            instance.returncode not in (None, 0, 130, -signal.SIGINT)
        ):
            request.node.add_report_section("teardown", "sitl", instance.report())
