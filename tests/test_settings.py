"""The ``record`` group's settings (vsrun/outputs/settings.py)."""

import pytest

from vsrun.errors import ConfigError
from vsrun.outputs.settings import RECORD_MODES, RecordSettings
from vsrun.outputs.snapshots import SnapshotSettings


def test_defaults_save_every_tenth_step_and_leave_the_figures_to_the_command():
    s = RecordSettings()
    assert (s.mode, s.decimate, s.figures, s.snapshots) == ("save", 10, None, SnapshotSettings())
    assert all(RecordSettings(mode=m).mode == m for m in RECORD_MODES)


@pytest.mark.parametrize(("change", "message"), [
    ({"mode": "tape"}, r"record\.mode: unknown mode 'tape' \(valid: off, save, spawn, connect\)"),
    ({"decimate": 0}, r"record\.decimate: must be >= 1, got 0"),
])
def test_bad_settings_name_their_key(change, message):
    with pytest.raises(ConfigError, match=message):
        RecordSettings(**change)
