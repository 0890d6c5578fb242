"""A camera's timing against the control loop: frame rate, latency in whole frames, exposure, and the features
between frames (held, or predicted to first order from the camera's own motion, eq. 2).

The world exists at the control steps only, so frame n, due at n / rate, is captured at the first control step
at or after that instant (at most one control period late) and stamped with that step's time. Its exposure
averages the renders of the ``exposure_steps`` control steps that end at the capture step. The measurement
becomes available ``latency_frames`` frame periods after its capture, at the first control step at or after
that instant. ``rate_hz = 0`` is a frame at every control step.
"""

from __future__ import annotations

import math
from dataclasses import dataclass

import numpy as np
import pinocchio as pin

from vsrun.errors import ConfigError

__all__ = ["BETWEEN_FRAMES", "CameraTiming", "FrameSchedule", "camera_displacement", "predict"]

BETWEEN_FRAMES = ("predict", "hold")


@dataclass(frozen=True, slots=True)
class CameraTiming:
    """``rate_hz`` (0: every control step), ``latency_frames`` (whole frames from capture to use),
    ``exposure_s`` (0: instantaneous), ``between_frames`` "predict" | "hold"."""

    rate_hz: float = 0.0
    latency_frames: int = 0
    exposure_s: float = 0.0
    between_frames: str = "predict"

    def __post_init__(self) -> None:
        if not (math.isfinite(self.rate_hz) and self.rate_hz >= 0.0):
            raise ConfigError(f"camera.rate_hz: must be >= 0 (0: every control step), got {self.rate_hz}")
        if int(self.latency_frames) != self.latency_frames or self.latency_frames < 0:
            raise ConfigError(f"camera.latency_frames: must be a whole number >= 0, got {self.latency_frames}")
        if not (math.isfinite(self.exposure_s) and self.exposure_s >= 0.0):
            raise ConfigError(f"camera.exposure_s: must be >= 0, got {self.exposure_s}")
        if self.between_frames not in BETWEEN_FRAMES:
            raise ConfigError(f"camera.between_frames: unknown {self.between_frames!r} "
                              f"(valid: {', '.join(BETWEEN_FRAMES)})")


class FrameSchedule:
    """Which control steps of an episode render, capture a frame, and receive which frame's measurement."""

    def __init__(self, timing: CameraTiming, control_dt: float, steps: int) -> None:
        if timing.rate_hz and timing.rate_hz * control_dt > 1.0 + 1e-9:
            raise ConfigError(f"camera.rate_hz: {timing.rate_hz:g} Hz is faster than the control loop "
                              f"({1.0 / control_dt:g} Hz)")
        period = 1.0 / timing.rate_hz if timing.rate_hz else control_dt
        if timing.exposure_s > period:
            raise ConfigError(f"camera.exposure_s: {timing.exposure_s:g} s is longer than the frame period "
                              f"({period:g} s)")
        self.period_s = period
        n_frames = int(math.floor((steps - 1) * control_dt / period + 1e-9)) + 1
        due = np.arange(n_frames) * period
        capture = np.ceil(due / control_dt - 1e-9).astype(int)
        ready = np.ceil((capture * control_dt + timing.latency_frames * period) / control_dt - 1e-9)
        keep = capture < steps
        self.capture_steps = capture[keep]
        self.ready_steps = np.minimum(ready[keep], steps).astype(int)  # ``steps``: after the episode's end
        self.exposure_steps = max(1, round(timing.exposure_s / control_dt))
        self.renders = np.zeros(steps, dtype=bool)  # control steps that render (every step of an exposure)
        for k in self.capture_steps:
            self.renders[max(0, k - self.exposure_steps + 1): k + 1] = True
        self.captures = np.zeros(steps, dtype=bool)
        self.captures[self.capture_steps] = True


def camera_displacement(T_from: np.ndarray, T_to: np.ndarray) -> np.ndarray:
    """The twist ξ (6,) = (v, ω) in the frame of the camera at ``T_from`` with T_to = T_from exp(ξ): the
    constant camera velocity of eq. (2) that moves the camera from one pose to the other in unit time."""
    R_from = T_from[:3, :3]  # T_from⁻¹ T_to of rigid poses: a transpose, not a 4 × 4 solve
    return pin.log6(pin.SE3(R_from.T @ T_to[:3, :3], R_from.T @ (T_to[:3, 3] - T_from[:3, 3]))).vector


def predict(s: np.ndarray, L: np.ndarray, xi: np.ndarray, out: np.ndarray) -> np.ndarray:
    """s + L ξ into ``out``: the features after the camera displacement ``ξ``, to first order (ṡ = L v_c, eq. 2)."""
    np.matmul(L, xi, out=out)
    out += s
    return out
