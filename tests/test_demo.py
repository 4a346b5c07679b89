"""`topo-nav demo`, the README's main job: teach, go there and back, draw (slow: about a minute)."""

from __future__ import annotations

import json

import cv2
import pytest
from typer.testing import CliRunner

from cli import app

runner = CliRunner()


@pytest.mark.slow
def test_demo_reaches_both_ends_and_draws(tmp_path, monkeypatch):
    monkeypatch.chdir(tmp_path)
    r = runner.invoke(app, ["demo", "--out", "out", "--json"])
    summary = json.loads(r.stdout)
    assert r.exit_code == 0, summary
    for leg in ("there", "back"):
        run = summary[leg]
        assert run["success"] and run["position_error"] <= 0.25, run
        assert run["heading_error_deg"] <= 15.0 and 0.0 < run["spl"] <= 1.0
    assert summary["there"]["target_label"] == "window"
    assert summary["back"]["target_label"] == "entrance"
    assert (tmp_path / "maps" / "demo_office.db").exists()
    assert cv2.imread(str(tmp_path / "out" / "demo.png")) is not None
    assert not list((tmp_path / "maps").glob(".demo_*"))  # no temporary map left behind
