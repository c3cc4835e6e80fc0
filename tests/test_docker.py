"""docker/Dockerfile and docker/compose.yaml, checked without a Docker engine (none runs here).

What can be checked without building: the Dockerfile installs the project with the README's own
commands, runs as a non-root user, exposes the simulator's default ports and has ``sitl`` as entry
point with a valid default command; the compose file parses, has the simulator and the mission
runner, its ``sitl`` command is a valid invocation (parsed by ``sitl.cli.build_parser()``, then
run, shortened, outside Docker), its ports are the defaults, and the mission runner runs the
example MAVSDK script against the simulator's service.
"""

from __future__ import annotations

import json
import re
import shlex
import subprocess
import sys
import tomllib
from pathlib import Path

import pytest
import yaml

from sitl.cli import build_parser

ROOT = Path(__file__).resolve().parents[1]
DOCKERFILE = ROOT / "docker" / "Dockerfile"
COMPOSE = ROOT / "docker" / "compose.yaml"
IMAGE_ROOT = "/opt/quadsitl"  # WORKDIR of the install in the Dockerfile: the repository's copy
MISSION_SCRIPT = "examples/mavsdk_mission.py"  # the example the mission runner flies (issue 7)


def _default_ports() -> dict[str, int]:
    """The simulator's default ports, from the code where it exists, else as documented (issue 4)."""
    ports = {"mavsdk": 14540, "gcs": 14550, "px4": 4560}
    try:
        from bridges.mavlink.links import DEFAULT_URLS

        ports["mavsdk"], ports["gcs"] = (int(u.rsplit(":", 1)[1]) for u in DEFAULT_URLS)
    except ImportError:
        pass
    try:
        from bridges.px4.backend import SIM_TCP_BASE_PORT

        ports["px4"] = int(SIM_TCP_BASE_PORT)
    except ImportError:
        pass
    return ports


def _instructions(text: str) -> list[tuple[str, str]]:
    """Dockerfile instructions as (INSTRUCTION, arguments), continuation lines joined."""
    out: list[tuple[str, str]] = []
    pending = ""
    for raw in text.splitlines():
        line = raw.strip()
        if not pending and (not line or line.startswith("#")):
            continue
        if line.endswith("\\"):
            pending += line[:-1].strip() + " "
            continue
        line = pending + line
        pending = ""
        word, _, rest = line.partition(" ")
        out.append((word.upper(), rest.strip()))
    assert not pending, "Dockerfile ends in a line continuation"
    return out


@pytest.fixture(scope="module")
def dockerfile() -> list[tuple[str, str]]:
    return _instructions(DOCKERFILE.read_text(encoding="utf-8"))


@pytest.fixture(scope="module")
def compose() -> dict:
    doc = yaml.safe_load(COMPOSE.read_text(encoding="utf-8"))
    assert isinstance(doc, dict)
    return doc


def _readme_install_steps() -> list[str]:
    """The README's set-up command (the first code line that pip-installs the project), up to its
    last ``pip install`` (what follows runs the simulator)."""
    readme = (ROOT / "README.md").read_text(encoding="utf-8")
    for line in readme.splitlines():
        if line.startswith("    ") and "pip install" in line:
            steps = [s.strip() for s in line.strip().split("&&")]
            last = max(i for i, s in enumerate(steps) if "pip install" in s)
            return steps[: last + 1]
    raise AssertionError("the README has no set-up command with pip install")


def _exec_form(args: str) -> list[str]:
    value = json.loads(args)
    assert isinstance(value, list) and all(isinstance(v, str) for v in value), args
    return value


# --- Dockerfile -----------------------------------------------------------------------------


def test_base_image_is_slim_python_of_the_supported_version(dockerfile: list[tuple[str, str]]) -> None:
    froms = [a for i, a in dockerfile if i == "FROM"]
    assert len(froms) == 1
    m = re.fullmatch(r"python:(\d+)\.(\d+)-slim(?:-\w+)?", froms[0])
    assert m, froms[0]
    meta = tomllib.loads((ROOT / "pyproject.toml").read_text(encoding="utf-8"))
    need = re.fullmatch(r">=(\d+)\.(\d+)", meta["project"]["requires-python"])
    assert need and (int(m[1]), int(m[2])) >= (int(need[1]), int(need[2]))


def test_install_steps_are_the_readmes(dockerfile: list[tuple[str, str]]) -> None:
    steps = _readme_install_steps()
    assert steps == ["python3 -m venv .venv", ".venv/bin/pip install -e ."]  # what we compare
    runs = [[s.strip() for s in a.split("&&")] for i, a in dockerfile if i == "RUN"]
    assert any(run[k : k + len(steps)] == steps for run in runs for k in range(len(run))), (
        f"no RUN line runs the README's install {' && '.join(steps)!r}; RUN lines: {runs}"
    )
    # in the copied tree, so that the venv is where the README puts it
    workdir, copied = "/", False
    for instr, a in dockerfile:
        if instr == "WORKDIR":
            workdir = a
        elif instr == "COPY" and a == ". .":
            copied = workdir == IMAGE_ROOT
        elif instr == "RUN" and steps[0] in a:
            assert workdir == IMAGE_ROOT and copied, "the install runs in the copied tree"
            break
    env = " ".join(a for i, a in dockerfile if i == "ENV")
    assert f"PATH={IMAGE_ROOT}/.venv/bin:$PATH" in env


def test_runs_as_a_non_root_user(dockerfile: list[tuple[str, str]]) -> None:
    users = [(k, a) for k, (i, a) in enumerate(dockerfile) if i == "USER"]
    assert users, "no USER instruction: the container would run as root"
    k_last, user = users[-1]
    assert user not in ("root", "0") and not user.startswith(("root:", "0:"))
    assert any(i == "RUN" and "useradd" in a and a.split()[-1] == user for i, a in dockerfile)
    k_entry = next(k for k, (i, _) in enumerate(dockerfile) if i == "ENTRYPOINT")
    assert k_last < k_entry


def test_exposes_the_default_ports(dockerfile: list[tuple[str, str]]) -> None:
    exposed = {p for i, a in dockerfile if i == "EXPOSE" for p in a.split()}
    ports = _default_ports()
    assert exposed == {f"{ports['mavsdk']}/udp", f"{ports['gcs']}/udp", f"{ports['px4']}/tcp"}


def test_entrypoint_is_sitl_and_the_default_command_is_valid(dockerfile: list[tuple[str, str]]) -> None:
    entry = [_exec_form(a) for i, a in dockerfile if i == "ENTRYPOINT"]
    assert entry == [["sitl"]]
    meta = tomllib.loads((ROOT / "pyproject.toml").read_text(encoding="utf-8"))
    assert "sitl" in meta["project"]["scripts"]
    (cmd,) = [_exec_form(a) for i, a in dockerfile if i == "CMD"]
    args = build_parser().parse_args(cmd)
    assert args.command == "run"
    # the build-time warm-up is a valid invocation too
    warm = [a for i, a in dockerfile if i == "RUN" and a.startswith("sitl ")]
    for line in warm:
        build_parser().parse_args(shlex.split(line)[1:])


def test_dockerignore_keeps_the_host_venv_out() -> None:
    ignore = (ROOT / "docker" / "Dockerfile.dockerignore").read_text(encoding="utf-8").split()
    assert ".venv" in ignore and ".git" in ignore


# --- compose --------------------------------------------------------------------------------


def test_compose_has_the_simulator_and_the_mission_runner(compose: dict) -> None:
    services = compose["services"]
    assert set(services) == {"sitl", "mission"}
    for svc in services.values():
        build = svc["build"]
        assert (COMPOSE.parent / build["context"] / build["dockerfile"]).resolve() == DOCKERFILE
    assert services["mission"]["depends_on"] == ["sitl"]
    # the classic MAVSDK-Python API (what the example imports) ships as mavsdk-grpc since 4.0
    assert services["mission"]["build"]["args"]["EXTRA_PIP"].split() == ["mavsdk-grpc"]


def test_compose_sitl_command_is_a_valid_invocation(compose: dict) -> None:
    cmd = compose["services"]["sitl"]["command"]
    assert isinstance(cmd, list) and all(isinstance(c, str) for c in cmd)
    # the image's entry point is `sitl`: the command is its arguments. Unknown flags fail here.
    args = build_parser().parse_args(cmd)
    assert args.command == "run"
    # it serves MAVLink to the other containers on the default ports
    ports = _default_ports()
    assert args.mavlink == [f"udpin://0.0.0.0:{ports['mavsdk']}", f"udpin://0.0.0.0:{ports['gcs']}"]


def test_compose_sitl_command_runs_outside_docker(compose: dict) -> None:
    """The same arguments, shortened (a later --duration wins in argparse), with the links moved
    from 0.0.0.0 and the default ports (the compose network's) to free ports on 127.0.0.1."""
    from sitl.pytest_plugin import free_udp_ports

    cmd = list(compose["services"]["sitl"]["command"])
    links = [k for k, c in enumerate(cmd) if c.startswith(("udpin://", "udpout://", "tcpin://"))]
    for k, port in zip(links, free_udp_ports(len(links)), strict=True):
        scheme = cmd[k].split("://", 1)[0]
        cmd[k] = f"{scheme}://127.0.0.1:{port}"
    proc = subprocess.run(
        [sys.executable, "-m", "sitl", *cmd, "--duration", "0.3"],
        capture_output=True,
        text=True,
        timeout=120,
        cwd=ROOT,
    )
    assert proc.returncode == 0, proc.stderr
    assert "sim time      0.300 s" in proc.stdout
    for k in links:  # it served on the links it was given
        assert cmd[k] in proc.stderr


def test_compose_ports_are_the_defaults_on_loopback(compose: dict) -> None:
    ports = _default_ports()
    published = compose["services"]["sitl"]["ports"]
    want = {f"{ports['mavsdk']}/udp", f"{ports['gcs']}/udp"}
    seen = set()
    for spec in published:
        host_ip, host_port, container = spec.split(":")
        assert host_ip == "127.0.0.1", f"{spec}: publish on the host's loopback only"
        assert container.split("/")[0] == host_port
        seen.add(container)
    assert seen == want


def test_zero_address_only_in_the_simulator_command(compose: dict) -> None:
    """0.0.0.0 is acceptable inside the simulator's container (the compose network) and nowhere else."""

    def strings(node: object, path: str) -> list[tuple[str, str]]:
        if isinstance(node, dict):
            return [s for k, v in node.items() for s in strings(v, f"{path}.{k}")]
        if isinstance(node, list):
            return [s for k, v in enumerate(node) for s in strings(v, f"{path}[{k}]")]
        return [(path, str(node))]

    for path, value in strings(compose, ""):
        if "0.0.0.0" in value:
            assert path.startswith(".services.sitl.command["), f"{path} = {value}"


def test_mission_runner_flies_the_example_against_the_simulator(compose: dict) -> None:
    mission = compose["services"]["mission"]
    assert mission["entrypoint"] == ["python"]
    script, url, *_ = mission["command"]
    assert script == f"{IMAGE_ROOT}/{MISSION_SCRIPT}"
    local = ROOT / MISSION_SCRIPT
    # the script imports the package the image installs (EXTRA_PIP mavsdk-grpc -> mavsdk_grpc)
    assert "from mavsdk_grpc import System" in local.read_text(encoding="utf-8")
    m = re.fullmatch(r"(udpout|udp|tcp)://([\w.-]+):(\d+)", url)
    assert m, url
    assert m[2] == "sitl", "the mission runner reaches the simulator by its service name"
    assert int(m[3]) == _default_ports()["mavsdk"]


# --- README ---------------------------------------------------------------------------------


def test_readme_says_the_image_was_not_built_here() -> None:
    readme = (ROOT / "README.md").read_text(encoding="utf-8")
    section = readme.split("## Docker", 1)
    assert len(section) == 2, "the README has no Docker section"
    body = section[1].split("\n## ", 1)[0]
    assert "docker/Dockerfile" in body and "docker/compose.yaml" in body
    assert "not built" in body
