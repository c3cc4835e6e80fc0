"""examples/ci/: the GitHub Actions workflow a user copies, and the example user test it runs.

The workflow cannot run here; what it relies on is checked: it parses, installs the project by
its name, runs pytest with options the plugin really has, uploads the report and the logs even on
failure. The example user test is run through pytester with the workflow's own pytest options: it
passes with 0.5 kg, fails on demand with a payload too heavy to carry (one readable line), and
leaves pytest's JUnit XML and the per-test simulator files where the upload step looks for them.
"""

from __future__ import annotations

import json
import shlex
import shutil
import tomllib
import xml.etree.ElementTree as ET
from pathlib import Path

import pytest
import yaml

from sitl import pytest_plugin
from sitl.cli import build_parser

pytest_plugins = ["pytester"]

ROOT = Path(__file__).resolve().parents[1]
WORKFLOW = ROOT / "examples" / "ci" / "github-actions.yml"
EXAMPLE_TEST = ROOT / "examples" / "ci" / "test_hover_payload.py"


@pytest.fixture(scope="module")
def workflow() -> dict:
    doc = yaml.safe_load(WORKFLOW.read_text(encoding="utf-8"))
    assert isinstance(doc, dict)
    return doc


def _steps(workflow: dict) -> list[dict]:
    (job,) = workflow["jobs"].values()
    return job["steps"]


def _uses(steps: list[dict], action: str) -> dict:
    found = [s for s in steps if str(s.get("uses", "")).split("@")[0] == action]
    assert len(found) == 1, f"one step uses {action}"
    return found[0]


def _pytest_step(steps: list[dict]) -> list[str]:
    runs = [shlex.split(s["run"]) for s in steps if "-m pytest" in s.get("run", "")]
    assert len(runs) == 1
    argv = runs[0]
    assert argv[:3] == ["python", "-m", "pytest"]
    return argv[3:]


class _OptionRecorder:
    """Stands in for pytest's Parser to list the options the plugin adds."""

    def __init__(self) -> None:
        self.options: set[str] = set()

    def getgroup(self, *_args: object, **_kw: object) -> _OptionRecorder:
        return self

    def addoption(self, *names: str, **_kw: object) -> None:
        self.options.update(names)


def test_workflow_installs_and_runs_with_real_options(workflow: dict) -> None:
    assert workflow.get("on", workflow.get(True))  # YAML 1.1 reads the bare key `on` as true
    steps = _steps(workflow)
    _uses(steps, "actions/checkout")
    setup = _uses(steps, "actions/setup-python")
    assert str(setup["with"]["python-version"]) == "3.11"
    (job,) = workflow["jobs"].values()
    meta = tomllib.loads((ROOT / "pyproject.toml").read_text(encoding="utf-8"))
    assert job["env"]["QUADSITL"] == meta["project"]["name"]
    assert any('pip install "$QUADSITL"' in s.get("run", "") for s in steps)

    args = _pytest_step(steps)
    recorder = _OptionRecorder()
    pytest_plugin.pytest_addoption(recorder)  # type: ignore[arg-type]
    for arg in args:
        if arg.startswith("--sitl-"):
            assert arg.split("=", 1)[0] in recorder.options, f"{arg}: the plugin has no such option"
    opts = dict(a.split("=", 1) for a in args if a.startswith("--") and "=" in a)
    assert opts["--junitxml"].endswith(".xml") and "--sitl-log-dir" in opts

    upload = _uses(steps, "actions/upload-artifact")
    assert upload["if"] == "always()", "the reports are uploaded when the tests fail too"
    paths = upload["with"]["path"].split()
    assert any(Path(opts["--junitxml"]).match(p) for p in paths)
    assert any(p.rstrip("/") == opts["--sitl-log-dir"] for p in paths)
    # any `sitl` command in a step is a valid invocation today
    for s in steps:
        for line in s.get("run", "").splitlines():
            if line.strip().startswith("sitl "):
                build_parser().parse_args(shlex.split(line)[1:])


def _run_example(pytester: pytest.Pytester, workflow: dict) -> tuple[pytest.RunResult, Path]:
    shutil.copy(EXAMPLE_TEST, pytester.path / EXAMPLE_TEST.name)
    shutil.copy(EXAMPLE_TEST.with_name("square.waypoints"), pytester.path / "square.waypoints")
    args = [a for a in _pytest_step(_steps(workflow)) if a.startswith("--")]
    result = pytester.runpytest_inprocess("-p", "no:cacheprovider", *args)
    return result, pytester.path


def _junit(path: Path) -> ET.Element:
    """pytest's own report (not ours: it has zoned timestamps and failures without a type, which the
    strict schema of tests/data refuses, so only its structure is checked)."""
    root = ET.parse(path).getroot()
    assert root.tag == "testsuites" and len(root.findall("testsuite")) == 1
    return root


@pytest.mark.long
def test_example_user_test_passes_with_the_workflow_options(
    pytester: pytest.Pytester, workflow: dict
) -> None:
    result, where = _run_example(pytester, workflow)
    result.assert_outcomes(passed=1)
    root = _junit(where / "reports" / "junit.xml")
    assert root.find("testsuite").get("failures") == "0"
    (summary,) = (where / "reports" / "sitl").glob("*/summary.json")
    data = json.loads(summary.read_text())
    # a real mission over MAVLink: took off, flew the square, came back and landed with its reserve
    assert data["flight_end"] == "landed" and data["max_altitude_m"] > 9.0
    assert data["landing_soc"] > 0.2 and data["flight_time_s"] > 60.0 and data["interrupted"] is True
    assert (summary.parent / "scenario.toml").read_text().count("mass_kg = 0.5") == 1


def test_example_user_test_fails_on_demand_with_a_heavy_payload(
    pytester: pytest.Pytester, workflow: dict, monkeypatch: pytest.MonkeyPatch
) -> None:
    monkeypatch.setenv("PAYLOAD_KG", "10")
    result, where = _run_example(pytester, workflow)
    result.assert_outcomes(failed=1)
    result.stdout.fnmatch_lines(
        [
            "E * AssertionError: requirement not met: landing state of charge not measured"
            " (required 20.0 %) (never took off)*"
        ]
    )
    root = _junit(where / "reports" / "junit.xml")
    failure = root.find("testsuite/testcase/failure")
    assert failure is not None and "landing state of charge" in failure.get("message", "")
