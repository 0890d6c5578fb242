"""What an episode writes besides its tables (the ``record`` config group), validated on construction."""

from __future__ import annotations

from dataclasses import dataclass, field, replace

from vsrun.episode.spec import EpisodeSpec
from vsrun.errors import ConfigError
from vsrun.outputs.snapshots import SnapshotSettings

__all__ = ["RECORD_MODES", "RecordSettings", "recorded_spec"]

RECORD_MODES = ("off", "save", "spawn", "connect")


@dataclass(frozen=True, slots=True)
class RecordSettings:
    """The Rerun recording (``mode``: off, save to recording.rrd, spawn a viewer, connect to ``url``), its 3-D
    entities every ``decimate`` control steps (scalars at full rate), the figures and the snapshot figure.

    ``figures`` None: a single run draws its figures, the jobs of a sweep do not (the sweep draws one comparison
    figure after its jobs instead, docs/sweeps.md); true / false: every job draws them / none does.
    """

    mode: str = "save"
    decimate: int = 10
    url: str = "rerun+http://127.0.0.1:9876/proxy"
    figures: bool | None = None
    snapshots: SnapshotSettings = field(default_factory=SnapshotSettings)

    def __post_init__(self) -> None:
        if self.mode not in RECORD_MODES:
            raise ConfigError(f"record.mode: unknown mode {self.mode!r} (valid: {', '.join(RECORD_MODES)})")
        if not self.decimate >= 1:
            raise ConfigError(f"record.decimate: must be >= 1, got {self.decimate}")


def recorded_spec(spec: EpisodeSpec, settings: RecordSettings) -> EpisodeSpec:
    """``spec`` to be recorded as ``settings`` ask: the camera in the loop (``camera.source=image``) keeps a
    rendered frame every ``decimate`` control steps for the recording, none when it is off. What the episode
    does is the same either way."""
    stride = settings.decimate if settings.mode != "off" else 0
    return spec.with_(sensor=replace(spec.sensor, frame_stride=stride))
