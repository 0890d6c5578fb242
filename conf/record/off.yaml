# No recording. Keys and defaults: vsrun/outputs/settings.py:RecordSettings.
mode: "off"
