"""The figures of a sweep: endurance over two chosen fields, and the pass/fail map.

Both are drawn over the sweep's ``x`` and ``y`` fields (``[outputs]``; default the first two
varied). With a third varied field of at most :data:`MAX_PANELS` values, there is one panel per
value of it; cases that differ only in other fields fall on one point and are averaged (endurance)
or counted (the pass/fail map shows the fraction that passed). PNG, matplotlib's Agg backend (no
display needed).
"""

from __future__ import annotations

import math
from collections import defaultdict
from collections.abc import Mapping, Sequence
from pathlib import Path
from typing import Any

from sitl.sweep.spec import SweepSpec

MAX_PANELS = 6


def _panel_field(spec: SweepSpec, rows: Sequence[Mapping[str, Any]]) -> str | None:
    for f in spec.fields:
        if f in (spec.plot_x, spec.plot_y):
            continue
        if 1 < len({repr(r.get(f)) for r in rows}) <= MAX_PANELS:
            return f
    return None


def _groups(spec: SweepSpec, rows: Sequence[Mapping[str, Any]], panel: str | None) -> dict[Any, list]:
    out: dict[Any, list] = defaultdict(list)
    for r in rows:
        out[r.get(panel) if panel else None].append(r)
    return dict(sorted(out.items(), key=lambda kv: (str(type(kv[0])), kv[0])))


def _xy(spec: SweepSpec, rows: Sequence[Mapping[str, Any]]) -> dict[tuple[Any, Any], list]:
    pts: dict[tuple[Any, Any], list] = defaultdict(list)
    for r in rows:
        pts[(r.get(spec.plot_x), r.get(spec.plot_y) if spec.plot_y else 0.0)].append(r)
    return pts


def _is_number(v: Any) -> bool:
    return isinstance(v, (int, float)) and not isinstance(v, bool)


class _Axis:
    """Where a field's values go on a figure axis: numbers as they are, anything else (a battery
    model, an airframe name) at 0, 1, 2, ... in the order the sweep lists them, labelled."""

    def __init__(self, field: str | None, rows: Sequence[Mapping[str, Any]]) -> None:
        values = [r.get(field) for r in rows] if field else [0.0]
        self.numeric = all(_is_number(v) for v in values)
        self.labels: list[Any] = []
        if not self.numeric:
            for v in values:
                if v not in self.labels:
                    self.labels.append(v)

    def __call__(self, v: Any) -> float:
        if self.numeric:
            return float(v) if _is_number(v) else math.nan
        return float(self.labels.index(v)) if v in self.labels else math.nan

    def ticks(self, set_ticks: Any, set_labels: Any) -> None:
        """Label a categorical axis (no-op for numbers)."""
        if not self.numeric:
            set_ticks(range(len(self.labels)))
            set_labels([str(v) for v in self.labels])


def plot_sweep(spec: SweepSpec, rows: Sequence[Mapping[str, Any]], out_dir: Path | None = None) -> list[Path]:
    """Draw ``endurance.png`` and ``pass_fail.png`` into ``out_dir`` (default the sweep's); their paths."""
    import matplotlib

    matplotlib.use("Agg")
    import matplotlib.pyplot as plt

    out = Path(out_dir or spec.out_dir)
    out.mkdir(parents=True, exist_ok=True)
    ok = [r for r in rows if r.get("status") == "ok"]
    panel = _panel_field(spec, rows)
    groups = _groups(spec, rows, panel)
    paths = []
    y_label = spec.plot_y or ""
    ax_x, ax_y = _Axis(spec.plot_x, rows), _Axis(spec.plot_y, rows)
    for kind in ("endurance", "pass_fail"):
        n = len(groups)
        fig, axes = plt.subplots(1, n, figsize=(4.6 * n + 1.2, 4.2), squeeze=False, sharey=True)
        times = [r["flight_time_min"] for r in ok if r.get("flight_time_min") is not None]
        vmin, vmax = (min(times), max(times)) if times else (0.0, 1.0)
        mappable = None
        for ax, (key, group) in zip(axes[0], groups.items(), strict=True):
            for (x, y), pts in _xy(spec, group).items():
                xs, ys = ax_x(x), ax_y(y)
                if kind == "endurance":
                    vals = [p["flight_time_min"] for p in pts if p.get("status") == "ok"
                            and p.get("flight_time_min") is not None]  # fmt: skip
                    if not vals:
                        ax.scatter([xs], [ys], marker="x", c="k", s=60)
                        continue
                    v = sum(vals) / len(vals)
                    mappable = ax.scatter([xs], [ys], c=[v], cmap="viridis", vmin=vmin, vmax=vmax, s=260,
                                          marker="s")  # fmt: skip
                    ax.annotate(f"{v:.1f}", (xs, ys), ha="center", va="center", fontsize=7, color="w")
                else:
                    passed = sum(1 for p in pts if p.get("pass"))
                    errors = sum(1 for p in pts if p.get("status") != "ok")
                    frac = passed / len(pts)
                    colour = "black" if errors == len(pts) else plt.cm.RdYlGn(frac)
                    ax.scatter([xs], [ys], c=[colour], s=260, marker="s", edgecolors="k", linewidths=0.5)
                    text = "err" if errors == len(pts) else (f"{passed}/{len(pts)}" if len(pts) > 1 else
                                                             ("pass" if passed else "fail"))  # fmt: skip
                    ax.annotate(text, (xs, ys), ha="center", va="center", fontsize=6)
            ax.set_xlabel(spec.plot_x or "")
            ax_x.ticks(ax.set_xticks, ax.set_xticklabels)
            ax_y.ticks(ax.set_yticks, ax.set_yticklabels)
            ax.grid(True, alpha=0.3)
            ax.margins(0.12)  # the squares at the ends of a range stay inside the frame
            if panel:
                ax.set_title(f"{panel} = {key}", fontsize=9)
        axes[0][0].set_ylabel(y_label)
        if kind == "endurance":
            title = "flight time [min]"
            if mappable is not None:
                fig.colorbar(mappable, ax=axes[0].tolist(), label="flight time [min]")
        else:
            gated = sorted(
                {k[4:] for r in rows for k in r if k.startswith("req.") and not k.endswith(".margin")}
            )
            title = (
                "requirements: " + (", ".join(gated) if gated else "none gated") + " (green pass, red fail)"
            )
        fig.suptitle(f"{spec.name}: {title}", fontsize=10)
        path = out / f"{kind}.png"
        fig.savefig(path, dpi=110, bbox_inches="tight")
        plt.close(fig)
        paths.append(path)
    return paths
