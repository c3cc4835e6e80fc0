"""The battery failsafe lands a full-pack flight before the pack's protection cuts off.

The invariant users rely on: hovering (with or without a payload) or flying a mission until the
battery runs low, the autopilot warns, lands and touches down softly while the pack still supplies
the motors. It failed when the estimate read the loaded pack as fuller than it was (BAT_R_INTERNAL
compensating the whole DC resistance, BAT_V_EMPTY at the open-circuit zero): a 0.5 kg hover cut off
at 9 % true charge with the estimate at 24 % and no warning; the qgc square mission fell at 14.5 m/s.
"""

from __future__ import annotations

import json
from pathlib import Path

import pytest

from sitl.cli import main
from sitl.endurance import run_endurance
from sitl.scenario import load_scenario

SQUARE = Path(__file__).parent / "data" / "missions" / "qgc_simple_square.plan"


@pytest.mark.parametrize("payload_kg", [0.0, 0.5])
def test_full_pack_hover_lands_before_the_cut_off(payload_kg):
    res = run_endurance(load_scenario("endurance", {"payload.mass_kg": payload_kg}))
    assert res.threshold_times_s["low"] is not None, res.events  # a low-battery warning was raised
    assert not res.battery_cut_off, res.events
    assert res.end_reason == "landed and disarmed"
    assert res.impact_speed_m_s is not None and res.impact_speed_m_s < 2.0
    assert res.soc_at_touchdown is not None and res.soc_at_touchdown > 0.05
    assert res.flight_time_s > 400.0  # a failsafe that lands at once would also pass the rest


def test_full_pack_mission_lands_before_the_cut_off(tmp_path, capsys):
    out = tmp_path / "fly.json"
    rc = main(["fly", str(SQUARE), "--json", str(out), "--max-impact", "2.0"])
    printed = capsys.readouterr().out
    assert rc == 0, printed
    assert "Low battery level" in printed
    data = json.loads(out.read_text())
    assert not data["battery_cut_off"], data
    assert data["impact_speed_m_s"] < 2.0
