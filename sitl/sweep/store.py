"""Where a sweep's results go: a journal a case at a time, and one Parquet table a row per case.

Each finished case (flown or failed) is appended to ``<out>/cases.jsonl`` as one JSON line and
flushed at once, so a sweep killed at any moment loses at most the cases in flight; the next run
reads the journal and skips the cases already there (by case id). The Parquet table
``<out>/<table>`` is rebuilt from the journal at the end (and on Ctrl-C): one row per case of the
sweep, in case order, with its inputs, figures, requirement verdicts (evaluated now, from the stored
figures, so changing a requirement needs no re-run), wall time and error text.

Columns: ``case_index``, ``case_id``, one per varied field (named as in the sweep file),
``status`` (``ok`` | ``error``), ``error`` (one line), ``wall_s`` and ``cpu_s`` (the worker
process's CPU time) of the case, ``worker``, the endurance figures
(``sitl.endurance.EnduranceResult`` keys: ``flight_time_s``, ``min_voltage_v``, ``soc_at_touchdown``,
``energy_battery_j``, ``end_reason``, ...; ``threshold_<name>_s`` for the battery warnings;
``flight_time_min``), one ``req.<name>`` (bool) and ``req.<name>.margin`` (in the requirement's
unit) per gated requirement, ``unmet`` (the reasons, one line) and ``pass``.
"""

from __future__ import annotations

import json
import math
from collections.abc import Iterable, Mapping, Sequence
from pathlib import Path
from typing import Any

from sitl.requirements import annotate_unmet, standard_requirements
from sitl.sweep.cases import Case
from sitl.sweep.spec import SweepSpec

JOURNAL = "cases.jsonl"


def _clean(x: Any) -> Any:
    if isinstance(x, float) and not math.isfinite(x):
        return None
    return x


class SweepStore:
    """The journal and the table of one output folder."""

    def __init__(self, out_dir: Path) -> None:
        self.out_dir = Path(out_dir)
        self.journal = self.out_dir / JOURNAL
        self._fh: Any = None

    def rows(self) -> list[dict[str, Any]]:
        """Every row of the journal (a half-written last line, from a kill, is skipped)."""
        if not self.journal.is_file():
            return []
        out = []
        for line in self.journal.read_text(encoding="utf-8").splitlines():
            try:
                row = json.loads(line)
            except json.JSONDecodeError:
                continue
            if isinstance(row, dict) and "case_id" in row:
                out.append(row)
        return out

    def done(self, retry_failed: bool = False) -> set[str]:
        """Ids of the cases already in the journal (only the flown ones with ``retry_failed``)."""
        return {r["case_id"] for r in self.rows() if r.get("status") == "ok" or not retry_failed}

    def append(self, row: Mapping[str, Any]) -> None:
        """Add one finished case to the journal, flushed."""
        if self._fh is None:
            self.out_dir.mkdir(parents=True, exist_ok=True)
            torn = self.journal.is_file() and not self.journal.read_bytes().endswith(b"\n")
            self._fh = self.journal.open("a", encoding="utf-8")
            if torn and self.journal.stat().st_size > 0:
                self._fh.write("\n")  # a line cut by a kill: end it, so the next row starts clean
        self._fh.write(json.dumps({k: _clean(v) for k, v in row.items()}, sort_keys=True) + "\n")
        self._fh.flush()

    def close(self) -> None:
        """Close the journal."""
        if self._fh is not None:
            self._fh.close()
            self._fh = None

    def table_rows(self, spec: SweepSpec, cases: Sequence[Case]) -> list[dict[str, Any]]:
        """One row per case of ``cases`` that has a result (the latest), with its verdicts."""
        latest: dict[str, dict[str, Any]] = {}
        for row in self.rows():
            latest[row["case_id"]] = row  # a retried case: the last attempt wins
        out = []
        for case in cases:
            row = latest.get(case.id)
            if row is None:
                continue
            full: dict[str, Any] = {"case_index": case.index, "case_id": case.id}
            full.update(case.values)
            full.update({k: v for k, v in row.items() if k not in ("case_id", "case_index", "values")})
            full.update(verdicts(full, spec.requirements))
            out.append(full)
        return out

    def write_table(self, spec: SweepSpec, cases: Sequence[Case]) -> tuple[Path, list[dict[str, Any]]]:
        """Write the Parquet table of the sweep; returns its path and rows."""
        import pyarrow as pa
        import pyarrow.parquet as pq

        rows = self.table_rows(spec, cases)
        columns = _column_order(rows, spec.fields)
        table = pa.Table.from_pylist([{c: r.get(c) for c in columns} for r in rows]) if rows else pa.table({})
        self.out_dir.mkdir(parents=True, exist_ok=True)
        pq.write_table(table, spec.table_path)
        return spec.table_path, rows


def _column_order(rows: Iterable[Mapping[str, Any]], fields: Sequence[str]) -> list[str]:
    first = ["case_index", "case_id", *fields, "status", "pass", "unmet", "error", "wall_s", "worker"]
    seen = dict.fromkeys(first)
    for r in rows:
        for k in r:
            seen.setdefault(k, None)
    return list(seen)


def verdicts(row: Mapping[str, Any], limits: Mapping[str, float | None]) -> dict[str, Any]:
    """The requirement columns of one row (see the module docstring); an errored case passes nothing."""
    out: dict[str, Any] = {}
    ok = row.get("status") == "ok"
    reqs = standard_requirements(row, **limits) if ok else standard_requirements({}, **limits)
    if ok:
        ended = row.get("end_reason", "")
        reqs = annotate_unmet(
            reqs, ended if row.get("touchdown_time_s") is not None else f"no touchdown: {ended}"
        )
    unmet = []
    for r in reqs:
        if not r.gated:
            continue
        met = bool(r.met) if ok else False
        out[f"req.{r.name}"] = met
        out[f"req.{r.name}.margin"] = r.margin if ok else None
        if ok and not met:
            unmet.append(r.reason)
    out["unmet"] = "; ".join(unmet) if ok else "case failed: " + str(row.get("error", ""))
    out["pass"] = ok and not unmet
    return out
