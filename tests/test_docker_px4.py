"""docker/compose.px4.yaml, checked without a Docker engine (none runs here).

The file parses; its three services agree with each other and with the simulator: the simulator's
command is a valid ``sitl run --autopilot px4`` invocation; the px4 service runs, from a build
folder the user gives (PX4_BUILD_DIR, mounted read-only: the repository builds no PX4), exactly
the start line the simulator prints for that instance, in the simulator's network namespace; the
mission runner flies the example on PX4's MAVSDK port of that instance. With ``PX4_BIN`` set (a PX4
v1.16 SITL build), the three commands run outside Docker, on a free instance, and the example
mission flies to the landing.
"""

from __future__ import annotations

import os
import random
import socket
import subprocess
import sys
import tempfile
import time
from pathlib import Path

import pytest
from mavlink_util import port_free, stop_px4_and_simulator

from sitl.cli import build_parser

yaml = pytest.importorskip("yaml")

ROOT = Path(__file__).resolve().parents[1]
COMPOSE = ROOT / "docker" / "compose.px4.yaml"
IMAGE_ROOT = "/opt/quadsitl"
PX4_BIN = os.environ.get("PX4_BIN", "")


@pytest.fixture(scope="module")
def services() -> dict:
    doc = yaml.safe_load(COMPOSE.read_text(encoding="utf-8"))
    return doc["services"]


def _instance(services: dict) -> int:
    args = build_parser().parse_args(services["sitl"]["command"])
    return args.instance


def test_the_simulator_runs_the_px4_backend(services):
    assert set(services) == {"sitl", "px4", "mission"}
    sitl = services["sitl"]
    assert (COMPOSE.parent / sitl["build"]["context"] / sitl["build"]["dockerfile"]).resolve() == (
        ROOT / "docker" / "Dockerfile"
    )
    args = build_parser().parse_args(sitl["command"])
    assert args.command == "run" and args.autopilot == "px4" and args.instance >= 1
    assert sitl["build"]["args"]["EXTRA_PIP"].split() == ["mavsdk-grpc"]  # the example's API


def test_px4_runs_the_start_line_the_simulator_prints(services):
    from bridges.px4 import Px4Config

    inst = _instance(services)
    px4 = services["px4"]
    assert px4["network_mode"] == "service:sitl" and px4["depends_on"] == ["sitl"]
    (mount,) = px4["volumes"]
    assert mount["type"] == "bind" and mount["read_only"] and mount["target"] == "/px4"
    assert mount["source"].startswith("${PX4_BUILD_DIR:?")  # the user's own build, required
    # what `sitl run --autopilot px4 --instance N` prints, word for word
    line = Px4Config(instance=inst).px4_command().split()
    env = [w for w in line if "=" in w]
    assert dict(w.split("=", 1) for w in env) == px4["environment"]
    assert line[len(env) :] == ["bin/px4", "-i", str(inst)]
    assert px4["command"][:3] == ["/px4/bin/px4", "-i", str(inst)]
    assert px4["command"][3:] == ["-d", "/px4/etc"]  # the ROMFS of the build folder
    assert px4["working_dir"] in px4["tmpfs"]


def test_mission_flies_the_example_on_px4s_mavsdk_port(services):
    inst = _instance(services)
    mission = services["mission"]
    assert mission["network_mode"] == "service:sitl" and mission["depends_on"] == ["px4"]
    assert mission["entrypoint"] == ["python"]
    script, url = mission["command"]
    assert (
        script == f"{IMAGE_ROOT}/examples/mavsdk_mission.py"
        and (ROOT / script[len(IMAGE_ROOT) + 1 :]).exists()
    )
    assert url == f"udpin://0.0.0.0:{14540 + inst}"


def test_no_script_here_builds_px4():
    """PX4 is built with PX4's own instructions; the repository carries no build of fetched code."""
    text = COMPOSE.read_text(encoding="utf-8")
    assert "docs.px4.io" in text and "PX4_BUILD_DIR" in text
    assert not [p for p in (ROOT / "docker").iterdir() if "build" in p.name.lower()]


@pytest.mark.px4
@pytest.mark.timeout(900)
@pytest.mark.skipif(
    not (PX4_BIN and os.access(PX4_BIN, os.X_OK)),
    reason="PX4_BIN does not point at a PX4 SITL binary (build/px4_sitl_default/bin/px4)",
)
def test_the_three_commands_fly_the_example_mission_outside_docker(services):
    """The compose commands on this machine (one network namespace, as the services share one), the
    instance moved to a free one (never the default ports), /px4 = PX4_BIN's build folder."""
    pytest.importorskip("mavsdk_grpc")
    inst0 = _instance(services)
    for inst in random.sample(range(2, 10), 8):
        udp = [
            14540 + inst,
            14580 + inst,
            14030 + inst,
            14280 + inst,
            14130 + inst,
            14380 + inst,
            18570 + inst,
        ]
        if port_free(socket.SOCK_STREAM, 4560 + inst) and all(port_free(socket.SOCK_DGRAM, p) for p in udp):
            break
    else:
        pytest.skip("no PX4 instance 2..9 with free ports")
    build = Path(PX4_BIN).resolve().parent.parent

    def moved(cmd: list[str]) -> list[str]:
        out = []
        for k, word in enumerate(cmd):
            if word == str(inst0) and k and cmd[k - 1] in ("--instance", "-i"):
                word = str(inst)
            word = word.replace(f":{14540 + inst0}", f":{14540 + inst}").replace("/px4/", f"{build}/")
            out.append(word.replace(IMAGE_ROOT, str(ROOT)))
        return out

    work = Path(tempfile.mkdtemp(prefix="px4compose-"))
    sim = subprocess.Popen(
        [sys.executable, "-m", "sitl", *moved(services["sitl"]["command"])],
        stdout=subprocess.PIPE,
        stderr=subprocess.PIPE,
        text=True,
    )
    px4 = mission = None
    try:
        deadline = time.monotonic() + 60
        while port_free(socket.SOCK_STREAM, 4560 + inst):
            assert sim.poll() is None, sim.communicate()[1]
            assert time.monotonic() < deadline, "simulator did not listen within 60 s"
            time.sleep(0.2)
        env = dict(os.environ, **services["px4"]["environment"])
        px4 = subprocess.Popen(
            moved(services["px4"]["command"]),
            cwd=work,
            env=env,
            stdout=open(work / "px4.log", "w"),  # noqa: SIM115 (closed with the process)
            stderr=subprocess.STDOUT,
        )
        script, url = moved(services["mission"]["command"])
        mission = subprocess.run(
            [sys.executable, script, url, "--grpc-port", str(50100 + inst), "--timeout", "400"],
            capture_output=True,
            text=True,
            timeout=600,
        )
    finally:
        _, sim_err, px4_log = stop_px4_and_simulator(px4, sim, work)
        print(f"PX4 instance {inst}; mission runner:\n" + (mission.stdout[-2000:] if mission else ""))
        print("simulator log:\n" + sim_err[-2000:])
        print("PX4 log (tail):\n" + px4_log[-2000:])
    assert mission.returncode == 0, mission.stderr[-2000:]
    assert "-- Landed" in mission.stdout and "Mission progress: 3/3" in mission.stdout
    assert f"bin/px4 -i {inst}" in sim_err  # the start line the px4 service runs
