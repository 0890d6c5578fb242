mode: current
depth: "true"   # true | desired | plane (eq. 29 depth source)
