"""``sitl study thermal``: endurance and peak temperatures of the iris pack against the ambient.

The bundled ``endurance`` flight (take off, hold 5 m until the battery failsafe lands the vehicle)
at -10, 0, 25 and 40 degC ambient, without and with a 0.5 kg payload: the air density follows the
ambient, the pack's resistances follow Arrhenius and its usable capacity falls in the cold, the
motors' windings follow copper's 0.393 %/K (powertrain/thermal.py). One table and one figure.
"""

from __future__ import annotations

from dataclasses import dataclass
from pathlib import Path
from typing import Any

from sitl.endurance import run_endurance
from sitl.scenario import load_scenario

AMBIENTS_C = (-10.0, 0.0, 25.0, 40.0)
PAYLOADS_KG = (0.0, 0.5)


@dataclass(frozen=True)
class ThermalCase:
    """One flight of the study and what it gave."""

    ambient_c: float
    payload_kg: float
    flight_time_s: float
    end_reason: str
    min_voltage_v: float
    max_battery_temperature_c: float
    max_motor_temperature_c: float
    final_soc: float


def run_case(ambient_c: float, payload_kg: float) -> ThermalCase:
    """Fly the endurance flight at ``ambient_c`` [degC] with ``payload_kg`` [kg] under the body."""
    overrides: dict[str, Any] = {"environment.temperature_c": ambient_c}
    if payload_kg > 0.0:
        overrides["payload.mass_kg"] = payload_kg
    res = run_endurance(load_scenario("endurance", overrides))
    return ThermalCase(
        ambient_c,
        payload_kg,
        float(res.flight_time_s),
        res.end_reason,
        float(res.min_voltage_v),
        float(res.max_battery_temperature_c),
        float(res.max_motor_temperature_c),
        float(res.final_soc),
    )


def run_study(
    ambients_c: tuple[float, ...] = AMBIENTS_C, payloads_kg: tuple[float, ...] = PAYLOADS_KG
) -> list[ThermalCase]:
    """Every (ambient, payload) case, ambient-major."""
    return [run_case(a, m) for a in ambients_c for m in payloads_kg]


def table(cases: list[ThermalCase]) -> str:
    """The study as a Markdown table."""
    lines = [
        "| ambient [degC] | payload [kg] | flight time [min] | min bus [V] | peak battery [degC] "
        "| peak motor winding [degC] | final SoC | end |",
        "|---:|---:|---:|---:|---:|---:|---:|---|",
    ]
    for c in cases:
        lines.append(
            f"| {c.ambient_c:g} | {c.payload_kg:g} | {c.flight_time_s / 60.0:.2f} | {c.min_voltage_v:.2f} "
            f"| {c.max_battery_temperature_c:.1f} | {c.max_motor_temperature_c:.1f} | {c.final_soc:.3f} "
            f"| {c.end_reason} |"
        )
    return "\n".join(lines)


def plot(cases: list[ThermalCase], path: Path) -> Path:
    """Flight time and peak temperatures against the ambient, one line per payload (PNG)."""
    from sitl.study.plots import _plt

    plt = _plt()
    fig, (ax_t, ax_k) = plt.subplots(1, 2, figsize=(10, 4))
    for m in sorted({c.payload_kg for c in cases}):
        cs = sorted((c for c in cases if c.payload_kg == m), key=lambda c: c.ambient_c)
        amb = [c.ambient_c for c in cs]
        ax_t.plot(amb, [c.flight_time_s / 60.0 for c in cs], "o-", label=f"payload {m:g} kg")
        ax_k.plot(amb, [c.max_battery_temperature_c for c in cs], "o-", label=f"battery, {m:g} kg")
        ax_k.plot(amb, [c.max_motor_temperature_c for c in cs], "s--", label=f"motor winding, {m:g} kg")
    ax_t.set_xlabel("ambient temperature [degC]")
    ax_t.set_ylabel("flight time to the failsafe landing [min]")
    ax_t.grid(True, alpha=0.3)
    ax_t.legend()
    ax_k.set_xlabel("ambient temperature [degC]")
    ax_k.set_ylabel("peak temperature [degC]")
    ax_k.grid(True, alpha=0.3)
    ax_k.legend(fontsize=8)
    fig.suptitle("iris endurance hover at 5 m: ambient and payload")
    fig.tight_layout()
    path.parent.mkdir(parents=True, exist_ok=True)
    fig.savefig(path, dpi=110)
    plt.close(fig)
    return path


def write_report(cases: list[ThermalCase], out: Path, plots: bool = True) -> Path:
    """``out/thermal.md`` with the table (and ``out/thermal.png``); returns the report's path."""
    out.mkdir(parents=True, exist_ok=True)
    body = [
        "# Thermal study: the iris pack against the ambient",
        "",
        "Command: `sitl study thermal`. The bundled `endurance` flight (hold 5 m until the battery "
        "failsafe lands it) with `[environment] temperature_c` set and, for 0.5 kg, `payload.mass_kg`.",
        "Models: powertrain/thermal.py with the `[thermal]` section of vehicle/airframes/iris.toml.",
        "",
        table(cases),
        "",
    ]
    if plots:
        plot(cases, out / "thermal.png")
        body += ["![flight time and peak temperatures](thermal.png)", ""]
    path = out / "thermal.md"
    path.write_text("\n".join(body), encoding="utf-8")
    return path
