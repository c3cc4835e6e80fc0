"""Requirements and verdicts: what a CI gate checks after a flight, and the one-line reason.

A :class:`Requirement` is one figure of a flight (measured) against one limit, in one unit, with
a comparison. It knows whether it is ``met`` and says why in one line (``reason``)::

    flight time 11.2 min < required 12.0 min (short by 0.8 min)

A requirement whose ``limit`` is ``None`` is *reported, not gated*: it is always met and its reason
just states the figure. That lets a report carry the same four test cases (flight time, landing
state of charge, minimum voltage, no crash) whichever limits a user asked for.

Dependency-free (standard library only); used by ``sitl endurance`` / ``sitl fly`` for
``--require-*`` and ``--junit`` (see :mod:`sitl.junit`) and by the pytest plugin.

Public API
----------
``Requirement(name, description, measured, limit, unit="", comparison=">=", precision=1, detail="",
force_fail=False)``
    ``.met -> bool``, ``.gated -> bool``, ``.reason -> str`` (one line), ``.margin -> float | None``
``flight_time(measured_s, required_min=None)``            minutes, ``>=``
``landing_soc(measured_fraction, required_pct=None)``     percent, ``>=`` (measured as 0..1)
``min_voltage(measured_v, required_v=None)``              volts, ``>=``
``no_crash(impact_speed_m_s, max_impact_m_s=DEFAULT_MAX_IMPACT_M_S, battery_cut_off=False)``
    touchdown speed in m/s, ``<=``; a battery cut-off in flight is a crash whatever the speed
``standard_requirements(summary, *, flight_time_min=None, landing_soc_pct=None, min_voltage_v=None,
max_impact_m_s=DEFAULT_MAX_IMPACT_M_S) -> list[Requirement]``
    the four standard cases from a run summary: ``Simulation.summary()`` or
    ``sitl.endurance.EnduranceResult.to_dict()`` keys (see the function's docstring)
``annotate_unmet(requirements, detail) -> list[Requirement]``
    the same list with ``detail`` (e.g. how the flight ended) appended to each unmet reason
``exit_code_and_line(requirements) -> tuple[int, str]``
    ``(0, "all 4 requirements met")`` or ``(EXIT_REQUIREMENT_NOT_MET, "requirement not met: ...")``
    with every unmet requirement's reason joined by ``"; "`` on one line. A command prints the line
    (stderr when not met) and returns the code::

        code, line = exit_code_and_line(reqs)
        print(line, file=sys.stderr if code else sys.stdout)
        return code
"""

from __future__ import annotations

import math
from collections.abc import Iterable, Mapping
from dataclasses import dataclass, replace
from typing import Any

__all__ = [
    "COMPARISONS",
    "DEFAULT_MAX_IMPACT_M_S",
    "EXIT_REQUIREMENT_NOT_MET",
    "Requirement",
    "annotate_unmet",
    "exit_code_and_line",
    "flight_time",
    "landing_soc",
    "min_voltage",
    "no_crash",
    "standard_requirements",
]

# Exit status of a command whose flight did not meet a requirement (2 is bad input, 130 Ctrl-C).
EXIT_REQUIREMENT_NOT_MET = 1

# Touchdown vertical speed above which a landing counts as a crash [m/s]. PX4's default landing
# descent is 0.7 m/s (MPC_LAND_SPEED); 2 m/s leaves room for a firm autoland and still catches a
# vehicle that fell out of the sky (a 1 m drop already lands at 4.4 m/s).
DEFAULT_MAX_IMPACT_M_S = 2.0

# comparison -> (holds(measured, limit), word when it fails, word for the shortfall)
COMPARISONS: dict[str, tuple[Any, str, str]] = {
    ">=": (lambda m, lim: m >= lim, "<", "short by"),
    ">": (lambda m, lim: m > lim, "<=", "short by"),
    "<=": (lambda m, lim: m <= lim, ">", "over by"),
    "<": (lambda m, lim: m < lim, ">=", "over by"),
}
_LIMIT_WORD = {">=": "required", ">": "required more than", "<=": "allowed", "<": "allowed less than"}


def _fmt(x: float, precision: int, unit: str) -> str:
    text = f"{x:.{precision}f}"
    if text.startswith("-") and float(text) == 0.0:
        text = text[1:]  # no "-0.0"
    return f"{text} {unit}" if unit else text


@dataclass(frozen=True, slots=True)
class Requirement:
    """One measured figure of a flight against one limit.

    ``measured`` and ``limit`` are in ``unit`` (the unit the reason is written in). ``measured``
    ``None`` or NaN means the figure could not be measured: never met when gated. ``limit`` ``None``
    means reported only (always met). ``comparison`` is how ``measured`` must relate to ``limit``:
    one of ``>=``, ``>``, ``<=``, ``<``. ``detail`` is appended to the reason in parentheses.
    """

    name: str  # identifier, used as the JUnit test case name ("flight_time")
    description: str  # words for the reason ("flight time")
    measured: float | None
    limit: float | None
    unit: str = ""
    comparison: str = ">="
    precision: int = 1  # decimals in the reason
    detail: str = ""  # extra words for the reason, e.g. "battery cut off in flight"
    force_fail: bool = False  # fails regardless of the numbers (detail says why)

    def __post_init__(self) -> None:
        if self.comparison not in COMPARISONS:
            raise ValueError(
                f"requirement {self.name}: comparison {self.comparison!r} is not one of "
                f"{', '.join(COMPARISONS)}"
            )

    @property
    def gated(self) -> bool:
        """Whether the requirement has a limit (else it is only reported)."""
        return self.limit is not None or self.force_fail

    @property
    def measurable(self) -> bool:
        return self.measured is not None and not math.isnan(self.measured)

    @property
    def met(self) -> bool:
        """Whether the flight met the requirement (always true when not gated)."""
        if self.force_fail:
            return False
        if self.limit is None:
            return True
        if not self.measurable:
            return False
        holds = COMPARISONS[self.comparison][0]
        return bool(holds(self.measured, self.limit))

    @property
    def margin(self) -> float | None:
        """How far inside the limit the figure is (positive) or outside it (negative), in ``unit``."""
        if self.limit is None or not self.measurable:
            return None
        assert self.measured is not None
        if self.comparison in (">=", ">"):
            return self.measured - self.limit
        return self.limit - self.measured

    def measured_text(self, digits: int | None = None) -> str:
        """The measured figure with its unit ("11.2 min", or "not measured")."""
        if not self.measurable:
            return "not measured"
        assert self.measured is not None
        return _fmt(self.measured, self.precision if digits is None else digits, self.unit)

    def limit_text(self) -> str:
        """The limit with its unit and comparison (">= 12.0 min"), or "" when not gated."""
        if self.limit is None:
            return ""
        return f"{self.comparison} {_fmt(self.limit, self.precision, self.unit)}"

    def _digits(self) -> int:
        """Decimals enough to write the limit as given (99.99 %, not 100.0 %) and that a missed
        limit never reads "12.0 min < required 12.0 min"."""
        digits = self.precision
        if self.limit is None:
            return digits
        most = self.precision + 4
        while digits < most and abs(round(self.limit, digits) - self.limit) > 1e-9 * max(
            1.0, abs(self.limit)
        ):
            digits += 1
        if self.measurable and not self.met:
            assert self.measured is not None
            while digits < most and _fmt(self.measured, digits, "") == _fmt(self.limit, digits, ""):
                digits += 1
        return digits

    @property
    def reason(self) -> str:
        """One line saying what was measured against what, and by how much it missed."""
        digits = self._digits()
        detail = f" ({self.detail})" if self.detail else ""
        if self.limit is None:
            if self.force_fail:
                return f"{self.description} {self.measured_text()}{detail}"
            return f"{self.description} {self.measured_text()} (no requirement){detail}"
        limit = _fmt(self.limit, digits, self.unit)
        if not self.measurable:
            return f"{self.description} not measured ({_LIMIT_WORD[self.comparison]} {limit}){detail}"
        measured = self.measured_text(digits)
        if self.met:
            return f"{self.description} {measured} {self.comparison} {_LIMIT_WORD[self.comparison]} {limit}"
        _, fail_word, short_word = COMPARISONS[self.comparison]
        margin = self.margin
        assert margin is not None
        if margin < 0:
            by = f" ({short_word} {_fmt(-margin, digits, self.unit)})"
        else:  # only when force_fail: the numbers were fine but something else was not
            by = ""
            fail_word = self.comparison
        words = f"{self.description} {measured} {fail_word} {_LIMIT_WORD[self.comparison]} {limit}"
        return words + by + detail


def flight_time(measured_s: float | None, required_min: float | None = None) -> Requirement:
    """Flight time (takeoff to touchdown) in minutes, at least ``required_min``."""
    return Requirement(
        "flight_time",
        "flight time",
        None if measured_s is None else measured_s / 60.0,
        required_min,
        unit="min",
        comparison=">=",
        precision=1,
    )


def landing_soc(measured_fraction: float | None, required_pct: float | None = None) -> Requirement:
    """State of charge at touchdown in percent (measured as a 0..1 fraction), at least ``required_pct``."""
    return Requirement(
        "landing_soc",
        "landing state of charge",
        None if measured_fraction is None else 100.0 * measured_fraction,
        required_pct,
        unit="%",
        comparison=">=",
        precision=1,
    )


def min_voltage(measured_v: float | None, required_v: float | None = None) -> Requirement:
    """Minimum battery (bus) voltage during the flight, at least ``required_v``."""
    return Requirement(
        "min_voltage",
        "minimum voltage",
        measured_v,
        required_v,
        unit="V",
        comparison=">=",
        precision=2,
    )


def no_crash(
    impact_speed_m_s: float | None,
    max_impact_m_s: float | None = DEFAULT_MAX_IMPACT_M_S,
    battery_cut_off: bool = False,
) -> Requirement:
    """No crash: touchdown speed at most ``max_impact_m_s``, and no battery cut-off in flight.

    ``impact_speed_m_s`` ``None`` means the vehicle never touched down hard (0 m/s is used).
    """
    return Requirement(
        "no_crash",
        "touchdown speed",
        0.0 if impact_speed_m_s is None else impact_speed_m_s,
        max_impact_m_s,
        unit="m/s",
        comparison="<=",
        precision=2,
        detail="battery cut off in flight" if battery_cut_off else "",
        force_fail=battery_cut_off,
    )


def _first(summary: Mapping[str, Any], *keys: str) -> Any:
    """The value of the first of ``keys`` present in ``summary`` (present with None counts)."""
    for key in keys:
        if key in summary:
            return summary[key]
    return None


def standard_requirements(
    summary: Mapping[str, Any],
    *,
    flight_time_min: float | None = None,
    landing_soc_pct: float | None = None,
    min_voltage_v: float | None = None,
    max_impact_m_s: float | None = DEFAULT_MAX_IMPACT_M_S,
) -> list[Requirement]:
    """The four standard requirements of a flight from its summary dict.

    Keys read, the first present wins (a key present with ``None`` means "not measured"; missing
    keys too): flight time ``flight_time_s``, ``sim_time_s`` [s]; landing state of charge
    ``landing_soc``, ``soc_at_touchdown``, ``final_soc`` [0..1]; minimum voltage
    ``min_bus_voltage_v``, ``min_voltage_v`` [V]; ``impact_speed_m_s`` [m/s, None = no hard
    touchdown; a missing key = not measured] and ``battery_cut_off`` [bool]. These are the names of
    ``Simulation.summary()`` and of ``sitl.endurance.EnduranceResult.to_dict()``.
    """
    t = _first(summary, "flight_time_s", "sim_time_s")
    soc = _first(summary, "landing_soc", "soc_at_touchdown", "final_soc")
    volts = _first(summary, "min_bus_voltage_v", "min_voltage_v")
    crash = no_crash(summary.get("impact_speed_m_s"), max_impact_m_s, bool(summary.get("battery_cut_off")))
    if "impact_speed_m_s" not in summary:
        crash = replace(crash, measured=None)
    return [
        flight_time(t, flight_time_min),
        landing_soc(soc, landing_soc_pct),
        min_voltage(volts, min_voltage_v),
        crash,
    ]


def annotate_unmet(requirements: Iterable[Requirement], detail: str) -> list[Requirement]:
    """The requirements with ``detail`` (how the flight ended, say) added to the unmet ones' reasons."""
    if not detail:
        return list(requirements)
    return [
        r if r.met else replace(r, detail="; ".join(d for d in (r.detail, detail) if d)) for r in requirements
    ]


def exit_code_and_line(requirements: Iterable[Requirement]) -> tuple[int, str]:
    """The exit status and the one line a command prints about its requirements."""
    reqs = list(requirements)
    failed = [r for r in reqs if not r.met]
    if failed:
        return EXIT_REQUIREMENT_NOT_MET, "requirement not met: " + "; ".join(r.reason for r in failed)
    gated = sum(1 for r in reqs if r.gated)
    if gated == 0:
        return 0, "no requirement to check"
    noun = "requirement" if gated == 1 else "requirements"
    return 0, f"all {gated} {noun} met"
