"""Optimal control by Pontryagin's principle: Hamiltonian, costates, control law.

For the (robust) state X with X' = F(X, u, p), the running cost

    L = 1/2 v^2 + beta * exp(gamma * s^2)            (cost_form="squared", default)
    L = 1/2 v^2 + beta * exp((gamma * s)^2)          (cost_form="paper", as printed)

(s the sway output, v the reference) and H = L + lambda^T F, the necessary conditions are

    X' = dH/dlambda,   lambda' = -dH/dX (at fixed u),   dH/du = 0.

H is quadratic in u, so dH/du = 0 gives u_unc = -H_u(u=0) / H_uu exactly.  With an input
bound |v| <= u_max the control is the smooth saturation of the 2016 paper, Eq. 29:

    SAT(s; g, nu) = g/2 (sqrt(nu + (s/g + 1)^2) - sqrt(nu + (s/g - 1)^2)).

With a bound |x'| <= V on the actuated velocity (``velocity_bounded``) the running cost
gains the relaxed log barrier of the ratio r = x'/V (``velocity_barrier``),

    eps_v * B(1 - r^2),   B(z) = -log z (z >= delta),
                          B(z) = -log delta + ((z - 2 delta)/delta)^2 / 2 - 1/2 (z < delta),

twice continuously differentiable and finite everywhere (Hauser and Saccon's relaxed
barrier), so that Newton's iterates may leave |r| < 1 on the way: the returned plan's peak
|x'| is checked against V by the planner.  As eps_v -> 0 the plan tends to the least-effort
plan under the bound; the shortest duration a plan exists for is the same for any eps_v.

``smooth=True`` makes the reference a state z with z' = w (w the jerk of the reference,
the new control), z(0) = z(tf) = 0 and the extra cost eps/2 w^2; with a bound the
reference is SAT(z).  All derivatives come from CasADi.  Time is normalised, t = tf s,
so the TPBVP right-hand side is tf * [X'; lambda'] on s in [0, 1].

A plant with several inputs (``plant.n_inputs`` > 1, e.g. the hoist: the cart's and the
cable's acceleration references) has the control vector v, the effort
1/2 sum_k w_k v_k^2 (w_1 = 1) and H_uu = diag(w) (F is affine in v), so
u_unc = -H_uu^-1 H_u(u=0), and with bounds each component is saturated by its own
bound: SAT(u_unc_k; u_max_k, nu).  Smooth plans and the speed bound are single-input.
"""
from __future__ import annotations

import math

import casadi as ca
import numpy as np

from ..errors import InputError
from ..models.base import Plant
from .linearised import linearise
from .sensitivities import augment

RUNTIME = ("tf", "beta", "gamma", "nu", "u_max", "eps")
VELOCITY_RUNTIME = ("speed_max", "eps_v")  # appended to P when the velocity is bounded


def input_runtime(n_inputs: int) -> tuple:
    """Runtime names of a plant with several inputs, appended to RUNTIME: the bound
    ``u_max_k`` and the effort weight ``w_k`` of every input k = 2.. (the first input's
    bound is ``u_max``, its weight 1)."""
    return tuple(name for k in range(2, n_inputs + 1) for name in (f"u_max_{k}", f"w_{k}"))
# where the relaxed barrier turns quadratic, in z = 1 - (x'/V)^2: at |x'| = 0.9999995 V
BARRIER_DELTA = 1e-6
COST_FORMS = ("squared", "paper")


def smooth_saturation(s, bound, nu):
    """Smooth approximation of clip(s, -bound, bound) (2016 paper, Eq. 29)."""
    return bound / 2 * (ca.sqrt(nu + (s / bound + 1) ** 2) - ca.sqrt(nu + (s / bound - 1) ** 2))


def velocity_barrier(ratio, delta=BARRIER_DELTA):
    """Relaxed log barrier B(1 - ratio^2) of |ratio| < 1 (module docstring)."""
    z = 1 - ratio**2
    quad = -math.log(delta) + 0.5 * ((z - 2 * delta) / delta) ** 2 - 0.5
    return ca.if_else(z >= delta, -ca.log(ca.fmax(z, delta)), quad)


class OptimalControlProblem:
    """The (robust) optimal control problem of a plant, with runtime parameters
    ``P = [plant parameters, tf, beta, gamma, nu, u_max, eps]`` (and ``speed_max, eps_v``
    with ``velocity_bounded``)."""

    def __init__(self, plant: Plant, robust=(), bounded=False, smooth=False,
                 cost_form="squared", sway=None, velocity_bounded=False):
        if cost_form not in COST_FORMS:
            raise InputError("cost_form", f"must be one of {COST_FORMS}, got {cost_form!r}")
        sway = sway or plant.cost_sway
        if sway not in plant.sways:
            raise InputError("sway", f"unknown sway output {sway!r} of the {plant.name} "
                                     f"model; known: {', '.join(plant.sways)}")
        self.plant, self.robust = plant, tuple(robust)
        self.bounded, self.smooth, self.cost_form, self.sway = bool(bounded), bool(smooth), \
            cost_form, sway
        self.velocity_bounded = bool(velocity_bounded)
        self.n_inputs = int(getattr(plant, "n_inputs", 1))
        if self.n_inputs > 1 and (self.smooth or self.velocity_bounded):
            raise InputError("smooth" if self.smooth else "speed_max",
                             f"the {plant.name} has {self.n_inputs} inputs: smooth plans "
                             "and the speed bound are planned for single-input plants only")
        self.key = (plant.structure, self.robust, self.bounded, self.smooth, cost_form, sway)
        if self.velocity_bounded:
            self.key += ("velocity_bounded",)
        self.aug = augment(plant, self.robust)

        names = RUNTIME + input_runtime(self.n_inputs) + \
            (VELOCITY_RUNTIME if self.velocity_bounded else ())
        rt = {name: ca.SX.sym(name) for name in names}
        self.P = ca.vertcat(plant.p, *rt.values())
        self.n_plant_params = plant.p.shape[0]
        self._running_problem(rt)
        self._boundary_value_problem(rt)

    def _running_problem(self, rt):
        """The state X (the augmented plant's, and the reference z when smooth), the
        control u, the dynamics X' = F and the running cost
        L = 1/2 vref^2 + beta exp(gamma s^2) (+ 1/2 eps w^2, + eps_v B(x'/speed_max))."""
        plant, bounded = self.plant, self.bounded
        if self.smooth:
            z, u = ca.SX.sym("z"), ca.SX.sym("w")
            vref = smooth_saturation(z, rt["u_max"], rt["nu"]) if bounded else z
            X = ca.vertcat(self.aug.x, z)
            F = ca.vertcat(ca.substitute(self.aug.f, plant.v, vref), u)
            extra = 0.5 * rt["eps"] * u**2
        else:
            u = plant.v
            vref = u
            X, F, extra = self.aug.x, self.aug.f, 0
        s = plant.sways[self.sway].expr
        arg = rt["gamma"] * s**2 if self.cost_form == "squared" else (rt["gamma"] * s) ** 2
        if self.n_inputs == 1:
            effort = 0.5 * vref**2
        else:
            weights = [1.0] + [rt[f"w_{k}"] for k in range(2, self.n_inputs + 1)]
            effort = 0.5 * sum(w * vref[k] ** 2 for k, w in enumerate(weights))
        L = effort + rt["beta"] * ca.exp(arg) + extra
        if self.velocity_bounded:
            ratio = self.aug.x[plant.velocity_index] / rt["speed_max"]
            L = L + rt["eps_v"] * velocity_barrier(ratio)
        self.X, self.u, self.F, self.L, self.vref = X, u, F, L, vref
        self.nX = X.shape[0]
        self.dynamics = ca.Function("dynamics", [X, u, self.P], [F])
        self.running_cost = ca.Function("running_cost", [X, u, self.P], [L, effort, vref])
        self._effort = effort

    def _boundary_value_problem(self, rt):
        """Pontryagin's conditions: H = L + lambda . F, u* from dH/du = 0 (saturated when
        bounded and not smooth), lambda' = -dH/dX; the TPBVP right-hand side
        tf [F; lambda'] at u* in y = [X; lambda] and the pointwise outputs there."""
        X, u, F, L, vref = self.X, self.u, self.F, self.L, self.vref
        lam = ca.SX.sym("lam", self.nX)
        H = L + ca.dot(lam, F)
        Hu = ca.gradient(H, u)
        Huu = ca.jacobian(Hu, u)
        if ca.depends_on(Huu, u):
            raise ValueError("the Hamiltonian is not quadratic in the control")
        if self.n_inputs == 1:
            u_unc = -ca.substitute(Hu, u, 0) / Huu
        else:
            u_unc = -ca.solve(Huu, ca.substitute(Hu, u, ca.DM.zeros(self.n_inputs)))
        u_star = self._saturated(u_unc, rt) if self.bounded and not self.smooth else u_unc
        lam_dot = -ca.gradient(H, X)  # partial derivative at fixed u, then u = u*
        y = ca.vertcat(X, lam)
        rhs = rt["tf"] * ca.substitute(ca.vertcat(F, lam_dot), u, u_star)
        self.y = y
        self.m = 2 * self.nX
        self.rhs = ca.Function("rhs", [y, self.P], [rhs])
        on_star = ca.substitute(ca.vertcat(vref, L, self._effort, u), u, u_star)
        self.pointwise = ca.Function("pointwise", [y, self.P], [on_star])

    def _saturated(self, u_unc, rt):
        """SAT of every input by its own bound (``u_max``, ``u_max_k``)."""
        if self.n_inputs == 1:
            return smooth_saturation(u_unc, rt["u_max"], rt["nu"])
        bounds = [rt["u_max"]] + [rt[f"u_max_{k}"] for k in range(2, self.n_inputs + 1)]
        return ca.vertcat(*(smooth_saturation(u_unc[k], b, rt["nu"])
                            for k, b in enumerate(bounds)))

    # ------------------------------------------------------------------ helpers
    def runtime_vector(self, pvals, tf, beta=0.0, gamma=500.0, nu=1e-9, u_max=1.0, eps=1.0,
                       speed_max=1.0, eps_v=0.0, weights=None):
        """P for these values.  With several inputs ``u_max`` is one bound per input (a
        number: the same for all) and ``weights`` the effort weights of inputs 2.. (None:
        1 each)."""
        extra = [speed_max, eps_v] if self.velocity_bounded else []
        first = u_max
        inputs = []
        if self.n_inputs > 1:
            bounds = np.broadcast_to(np.asarray(u_max, float), (self.n_inputs,))
            weights = np.ones(self.n_inputs - 1) if weights is None else \
                np.asarray(weights, float).reshape(self.n_inputs - 1)
            first = float(bounds[0])
            inputs = [x for k in range(1, self.n_inputs) for x in (bounds[k], weights[k - 1])]
        return np.concatenate([np.asarray(pvals, float),
                               [tf, beta, gamma, nu, first, eps] + inputs + extra])

    def boundary_conditions(self, start, goal, pvals, initial=None, end_rows=None):
        """((A_l, b_l), (A_r, b_r)) for the TPBVP y = [X; lambda].

        X(0) is fixed: at rest at ``start``, or ``initial`` (a re-plan's [x; S; z]).
        At tf the plant state (and z) is fixed, and of the stacked
        sensitivities S(tf) the independent conditions ``K S(tf) = 0``; the directions
        that the others fix to first order (a conserved combination, a condition another
        parameter's already imposes: ``linearised.Linearised.end_rows``, at these
        parameter values) are left free, with ``W lambda_S(tf) = 0``.  ``end_rows``: the
        (K, W) of the request's own linearisation (a position-dependent plant's, along
        the move), instead of those at rest at the start.
        """
        nX, m = self.nX, self.m
        Al = np.hstack([np.eye(nX), np.zeros((nX, nX))])
        bl = self.boundary_state(start, pvals) if initial is None else \
            np.asarray(initial, float).copy()
        x1 = self.boundary_state(goal, pvals)
        n = self.plant.n_states
        offset = n + sum(len(self.aug.rows[name]) for name in self.robust)
        rows, rhs = [], []
        for i in range(nX):
            if n <= i < offset:
                continue
            e = np.zeros(m)
            e[i] = 1.0
            rows.append(e)
            rhs.append(x1[i])
        if self.robust:
            K, W = self._end_rows(pvals, start) if end_rows is None else end_rows
            for block, shift in ((K, 0), (W, nX)):
                for q in block:
                    e = np.zeros(m)
                    e[shift + n:shift + offset] = q
                    rows.append(e)
                    rhs.append(0.0)
        return (Al, bl), (np.array(rows), np.array(rhs))

    def _end_rows(self, pvals, position):
        """``Linearised.end_rows`` at these parameter values and start, memoised (a few
        ms, otherwise repeated by every plan of the same plant)."""
        key = (tuple(np.asarray(pvals, float).tolist()),
               tuple(np.atleast_1d(np.asarray(position, float)).tolist()))
        memo = self.__dict__.setdefault("_end_rows_memo", {})
        out = memo.get(key)
        if out is None:
            if len(memo) > 256:
                memo.clear()
            out = memo[key] = linearise(self.aug, pvals, position).end_rows()
        return out

    def initial_state(self, start_state, reference=None) -> np.ndarray:
        """X(0) of a re-plan from ``start_state`` (``start_state.StartState``): its plant
        state and the sensitivities of the planned set, and a smooth plan's reference
        ``reference``."""
        out = np.zeros(self.nX)
        out[:self.aug.n] = start_state.augmented(self.aug)
        if self.smooth:
            out[self.nX - 1] = 0.0 if reference is None else reference
        return out

    def boundary_state(self, position, pvals) -> np.ndarray:
        """X at rest: plant at rest at ``position``, sensitivities (and z) zero."""
        out = np.zeros(self.nX)
        out[:self.plant.n_states] = self.plant.rest_state(position, pvals)
        return out
