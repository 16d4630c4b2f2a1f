"""A planning service answer as plain, picklable data: what a node needs of a
``motion.MotionPlan`` to fill its response and Plan message, also when the plan was made
in another process (``service.long_solves``)."""
from __future__ import annotations

import math
from dataclasses import dataclass, field

from ..trajectory.sampling import TrajectorySamples
from .motion import MotionPlan
from .request import MotionRequest


@dataclass
class Answer:
    """``success`` False: only ``message`` and ``solve_time`` (and NaN figures)."""

    success: bool
    message: str
    solve_time: float = math.nan
    status: str = ""  # ``MotionPlan.status`` (``robust_traj.status``): SUCCESS, ...
    range_worst_residual: float = math.nan
    plant: str = ""                     # the scenario's name
    resolved: MotionRequest | None = None
    samples: TrajectorySamples | None = None
    effort: float = math.nan
    cost: float = math.nan
    predicted_peak: float = math.nan
    predicted_rms: float = math.nan
    predicted_residual: float = math.nan
    predicted_worst_residual: float = math.nan
    sway: str = ""
    sway_unit: str = ""
    perturbed: dict = field(default_factory=dict)
    residual_window: float = math.nan
    redundant: tuple = ()
    start_state_names: list = field(default_factory=list)  # a re-plan's start (empty: rest)
    start_state_values: list = field(default_factory=list)
    switch_time: float = math.nan  # s into the source plan a re-plan takes over (NaN: none)


def answer_of(result: MotionPlan) -> Answer:
    """The plain answer of ``result``."""
    out = Answer(bool(result.success), str(result.message), float(result.solve_time),
                 str(result.status), float(result.range_worst_residual))
    if not result.success:
        return out
    r, plan = result.resolved, result.plan
    out.plant, out.resolved, out.samples = r.scenario.name, r.as_request(), result.samples
    out.effort, out.cost = float(plan.effort), float(plan.cost)
    out.predicted_peak = float(result.predicted_peak)
    out.predicted_rms = float(result.predicted_rms)
    out.predicted_residual = float(result.predicted_residual)
    out.predicted_worst_residual = float(result.predicted_worst_residual)
    out.sway, out.sway_unit = r.sway, r.plant.sways[r.sway].unit
    out.perturbed = {str(k): float(v) for k, v in result.perturbed.items()}
    out.residual_window = float(result.residual_window)
    out.redundant = tuple(result.redundant)
    if result.start_state is not None:
        state = result.start_state.as_dict()
        out.start_state_names = list(state)
        out.start_state_values = [float(v) for v in state.values()]
    out.switch_time = float(result.switch_time)
    return out
