# Spawn a viewer and stream the recording to it. Keys and defaults: vsrun/outputs/settings.py:RecordSettings.
mode: spawn
