"""What the controller may know of the obstacles: sensors between the world's truth and the step state.

A sensor has ``due(t)`` (a reading is taken now), ``measure(t, truth)`` (take it) and ``estimate(t)`` (the
latest estimate, predicted to the control instant ``t``). ``oracle`` hands the truth through; ``tracked``
measures the obstacle's pose at its own rate, late, noisy and with dropouts, and a Kalman filter predicts it
to now. Nothing here reads MuJoCo: the episode loop passes the truth in.
"""

from vsrun.sensing.kalman import KalmanTrack
from vsrun.sensing.params import FILTER_MODELS, SENSING_KINDS, SensingParams
from vsrun.sensing.sensor import ObstacleEstimate, OracleSensor, TrackedSensor, make_sensor

__all__ = ["FILTER_MODELS", "SENSING_KINDS", "SensingParams", "KalmanTrack", "ObstacleEstimate", "OracleSensor",
           "TrackedSensor", "make_sensor"]
