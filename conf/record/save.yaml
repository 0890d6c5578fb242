mode: save
decimate: 10
figures: true
