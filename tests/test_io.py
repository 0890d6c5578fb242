import json

import pytest

from vsrun.errors import EpisodeError
from vsrun.outputs.io import atomic_path, atomic_write_bytes, atomic_write_json, atomic_write_text


def test_writes_and_creates_parent(tmp_path):
    path = atomic_write_bytes(tmp_path / "a" / "b.bin", b"\x00\x01")
    assert path.read_bytes() == b"\x00\x01"
    assert sorted(p.name for p in path.parent.iterdir()) == ["b.bin"]  # no temporary left


def test_refuses_to_overwrite_unless_asked(tmp_path):
    path = atomic_write_text(tmp_path / "x.txt", "first")
    with pytest.raises(EpisodeError, match="x.txt already exists"):
        atomic_write_text(path, "second")
    assert path.read_text() == "first"
    atomic_write_text(path, "second", overwrite=True)
    assert path.read_text() == "second"


def test_json_is_sorted_and_refuses_nan(tmp_path):
    path = atomic_write_json(tmp_path / "m.json", {"b": 1, "a": [1.5]})
    assert path.read_text() == json.dumps({"a": [1.5], "b": 1}, indent=2) + "\n"
    with pytest.raises(ValueError):
        atomic_write_json(tmp_path / "n.json", {"x": float("nan")})
    assert not (tmp_path / "n.json").exists()


def test_failed_write_leaves_nothing(tmp_path):
    with pytest.raises(RuntimeError), atomic_path(tmp_path / "out.parquet") as tmp:
        assert tmp.parent == tmp_path and tmp.suffix == ".parquet"
        tmp.write_bytes(b"partial")
        raise RuntimeError("writer failed")
    assert list(tmp_path.iterdir()) == []


def test_file_appearing_during_write_is_not_clobbered(tmp_path):
    path = tmp_path / "r.rrd"
    with pytest.raises(EpisodeError, match="already exists"), atomic_path(path) as tmp:
        tmp.write_bytes(b"new")
        path.write_bytes(b"someone else's")
    assert path.read_bytes() == b"someone else's"
    assert [p.name for p in tmp_path.iterdir()] == ["r.rrd"]


def test_outputs_get_the_usual_permissions(tmp_path):
    import os
    import stat

    from vsrun.outputs.io import atomic_write_text

    p = atomic_write_text(tmp_path / "a.txt", "x")
    mask = os.umask(0)
    os.umask(mask)
    assert stat.S_IMODE(p.stat().st_mode) == 0o666 & ~mask


