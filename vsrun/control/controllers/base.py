"""The controller interface and what every controller shares: the proximities of eq. (20) computed once
per step (:meth:`Controller.prepare`) and the output buffer. A controller composes the tasks and laws of
:mod:`vsrun.control.laws`, the barriers and the QP programs of :mod:`vsrun.control.programs`."""

from __future__ import annotations

from abc import ABC, abstractmethod
from typing import ClassVar

import numpy as np

from vsrun.control.context import ControllerContext
from vsrun.control.output import ControlOutput
from vsrun.control.params import ControllerParams, negligible_beyond
from vsrun.control.state import Interaction, StepState
from vsrun.safety.proximity import proximities

__all__ = ["ControllerContext", "ControlOutput", "Controller", "make_controller"]


class Controller(ABC):
    """Maps a :class:`StepState` to a joint-velocity command. Subclasses set ``name`` and register."""

    name: ClassVar[str]
    uses_planner: ClassVar[bool] = False  # the desired kept features come from the planner while relaxed
    repulsion: ClassVar[bool] = True  # eqs. (21)–(22) are part of the law
    needs_features: ClassVar[bool] = True  # losing the target ends the episode (not for `evade`)

    def __init__(self, params: ControllerParams, ctx: ControllerContext) -> None:
        self.params = params
        self.ctx = ctx
        self._out = ControlOutput(qd=np.zeros(ctx.nq), nu1=0.0, nu2=0.0, visual_task_active=True)
        # Beyond this effective distance ν1 < NEGLIGIBLE_NU: the obstacle's repulsion (and its J_P) is skipped.
        self._repulsion_reach = negligible_beyond(params.nu1) if self.repulsion else -np.inf

    def reset(self) -> None:  # noqa: B027 - an optional hook: most controllers keep no state
        """Forget the state of a previous episode."""

    # ------------------------------------------------------------------ proximities, once per step
    def effective_distances(self, state: StepState) -> np.ndarray:
        """The distances that ν sees: shortened by how far each obstacle closes in over ``anticipation_s``.

        The paper notes (section III.C) that the obstacle's direction and speed are worth using; with
        ``anticipation_s`` = 0 (the published law) these are the measured distances.
        """
        tau = self.params.anticipation_s
        if tau <= 0.0 or state.n_obstacles == 0:
            return state.distances
        d = state.interaction.anticipated
        np.einsum("ij,ij->i", state.D, state.obstacle_velocity, out=d)  # closing speed, D: obstacle → robot
        np.maximum(d, 0.0, out=d)
        d *= -tau
        d += state.distances
        return d

    def prepare(self, state: StepState) -> Interaction:
        """ν1 per obstacle, ν2 (closest obstacle, eq. 20, then the FOV guard) and the repelling obstacles:
        filled into ``state.interaction`` for the planner, the controller and the log."""
        p, it = self.params, state.interaction
        it.distances = self.effective_distances(state)
        it.nu2, it.nu1_max = proximities(it.distances, p.nu1, p.nu2, self._repulsion_reach, it.nu1, it.repels)
        if p.fov_guard_px > 0.0:
            # The kept centroid/area task does not bound the corners when rotation and tilt are released
            # (a rotated rectangle keeps μ20 + μ02): near the image border the released features return,
            # in proportion to the lost margin, before the target can leave the view.
            it.nu2 *= min(max(state.fov_margin_px / p.fov_guard_px, 0.0), 1.0)
        return it

    # ------------------------------------------------------------------ the output
    def output(self, state: StepState, visual_task_active: bool = True) -> ControlOutput:
        """The output buffer with this step's proximities; the caller fills its ``qd``."""
        it, out = state.interaction, self._out
        out.nu1 = it.nu1_max
        out.nu2 = it.nu2
        out.visual_task_active = visual_task_active
        return out

    @abstractmethod
    def compute(self, state: StepState) -> ControlOutput:
        """The command of this step (after :meth:`prepare`; ``state`` has valid features if ``needs_features``)."""


def make_controller(params: ControllerParams, ctx: ControllerContext) -> Controller:
    from vsrun.control.controllers import controller_class

    return controller_class(params.kind)(params, ctx)
