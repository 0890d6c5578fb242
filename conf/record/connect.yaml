# Stream the recording to a running viewer at record.url. Keys and defaults: vsrun/outputs/settings.py:RecordSettings.
mode: connect
