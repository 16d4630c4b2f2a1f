"""The verification gate: what a re-simulated plan must show before it is returned."""
from __future__ import annotations

import math
from dataclasses import dataclass

import numpy as np

from ..models.base import Plant

RANGE_SLACK = 1e-3  # relative: a range plan's residual from its sampled points


@dataclass(frozen=True)
class Gate:
    """What a plan must show, re-simulated on its planning model, before it is returned
    (the planner node's parameters of the same names): at the end of the residual window
    the actuated coordinate is at the goal, ``|p - goal| <= goal_tolerance`` (m or rad),
    and at rest, ``|p'| <= rest_tolerance`` (m/s or rad/s); the nominal residual peak is
    at most ``residual_tolerance`` times the transient peak for a plan,
    ``shaped_residual_tolerance`` times for a shaped baseline (an EI shaper leaves 5 % of
    the unshaped residual by design).  Measured on the scenarios' default requests:
    end errors below 1e-9, residual ratios below 2e-6 for plans (1.4e-3 for the crane
    with points every 0.1 s) and up to 0.40 for the shapers (EI)."""

    goal_tolerance: float = 1e-4
    rest_tolerance: float = 1e-4
    residual_tolerance: float = 0.01
    shaped_residual_tolerance: float = 0.5

    def refusal(self, plant: Plant, goal: float, end_state, peak: float,
                residual: float, unit: str, shaped: bool = False,
                range_tolerance: float | None = None) -> str:
        """Why the re-simulated plan fails the gate, or "" when it passes.  A range plan
        (``range_tolerance``: the request's residual tolerance) must leave at most that
        residual, within ``RANGE_SLACK`` (its points' sampling), instead of a fraction
        of its transient peak: the planning model is one point of its range."""
        x = np.asarray(end_state, float)
        if not (np.all(np.isfinite(x)) and math.isfinite(peak) and math.isfinite(residual)):
            return "non-finite values in its re-simulation"
        why = self._end_refusal(plant, goal, x)
        if why:
            return why
        if range_tolerance is not None:
            if residual > range_tolerance * (1 + RANGE_SLACK):
                return (f"re-simulated on its own model, it leaves a residual sway of "
                        f"{residual:.4g} {unit}, above the range plan's "
                        f"residual_tolerance {range_tolerance:g} {unit}")
            return ""
        limit, name = ((self.shaped_residual_tolerance, "shaped_residual_tolerance")
                       if shaped else (self.residual_tolerance, "residual_tolerance"))
        if residual > limit * peak:
            return (f"re-simulated on its own model, it leaves a residual sway of "
                    f"{residual:.4g} {unit}, {residual / peak:.3g} of its transient peak "
                    f"{peak:.4g} {unit} ({name} {limit:g})")
        return ""

    def _end_refusal(self, plant: Plant, goal, x) -> str:
        """Why the end state ``x`` is not at rest at ``goal`` ("" when it is); a plant of
        several inputs: every joint at its own goal (``goal`` one value per joint)."""
        if int(getattr(plant, "n_inputs", 1)) > 1:
            ends = [(f"joint {name} ", x[ip], x[iv], float(g)) for name, (ip, iv, _), g in
                    zip(plant.joint_names, plant.actuated, np.asarray(goal, float))]
        else:
            ends = [("", x[plant.position_index], x[plant.velocity_index], goal)]
        for who, p, w, g in ends:
            if abs(p - g) > self.goal_tolerance:
                return (f"re-simulated, {who}it ends at {p:.6g}, {p - g:+.4g} from the "
                        f"goal {g:g} (goal_tolerance {self.goal_tolerance:g})")
            if abs(w) > self.rest_tolerance:
                return (f"re-simulated, {who}it ends moving at {w:.4g} per s "
                        f"(rest_tolerance {self.rest_tolerance:g})")
        return ""
