"""Repulsive velocity of eq. (21), its pivot modulation, and its joint-space image of eq. (22)."""

from __future__ import annotations

from dataclasses import dataclass, field

import numpy as np

__all__ = ["RepulsionParams", "repulsive_velocity", "pivot_direction", "joint_repulsion"]


@dataclass(frozen=True, slots=True)
class RepulsionParams:
    """``v_max``: V_max of eq. (21) (case studies: 5); ``pivot``: escape across the obstacle's path."""

    v_max: float = 5.0
    pivot: bool = False
    pivot_min_speed: float = field(default=0.05, metadata={"config": False})  # m/s; slower obstacles give no
    # reliable path direction


def pivot_direction(D: np.ndarray, obstacle_velocity: np.ndarray, min_speed: float) -> np.ndarray:
    """Pivot modulation (Flacco et al. 2012, cited in section III.C): turn the unit repulsion ``D``
    perpendicular to the obstacle's path, so the robot steps aside instead of running ahead of it.

    The path direction comes from the time variation of the obstacle position (V̇_rep in the paper).
    Falls back to ``D`` when the obstacle is (nearly) still or comes straight at P.
    """
    speed = float(np.linalg.norm(obstacle_velocity))
    if speed < min_speed:
        return D
    u = obstacle_velocity / speed
    perp = D - float(D @ u) * u
    n = float(np.linalg.norm(perp))
    if n < 0.2:  # head-on: the perpendicular is ill-defined, keep the plain repulsion
        return D
    return perp / n


def repulsive_velocity(nu1: float, D: np.ndarray, p: RepulsionParams,
                       obstacle_velocity: np.ndarray | None = None) -> np.ndarray:
    """V_rep = ν1 V_max D/‖D‖ (eq. 21); ``D`` is the unit vector from the obstacle towards P."""
    direction = D
    if p.pivot and obstacle_velocity is not None:
        direction = pivot_direction(D, obstacle_velocity, p.pivot_min_speed)
    return (nu1 * p.v_max) * direction


def joint_repulsion(J_P: np.ndarray, V_rep: np.ndarray) -> np.ndarray:
    """q̇_rep = J_Pᵀ V_rep (eq. 22): the transpose, not a pseudo-inverse (docs/derivations.md)."""
    return V_rep.dot(J_P)  # = J_P.T @ V_rep, bit for bit, at half the cost of matmul's dispatch
