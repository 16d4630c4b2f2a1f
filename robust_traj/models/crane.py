"""Double pendulum on a cart (2023 paper, Sect. 4), derived with Lagrange's equations.

Coordinates: cart position ``y`` (actuated), ``th1`` the upper cable's angle from the
vertical, ``th2`` the lower cable's angle *relative to* the upper one; point masses m1
at the end of cable L1 and m2 at the end of L2:

    r1 = (y + L1 sin th1, -L1 cos th1)
    r2 = r1 + (L2 sin(th1+th2), -L2 cos(th1+th2))
    T  = m1/2 |r1'|^2 + m2/2 |r2'|^2,   V = -g (m1 L1 cos th1 + m2 (L1 cos th1 + L2 cos(th1+th2)))

The unactuated rows of d/dt dT/dq' - dT/dq + dV/dq = 0 give
``M_uu th'' = -M_ua y'' - c(q, q')`` with the cart acceleration ``y''`` as input.
State ``x = [th1, th2, th1', th2', y, y', a]`` with ``a`` the lagged cart acceleration.

Damping (opt-in, ``Crane(damping=True)``, a scenario's ``model_options: {damping: true}``):
viscous torques on the unactuated joints, the generalised forces ``Q = (-c1 th1',
-c2 th2')`` on the right of the th1 and th2 rows (``c1`` at the cart's pivot on the upper
cable's rotation, ``c2`` at the hook on the lower cable's rotation relative to the upper),
so ``M_uu th'' = -M_ua y'' - c(q, q') + Q``; the energy ``T + V`` falls at the rate
``c1 th1'^2 + c2 th2'^2`` when the cart is at rest.  Parameters ``c1``, ``c2`` (N m s/rad,
nominal 0) follow the others in ``p``.  Without the option the model is the undamped one,
expressions, parameters and ``structure`` unchanged.
"""
from __future__ import annotations

import math

import casadi as ca
import numpy as np

from .base import (DAMPING, GRAVITY, LENGTH, MASS, TAU, Parameter, Plant, SwayOutput, lag_chain,
                   lagrange_unactuated)

PARAMETERS = (
    Parameter("L1", 0.47, "m", "upper cable length", *LENGTH),
    Parameter("L2", 0.391, "m", "lower cable length", *LENGTH),
    Parameter("m1", 0.192, "kg", "upper mass", *MASS),
    Parameter("m2", 0.203, "kg", "lower mass", *MASS),
    Parameter("g", 9.81, "m/s^2", "gravity", *GRAVITY),
    Parameter("tau", 0.002, "s", "drive time constant (first-order lag)", *TAU),
)
# the opt-in damping (``Crane(damping=True)``): viscous torques on th1 and th2
DAMPING_PARAMETERS = (
    Parameter("c1", 0.0, "N m s/rad", "viscous damping of the upper cable's swing th1",
              *DAMPING, kind="nonnegative"),
    Parameter("c2", 0.0, "N m s/rad", "viscous damping of the lower cable's swing th2 "
              "relative to the upper", *DAMPING, kind="nonnegative"),
)


class Crane(Plant):
    name = "crane"
    joint_names = ("cart",)
    cost_sway = "physical"

    def __init__(self, lag: bool = True, damping: bool = False):
        self.lag, self.damping = lag, bool(damping)
        self.structure = ("crane", lag) + (("damping",) if damping else ())
        self.parameters = (PARAMETERS if lag else PARAMETERS[:-1]) + \
            (DAMPING_PARAMETERS if damping else ())
        self.p = ca.SX.sym("p", len(self.parameters))
        L1, L2, m1, m2, g = (self.p[i] for i in range(5))
        tau = self.p[5] if lag else None
        self._c = 6 if lag else 5  # the entry of c1 in p (with damping)
        self.damping_parameters = ("c1", "c2") if damping else ()

        y, th1, th2 = ca.SX.sym("y"), ca.SX.sym("th1"), ca.SX.sym("th2")
        dy, dth1, dth2 = ca.SX.sym("dy"), ca.SX.sym("dth1"), ca.SX.sym("dth2")
        q = ca.vertcat(y, th1, th2)
        dq = ca.vertcat(dy, dth1, dth2)
        r1 = ca.vertcat(y + L1 * ca.sin(th1), -L1 * ca.cos(th1))
        r2 = r1 + ca.vertcat(L2 * ca.sin(th1 + th2), -L2 * ca.cos(th1 + th2))
        v1 = ca.jtimes(r1, q, dq)
        v2 = ca.jtimes(r2, q, dq)
        T = 0.5 * m1 * ca.dot(v1, v1) + 0.5 * m2 * ca.dot(v2, v2)
        V = g * (m1 * r1[1] + m2 * r2[1])
        M_uu, M_ua, c = lagrange_unactuated(q, dq, T, V)

        self.v = ca.SX.sym("v")
        a, chain_x, chain_f = lag_chain(lag, self.v, tau)
        if damping:  # the generalised forces -c1 th1', -c2 th2'
            c = c + ca.vertcat(self.p[self._c] * dth1, self.p[self._c + 1] * dth2)
        ddth = ca.simplify(-ca.solve(M_uu, M_ua * a + c))
        self.x = ca.vertcat(th1, th2, dth1, dth2, y, dy, *chain_x)
        self.f = ca.vertcat(dth1, dth2, ddth, dy, a, *chain_f)
        self.state_names = ("th1", "th2", "dth1", "dth2", "y", "dy") + (("a",) if lag else ())
        self.position_index, self.velocity_index = 4, 5
        self.input_index = 6 if lag else None
        self.sways = {
            "physical": SwayOutput(
                "physical", "m", "horizontal offset of mass 2 from the cart, "
                "L1 sin th1 + L2 sin(th1 + th2)",
                L1 * ca.sin(th1) + L2 * ca.sin(th1 + th2)),
            "paper": SwayOutput(
                "paper", "m", "the 2023 paper's Table 2 measure, L1 sin th1 + L2 sin th2 "
                "with th2 relative and the planning model's L1, L2",
                L1 * ca.sin(th1) + L2 * ca.sin(th2)),
        }

    # Numeric right-hand side, with absolute angles phi1 = th1, phi2 = th1 + th2:
    #   (m1+m2) L1 phi1'' + m2 L2 cos(phi1-phi2) phi2'' + m2 L2 sin(phi1-phi2) phi2'^2
    #        + (m1+m2) g sin phi1 = -(m1+m2) cos(phi1) a
    #   L1 cos(phi1-phi2) phi1'' + L2 phi2'' - L1 sin(phi1-phi2) phi1'^2 + g sin phi2
    #        = -cos(phi2) a
    # (the th1 and th2 rows of Lagrange's equations are L1 times the first plus m2 L2
    # times the second, and m2 L2 times the second).  Damping adds the generalised forces
    # Q_th = (-c1 th1', -c2 th2'), in absolute angles Q_phi1 = Q_th1 - Q_th2 and
    # Q_phi2 = Q_th2: Q_phi1 / L1 on the right of the first, Q_phi2 / (m2 L2) of the second.
    def rhs_numeric(self, x, v, pvals):
        L1, L2, m1, m2, g = pvals[:5]
        th1, th2, w1, w2 = x[0], x[1], x[2], x[3]
        a = x[6] if self.lag else v
        p1, p2 = th1, th1 + th2
        d1, d2 = w1, w1 + w2
        cd, sd = math.cos(p1 - p2), math.sin(p1 - p2)
        M = m1 + m2
        a11, a12 = M * L1, m2 * L2 * cd
        a21, a22 = L1 * cd, L2
        b1 = -M * math.cos(p1) * a - m2 * L2 * sd * d2 * d2 - M * g * math.sin(p1)
        b2 = -math.cos(p2) * a + L1 * sd * d1 * d1 - g * math.sin(p2)
        if self.damping:
            q1, q2 = pvals[self._c] * w1, pvals[self._c + 1] * w2
            b1 += (q2 - q1) / L1
            b2 -= q2 / (m2 * L2)
        det = a11 * a22 - a12 * a21
        dd1 = (b1 * a22 - a12 * b2) / det
        dd2 = (a11 * b2 - a21 * b1) / det
        out = [w1, w2, dd1, dd2 - dd1, x[5], a]
        if self.lag:
            out.append((v - a) / pvals[5])
        return np.array(out)

    def batch_rhs(self, P):
        """``rhs_numeric`` vectorised over the columns of X (n, N) and P (n_params, N)."""
        L1, L2, m1, m2, g = (np.asarray(P[i], float) for i in range(5))
        M = m1 + m2
        inv_tau = 1.0 / np.asarray(P[5], float) if self.lag else None
        if self.damping:
            c1, c2 = (np.asarray(P[self._c + i], float) for i in range(2))

        def rhs(X, v):
            th1, th2, w1, w2 = X[0], X[1], X[2], X[3]
            a = X[6] if self.lag else v
            d1, d2 = w1, w1 + w2
            cd, sd = np.cos(th2), -np.sin(th2)  # phi1 - phi2 = -th2
            p1, p2 = th1, th1 + th2
            a12, a21 = m2 * L2 * cd, L1 * cd
            b1 = -M * np.cos(p1) * a - m2 * L2 * sd * d2 * d2 - M * g * np.sin(p1)
            b2 = -np.cos(p2) * a + L1 * sd * d1 * d1 - g * np.sin(p2)
            if self.damping:
                q2 = c2 * w2
                b1 = b1 + (q2 - c1 * w1) / L1
                b2 = b2 - q2 / (m2 * L2)
            det = M * L1 * L2 - a12 * a21
            dd1 = (b1 * L2 - a12 * b2) / det
            dd2 = (M * L1 * b2 - a21 * b1) / det
            out = np.empty_like(X)
            out[0], out[1], out[2], out[3] = w1, w2, dd1, dd2 - dd1
            out[4], out[5] = X[5], a
            if self.lag:
                out[6] = (v - a) * inv_tau
            return out
        return rhs

    def sway_numeric(self, x, name, pvals, reference=None):
        x = np.asarray(x)
        ref = pvals if reference is None else reference
        if name == "physical":
            return pvals[0] * np.sin(x[0]) + pvals[1] * np.sin(x[0] + x[1])
        if name == "paper":
            return ref[0] * np.sin(x[0]) + ref[1] * np.sin(x[1])
        raise KeyError(name)
