"""The barrier interface, the preallocated rows the barriers fill, and the set that fills them."""

from __future__ import annotations

from abc import ABC, abstractmethod
from collections.abc import Iterable
from dataclasses import dataclass
from typing import TYPE_CHECKING, ClassVar

import numpy as np

from vsrun import jit
from vsrun.control.state import StepState
from vsrun.errors import ConfigError

if TYPE_CHECKING:
    from vsrun.control.context import ControllerContext
    from vsrun.control.params import ControllerParams

__all__ = ["Barrier", "BarrierParams", "BarrierRows", "BarrierSet"]


@dataclass(frozen=True, slots=True)
class BarrierParams:
    """Barrier settings (m, 1/s, px, rad). Defaults: d_s = ρ2 + 1 cm, γΔt = 0.1 at 100 Hz."""

    detect_m: float = 0.3
    margin_m: float = 0.01
    gamma: float = 10.0
    env_detect_m: float = 0.15
    env_margin_m: float = 0.005
    env_gamma: float = 10.0
    # s, the joint servo's time constant 1/k_p: the environment rows count the share of its tracking error that it
    # closes over the period on top of the command (the motion the arm makes; 0: the command alone)
    env_servo_s: float = 0.02
    fov_detect_px: float = 120.0
    fov_margin_px: float = 10.0
    fov_gamma: float = 5.0
    joint_margin_rad: float = 0.02
    joint_gamma: float = 10.0
    los: bool = False  # line-of-sight barriers (soft): obstacles kept out of the camera–target cone
    los_detect_m: float = 0.15
    los_margin_m: float = 0.02
    los_gamma: float = 5.0
    los_fov_px: float = 40.0  # px; an image point this close to the border: no line-of-sight rows (the view first)
    los_px_per_m: float = 100.0  # the rows' scale against the slack they share with the FOV (docs: los.py)
    # rad/s², the largest change of the command per second the QPs may ask (0: none); a command the servo can follow,
    # so that a barrier computed for the command holds for the motion. 40: below the torque-limited acceleration of
    # the LWR's shoulder joints with the arm stretched out (τ_max / M_ii ≈ 50 rad/s², docs/safety.md)
    accel_radps2: float = 40.0
    # the protective separation distance (ISO/TS 15066 S_p, docs/safety.md): T = sp_age × the age of the obstacle
    # reading (its latency) + sp_periods control periods + sp_reaction_s of the robot. The age and the standard
    # deviations are 0 under oracle sensing, so these defaults give T = Δt + 20 ms there and grow with the sensor.
    sp_age: float = 1.0  # share of the reading's age in T (1: all of it)
    sp_periods: float = 1.0  # control periods in T (1: the oracle's velocity is one period old)
    sp_reaction_s: float = 0.02  # s, the robot's reaction (its velocity servo's lag)
    sp_accel_mps2: float = 0.0  # m/s², the largest obstacle acceleration assumed: ½ a T² in d_s
    sp_sigma: float = 2.0  # standard deviations of the sensed position (and of the speed over T) in d_s
    # share of the retreat deficit in d_s: the distance an approaching obstacle still closes on a pair whose point
    # retreats at the most its joints' speed limits allow (S_r/S_s, obstacle.retreat_deficit; 0: off)
    sp_retreat: float = 1.0

    def __post_init__(self) -> None:
        for key in ("detect_m", "env_detect_m", "fov_detect_px", "los_detect_m", "los_px_per_m", "gamma", "env_gamma",
                    "fov_gamma", "joint_gamma", "los_gamma"):
            if not getattr(self, key) > 0.0:
                raise ConfigError(f"controller.barriers.{key} must be positive, got {getattr(self, key)}")
        for key in ("margin_m", "env_margin_m", "env_servo_s", "fov_margin_px", "los_margin_m", "los_fov_px",
                    "joint_margin_rad", "accel_radps2", "sp_age", "sp_periods", "sp_reaction_s", "sp_accel_mps2",
                    "sp_sigma", "sp_retreat"):
            if getattr(self, key) < 0.0:
                raise ConfigError(f"controller.barriers.{key} must be >= 0, got {getattr(self, key)}")

    def check_period(self, dt: float) -> None:
        """γΔt ≤ 1 for every barrier gain: otherwise the discrete barrier promises nothing."""
        for key in ("gamma", "env_gamma", "fov_gamma", "joint_gamma", "los_gamma"):
            if getattr(self, key) * dt > 1.0:
                raise ConfigError(f"controller.barriers.{key}: γ·Δt = {getattr(self, key) * dt:g} > 1 at the "
                                  f"control period {dt:g} s")


@dataclass(slots=True)
class BarrierRows:
    """Preallocated rows h ≥ 0: value h, Jacobian ∂h/∂q, time derivative ∂h/∂t, gain γ, and whether the row
    is hard (kept by the QP) or soft (relaxed through a slack); ``n`` rows in use."""

    value: np.ndarray
    jacobian: np.ndarray
    rate: np.ndarray
    gain: np.ndarray
    hard: np.ndarray  # (max_rows,) bool
    scalars: np.ndarray  # (3, max_rows): value, rate and gain are its rows (one argument for the kernels)
    n: int = 0

    @classmethod
    def allocate(cls, max_rows: int, nq: int) -> BarrierRows:
        scalars = np.zeros((3, max_rows))
        return cls(value=scalars[0], jacobian=np.zeros((max_rows, nq)), rate=scalars[1], gain=scalars[2],
                   hard=np.ones(max_rows, dtype=bool), scalars=scalars)

    def clear(self) -> None:
        self.n = 0

    def append(self, value: float, rate: float, gain: float) -> np.ndarray:
        """A new row's scalars; its Jacobian row, for the caller to fill."""
        i = self.n
        self.value[i], self.rate[i], self.gain[i] = value, rate, gain
        self.n = i + 1
        return self.jacobian[i]

    def constraint(self, G: np.ndarray, h: np.ndarray, slack: float = 0.0) -> None:
        """Fill ``G x ≤ h`` (first ``n`` rows): G = −∂h/∂q, h = γ h + ∂h/∂t. A G of one column more (for a
        slack variable) gets ``slack`` there on the soft rows, 0 on the hard ones."""
        if self.n:
            _constraint(self.scalars, self.jacobian, self.hard, self.n, slack, G, h)


def _constraint_numpy(scalars: np.ndarray, jacobian: np.ndarray, hard: np.ndarray, n: int, slack: float,
                      G: np.ndarray, h: np.ndarray) -> None:
    """:meth:`BarrierRows.constraint` in numpy (the reference of :func:`_constraint`)."""
    nq = jacobian.shape[1]
    np.negative(jacobian[:n], out=G[:n, :nq])
    np.multiply(scalars[2, :n], scalars[0, :n], out=h[:n])
    h[:n] += scalars[1, :n]
    if G.shape[1] > nq:
        G[:n, nq] = np.where(hard[:n], 0.0, slack)


@jit.kernel("void(float64[:, ::1], float64[:, ::1], boolean[::1], int64, float64, float64[:, ::1], float64[::1])",
            reference=_constraint_numpy)
def _constraint(scalars, jacobian, hard, n, slack, G, h):
    """:meth:`BarrierRows.constraint` in one pass over the rows (a slack column when G has one more)."""
    nq = jacobian.shape[1]
    for i in range(n):
        for j in range(nq):
            G[i, j] = -jacobian[i, j]
        if G.shape[1] > nq:
            G[i, nq] = 0.0 if hard[i] else slack
        h[i] = scalars[2, i] * scalars[0, i] + scalars[1, i]


class Barrier(ABC):
    """One kind of barrier: built once per episode (its buffers sized for it), it appends its rows for a step
    state to :class:`BarrierRows`, at most :attr:`max_rows` of them."""

    name: ClassVar[str]
    order: ClassVar[int]  # rows of a lower order come first (a fixed stacking: reruns are bit-identical)
    soft: ClassVar[bool] = False  # relaxed through the QP's slack instead of kept

    max_rows: int

    @abstractmethod
    def __init__(self, params: ControllerParams, ctx: ControllerContext) -> None: ...

    @abstractmethod
    def fill(self, state: StepState, rows: BarrierRows) -> None:
        """Append this step's rows (those within the barrier's detection distance)."""


class BarrierSet:
    """The barriers of one controller with their rows: :meth:`fill` stacks the rows of each for a step."""

    def __init__(self, barriers: Iterable[Barrier], nq: int) -> None:
        self.barriers = tuple(barriers)
        self.rows = BarrierRows.allocate(sum(b.max_rows for b in self.barriers), nq)
        self._ends = [0] * len(self.barriers)  # the row after each barrier's last, this step

    @classmethod
    def of(cls, params: ControllerParams, ctx: ControllerContext, without: tuple[str, ...] = ()) -> BarrierSet:
        """Every registered barrier but those named in ``without``, for this episode (γΔt ≤ 1 checked)."""
        from vsrun.control.barriers import barrier_classes

        params.barriers.check_period(ctx.dt)
        return cls((b(params, ctx) for b in barrier_classes() if b.name not in without), ctx.nq)

    def fill(self, state: StepState) -> BarrierRows:
        rows = self.rows
        rows.clear()
        for i, barrier in enumerate(self.barriers):
            start = rows.n
            barrier.fill(state, rows)
            if rows.n > start:
                rows.hard[start: rows.n] = not barrier.soft
            self._ends[i] = rows.n
        return rows

    def span(self, name: str) -> slice:
        """The rows of barrier ``name`` at the last :meth:`fill`."""
        i = next(i for i, b in enumerate(self.barriers) if b.name == name)
        return slice(self._ends[i - 1] if i else 0, self._ends[i])
