mode: mean
# depth: the source of Z in eq. (29), true | desired | plane (default true: vsrun/episode/spec.py:EstimatorSpec)
