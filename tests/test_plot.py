"""``sitl plot LOG`` writes the standard PNG figures."""

from __future__ import annotations

import pytest

pytest.importorskip("matplotlib")

from bridges.logs.plot import FIGURES  # noqa: E402
from sitl.cli import main  # noqa: E402
from sitl.runner import run_scenario  # noqa: E402
from sitl.scenario import load_scenario  # noqa: E402


def test_plot_command_writes_pngs(tmp_path, capsys):
    log = tmp_path / "f.csv"
    run_scenario(load_scenario("hover", {"duration": 1.0}), log_path=log, progress=False)
    out = tmp_path / "plots"
    assert main(["plot", str(log), "--out", str(out)]) == 0
    for name in FIGURES:
        png = out / f"{name}.png"
        assert png.read_bytes()[:8] == b"\x89PNG\r\n\x1a\n"
    assert main(["plot", str(tmp_path / "missing.csv")]) == 2


def test_view_without_display_is_a_clear_error(tmp_path, capsys, monkeypatch):
    monkeypatch.delenv("DISPLAY", raising=False)
    monkeypatch.delenv("WAYLAND_DISPLAY", raising=False)
    rrd = tmp_path / "r.rrd"
    rrd.write_bytes(b"")
    assert main(["view", str(rrd)]) == 2
    assert "no display" in capsys.readouterr().err
