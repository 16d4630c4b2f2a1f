"""Overhead crane that hoists while it travels: the crane's double pendulum on a cart
(``crane.py``) with the upper cable's length as a second actuated coordinate, derived
with Lagrange's equations as the crane is.

Coordinates: cart position ``y`` and the hoist's cable length ``l`` (its encoder's,
both actuated), ``th1`` the upper cable's angle from the vertical, ``th2`` the lower
cable's angle *relative to* the upper one; the physical upper length is
``L1 = l + dL`` (``dL`` the encoder's offset, of either sign; the caller keeps L1 > 0),
point masses m1 (hook) at the end of L1 and m2 (payload) at the end of the rigging L2:

    r1 = (y + L1 sin th1, -L1 cos th1)
    r2 = r1 + (L2 sin(th1+th2), -L2 cos(th1+th2))
    T  = m1/2 |r1'|^2 + m2/2 |r2'|^2,   V = g (m1 r1_z + m2 r2_z)

The unactuated rows of d/dt dT/dq' - dT/dq + dV/dq = 0, q = (y, l, th1, th2), with the
accelerations ``y'' = a`` and ``l'' = ah`` as inputs, in absolute angles phi1 = th1,
phi2 = th1 + th2, M = m1 + m2 (the crane's with the rate terms of L1' = l', L1'' = ah):

    M L1 phi1'' + m2 L2 cos(phi1-phi2) phi2'' + m2 L2 sin(phi1-phi2) phi2'^2
        + 2 M L1' phi1' + M g sin phi1 = -M cos(phi1) a
    L1 cos(phi1-phi2) phi1'' + L2 phi2'' - L1 sin(phi1-phi2) phi1'^2
        + 2 L1' phi1' cos(phi1-phi2) + L1'' sin(phi1-phi2) + g sin phi2 = -cos(phi2) a

Each drive follows its own reference through a first-order lag: v = (v0, v1), the cart's
and the hoist's acceleration references, a' = (v0 - a)/tau, ah' = (v1 - ah)/tau_h.
State ``x = [th1, th2, th1', th2', y, y', a, l, l', ah]``.

Damping (opt-in, ``Hoist(damping=True)``, ``model_options: {damping: true}``): the crane's
viscous torques on the swing joints, the generalised forces ``Q = (-c1 th1', -c2 th2')``
on the right of the th1 and th2 rows (``c1`` at the trolley's sheave on the upper cable's
swing, ``c2`` at the hook on the lower cable's rotation relative to the upper), parameters
``c1``, ``c2`` (N m s/rad, nominal 0) after the others.  The cable's changing length
does not change them: they are generalised forces on the angles, and the Lagrange
equations with ``L1(t)`` (its rate terms ``2 L1' phi1'`` above) take them as they are.
In absolute angles (the rows above are the th1 row minus the th2 row over L1, and the th2
row over m2 L2) they add ``(Q_th1 - Q_th2) / L1`` to the first's right side and
``Q_th2 / (m2 L2)`` to the second's.  With the cart at rest and the length fixed the
energy ``T + V`` falls at the rate ``c1 th1'^2 + c2 th2'^2``; travelling or hoisting the
drives work too, ``E' = F_y y' + F_l l' - c1 th1'^2 - c2 th2'^2`` (``F_y``, ``F_l`` the
forces of the actuated rows of Lagrange's equations).  Without the option the model is
unchanged.
"""
from __future__ import annotations

import math

import casadi as ca
import numpy as np

from ..errors import InputError
from .base import (GRAVITY, LENGTH, MASS, TAU, Parameter, Plant, SwayOutput, lag_chain,
                   lagrange_unactuated)
from .crane import DAMPING_PARAMETERS

PARAMETERS = (
    Parameter("L2", 0.391, "m", "rigging length (hook to payload)", *LENGTH),
    Parameter("m1", 0.192, "kg", "hook mass", *MASS),
    Parameter("m2", 0.203, "kg", "payload mass", *MASS),
    Parameter("g", 9.81, "m/s^2", "gravity", *GRAVITY),
    Parameter("tau", 0.002, "s", "trolley drive time constant (first-order lag)", *TAU),
    Parameter("tau_h", 0.01, "s", "hoist drive time constant (first-order lag)", *TAU),
    Parameter("dL", 0.0, "m", "offset of the upper cable length from the hoist's encoder "
              "(L1 = l + dL)", -0.5, 0.5, kind="real"),
)


def _pair(value, field: str, what: str) -> np.ndarray:
    """``value`` as the hoist's (cart, cable length) pair, else InputError naming
    ``field``."""
    arr = np.asarray(value, float)
    if arr.shape != (2,):
        raise InputError(field, f"the hoist's {what} is a pair (cart, cable length), "
                                f"got {value!r}")
    return arr


class Hoist(Plant):
    name = "hoist"
    cost_sway = "physical"
    n_inputs = 2
    home = (0.0, 0.47)
    joint_names = ("cart", "hoist")
    position_dependent = True  # the pendulum's frequencies follow the cable's length
    structure = ("hoist",)

    def __init__(self, damping: bool = False):
        self.damping = bool(damping)
        if self.damping:
            self.structure = ("hoist", "damping")
        self.parameters = PARAMETERS + (DAMPING_PARAMETERS if self.damping else ())
        self.damping_parameters = ("c1", "c2") if self.damping else ()
        self._c = len(PARAMETERS)  # the entry of c1 in p (with damping)
        self.p = ca.SX.sym("p", len(self.parameters))
        L2, m1, m2, g, tau, tau_h, dL = (self.p[i] for i in range(7))

        y, ell, th1, th2 = (ca.SX.sym(s) for s in ("y", "l", "th1", "th2"))
        dy, dl, dth1, dth2 = (ca.SX.sym(s) for s in ("dy", "dl", "dth1", "dth2"))
        q = ca.vertcat(y, ell, th1, th2)
        dq = ca.vertcat(dy, dl, dth1, dth2)
        L1 = ell + dL
        r1 = ca.vertcat(y + L1 * ca.sin(th1), -L1 * ca.cos(th1))
        r2 = r1 + ca.vertcat(L2 * ca.sin(th1 + th2), -L2 * ca.cos(th1 + th2))
        w1 = ca.jtimes(r1, q, dq)
        w2 = ca.jtimes(r2, q, dq)
        T = 0.5 * m1 * ca.dot(w1, w1) + 0.5 * m2 * ca.dot(w2, w2)
        V = g * (m1 * r1[1] + m2 * r2[1])
        M_uu, M_ua, c = lagrange_unactuated(q, dq, T, V, n_act=2)

        self.v = ca.SX.sym("v", 2)
        a, cart_x, cart_f = lag_chain(True, self.v[0], tau)
        ah = ca.SX.sym("ah")
        if self.damping:  # the generalised forces -c1 th1', -c2 th2'
            c = c + ca.vertcat(self.p[self._c] * dth1, self.p[self._c + 1] * dth2)
        ddth = ca.simplify(-ca.solve(M_uu, ca.mtimes(M_ua, ca.vertcat(a, ah)) + c))
        self.x = ca.vertcat(th1, th2, dth1, dth2, y, dy, *cart_x, ell, dl, ah)
        self.f = ca.vertcat(dth1, dth2, ddth, dy, a, *cart_f, dl, ah, (self.v[1] - ah) / tau_h)
        self.state_names = ("th1", "th2", "dth1", "dth2", "y", "dy", "a", "l", "dl", "ah")
        self.position_index, self.velocity_index, self.input_index = 4, 5, 6
        self.sways = {
            "physical": SwayOutput(
                "physical", "m", "horizontal offset of mass 2 from the cart, "
                "(l + dL) sin th1 + L2 sin(th1 + th2)",
                L1 * ca.sin(th1) + L2 * ca.sin(th1 + th2)),
        }

    @property
    def actuated(self) -> tuple:
        return ((4, 5, 6), (7, 8, 9))

    @property
    def input_names(self) -> tuple:
        return ("cart acceleration reference", "hoist acceleration reference")

    @property
    def input_units(self) -> tuple:
        return ("m/s^2", "m/s^2")

    # ----------------------------------------------------------------- states
    def rest_state(self, position, pvals=None):
        """At rest with the cart at ``position[0]`` and the cable length (the encoder's)
        at ``position[1]``; the physical L1 = l + dL must be positive (not checked)."""
        y, length = _pair(position, "start", "position")
        x = np.zeros(self.n_states)
        x[4], x[7] = y, length
        return x

    def coordinates(self):
        return [("th1", 0, 2), ("th2", 1, 3), ("y", 4, 5), ("l", 7, 8)]

    def guess_states(self, pos, vel, acc, pvals):
        """A rigid move with the pendulum at rest: ``pos``, ``vel``, ``acc`` of shape
        (T, 2), column 0 the cart's, column 1 the cable's."""
        pos, vel, acc = (np.asarray(z, float).reshape(-1, 2) for z in (pos, vel, acc))
        acc = self.guess_input(acc, pvals)
        X = np.zeros((len(pos), self.n_states))
        for k, (i_pos, i_vel, i_in) in enumerate(self.actuated):
            X[:, i_pos], X[:, i_vel], X[:, i_in] = pos[:, k], vel[:, k], acc[:, k]
        return X

    def min_input_bound(self, distance, tf, pvals):
        """Per input, the smallest |v_i| bound with which a rest-to-rest move of
        ``distance = (D_cart, D_cable)`` in ``tf`` is possible (bang-bang double
        integrator, ignoring the sway): a tuple (4 |D_cart| / tf^2, 4 |D_cable| / tf^2)."""
        D = _pair(distance, "distance", "distance")
        return tuple(float(4.0 * abs(d) / tf**2) for d in D)

    def min_duration(self, distance, speed_max, u_max, pvals):
        """The slowest drive's ``Plant.min_duration``: ``distance`` a pair, ``speed_max``
        and ``u_max`` one per drive or one for both (``u_max`` None: unbounded)."""
        D = _pair(distance, "distance", "move")
        V = np.broadcast_to(np.asarray(speed_max, float), (2,))
        U = [None, None] if u_max is None else np.broadcast_to(np.asarray(u_max, float),
                                                               (2,))
        return max(Plant.min_duration(self, float(d), float(v), None if u is None
                                      else float(u), pvals) for d, v, u in zip(D, V, U))

    # ----------------------------------------------------------------- numerics
    # The equations of the module docstring, solved for phi1'', phi2'' by Cramer's rule.
    def rhs_numeric(self, x, v, pvals):
        L2, m1, m2, g, tau, tau_h, dL = pvals[:7]
        th1, th2, w1, w2 = x[0], x[1], x[2], x[3]
        a, L1, dL1, ah = x[6], x[7] + dL, x[8], x[9]
        p1, p2 = th1, th1 + th2
        d1, d2 = w1, w1 + w2
        cd, sd = math.cos(p1 - p2), math.sin(p1 - p2)
        M = m1 + m2
        a11, a12 = M * L1, m2 * L2 * cd
        a21, a22 = L1 * cd, L2
        b1 = (-M * math.cos(p1) * a - m2 * L2 * sd * d2 * d2 - M * g * math.sin(p1)
              - 2.0 * M * dL1 * d1)
        b2 = (-math.cos(p2) * a + L1 * sd * d1 * d1 - g * math.sin(p2)
              - 2.0 * dL1 * d1 * cd - ah * sd)
        if self.damping:
            q1, q2 = pvals[self._c] * w1, pvals[self._c + 1] * w2
            b1 += (q2 - q1) / L1
            b2 -= q2 / (m2 * L2)
        det = a11 * a22 - a12 * a21
        dd1 = (b1 * a22 - a12 * b2) / det
        dd2 = (a11 * b2 - a21 * b1) / det
        return np.array([w1, w2, dd1, dd2 - dd1, x[5], a, (v[0] - a) / tau,
                         dL1, ah, (v[1] - ah) / tau_h])

    def batch_rhs(self, P):
        """``rhs_numeric`` vectorised over the columns of X (n, N) and P (n_params, N);
        v = (v0, v1) shared by the copies."""
        L2, m1, m2, g, tau, tau_h, dL = (np.asarray(P[i], float) for i in range(7))
        M = m1 + m2
        inv_tau, inv_tau_h = 1.0 / tau, 1.0 / tau_h
        if self.damping:
            c1, c2 = (np.asarray(P[self._c + i], float) for i in range(2))

        def rhs(X, v):
            th1, th2, w1, w2 = X[0], X[1], X[2], X[3]
            a, L1, dL1, ah = X[6], X[7] + dL, X[8], X[9]
            d1, d2 = w1, w1 + w2
            cd, sd = np.cos(th2), -np.sin(th2)  # phi1 - phi2 = -th2
            p1, p2 = th1, th1 + th2
            a12, a21 = m2 * L2 * cd, L1 * cd
            b1 = (-M * np.cos(p1) * a - m2 * L2 * sd * d2 * d2 - M * g * np.sin(p1)
                  - 2.0 * M * dL1 * d1)
            b2 = (-np.cos(p2) * a + L1 * sd * d1 * d1 - g * np.sin(p2)
                  - 2.0 * dL1 * d1 * cd - ah * sd)
            if self.damping:
                q2 = c2 * w2
                b1 = b1 + (q2 - c1 * w1) / L1
                b2 = b2 - q2 / (m2 * L2)
            det = M * L1 * L2 - a12 * a21
            dd1 = (b1 * L2 - a12 * b2) / det
            dd2 = (M * L1 * b2 - a21 * b1) / det
            out = np.empty_like(X)
            out[0], out[1], out[2], out[3] = w1, w2, dd1, dd2 - dd1
            out[4], out[5], out[6] = X[5], a, (v[0] - a) * inv_tau
            out[7], out[8], out[9] = dL1, ah, (v[1] - ah) * inv_tau_h
            return out
        return rhs

    def sway_numeric(self, x, name, pvals, reference=None):
        """"physical": the load's horizontal offset from the cart,
        (l + dL) sin th1 + L2 sin(th1 + th2) (the plant's own lengths)."""
        x = np.asarray(x)
        if name == "physical":
            return (x[7] + pvals[6]) * np.sin(x[0]) + pvals[0] * np.sin(x[0] + x[1])
        raise KeyError(name)
