mode: desired
depth: true
