"""Elastic joint with a cubic spring (2016 paper, Eq. 23), torque-driven:

    J1 q1'' =  k d + k d^3 + u,     J2 q2'' = -(k d + k d^3),     d = q2 - q1

State ``x = [q1, q2, q1', q2', u]``; the input is the torque reference ``v`` and, with a
lag (tau > 0), the applied torque follows ``u' = (v - u)/tau``; ``lag=False`` (tau = 0)
is the paper's model.  The sway is the spring deflection d (rad).  Energy (Eq. 30-32,
with the correct potential of the spring k d + k d^3):

    E = 1/2 (J1 q1'^2 + J2 q2'^2) + k (d^2/2 + d^4/4)

Damping (opt-in, ``Joint(damping=True)``, ``model_options: {damping: true}``): a viscous
torque ``c d'`` across the spring, in parallel with it (``k d + k d^3 + c d'`` in both
equations), so that ``E' = u q1' - c d'^2``; parameter ``c`` (N m s/rad, nominal 0) after
the others.  Linearised, the mode has ``omega = sqrt(k / J)`` and ``zeta = c / (2 sqrt(k
J))`` with ``J = J1 J2 / (J1 + J2)``.  Without the option the model is unchanged.
"""
from __future__ import annotations

import math

import casadi as ca
import numpy as np

from .base import DAMPING, TAU, Parameter, Plant, SwayOutput, lag_chain

INERTIA = (1e-6, 1e6)  # kg m^2
STIFFNESS = (1e-3, 1e6)  # Nm/rad

PARAMETERS = (
    Parameter("J1", 1.0, "kg m^2", "motor-side inertia", *INERTIA),
    Parameter("J2", 1.0, "kg m^2", "load-side inertia", *INERTIA),
    Parameter("k", 1.0, "Nm/rad", "spring stiffness (linear and cubic coefficient)",
              *STIFFNESS),
    Parameter("tau", 0.01, "s", "drive time constant (first-order lag)", *TAU),
)
DAMPING_PARAMETER = Parameter("c", 0.0, "N m s/rad", "viscous damping across the spring "
                              "(torque c (q2' - q1'))", *DAMPING, kind="nonnegative")


class Joint(Plant):
    name = "joint"
    joint_names = ("motor",)
    cost_sway = "deflection"
    input_name = "torque reference"
    input_unit = "Nm"
    position_unit = "rad"

    def __init__(self, lag: bool = False, damping: bool = False):
        self.lag, self.damping = lag, bool(damping)
        self.structure = ("joint", lag) + (("damping",) if damping else ())
        self.parameters = (PARAMETERS if lag else PARAMETERS[:-1]) + \
            ((DAMPING_PARAMETER,) if damping else ())
        self._c = 4 if lag else 3  # the entry of c in p (with damping)
        self.damping_parameters = ("c",) if damping else ()
        self.p = ca.SX.sym("p", len(self.parameters))
        J1, J2, k = self.p[0], self.p[1], self.p[2]
        tau = self.p[3] if lag else None
        q1, q2, w1, w2 = (ca.SX.sym(s) for s in ("q1", "q2", "w1", "w2"))
        self.v = ca.SX.sym("v")
        u, chain_x, chain_f = lag_chain(lag, self.v, tau)
        d = q2 - q1
        spring = k * d + k * d**3
        if damping:
            spring = spring + self.p[self._c] * (w2 - w1)
        self.x = ca.vertcat(q1, q2, w1, w2, *chain_x)
        self.f = ca.vertcat(w1, w2, (spring + u) / J1, -spring / J2, *chain_f)
        self.state_names = ("q1", "q2", "w1", "w2") + (("u",) if lag else ())
        self.position_index, self.velocity_index = 0, 2
        self.input_index = 4 if lag else None
        self.sways = {"deflection": SwayOutput("deflection", "rad",
                                               "spring deflection q2 - q1", d)}

    def rest_state(self, position, pvals=None):
        x = np.zeros(self.n_states)
        x[0] = x[1] = position
        return x

    def guess_states(self, pos, vel, acc, pvals):
        X = super().guess_states(pos, vel, acc, pvals)
        X[:, 1], X[:, 3] = pos, vel
        return X

    def guess_input(self, acc, pvals):
        return (pvals[0] + pvals[1]) * acc

    def min_input_bound(self, distance, tf, pvals):
        """The inertia-weighted mean angle obeys (J1 q1 + J2 q2)'' = u: a bang-bang move
        of it needs |u| >= 4 (J1 + J2) |D| / tf^2."""
        return 4.0 * (pvals[0] + pvals[1]) * abs(distance) / tf**2

    def min_duration(self, distance, speed_max, u_max, pvals):
        """|D| / V for the motor's speed, and the inertia-weighted mean angle's bang-bang
        time 2 sqrt((J1 + J2) |D| / u_max) (``min_input_bound``): the torque does not
        bound the motor's own acceleration, the spring adds to it."""
        D = abs(distance)
        rigid = 0.0 if u_max is None else 2.0 * math.sqrt((pvals[0] + pvals[1]) * D / u_max)
        return max(D / speed_max, rigid)

    def rhs_numeric(self, x, v, pvals):
        J1, J2, k = pvals[0], pvals[1], pvals[2]
        d = x[1] - x[0]
        spring = k * d + k * d**3
        if self.damping:
            spring += pvals[self._c] * (x[3] - x[2])
        u = x[4] if self.lag else v
        out = [x[2], x[3], (spring + u) / J1, -spring / J2]
        if self.lag:
            out.append((v - u) / pvals[3])
        return np.array(out)

    def batch_rhs(self, P):
        """``rhs_numeric`` vectorised over the columns of X (n, N) and P (n_params, N)."""
        J1, J2, k = (np.asarray(P[i], float) for i in range(3))
        inv_tau = 1.0 / np.asarray(P[3], float) if self.lag else None
        c = np.asarray(P[self._c], float) if self.damping else None

        def rhs(X, v):
            d = X[1] - X[0]
            spring = k * d + k * d**3
            if self.damping:
                spring = spring + c * (X[3] - X[2])
            u = X[4] if self.lag else v
            out = np.empty_like(X)
            out[0], out[1] = X[2], X[3]
            out[2], out[3] = (spring + u) / J1, -spring / J2
            if self.lag:
                out[4] = (v - u) * inv_tau
            return out
        return rhs

    def sway_numeric(self, x, name, pvals, reference=None):
        if name != "deflection":
            raise KeyError(name)
        x = np.asarray(x)
        return x[1] - x[0]

    def frequency_shift(self, sway, amplitude, pvals):
        """With u = 0 the deflection obeys Duffing's ``d'' + (k / J) (d + d^3) = 0`` (``J =
        J1 J2 / (J1 + J2)``): at amplitude A its frequency is ``omega (1 + 3/8 A^2)`` to
        first order (Lindstedt-Poincare), the relative shift ``3/8 A^2`` (rad)."""
        return 0.375 * amplitude**2 if sway == "deflection" else 0.0

    def energy(self, x, pvals):
        """Residual energy T + U (2016 paper, Eq. 30-32 with U = k (d^2/2 + d^4/4))."""
        x = np.asarray(x)
        J1, J2, k = pvals[0], pvals[1], pvals[2]
        d = x[1] - x[0]
        return 0.5 * (J1 * x[2]**2 + J2 * x[3]**2) + k * (d**2 / 2 + d**4 / 4)
