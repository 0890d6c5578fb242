mode: mean
depth: true
