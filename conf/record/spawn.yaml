mode: spawn
decimate: 10
figures: null   # a single run draws the figures, a sweep's jobs do not (docs/sweeps.md)
