"""Flight paths: ramp, circle, line, CSV table (happy path and errors naming line and column)."""

from __future__ import annotations

import math

import numpy as np
import pytest

from sitl.paths import (
    CirclePath,
    FilteredPath,
    LibraryCirclePath,
    LinePath,
    RampPath,
    TablePath,
    library_circle_path,
    load_path_csv,
    parse_path_csv,
    path_from_dict,
    setpoint_stream,
)


def test_ramp_is_the_papers_5_m_in_5_s() -> None:
    r = RampPath()
    assert np.allclose(r.position_ned(-1.0), [0, 0, 0])
    assert np.allclose(r.position_ned(2.5), [0, 0, -2.5])  # altitude = -z
    assert np.allclose(r.position_ned(5.0), [0, 0, -5.0])
    assert np.allclose(r.position_ned(9.0), [0, 0, -5.0])
    assert np.allclose(r.velocity_ned(1.0), [0, 0, -1.0])
    assert np.allclose(r.velocity_ned(6.0), [0, 0, 0])


def test_circle_values_and_speed() -> None:
    c = CirclePath(radius_m=2.0, period_s=4.0, centre_ned_m=(1.0, 2.0, -5.0), start_time_s=1.0)
    assert np.allclose(c.position_ned(0.0), [3.0, 2.0, -5.0])  # holds the start point (north of centre)
    assert np.allclose(c.position_ned(2.0), [1.0, 4.0, -5.0])  # a quarter turn clockwise: east
    assert np.allclose(c.position_ned(5.0), [3.0, 2.0, -5.0])
    assert np.linalg.norm(c.velocity_ned(3.3)) == pytest.approx(2 * math.pi * 2.0 / 4.0)
    # the velocity is the derivative of the position
    h = 1e-6
    assert np.allclose(
        (c.position_ned(3.3 + h) - c.position_ned(3.3 - h)) / (2 * h), c.velocity_ned(3.3), atol=1e-5
    )


def test_library_circle_path_matches_the_block() -> None:
    raw = LibraryCirclePath()
    assert np.allclose(raw.position_ned(1.0), [0.25, -0.25, 0.0])  # library (0.25, 0.25) z-up -> NED
    assert np.allclose(raw.position_ned(4.0), [0.25, -2.25, 0.0])  # after the y ramp at 3..3.5 s
    assert np.allclose(raw.position_ned(11.25), [2.25, -0.25, 0.0])  # quarter period after 10 s
    # radius 2 about (0.25, -0.25) from 10 s on
    for t in (10.3, 12.1, 14.9):
        p = raw.position_ned(t)
        assert math.hypot(p[0] - 0.25, p[1] + 0.25) == pytest.approx(2.0)
    f = library_circle_path()
    assert np.allclose(f.position_ned(0.0), [0, 0, 0])  # FirstOrder y_start = 0
    # after 5 time constants the 0.2 s filter has (almost) reached the held value
    assert np.allclose(f.position_ned(2.9), [0.25, -0.25, 0.0], atol=2e-3)


def test_first_order_filter_is_exact_on_a_ramp() -> None:
    ramp = RampPath(height_m=1.0, duration_s=1.0, direction_ned=(1.0, 0.0, 0.0))  # u = t for t < 1 s
    f = FilteredPath(ramp, 0.2, initial_ned_m=(0, 0, 0))
    for t in (0.1, 0.2, 0.5, 0.9):
        y = t - 0.2 * (1.0 - math.exp(-t / 0.2))
        assert f.position_ned(t)[0] == pytest.approx(y, abs=1e-9)
        assert f.velocity_ned(t)[0] == pytest.approx(1.0 - math.exp(-t / 0.2), abs=1e-9)


def test_line_by_speed_and_by_duration() -> None:
    a, b = (0.0, 0.0, -2.0), (3.0, 4.0, -2.0)
    by_speed = LinePath(a, b, speed_m_s=1.0, start_time_s=2.0)
    assert by_speed.duration_s == pytest.approx(5.0)
    assert np.allclose(by_speed.position_ned(1.0), a)
    assert np.allclose(by_speed.position_ned(4.5), [1.5, 2.0, -2.0])
    assert np.allclose(by_speed.position_ned(8.0), b)
    assert np.allclose(by_speed.velocity_ned(3.0), [0.6, 0.8, 0.0])
    by_time = LinePath(a, b, duration_s=10.0)
    assert np.allclose(by_time.velocity_ned(5.0), [0.3, 0.4, 0.0])
    with pytest.raises(ValueError, match="exactly one"):
        LinePath(a, b)


def test_csv_happy_path_ned_and_up(tmp_path) -> None:
    f = tmp_path / "p.csv"
    f.write_text("# a table\nt_s,x_m,y_m,z_m\n0,0,0,0\n2,2,0,-4\n4,2,2,-4\n", encoding="utf-8")
    p = load_path_csv(f)
    assert isinstance(p, TablePath)
    assert np.allclose(p.position_ned(1.0), [1.0, 0.0, -2.0])
    assert np.allclose(p.velocity_ned(1.0), [1.0, 0.0, -2.0])
    assert np.allclose(p.position_ned(10.0), [2.0, 2.0, -4.0])
    up = parse_path_csv("up_m,t_s,x_m,y_m\n4,0,0,0\n", label="u.csv")  # any column order, altitude up
    assert np.allclose(up.position_ned(0.0), [0.0, 0.0, -4.0])
    assert np.allclose(
        path_from_dict({"kind": "csv", "file": "p.csv"}, base_dir=tmp_path).position_ned(2.0), [2, 0, -4]
    )


@pytest.mark.parametrize(
    ("text", "where"),
    [
        ("t_s,x_m,y_m,z_m\n0,0,0,0\n1,0,abc,0\n", "line 3, column y_m"),
        ("t_s,x_m,y_m,z_m\n0,0,0,0\n1,0,0\n", "line 3, column 4"),
        ("t_s,x_m,y_m,z_m\n0,0,0,0\n\n0,1,0,0\n", "line 4, column t_s"),
        ("t_s,x_m,north,z_m\n0,0,0,0\n", "line 1, column 3"),
        ("# only a comment\nt_s,x_m,y_m,z_m\n1,0,0,nan\n", "line 3, column z_m"),
    ],
)
def test_bad_csv_names_line_and_column(text: str, where: str) -> None:
    with pytest.raises(ValueError, match=where):
        parse_path_csv(text, label="bad.csv")


def test_setpoint_stream_rate_and_values() -> None:
    pts = list(setpoint_stream(RampPath(), rate_hz=50.0, t_end_s=1.0))
    assert len(pts) == 51
    t, sp = pts[25]
    assert t == pytest.approx(0.5)
    assert np.allclose(sp.position_ned_m, [0, 0, -0.5])
    assert np.allclose(sp.velocity_ned_m_s, [0, 0, -1.0])


def test_path_from_dict_refuses_unknown_keys() -> None:
    assert np.allclose(
        path_from_dict({"kind": "ramp", "height_m": 2.0, "duration_s": 1.0}).position_ned(5), [0, 0, -2]
    )
    with pytest.raises(ValueError, match="unknown key"):
        path_from_dict({"kind": "ramp", "heigth_m": 2.0})
    with pytest.raises(ValueError, match="kind"):
        path_from_dict({"kind": "spiral"})
