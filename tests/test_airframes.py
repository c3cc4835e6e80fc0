"""Bundled airframes load and the default one is physically consistent (vehicle/airframes/*.toml).

Consistency figures of a hover (SYSTEM.md §4.4, issue 2 "Airframes"):

* hover throttle: the ESC command of :func:`vehicle.model.hover_point` on the airframe's own
  battery model, at full (SoC 1.0) and at a low pack (SoC 0.3): 35-65 %;
* figure of merit FM = P_ideal / P_shaft, with the momentum-theory induced power of a hovering
  rotor P_ideal = T^1.5 / sqrt(2 rho A), A = pi (D/2)^2, and the shaft power P_shaft = k_Q w^3 at
  the hover speed; rho = ISA at the 488 m home altitude. Real small propellers: 0.5-0.75. FM > 1
  would mean the rotor makes thrust with less power than an ideal actuator disc: unphysical;
* battery C-rate at hover = I_bat / (capacity in Ah): 1-5 C for a multirotor pack.
"""

from __future__ import annotations

import math
from pathlib import Path

import pytest

from vehicle.airframe import Airframe, AirframeError, bundled_airframe_path, load_airframe
from vehicle.model import ModelChoice, build_parameters, hover_point, pack_emf
from vehicle.world import HOME_ALT_M, isa_density_kg_m3

RHO = isa_density_kg_m3(488.0)


def _hover(af: Airframe, soc: float):
    p, rot, s, v = build_parameters(af, ModelChoice("dc", af.battery.model, "averaged", soc))
    return hover_point(p, rot, pack_emf(p, s, v, soc))


def _figure_of_merit(af: Airframe) -> float:
    hp = _hover(af, 1.0)
    area = math.pi * (af.propeller.diameter_m / 2.0) ** 2
    p_ideal = hp.thrust_per_rotor_n**1.5 / math.sqrt(2.0 * RHO * area)
    p_shaft = af.propeller.torque_quadratic * hp.rotor_speed_rad_s**3
    return p_ideal / p_shaft


@pytest.mark.parametrize("name", ["iris", "paper"])
def test_bundled_airframes_load(name):
    af = load_airframe(name)
    assert af.name == name
    assert len(af.rotors) == 4
    assert sorted(r.spin for r in af.rotors) == [-1, -1, 1, 1]
    assert af.body.mass_kg > 0.0
    # every number carries a source
    assert af.sources and all(src.strip() for src in af.sources.values())


def test_home_altitude_is_the_one_the_airframe_constants_assume():
    assert HOME_ALT_M == 488.0
    assert RHO == pytest.approx(1.169, abs=1e-3)


@pytest.mark.parametrize("soc", [1.0, 0.3])
def test_iris_hover_throttle_in_band(iris, soc):
    hp = _hover(iris, soc)
    assert 0.35 <= hp.throttle <= 0.65, f"hover throttle {hp.throttle:.3f} at SoC {soc}"


def test_iris_figure_of_merit_is_physical(iris):
    fm = _figure_of_merit(iris)
    assert 0.5 <= fm <= 0.75, f"FM = {fm:.3f}"


@pytest.mark.parametrize("soc", [1.0, 0.3])
def test_iris_hover_c_rate_plausible(iris, soc):
    hp = _hover(iris, soc)
    i_bat = hp.electrical_power_w / hp.bus_voltage_v
    c_rate = i_bat / (iris.battery.capacity_c / 3600.0)
    assert 1.0 <= c_rate <= 5.0, f"{c_rate:.2f} C at SoC {soc}"


def test_paper_figure_of_merit_is_unphysical_as_documented(paper):
    """The paper library's constants (thrust 0.0015 w^2, drag 3.5e-6 w^2) applied to one common w
    are not a real propeller (the file header says so): FM ~ 40. Pinned so that a change of those
    constants is noticed."""
    assert _figure_of_merit(paper) > 1.0


# ----------------------------------------------------------------------- malformed airframe files

MASS = 'mass = { value = 1.5, unit = "kg", source = "PX4 gazebo-classic iris.sdf, base_link mass" }'


def _broken(tmp_path: Path, old: str, new: str) -> Path:
    text = bundled_airframe_path("iris").read_text()
    assert old in text
    path = tmp_path / "broken.toml"
    path.write_text(text.replace(old, new, 1))
    return path


@pytest.mark.parametrize(
    "new, words",
    [
        ("", ["body.mass", "missing"]),
        (MASS.replace('unit = "kg"', 'unit = "g"'), ["body.mass", "'g'", "'kg'"]),
        (MASS.replace("value = 1.5", "value = 1500.0"), ["body.mass", "1500.0", "out of range", "500"]),
        (
            MASS.replace('source = "PX4 gazebo-classic iris.sdf, base_link mass"', 'source = ""'),
            ["body.mass", "source"],
        ),
        ("mass = 1.5", ["body.mass", "value = ..."]),
    ],
    ids=["missing", "wrong-unit", "out-of-range", "no-source", "bare-number"],
)
def test_malformed_airframe_names_the_field(tmp_path, new, words):
    path = _broken(tmp_path, MASS, new)
    with pytest.raises(AirframeError) as info:
        load_airframe(path)
    msg = str(info.value)
    assert "broken.toml" in msg
    for w in words:
        assert w in msg, f"{w!r} not in {msg!r}"


def test_malformed_rotor_spin_is_named(tmp_path):
    path = _broken(tmp_path, 'spin = "ccw"', 'spin = "left"')
    with pytest.raises(AirframeError, match=r"rotors\[0\]\.spin"):
        load_airframe(path)


def test_every_error_is_reported_at_once(tmp_path):
    text = bundled_airframe_path("iris").read_text()
    text = text.replace(MASS, "").replace(
        'unit = "ohm", source = "typical 22xx', 'unit = "mohm", source = "typical 22xx'
    )
    path = tmp_path / "two.toml"
    path.write_text(text)
    with pytest.raises(AirframeError) as info:
        load_airframe(path)
    msg = str(info.value)
    assert "body.mass" in msg and "motor.resistance" in msg
