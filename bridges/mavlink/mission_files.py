"""Mission files: QGroundControl ``.plan`` (JSON) and ``QGC WPL 110`` waypoint files -> mission items.

Both produce dicts with MissionItem's keyword arguments (seq, command, frame, param1..4, x/y degE7,
z, autocontinue, current), frames normalised like uploads (0 -> 5, 3 -> 6). In a ``QGC WPL 110``
file line 0 is the home position and is skipped (QGC/MAVProxy convention). In a ``.plan`` only
``SimpleItem``s are read (complex items such as surveys are refused with their name).
"""

from __future__ import annotations

import json
import math
from pathlib import Path
from typing import Any

_INT_FRAME_OF = {0: 5, 3: 6, 10: 11}


class MissionFileError(ValueError):
    """A mission file that cannot be read; the message names the file and the line/item."""


def _item(seq: int, frame: int, command: int, params: list[float], lat: float, lon: float, alt: float,
          autocontinue: int) -> dict[str, Any]:  # fmt: skip
    p = [float("nan") if v is None else float(v) for v in params]
    return dict(
        seq=seq, command=int(command), frame=_INT_FRAME_OF.get(int(frame), int(frame)),
        param1=p[0], param2=p[1], param3=p[2], param4=p[3],
        x=round(lat * 1e7) if math.isfinite(lat) else 0, y=round(lon * 1e7) if math.isfinite(lon) else 0,
        z=float(alt), autocontinue=int(autocontinue), current=int(seq == 0),
    )  # fmt: skip


def load_mission(path: str | Path) -> list[dict[str, Any]]:
    """Items of a ``.plan`` or ``QGC WPL 110`` file."""
    path = Path(path)
    try:
        text = path.read_text()
    except OSError as exc:
        raise MissionFileError(f"{path}: {exc.strerror}") from None
    if text.lstrip().startswith("QGC WPL"):
        return _load_wpl(path, text)
    try:
        doc = json.loads(text)
    except json.JSONDecodeError as exc:
        raise MissionFileError(f"{path}: neither a QGC WPL file nor JSON ({exc})") from None
    return _load_plan(path, doc)


def _load_wpl(path: Path, text: str) -> list[dict[str, Any]]:
    lines = [ln for ln in text.splitlines() if ln.strip()]
    if not lines[0].split()[:3] == ["QGC", "WPL", "110"]:
        raise MissionFileError(f"{path}: line 1: expected 'QGC WPL 110', got {lines[0]!r}")
    items = []
    for n, ln in enumerate(lines[1:], start=2):
        f = ln.split("\t") if "\t" in ln else ln.split()
        if len(f) != 12:
            raise MissionFileError(f"{path}: line {n}: expected 12 fields, got {len(f)}")
        try:
            idx, _cur, frame, cmd = int(f[0]), int(f[1]), int(f[2]), int(f[3])
            params = [float(v) for v in f[4:8]]
            lat, lon, alt = float(f[8]), float(f[9]), float(f[10])
            auto = int(float(f[11]))
        except ValueError as exc:
            raise MissionFileError(f"{path}: line {n}: {exc}") from None
        if idx == 0:
            continue  # home
        items.append(_item(len(items), frame, cmd, params, lat, lon, alt, auto))
    return items


def _load_plan(path: Path, doc: Any) -> list[dict[str, Any]]:
    if not isinstance(doc, dict) or doc.get("fileType") != "Plan" or "mission" not in doc:
        raise MissionFileError(f"{path}: not a QGroundControl plan (fileType 'Plan' with a 'mission')")
    items = []
    for k, it in enumerate(doc["mission"].get("items", [])):
        if it.get("type") != "SimpleItem":
            raise MissionFileError(f"{path}: item {k}: {it.get('type')!r} items are not supported")
        params = list(it.get("params", [])) + [None] * 7
        lat, lon, alt = (float("nan") if v is None else float(v) for v in params[4:7])
        if "Altitude" in it and it.get("AltitudeMode", 1) == 1:
            alt = float(it["Altitude"])
        items.append(_item(len(items), it.get("frame", 3), it["command"], params[:4], lat, lon, alt,
                           int(it.get("autoContinue", True))))  # fmt: skip
    return items
