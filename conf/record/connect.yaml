mode: connect
decimate: 10
figures: null   # a single run draws the figures, a sweep's jobs do not (docs/sweeps.md)
url: rerun+http://127.0.0.1:9876/proxy
