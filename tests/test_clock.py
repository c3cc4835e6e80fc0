"""The pacer: the only wall-clock reader (sitl/clock.py)."""

from __future__ import annotations

import time

import pytest

from sitl.clock import Pacer, speed_factor


def test_speed_factor_of_each_mode():
    assert speed_factor("lockstep", 5.0) is None
    assert speed_factor("realtime", 5.0) == 1.0
    assert speed_factor("speedup", 5.0) == 5.0
    with pytest.raises(ValueError, match="clock mode"):
        speed_factor("warp", 1.0)


def test_first_wait_anchors_the_schedule_so_start_up_is_not_lateness():
    """Time spent before the first wait (e.g. the first run's numba compilation) must neither count
    as lateness nor make the simulation race to catch up; after it, sim time tracks wall time."""
    pacer = Pacer(1.0)
    time.sleep(0.2)  # start-up work before the loop begins
    pacer.wait(0)
    t0 = time.perf_counter()
    pacer.wait(100_000)  # 0.1 s of sim at 1x: the pacer must hold it back ~0.1 s of wall time
    waited = time.perf_counter() - t0
    assert waited >= 0.09
    assert pacer.lateness_percentiles_ms()["max"] < 50.0


def test_speedup_paces_at_n_times_real_time():
    pacer = Pacer(4.0)
    pacer.wait(0)
    t0 = time.perf_counter()
    pacer.wait(400_000)  # 0.4 s of sim at 4x = 0.1 s of wall time
    assert 0.09 <= time.perf_counter() - t0 < 0.5


def test_far_behind_re_anchors_instead_of_racing():
    """A stall longer than MAX_CATCH_UP_S is recorded as lateness once, then the schedule moves on:
    the next step is paced again instead of running flat out to make up the lost time."""
    from sitl.clock import MAX_CATCH_UP_S

    pacer = Pacer(1.0)
    pacer.wait(0)
    time.sleep(MAX_CATCH_UP_S + 0.2)  # a stall
    pacer.wait(4_000)  # due long ago: late
    t0 = time.perf_counter()
    pacer.wait(104_000)  # 0.1 s of sim after the stall: held back ~0.1 s, not released at once
    assert time.perf_counter() - t0 >= 0.09
    assert pacer.lateness_percentiles_ms()["max"] >= MAX_CATCH_UP_S * 1e3


def test_lateness_histogram_fixed_memory_and_percentiles_within_a_bin():
    import numpy as np

    from sitl.clock import LatenessHistogram

    h = LatenessHistogram()
    size = h.counts.nbytes
    rng = np.random.default_rng(0)
    a = rng.exponential(0.002, 20000)
    a[:10000] = 0.0  # on time
    for v in a:
        h.add(float(v))
    assert h.counts.nbytes == size and h.n == 20000  # no list of every step: memory flat
    p = h.percentiles_ms()
    for name, q in (("p95", 95), ("p99", 99)):
        assert p[name] == pytest.approx(np.percentile(a, q) * 1e3, rel=0.011)
    assert p["p50"] < 0.01 and p["max"] == pytest.approx(a.max() * 1e3)
