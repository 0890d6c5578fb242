"""Fuzzy planner figures: membership functions (Figs. 5-8) and decision surfaces are written."""

from __future__ import annotations

from test_fuzzy import load

from vsrun.planning.fuzzy import fuzzy_planner_from_config
from vsrun.planning.plots import plot_fuzzy

PNG_MAGIC = b"\x89PNG\r\n\x1a\n"


def test_plot_fuzzy_from_config(tmp_path):
    paths = plot_fuzzy(load("on"), tmp_path / "figs")
    names = {p.name for p in paths}
    assert {f"mf_{v}.png" for v in ("distance", "side", "link", "config", "output")} <= names
    assert {"surface_distance_config.png", "surface_side_config.png"} <= names
    for p in paths:
        assert p.parent == tmp_path / "figs" and p.stat().st_size > 5_000
        assert p.read_bytes()[:8] == PNG_MAGIC


def test_plot_fuzzy_from_planner(tmp_path):
    paths = plot_fuzzy(fuzzy_planner_from_config(load("aggressive")), tmp_path)
    assert len(paths) == 7 and all(p.exists() for p in paths)
