mode: current
depth: true
