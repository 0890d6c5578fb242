import pytest

from vsrun.errors import EpisodeError
from vsrun.outputs import figures
from vsrun.outputs.figures import write_figures

PNG = b"\x89PNG\r\n\x1a\n"


def test_figures_are_pngs(synthetic_episode, tmp_path):
    ts, scene = synthetic_episode
    paths = write_figures(ts, scene, tmp_path / "figs")
    names = ["distance_nu.png", "centroid_variance.png", "paths.png", "features.png"]
    assert [p.name for p in paths] == names
    for p in paths:
        assert p.read_bytes().startswith(PNG) and p.stat().st_size > 10_000
    with pytest.raises(EpisodeError, match="already exists"):
        write_figures(ts, scene, tmp_path / "figs")
    assert write_figures(ts, scene, tmp_path / "figs", overwrite=True) == paths


def test_decimated_plots_are_deterministic(synthetic_episode, tmp_path, monkeypatch):
    ts, scene = synthetic_episode
    monkeypatch.setattr(figures, "MAX_PLOT_POINTS", 70)
    a = write_figures(ts, scene, tmp_path / "a")
    b = write_figures(ts, scene, tmp_path / "b")
    assert [p.read_bytes() for p in a] == [p.read_bytes() for p in b]
