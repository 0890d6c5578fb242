# A 1 kHz physics step under a 100 Hz control loop: the defaults of vsrun/episode/spec.py:SimParams.
