# recording.rrd in the run directory. Keys and defaults (figures: a single run draws them, a sweep's jobs do not,
# docs/sweeps.md): vsrun/outputs/settings.py:RecordSettings.
mode: save
