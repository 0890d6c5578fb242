import json

import pytest

from vsrun.errors import EpisodeError
from vsrun.outputs.summarize import collect_runs, format_table, summarize


def make_run(root, name, metrics, overrides):
    d = root / name
    (d / ".hydra").mkdir(parents=True)
    (d / ".hydra" / "overrides.yaml").write_text("".join(f"- {o}\n" for o in overrides))
    if metrics is not None:
        (d / "metrics.json").write_text(metrics if isinstance(metrics, str) else json.dumps(metrics))
    return d


def test_sweep_table(tmp_path):
    make_run(tmp_path, "0", {"status": "converged", "final_error": 1e-4}, ["gains.gamma1=1", "fuzzy=on"])
    make_run(tmp_path, "1", {"status": "error", "reason": "ConfigError: x"}, ["gains.gamma1=3", "fuzzy=on"])
    make_run(tmp_path, "2", None, ["gains.gamma1=5", "fuzzy=on"])  # interrupted: no metrics
    make_run(tmp_path, "3", "{not json", ["gains.gamma1=7", "fuzzy=on"])  # corrupt
    table, csv, parquet = summarize(tmp_path)
    assert list(table["status"]) == ["converged", "error", "incomplete", "incomplete"]
    assert list(table["override.gains.gamma1"]) == ["1", "3", "5", "7"]
    assert csv.is_file() and parquet.is_file()
    text = format_table(table)
    assert "gains.gamma1" in text and "incomplete" in text


def test_missing_dir(tmp_path):
    with pytest.raises(EpisodeError, match="no such directory"):
        collect_runs(tmp_path / "nope")
    with pytest.raises(EpisodeError, match="no runs"):
        collect_runs(tmp_path)
