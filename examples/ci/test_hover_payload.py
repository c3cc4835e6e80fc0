"""An example user test with the ``sitl`` fixture (copy it into your repository's tests/).

It hovers the default quad with a payload on the scenario's open-loop hover (``serve=False``: no
MAVLink client needed) and requires a reserve: state of charge at the end at least 20 % and the
bus never below 10.5 V, with no crash. ``PAYLOAD_KG=10 pytest`` makes it fail on
demand: the vehicle cannot carry 10 kg, falls, and the failure says so in one line::

    AssertionError: requirement not met: touchdown speed 10.89 m/s > allowed 2.00 m/s (over by 8.89 m/s)
"""

import os

import pytest

PAYLOAD_KG = float(os.environ.get("PAYLOAD_KG", "0.5"))


@pytest.mark.sitl(scenario="hover", seed=1, duration=5.0, payload_kg=PAYLOAD_KG, serve=False)
def test_hover_with_payload_keeps_its_reserve(sitl):
    result = sitl.result()
    result.assert_requirements(landing_soc_pct=20.0, min_voltage_v=10.5)
