"""``sitl study validation``: the models against measurements nobody here made.

Each comparison is a named check with a root-mean-square error and an a-priori bound; the command
prints ``validation <name>: rms error <x> <unit> (bound <y>)`` for each, writes a Markdown report
with its figures and exits 1 when a bound is missed. Data files and their sources are in
``sitl/data/validation/`` (SOURCE.md).

Checks:
- ``uiuc_apcsf_10x4.7_ct`` / ``_cp``: the iris propeller's thrust and power coefficients,
  ``C_T = k_T (2 pi)^2 / (rho D^4)`` and ``C_P = k_Q (2 pi)^3 / (rho D^5)`` with the density the
  coefficients were filed at, against the UIUC static test of the APC SF 10x4.7 over 2400-6500 rpm.
  Bound: 10 % of the measured mean (what a derived static coefficient is meant to hold).
"""

from __future__ import annotations

import math
from dataclasses import dataclass
from importlib import resources
from pathlib import Path

import numpy as np

from vehicle.airframe import load_airframe

UIUC_FILE = "apcsf_10x4.7_static_kt0835.txt"
RELATIVE_BOUND = 0.10  # [-] of the measured mean


@dataclass(frozen=True)
class Check:
    """One comparison: model and measurement at the same points, the rms error and its bound."""

    name: str
    unit: str
    x: np.ndarray  # the points (e.g. rpm)
    x_label: str
    measured: np.ndarray
    model: np.ndarray
    bound: float
    source: str

    @property
    def rms_error(self) -> float:
        return float(np.sqrt(np.mean((self.model - self.measured) ** 2)))

    @property
    def passed(self) -> bool:
        return self.rms_error <= self.bound

    def line(self) -> str:
        return f"validation {self.name}: rms error {self.rms_error:.4g} {self.unit} (bound {self.bound:.4g})"


def read_uiuc_static(name: str = UIUC_FILE) -> tuple[np.ndarray, np.ndarray, np.ndarray]:
    """``(rpm, C_T, C_P)`` of a UIUC static test file in ``sitl/data/validation``."""
    text = (resources.files("sitl.data.validation") / name).read_text(encoding="utf-8")
    rows = [line.split() for line in text.splitlines()[1:] if line.strip()]
    data = np.array(rows, dtype=float)
    return data[:, 0], data[:, 1], data[:, 2]


def propeller_checks(airframe: str = "iris") -> list[Check]:
    """The airframe's propeller coefficients against the UIUC APC SF 10x4.7 static test."""
    af = load_airframe(airframe)
    prop = af.propeller
    rho = prop.air_density_kg_m3 if prop.air_density_kg_m3 is not None else 1.225
    d = prop.diameter_m
    ct_model = prop.thrust_quadratic * (2.0 * math.pi) ** 2 / (rho * d**4)
    cp_model = prop.torque_quadratic * (2.0 * math.pi) ** 3 / (rho * d**5)
    rpm, ct, cp = read_uiuc_static()
    src = f"UIUC Propeller Data Site vol. 1, {UIUC_FILE}"
    return [
        Check("uiuc_apcsf_10x4.7_ct", "-", rpm, "rpm", ct, np.full_like(ct, ct_model),
              RELATIVE_BOUND * float(np.mean(ct)), src),
        Check("uiuc_apcsf_10x4.7_cp", "-", rpm, "rpm", cp, np.full_like(cp, cp_model),
              RELATIVE_BOUND * float(np.mean(cp)), src),
    ]  # fmt: skip


def run_checks() -> list[Check]:
    """Every validation check."""
    return propeller_checks()


def plot(check: Check, path: Path) -> Path:
    """Measured against model (PNG)."""
    from sitl.study.plots import _plt

    plt = _plt()
    fig, ax = plt.subplots(figsize=(6, 4))
    ax.plot(check.x, check.measured, "o", label="measured")
    ax.plot(check.x, check.model, "-", label="model")
    ax.set_xlabel(check.x_label)
    ax.set_ylabel(f"{check.name} [{check.unit}]")
    ax.set_title(f"{check.name}: rms error {check.rms_error:.3g} (bound {check.bound:.3g})", fontsize=9)
    ax.grid(True, alpha=0.3)
    ax.legend()
    fig.tight_layout()
    path.parent.mkdir(parents=True, exist_ok=True)
    fig.savefig(path, dpi=110)
    plt.close(fig)
    return path


def write_report(checks: list[Check], out: Path, plots: bool = True) -> Path:
    """``out/validation.md`` with a table of the checks and one figure each."""
    out.mkdir(parents=True, exist_ok=True)
    lines = [
        "# Validation against measured data",
        "",
        "Command: `sitl study validation`. Sources: `sitl/data/validation/SOURCE.md`.",
        "",
        "| check | rms error | bound | result | source |",
        "|---|---:|---:|---|---|",
    ]
    for c in checks:
        ok = "pass" if c.passed else "MISSED"
        lines.append(f"| {c.name} | {c.rms_error:.4g} {c.unit} | {c.bound:.4g} | {ok} | {c.source} |")
    lines.append("")
    if plots:
        for c in checks:
            plot(c, out / f"{c.name}.png")
            lines += [f"![{c.name}]({c.name}.png)", ""]
    path = out / "validation.md"
    path.write_text("\n".join(lines), encoding="utf-8")
    return path
