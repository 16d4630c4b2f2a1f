"""The state a move starts from: at rest, measured, or where a running plan is.

A re-plan starts from the augmented state ``X(0) = [x(t_s); S(t_s)]``.  From a running plan
``x(t_s)`` and the sensitivities ``S_j(t_s) = dx/dmu_j`` come from its solution (the
quintic Hermite interpolant of its collocation nodes, states and sensitivities alike), so
that with ``S(tf) = 0`` imposed on the new move the executed part and the new part, back to
back, are one robust move: ``S(tf)`` of the whole motion is zero.  A sensitivity the
running plan did not carry (a nominal plan re-planned robust) is integrated along its
reference from its own start,

    S_j' = f_x(x, v, p) S_j + f_mu_j(x, v, p),    S_j(start) = that start's S_j,

with ``solve_ivp`` (DOP853, rtol 1e-10).  A measured state carries no model error: its
``S`` is zero.  The reference ``v(t_s)`` comes along too: a smooth re-plan's reference
state starts there, so the reference stays continuous at the switch.
"""
from __future__ import annotations

import math

import numpy as np

from ..errors import InputError, check_number, clip
from ..models.base import SYMBOLIC, Plant
from .sensitivities import Augmented, augment

# how far past a plan's ends a switch time may fall and count as its end (round-off of a
# duration sent through a message)
SWITCH_SLACK = 1e-9


class StartState:
    """Where a move starts: the plant state ``x`` (``plant.state_names``), the
    sensitivities it carries (``sensitivity(name)``, a full state vector), the reference
    at the start (None: none known), and for a re-plan the ``switch_time`` (s after the
    running plan's start) and the plan it came from (``source``)."""

    def __init__(self, plant: Plant, x, sensitivities=None, reference=None,
                 switch_time=None, source=None):
        self.plant = plant
        self.x = np.array(x, float)
        self._sensitivities = {k: np.array(v, float) for k, v in (sensitivities or {}).items()}
        self.reference = None if reference is None else float(reference)
        self.switch_time = None if switch_time is None else float(switch_time)
        self.source = source  # the PlanResult it came from (None: measured or at rest)

    # ------------------------------------------------------------------ constructors
    @classmethod
    def at_rest(cls, plant: Plant, position: float, pvals=None) -> StartState:
        return cls(plant, plant.rest_state(position, pvals))

    @classmethod
    def measured(cls, plant: Plant, names, values) -> StartState:
        """A measured state: every entry of ``plant.state_names`` by name (InputError
        naming ``start_state`` for a missing, unknown, repeated or non-finite one);
        its sensitivities are zero."""
        names, values = list(names), list(values)
        if len(names) != len(values):
            raise InputError("start_state", f"{len(names)} names but {len(values)} values")
        known = plant.state_names
        x = np.full(len(known), math.nan)
        for name, value in zip(names, values):
            if name not in known:
                raise InputError("start_state", f"unknown state {clip(name, 40)!r} of the "
                                                f"{plant.name}; its states: {', '.join(known)}")
            i = known.index(name)
            if not math.isnan(x[i]):
                raise InputError("start_state", f"state {name!r} given twice")
            x[i] = check_number(f"start_state.{name}", value)
        missing = [n for n, v in zip(known, x) if math.isnan(v)]
        if missing:
            raise InputError("start_state", f"the {plant.name}'s state needs every entry "
                                            f"({', '.join(known)}); missing: "
                                            f"{', '.join(missing)}")
        return cls(plant, x)

    @classmethod
    def from_plan(cls, plant: Plant, plan, switch_time: float) -> StartState:
        """Where ``plan`` (a successful PlanResult of ``plant``) is at ``switch_time`` s
        after its start (InputError naming ``from_time`` outside [0, duration]), with the
        sensitivities it carried there."""
        plan.require()
        if plan.plant_name != plant.name:
            raise InputError("from_plan", f"the plan is of the {plan.plant_name}, not of "
                                          f"the {plant.name}")
        t_s = check_number("from_time", switch_time)
        if not -SWITCH_SLACK <= t_s <= plan.duration + SWITCH_SLACK:
            raise InputError("from_time", f"{t_s:g} s is outside the running plan, which "
                                          f"lasts {plan.duration:g} s (0 <= from_time <= "
                                          f"{plan.duration:g})")
        t_s = min(max(t_s, 0.0), plan.duration)
        t, X = plan.augmented_at(t_s)
        n = plant.n_states
        sens = {}
        offset = n
        for name, rows in plan.sensitivity_rows.items():
            full = np.zeros(n)
            full[rows] = X[offset:offset + len(rows)]
            sens[name] = full
            offset += len(rows)
        return cls(plant, X[:n], sens, float(plan.v_poly(t_s)), t_s, plan)

    # ------------------------------------------------------------------ queries
    @property
    def position(self) -> float:
        return float(self.x[self.plant.position_index])

    @property
    def carried(self) -> tuple:
        """The parameters whose sensitivities this state knows without integrating."""
        return tuple(self._sensitivities)

    def sensitivity(self, name: str) -> np.ndarray:
        """S = dx/d``name`` at this state: carried, zero for a measured state or one at
        rest, else integrated along the source plan from its start (module docstring)."""
        out = self._sensitivities.get(name)
        if out is not None:
            return out
        if self.source is None:
            return np.zeros(self.plant.n_states)
        out = self._sensitivities[name] = integrate_sensitivity(
            self.plant, self.source, self.switch_time, name)
        return out

    def augmented(self, aug: Augmented) -> np.ndarray:
        """``[x; S_1[rows_1]; ...]`` in the layout of ``aug``."""
        parts = [self.x]
        for name in aug.robust:
            parts.append(self.sensitivity(name)[aug.rows[name]])
        return np.concatenate(parts)

    def as_dict(self) -> dict:
        """{state name: value}."""
        return dict(zip(self.plant.state_names, map(float, self.x)))

    def actuated_acceleration(self, pvals) -> float:
        """``actuated_acceleration`` at this state."""
        return actuated_acceleration(self.plant, self.x, pvals)


def actuated_acceleration(plant: Plant, x, pvals) -> float:
    """The actuated coordinate's acceleration at the state ``x`` (0 without a lag, whose
    acceleration is the next reference itself)."""
    if not plant.lag:
        return 0.0
    f = plant.rhs_numeric(np.asarray(x, float), 0.0, np.asarray(pvals, float))
    return float(f[plant.velocity_index])


def integrate_sensitivity(plant: Plant, plan, t_s: float, name: str) -> np.ndarray:
    """S_name(t_s) along ``plan``'s reference, from its start state (module docstring)."""
    from scipy.integrate import solve_ivp

    import casadi as ca

    aug = augment(plant, (name,))
    start = plan.start_state or StartState.at_rest(plant, plan.start)
    x0 = start.augmented(aug)
    pvals = plant.parameter_vector(plan.parameters)
    with SYMBOLIC:
        f = ca.Function("sens_rhs", [aug.x, plant.v, plant.p], [aug.f])
    if t_s <= 0.0:
        X = x0
    else:
        sol = solve_ivp(lambda t, y: np.asarray(f(y, float(plan.v_poly(t)), pvals)).ravel(),
                        (0.0, t_s), x0, method="DOP853", rtol=1e-10, atol=1e-12)
        if not sol.success:
            raise InputError("from_plan", f"the sensitivity to {name} along the plan could "
                                          f"not be integrated: {sol.message}")
        X = sol.y[:, -1]
    out = np.zeros(plant.n_states)
    out[aug.rows[name]] = X[plant.n_states:]
    return out
