"""docker/compose.sweep.yaml, checked without a Docker engine (none runs here).

The file parses; the scheduler and the workers run commands that Dask's own command-line parsers
accept (``dask scheduler`` on 8786, ``dask worker tcp://scheduler:8786`` single-threaded); the sweep
service runs a valid ``sitl sweep`` invocation (``sitl.cli.build_parser()``) of a sweep file that is
in the repository, against that scheduler; the image gets the ``sweep`` extra's packages; the
published port binds 127.0.0.1.
"""

from __future__ import annotations

import re
import tomllib
from pathlib import Path

import pytest

from sitl.cli import build_parser

yaml = pytest.importorskip("yaml")
pytest.importorskip("distributed")

ROOT = Path(__file__).resolve().parents[1]
COMPOSE = ROOT / "docker" / "compose.sweep.yaml"


@pytest.fixture(scope="module")
def services() -> dict:
    doc = yaml.safe_load(COMPOSE.read_text(encoding="utf-8"))
    return doc["services"]


def test_scheduler_and_workers_run_valid_dask_commands(services):
    from distributed.cli.dask_scheduler import main as scheduler_cli
    from distributed.cli.dask_worker import main as worker_cli

    sch, wrk = services["scheduler"], services["worker"]
    assert sch["entrypoint"] == ["dask"] and sch["command"][0] == "scheduler"
    params = scheduler_cli.make_context("dask scheduler", sch["command"][1:]).params
    assert int(params["port"]) == 8786
    assert sch["ports"] == ["127.0.0.1:8786:8786"]
    assert wrk["entrypoint"] == ["dask"] and wrk["command"][0] == "worker"
    params = worker_cli.make_context("dask worker", wrk["command"][1:]).params
    assert params["scheduler"] == "tcp://scheduler:8786" and params["nthreads"] == 1


def test_sweep_service_is_a_valid_sitl_sweep_of_a_file_in_the_repo(services):
    sw = services["sweep"]
    assert sw["entrypoint"] == ["sitl"]
    args = build_parser().parse_args(sw["command"])
    assert args.command == "sweep" and args.scheduler == "tcp://scheduler:8786"
    host, container = sw["volumes"][0].split(":")
    local = (COMPOSE.parent / host).resolve() / Path(args.file).relative_to(container)
    assert local.is_file(), local


def test_image_gets_the_sweep_extra(services):
    extra = services["scheduler"]["build"]["args"]["EXTRA_PIP"].split()
    wanted = tomllib.loads((ROOT / "pyproject.toml").read_text())["project"]["optional-dependencies"]["sweep"]
    names = {re.split(r"[<>=]", w)[0] for w in wanted}
    assert set(extra) == names
    assert all(s.get("image") == "quadsitl-sweep:latest" for s in services.values())
