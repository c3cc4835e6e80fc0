"""A short seeded run of bench/fuzz.py (issue 11): a served vehicle flying at 10 m takes a few
thousand hostile datagrams (random bytes, truncated/bit-flipped frames, extreme values in valid
frames of every handled type, mission/param/command/offboard abuse, floods) and keeps holding."""

from __future__ import annotations

import pytest

from bench import fuzz


@pytest.mark.timeout(180)
def test_short_seeded_fuzz_run_flying_vehicle_survives_and_holds():
    r = fuzz.run(packets=3000, seed=11, flying=True, sockets=16, speedup=5.0, probe_timeout_s=2.0)
    assert r["crashes"] == 0, r["error"]
    assert r["probes_sent"] >= 1 and r["probes_unanswered"] == 0, r
    assert r["non_finite_in_state"] == [], r
    assert r["handler_errors"] == 0, r["faults"]  # every exception is a defect of the edge
    assert r["rx_bad_frames"] > 0 and r["rx_truncated"] > 0 and r["refused"] > 0  # it did fuzz
    assert r["armed_end"] and r["mode_end"] == "HOLD"
    assert r["alt_start_m"] - 1.0 < r["alt_min_m"] and r["alt_max_m"] < r["alt_start_m"] + 1.0, r


@pytest.mark.timeout(180)
def test_short_seeded_fuzz_run_on_the_ground_anything_goes():
    r = fuzz.run(packets=2000, seed=12, flying=False, sockets=16, speedup=5.0, probe_timeout_s=2.0)
    assert r["crashes"] == 0, r["error"]
    assert r["probes_unanswered"] == 0 and r["non_finite_in_state"] == [], r
    assert r["handler_errors"] == 0, r["faults"]
