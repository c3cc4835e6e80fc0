"""Flat-array layouts (``common.layout``): one table per array, offsets derived from it."""

from __future__ import annotations

import dataclasses

import pytest

from common.layout import Layout
from sitl.autopilot import control as C
from sitl.messages import HSQ_LAYOUT, HSQ_SIZE, HilStateQuaternion
from vehicle import sensors as S


def test_offsets_follow_the_rows_and_refuse_a_repeated_name():
    lay = Layout((("a", 3, "m"), ("b", 1, "s"), ("c", 4, "-")))
    assert (lay["a"], lay["b"], lay["c"], lay.size) == (0, 3, 4, 8)
    assert lay.span("c") == slice(4, 8) and lay.unit("b") == "s"
    with pytest.raises(ValueError, match="duplicate layout field 'a'"):
        Layout((("a", 1, "m"), ("a", 2, "m")))
    with pytest.raises(ValueError, match="size 0"):
        Layout((("a", 0, "m"),))


def test_hil_state_quaternion_array_has_the_fields_of_the_record_in_order():
    """The array form and the record cannot drift: same names, same order, the quaternion 4 wide."""
    assert list(HSQ_LAYOUT) == [f.name for f in dataclasses.fields(HilStateQuaternion)]
    assert HSQ_LAYOUT.offsets["attitude_quaternion"] == (1, 4) and HSQ_SIZE == 19


@pytest.mark.parametrize("layout", [C.GAINS, C.RATE_STATE, C.POSITION_STATE], ids=["g", "st", "pst"])
def test_controller_arrays_are_tables(layout):  # (the sensor vectors: below)
    """Every G_*/S_*/P_* index is a row's offset (the compiled controllers index with them)."""
    prefix = {id(C.GAINS): "G", id(C.RATE_STATE): "S", id(C.POSITION_STATE): "P"}[id(layout)]
    for name in layout:
        assert getattr(C, f"{prefix}_{name.upper()}") == layout[name]
    assert getattr(C, f"{prefix}_SIZE") == layout.size


@pytest.mark.parametrize(
    ("layout", "prefix"),
    [(S.TRUTH_LAYOUT, "TV"), (S.SAMPLE_LAYOUT, "SV"), (S.SENSOR_STATE_LAYOUT, "SS")],
    ids=["truth", "sample", "sensor-state"],
)
def test_sensor_vectors_are_tables(layout, prefix):
    for name in layout:
        assert getattr(S, f"{prefix}_{name.upper()}") == layout[name]
    assert getattr(S, f"{prefix}_SIZE") == layout.size
