"""Same scenario + same seed -> byte-identical logs; another seed -> another log (sitl/runner.py).

Wind gusts are the seeded random input that reaches the physics (and so the log): a first-order
Gauss-Markov process per axis drawn from the scenario seed (Simulation.update_wind).
"""

from __future__ import annotations

from pathlib import Path

from sitl.runner import run_scenario
from sitl.scenario import load_scenario, scenario_from_dict


def _gusty(seed: int):
    doc = load_scenario("hover").to_dict()
    doc["scenario"]["seed"] = seed
    doc["scenario"]["duration_s"] = 1.5
    doc["wind"] = {"velocity_ned_m_s": [2.0, -1.0, 0.0], "gust_std_m_s": 3.0, "gust_tau_s": 0.5}
    doc["log"] = {"rate_hz": 100.0}
    return scenario_from_dict(doc, label="gusty")


def _run(scenario, path: Path) -> bytes:
    result = run_scenario(scenario, log_path=path, progress=False)
    assert result.log_rows > 100
    return path.read_bytes()


def test_same_seed_gives_identical_log(tmp_path):
    a = _run(_gusty(7), tmp_path / "a.csv")
    b = _run(_gusty(7), tmp_path / "b.csv")
    assert a == b


def test_different_seed_gives_different_log(tmp_path):
    a = _run(_gusty(7), tmp_path / "a.csv")
    c = _run(_gusty(8), tmp_path / "c.csv")
    assert a != c
    # same header, same times: only the seeded quantities differ
    la, lc = a.decode().splitlines(), c.decode().splitlines()
    assert la[0] == lc[0] and len(la) == len(lc)
    assert [row.split(",")[0] for row in la] == [row.split(",")[0] for row in lc]
