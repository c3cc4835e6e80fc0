"""The interface of the exported vehicle FMU: every variable, its unit and where its value lives.

Units come from the kernel's own layout tables (:mod:`vehicle.layout`), so the FMU's
modelDescription.xml says what the kernel computes; ``-`` (dimensionless) is written ``1``, as FMI
expects. Each row names the layout field and the element it reads or writes.
"""

from __future__ import annotations

from dataclasses import dataclass

from vehicle.layout import AUX_FIELDS, N_ROTORS, PARAM_FIELDS, STATE_FIELDS

_TABLES = {"x": STATE_FIELDS, "aux": AUX_FIELDS, "p": PARAM_FIELDS}


def layout_unit(array: str, field: str) -> str:
    """Unit of ``field`` in the layout table of ``array`` (``x``, ``aux`` or ``p``), FMI spelling."""
    for name, _size, unit in _TABLES[array]:
        if name == field:
            return "1" if unit in ("-", "bool") else unit
    raise KeyError(f"{field!r} is not a field of the {array} layout")


@dataclass(frozen=True)
class FmuVariable:
    """One scalar of the FMU: ``array[field][index]`` of the kernel (``array`` ``derived``: computed)."""

    name: str
    causality: str  # "input" | "output" | "parameter"
    array: str  # "x" | "aux" | "p" | "derived"
    field: str  # layout field (derived: the layout field whose unit it has)
    index: int
    description: str
    unit_from: str = ""  # derived rows: the layout array of ``field``
    start: float | None = None
    minimum: float | None = None
    maximum: float | None = None
    integer: bool = False

    @property
    def unit(self) -> str:
        if self.array == "derived":
            return layout_unit(self.unit_from, self.field) if self.unit_from else self.field
        return layout_unit(self.array, self.field)


_AXES_NED = ("north", "east", "down")
_AXES_FRD = ("x", "y", "z")
_FRD_WORDS = ("forward", "right", "down")

INPUTS: tuple[FmuVariable, ...] = (
    *(
        FmuVariable(
            f"throttle_{k}",
            "input",
            "aux",
            "throttle",
            k,
            f"ESC command of motor {k} (PX4 quad-X order: 0 front-right CCW, 1 rear-left CCW, "
            "2 front-left CW, 3 rear-right CW), clamped to 0..1",
            start=0.0,
            minimum=0.0,
            maximum=1.0,
        )
        for k in range(N_ROTORS)
    ),
    *(
        FmuVariable(f"wind_{a}", "input", "p", "wind_ned", i, f"wind velocity towards {a} (NED)", start=0.0)
        for i, a in enumerate(_AXES_NED)
    ),
    FmuVariable(
        "payload_mass",
        "input",
        "p",
        "mass",
        0,
        "payload mass carried at the body reference point (adds to the airframe's mass and inertia)",
        start=0.0,
        minimum=0.0,
    ),
)

PARAMETERS: tuple[FmuVariable, ...] = (
    FmuVariable(
        "initial_soc",
        "parameter",
        "p",
        "battery_initial_soc",
        0,
        "battery state of charge at the start",
        start=1.0,
        minimum=0.0,
        maximum=1.0,
    ),
    FmuVariable(
        "ambient_temperature",
        "parameter",
        "derived",
        "K",
        0,
        "temperature of the air and the pack; the built-in pack models have no thermal state yet, "
        "so it does not change the dynamics",
        start=298.15,
        minimum=173.15,
        maximum=373.15,
    ),
    FmuVariable(
        "seed",
        "parameter",
        "derived",
        "1",
        0,
        "seed of the simulator's random draws (sensor noise; the exported outputs are noise-free truth)",
        start=0,
        minimum=0,
        maximum=2**31 - 1,
        integer=True,
    ),
)

OUTPUTS: tuple[FmuVariable, ...] = (
    *(
        FmuVariable(f"position_{a}", "output", "x", "position_ned", i, f"body reference point, {a} of home")
        for i, a in enumerate(_AXES_NED)
    ),
    *(
        FmuVariable(f"velocity_{a}", "output", "x", "velocity_ned", i, f"velocity towards {a} (NED)")
        for i, a in enumerate(_AXES_NED)
    ),
    *(
        FmuVariable(
            f"quaternion_{c}", "output", "x", "quaternion", i, f"attitude quaternion body FRD -> NED, {c}"
        )
        for i, c in enumerate("wxyz")
    ),
    *(
        FmuVariable(
            f"body_rate_{a}",
            "output",
            "x",
            "angular_velocity_frd",
            i,
            f"angular velocity about the body {w} axis (FRD)",
        )
        for i, (a, w) in enumerate(zip(_AXES_FRD, _FRD_WORDS, strict=True))
    ),
    FmuVariable(
        "altitude",
        "output",
        "derived",
        "position_ned",
        0,
        "height above home (-position_down)",
        unit_from="x",
    ),
    FmuVariable("bus_voltage", "output", "aux", "bus_voltage", 0, "DC bus voltage at the pack terminals"),
    FmuVariable("battery_current", "output", "aux", "battery_current", 0, "pack current, discharge positive"),
    FmuVariable(
        "state_of_charge",
        "output",
        "derived",
        "battery_initial_soc",
        0,
        "battery state of charge",
        unit_from="p",
    ),
    *(
        FmuVariable(
            f"motor_current_{k}", "output", "aux", "motor_current_avg", k, f"winding current of motor {k}"
        )
        for k in range(N_ROTORS)
    ),
    *(
        FmuVariable(f"motor_speed_{k}", "output", "x", "rotor_speed", k, f"shaft speed of motor {k}")
        for k in range(N_ROTORS)
    ),
)

ALL: tuple[FmuVariable, ...] = INPUTS + PARAMETERS + OUTPUTS
