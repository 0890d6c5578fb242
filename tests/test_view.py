import subprocess

import pytest

from vsrun.errors import EpisodeError
from vsrun.outputs.record import write_recording
from vsrun.outputs.view import open_viewer, verify_recording


@pytest.fixture
def recording(synthetic_episode, tmp_path):
    ts, scene = synthetic_episode
    return write_recording(ts, scene, tmp_path / "episode.rrd")


def test_missing_and_empty(tmp_path):
    with pytest.raises(EpisodeError, match="does not exist"):
        verify_recording(tmp_path / "nope.rrd")
    (tmp_path / "empty.rrd").write_bytes(b"")
    with pytest.raises(EpisodeError, match="is empty"):
        verify_recording(tmp_path / "empty.rrd")


@pytest.mark.parametrize("damage", ["truncate", "garbage", "header_only"])
def test_corrupt(recording, damage):
    data = recording.read_bytes()
    recording.write_bytes({"truncate": data[: len(data) // 2], "garbage": b"not a recording" * 100,
                           "header_only": data[:4]}[damage])
    with pytest.raises(EpisodeError, match="corrupt or incomplete") as err:
        verify_recording(recording)
    assert "\n" not in str(err.value)


def test_no_display_says_how_to_view(recording, monkeypatch):
    monkeypatch.setattr("sys.platform", "linux")
    monkeypatch.delenv("DISPLAY", raising=False)
    monkeypatch.delenv("WAYLAND_DISPLAY", raising=False)
    with pytest.raises(EpisodeError, match="no display") as err:
        open_viewer(recording)
    assert f"rerun --web-viewer {recording}" in str(err.value)


def test_spawns_detached_viewer(recording, monkeypatch):
    monkeypatch.setenv("DISPLAY", ":0")
    calls = []
    real_popen = subprocess.Popen

    def fake_popen(args, **kw):  # `rrd verify` still runs for real
        if "verify" in args:
            return real_popen(args, **kw)
        calls.append((args, kw))

    monkeypatch.setattr(subprocess, "Popen", fake_popen)
    open_viewer(recording)
    (args, kw), = calls
    assert args[0].name == "rerun" and args[1:] == [str(recording)]
    assert kw["start_new_session"]
