mode: mean
depth: "true"   # true | desired | plane (eq. 29 depth source)
