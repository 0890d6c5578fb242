mode: spawn
decimate: 10
figures: true
