"""One request of ``Planner.plan``, checked: what every solve of it (unbounded, bounded,
under a speed bound, with continuation) needs."""
from __future__ import annotations

from dataclasses import dataclass, replace

import numpy as np

from ..models.base import Plant
from .end_conditions import RobustEnds
from .result import PlanDiagnostics


@dataclass(frozen=True)
class PlanJob:
    """A checked request: the move ``start -> goal`` in ``tf`` s of ``plant`` at the
    parameter vector ``pvals``, the robust end conditions ``ends``, the cost's weights
    (``beta``, ``gamma``, the saturation's ``nu``, the rate weight ``eps`` of a ``smooth``
    plan), the solver's ``limits`` (tol, max_nodes, max_iter, max_refinements and the
    wall-clock ``deadline``), the settings a result reports (``options``), what is
    known before solving (``diagnostics``) and a re-plan's ``start_state``."""

    plant: Plant
    pvals: np.ndarray
    ends: RobustEnds
    start: float
    goal: float
    tf: float
    beta: float
    gamma: float
    nu: float
    eps: float
    smooth: bool
    cost_form: str
    sway: str | None
    n_mid: int | None
    warm_start: object
    limits: dict
    options: dict
    diagnostics: PlanDiagnostics
    t_start: float
    continuation: bool
    speed_max: float | None
    check_speed: bool
    time_limit: float | None
    start_state: object = None  # a re-plan's ``start_state.StartState`` (None: at rest)

    @property
    def moving(self) -> bool:
        """True for a re-plan from a moving (or measured) state."""
        return self.start_state is not None

    def bounded(self, u_max, **found) -> PlanJob:
        """The job with the bound ``u_max`` among its options and ``found`` among its
        diagnostics."""
        return replace(self, options=dict(self.options, u_max=u_max),
                       diagnostics=replace(self.diagnostics, **found))
