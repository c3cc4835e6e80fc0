"""A controller FMU in place of the embedded autopilot: ``[controller] fmu = "ctrl.fmu"``.

The FMU gets what PX4 gets from a simulator, the HIL_SENSOR quantities in MAVLink's units (acc
[m/s2], gyro [rad/s], mag [gauss], pressures [hPa], pressure altitude [m], temperature [degC]),
and gives the four motor throttles 0..1 in PX4 order. It is a runner backend (docs/ARCHITECTURE.md
"Backends") ticked at ``controller.rate_hz``: each tick samples the sensors, sets the mapped
inputs at ``t``, steps the FMU over one tick and applies its throttles from ``t`` on (as the
embedded autopilot's command applies at its tick). The motors are armed from the start unless
``controller.armed = false``.

``[controller.inputs]`` maps FMU input -> HIL_SENSOR field, ``[controller.outputs]`` FMU output ->
``throttle_0..3`` (each exactly once), ``[controller.start]`` sets FMU parameters.
"""

from __future__ import annotations

from pathlib import Path
from typing import Any

from bridges.fmi.fmu_check import CoSimulation, Port, check_ports, check_start_values, read_description
from sitl.messages import HilActuatorControls, build_hil_sensor
from sitl.scenario import ScenarioError

# HIL_SENSOR field -> accepted FMU unit spellings (MAVLink's units)
HIL_SENSOR_UNITS: dict[str, tuple[str, ...]] = {
    **{f"{a}acc": ("m/s2", "m/s^2") for a in "xyz"},
    **{f"{a}gyro": ("rad/s",) for a in "xyz"},
    **{f"{a}mag": ("G", "gauss") for a in "xyz"},
    "abs_pressure": ("hPa",),
    "diff_pressure": ("hPa",),
    "pressure_alt": ("m",),
    "temperature": ("degC",),
}
THROTTLES = tuple(f"throttle_{k}" for k in range(4))
MAV_MODE_FLAG_SAFETY_ARMED = 128


def _resolve(scenario: Any) -> Path:
    path = Path(scenario.controller.fmu).expanduser()
    if not path.is_absolute() and scenario.source_path is not None:
        path = Path(scenario.source_path).parent / path
    return path.resolve()


def controller_ports(cfg: Any) -> tuple[list[Port], list[str]]:
    """The mapped variables and the problems of the mapping itself (unknown fields, throttles)."""
    errors = []
    ports = []
    for name, quantity in cfg.inputs.items():
        if quantity not in HIL_SENSOR_UNITS:
            errors.append(
                f"controller.inputs.{name} = {quantity!r} is not a HIL_SENSOR quantity "
                f"(allowed: {', '.join(HIL_SENSOR_UNITS)})"
            )
        else:
            ports.append(Port(f"controller.inputs.{name}", name, "input", HIL_SENSOR_UNITS[quantity]))
    given = sorted(str(t) for t in cfg.outputs.values())
    if given != list(THROTTLES):
        errors.append(
            f"controller.outputs maps {', '.join(given) or 'nothing'}; each of {', '.join(THROTTLES)} "
            "must be mapped exactly once"
        )
    for name in cfg.outputs:
        ports.append(Port(f"controller.outputs.{name}", name, "output", ("1", "")))
    return ports, errors


def check_controller_fmu(scenario: Any) -> tuple[Path, Any]:
    """(path, model description) of the scenario's controller FMU, or a ScenarioError listing
    every problem of its mapping and rate."""
    cfg = scenario.controller
    path = _resolve(scenario)
    physics_hz = scenario.meta.physics_rate_hz
    if physics_hz % cfg.rate_hz:
        raise ScenarioError(
            [f"controller.rate_hz = {cfg.rate_hz} does not divide the physics rate {physics_hz} Hz"]
        )
    md = read_description(path, "controller.fmu")
    ports, errors = controller_ports(cfg)
    errors += check_ports(md, ports, path.name)
    errors += check_start_values(md, cfg.start, "controller.start", path.name)
    if errors:
        raise ScenarioError([f"{path.name}: {e}" for e in errors])
    return path, md


class FmuControllerBackend:
    """Runner backend: the scenario's controller FMU flies the vehicle from the HIL sensor data."""

    def __init__(self, scenario: Any) -> None:
        try:
            import fmpy  # noqa: F401
        except ImportError:
            raise ScenarioError(
                ["controller.fmu: running an FMU needs FMPy (pip install 'quadsitl[fmi]')"]
            ) from None
        cfg = scenario.controller
        path, md = check_controller_fmu(scenario)
        self.rate_hz = cfg.rate_hz
        self._path, self._md, self._cfg = path, md, cfg
        self._fields = list(cfg.inputs.values())
        by_throttle = {str(t): name for name, t in cfg.outputs.items()}
        self._outputs = [by_throttle[t] for t in THROTTLES]
        self._armed = MAV_MODE_FLAG_SAFETY_ARMED if cfg.armed else 0
        self.fmu: CoSimulation | None = None
        self._last: HilActuatorControls | None = None
        self._ticks = 0

    # --- Backend protocol
    def start(self) -> None:
        self.fmu = CoSimulation(self._path, self._md, "controller")
        self._in = self.fmu.references(list(self._cfg.inputs))
        self._out = self.fmu.references(self._outputs)
        self.fmu.initialize(dict(self._cfg.start))
        self._ticks = 0

    def stop(self) -> None:
        if self.fmu is not None:
            self.fmu.close()

    def reset(self) -> None:
        pass

    def on_tick(self, time_us: int, sim: Any) -> None:
        """Sensors at ``time_us`` into the FMU, one tick of it, its throttles out."""
        hil = build_hil_sensor(sim.sample_sensors())
        fmu = self.fmu.fmu
        fmu.setReal(self._in, [float(getattr(hil, f)) for f in self._fields])
        h = 1.0 / self.rate_hz
        fmu.doStep(currentCommunicationPoint=self._ticks * h, communicationStepSize=h)
        self._ticks += 1
        throttles = list(fmu.getReal(self._out))
        self._last = HilActuatorControls(time_us, throttles + [0.0] * 12, self._armed, 0)

    def actuator_command(self) -> HilActuatorControls | None:
        return self._last
