"""Verify a plan by re-simulating it: every residual figure comes from integrating the
planned v(t) through the nonlinear model, never from the solver's own end state: through
compiled code (``simulate_compiled``: fixed DOP853 steps on the output grid and the
plan's mesh nodes), which agrees with ``solve_ivp`` (DOP853, rtol 1e-10, through the
numpy right-hand side; ``compiled=False``) to 1e-6 relative (``test/test_startup.py``)."""
from __future__ import annotations

from bisect import bisect_right

import numpy as np

from ..measures.sway import sway_figures
from ..models.base import Plant
from ..planning.result import PlanResult
from .compiled import prepare
from .simulate import (simulate, simulate_compiled, simulate_sensitivities,
                       simulate_sensitivities_compiled)


def plan_reference(plan: PlanResult):
    """Scalar v(t) of a plan for the integrators: the plan's piecewise polynomial,
    evaluated by bisection and Horner's rule on plain floats (an integrator calls it
    tens of thousands of times; ``PPoly.__call__`` costs ten times more per call).  A
    plan of several inputs (a vector PPoly): v(t) is an array of one value per input."""
    poly = plan.v_poly
    if poly.c.ndim > 2:
        return _vector_reference(poly)
    breaks = poly.x.tolist()
    coefs = poly.c.T.tolist()  # per interval, highest power first
    last = len(coefs) - 1

    def v(t):
        k = min(max(bisect_right(breaks, t) - 1, 0), last)
        s = t - breaks[k]
        out = 0.0
        for c in coefs[k]:
            out = out * s + c
        return out
    return v


def _vector_reference(poly):
    """``plan_reference`` of a vector PPoly (coefficients (k, intervals, n_inputs))."""
    breaks = poly.x.tolist()
    coefs = np.ascontiguousarray(np.asarray(poly.c, float).transpose(1, 0, 2))
    last = len(coefs) - 1

    def v(t):
        k = min(max(bisect_right(breaks, t) - 1, 0), last)
        s = t - breaks[k]
        out = np.zeros(coefs.shape[2])
        for c in coefs[k]:
            out = out * s + c
        return out
    return v


def run_plan(plant: Plant, pvals, plan: PlanResult, window: float, dt: float = 2.5e-4,
             compiled: bool = True, x0=None):
    """Simulate the plan on ``plant`` with ``pvals`` from rest at the plan's start (or
    from ``x0``) until ``window`` s after the move (``compiled=False``: solve_ivp through
    numpy)."""
    x0 = plant.rest_state(plan.start, pvals) if x0 is None else np.asarray(x0, float)
    if compiled:
        return simulate_compiled(plant, pvals, plan.v_poly, plan.duration,
                                 t_end=plan.duration + window, x0=x0, dt=dt,
                                 breakpoints=plan.v_poly.x)
    return simulate(plant, pvals, plan_reference(plan), plan.duration,
                    t_end=plan.duration + window, x0=x0, dt=dt)


def sway_peaks(plant: Plant, pvals, plan: PlanResult, window: float, sway: str,
               reference=None, dt: float = 2.5e-4, compiled: bool = True, sim=None,
               x0=None) -> dict:
    """Transient peak and RMS (during the move) and residual peak (in the window after)
    of the sway ``sway``, re-simulated from rest at the plan's start or from ``x0``
    (``measures.sway`` on the ``dt`` grid; ``sim``: an earlier ``run_plan`` of the same
    plan, parameters and window)."""
    if sim is None:
        sim = run_plan(plant, pvals, plan, window, dt, compiled, x0)
    s = plant.sway_numeric(sim.x.T, sway, pvals, reference)
    f = sway_figures(sim.t, s, plan.duration, window)
    return {"transient_peak": f.transient_peak, "transient_rms": f.transient_rms,
            "residual_peak": f.residual_peak, "unit": plant.sways[sway].unit, "sim": sim,
            "sway": s}


def check_plan(plant: Plant, plan: PlanResult, window: float, perturbation=None,
               compiled: bool = True, sensitivities: bool = True) -> dict:
    """The figures a user needs to trust a plan, all re-simulated: residual and transient
    sway on the planning model for every sway measure (one simulation), the residual on
    the perturbed plant (``perturbation``: {parameter: factor}) and |S(tf)| against
    max |S|.  ``compiled=False``: every simulation by solve_ivp through numpy.

    ``plant`` may be another model of the same machine than the plan's (a scenario's
    evaluation model: more beam elements, the full model of a modal reduction; the same
    parameters and sway measures): the plan's reference v(t) drives it from rest; then
    ``sensitivities=False`` (the plan's S are of its own model)."""
    pvals = plant.parameter_vector(plan.parameters)
    out = {"sways": {}}
    sensitivities = sensitivities and bool(plan.robust)
    if compiled:  # a cold cache: both compiled at once
        prepare(plant, [(), tuple(plan.robust)] if sensitivities else [()])
    sim = run_plan(plant, pvals, plan, window, compiled=compiled)
    for name in plant.sways:
        peaks = sway_peaks(plant, pvals, plan, window, name, sim=sim)
        out["sways"][name] = {k: peaks[k] for k in ("transient_peak", "transient_rms",
                                                    "residual_peak", "unit")}
    cost_sway = plan.options.get("sway") or plant.cost_sway
    out["residual_sway"] = out["sways"][cost_sway]["residual_peak"]
    out["sway_unit"] = plant.sways[cost_sway].unit
    out["sway_measure"] = cost_sway
    if perturbation:
        changed = dict(plan.parameters)
        for k, factor in perturbation.items():
            changed[k] = changed[k] * factor
        p1 = plant.parameter_vector(changed)
        out["perturbation"] = dict(perturbation)
        out["residual_sway_perturbed"] = sway_peaks(plant, p1, plan, window, cost_sway,
                                                    reference=pvals,
                                                    compiled=compiled)["residual_peak"]
    if sensitivities:
        x0 = plant.rest_state(plan.start, pvals)
        if compiled:
            t, S = simulate_sensitivities_compiled(plant, plan.robust, pvals, plan.v_poly,
                                                   plan.duration, x0=x0,
                                                   breakpoints=plan.v_poly.x)
        else:
            t, S = simulate_sensitivities(plant, plan.robust, pvals, plan_reference(plan),
                                          plan.duration, x0=x0)
        out["sensitivity_norm_tf"] = float(max(np.max(np.abs(s[-1])) for s in S.values()))
        out["sensitivity_ratio_tf"] = float(max(np.max(np.abs(s[-1])) / np.max(np.abs(s))
                                                for s in S.values()))
    else:
        out["sensitivity_norm_tf"] = 0.0
        out["sensitivity_ratio_tf"] = 0.0
    return out
