"""Two independent single-input plants side by side as one plant with two inputs: a
test plant whose optimal plans are known independently.

With x = [x_a; x_b], v = [v_a; v_b], p = [p_a; p_b] and f = [f_a(x_a, v_a, p_a);
f_b(x_b, v_b, p_b)], a cost 1/2 (v_a^2 + w v_b^2) + beta exp(gamma s_a^2) separates: the
pair's optimum is plant a's plan (with its sway term and its robust set) beside plant b's
nominal least-effort plan, each what the single-input planner finds alone.
"""
from __future__ import annotations

import casadi as ca
import numpy as np

from robust_traj.models.base import Parameter, Plant, SwayOutput


class Pair(Plant):
    """``a`` and ``b`` (single-input plants with a lag) as one two-input plant; b's
    parameters are renamed ``<name>_b``."""

    n_inputs = 2
    home = (0.0, 0.0)

    def __init__(self, a: Plant, b: Plant):
        self.a, self.b = a, b
        self.name = f"pair_{a.name}_{b.name}"
        self.structure = ("pair", a.structure, b.structure)
        self.parameters = tuple(a.parameters) + tuple(
            Parameter(f"{q.name}_b", q.nominal, q.unit, q.description, q.minimum, q.maximum,
                      q.kind) for q in b.parameters)
        self.x = ca.vertcat(a.x, b.x)
        self.v = ca.vertcat(a.v, b.v)
        self.p = ca.vertcat(a.p, b.p)
        self.f = ca.vertcat(a.f, b.f)
        na = a.n_states
        self.state_names = tuple(a.state_names) + tuple(f"{s}_b" for s in b.state_names)
        self.position_index, self.velocity_index = a.position_index, a.velocity_index
        self.input_index = a.input_index
        self._actuated = ((a.position_index, a.velocity_index, a.input_index),
                          (na + b.position_index, na + b.velocity_index,
                           na + b.input_index))
        self.joint_names = ("cart_a", "cart_b")
        self.lag = True
        self.cost_sway = a.cost_sway
        s = a.sways[a.cost_sway]
        self.sways = {a.cost_sway: SwayOutput(s.name, s.unit, s.label, s.expr)}

    @property
    def actuated(self):
        return self._actuated

    @property
    def input_names(self):
        return ("a's acceleration reference", "b's acceleration reference")

    @property
    def input_units(self):
        return ("m/s^2", "m/s^2")

    def rest_state(self, position, pvals=None):
        ya, yb = np.asarray(position, float)
        return np.concatenate([self.a.rest_state(ya), self.b.rest_state(yb)])

    def guess_states(self, pos, vel, acc, pvals):
        pa = np.asarray(pvals)[:len(self.a.parameters)]
        pb = np.asarray(pvals)[len(self.a.parameters):]
        return np.hstack([self.a.guess_states(pos[:, 0], vel[:, 0], acc[:, 0], pa),
                          self.b.guess_states(pos[:, 1], vel[:, 1], acc[:, 1], pb)])

    def rhs_numeric(self, x, v, pvals):
        na, ka = self.a.n_states, len(self.a.parameters)
        return np.concatenate([self.a.rhs_numeric(x[:na], v[0], pvals[:ka]),
                               self.b.rhs_numeric(x[na:], v[1], pvals[ka:])])
