"""A re-plan judged on the whole move the machine makes, not on its new part alone: the
spliced reference (the source plan's v(t) up to the switch time T_S, then the re-plan's
v(t - T_S)) re-simulated through the nonlinear model piece by piece
(``simulate_compiled``; a step ending at T_S sees the source's reference, one starting
there the re-plan's) from the source's start (at rest at its ``start``, or its own start
state), at nominal and with perturbed parameters, until the residual window after the
re-plan's end.  A re-plan from a measured state is re-simulated from that state.  The
sensitivities at the end, ``sensitivity_norm_tf`` and ``sensitivity_ratio_tf``, are of
the whole move too, from S = 0 at its start, by ``solve_ivp`` (DOP853, rtol 1e-10) piece
by piece (exact from rest and for a measured state; None when the source plan itself
started from a moving state, whose start's S is not known here).
"""
from __future__ import annotations

import numpy as np

from ..errors import InputError
from ..models.base import SYMBOLIC
from ..measures.sway import sway_figures


class Spliced:
    """The whole move of a re-plan: its switch time ``t_s`` (0 from a measured state),
    its ``duration`` and its start (``x0(pvals)``)."""

    def __init__(self, plant, plan, source=None):
        self.plant, self.plan, self.source = plant, plan, source
        st = plan.start_state
        if source is None:  # from a measured state: the re-plan alone
            self.t_s = 0.0
            self.duration = plan.duration
            self._x0 = np.asarray(st.x, float)
            self.exact_sensitivity = True
        else:
            self.t_s = float(st.switch_time)
            self.duration = self.t_s + plan.duration
            self._x0 = None if source.start_state is None else \
                np.asarray(source.start_state.x, float)
            self.exact_sensitivity = source.start_state is None or \
                source.start_state.switch_time is None

    def x0(self, pvals):
        if self._x0 is not None:
            return self._x0
        return self.plant.rest_state(self.source.start, pvals)


def _run(sp: Spliced, plant, pvals, window, dt=2.5e-4):
    """The whole move simulated piece by piece (``simulate_compiled``): the source's
    reference up to T_S, then the re-plan's from the state reached (a step ending at T_S
    must see the source's reference, one starting there the re-plan's)."""
    from ..simulation.simulate import Simulation, simulate_compiled
    x0 = sp.x0(pvals)
    ts, xs, vs = [], [], []
    if sp.source is not None and sp.t_s > 0.0:
        first = simulate_compiled(plant, pvals, sp.source.v_poly, sp.t_s, t_end=sp.t_s,
                                  x0=x0, dt=dt, breakpoints=sp.source.v_poly.x)
        ts.append(first.t[:-1])
        xs.append(first.x[:-1])
        vs.append(first.v[:-1])
        x0 = first.x[-1]
    plan = sp.plan
    second = simulate_compiled(plant, pvals, plan.v_poly, plan.duration,
                               t_end=plan.duration + window, x0=x0, dt=dt,
                               breakpoints=plan.v_poly.x)
    ts.append(second.t + sp.t_s)
    xs.append(second.x)
    vs.append(second.v)
    return Simulation(np.concatenate(ts), np.concatenate(xs), np.concatenate(vs))


def _sensitivities(sp: Spliced, plant, robust, pvals, rtol=1e-10, atol=1e-12):
    """{name: S at the whole move's end, max |S| over it}: the state and its
    sensitivities (from S = 0) integrated piece by piece by ``solve_ivp`` (DOP853)."""
    import casadi as ca
    from scipy.integrate import solve_ivp

    from ..planning.sensitivities import augment

    aug = augment(plant, robust)
    with SYMBOLIC:
        fun = ca.Function("replan_sens", [aug.x, plant.v, plant.p], [aug.f])
    y = np.zeros(aug.n)
    y[:plant.n_states] = sp.x0(pvals)
    pieces = [(sp.plan.v_poly, 0.0, sp.plan.duration, sp.t_s)]
    if sp.source is not None and sp.t_s > 0.0:
        pieces.insert(0, (sp.source.v_poly, 0.0, sp.t_s, 0.0))
    peak = {name: 0.0 for name in aug.robust}
    for poly, a, b, shift in pieces:
        sol = solve_ivp(lambda t, x: np.asarray(fun(x, float(poly(t)), pvals)).ravel(),
                        (a, b), y, method="DOP853", rtol=rtol, atol=atol, dense_output=False)
        if not sol.success:
            raise InputError("from_plan", f"the whole move's sensitivities could not be "
                             f"integrated: {sol.message}")
        for name in aug.robust:
            S = aug.full_sensitivity(sol.y.T, name)
            peak[name] = max(peak[name], float(np.max(np.abs(S))))
        y = sol.y[:, -1]
    end = {name: float(np.max(np.abs(aug.full_sensitivity(y[None, :], name))))
           for name in aug.robust}
    return end, peak


def _residual(sp, plant, pvals, window, sway, reference=None):
    sim = _run(sp, plant, pvals, window)
    s = plant.sway_numeric(sim.x.T, sway, pvals, reference)
    return sway_figures(sim.t, s, sp.duration, window).residual_peak


def _perturbed(parameters, changes):
    out = dict(parameters)
    for k, factor in changes.items():
        out[k] = out[k] * factor
    return out


def whole_move_check(plant, plan, source, window, perturbation, labels=(),
                     sensitivities=True) -> dict:
    """The figures of ``check_plan`` (simulation.verify) on the whole move of the re-plan
    ``plan`` (module docstring), plus ``whole_move``: its ``duration_s``, ``switch_time_s``,
    ``start`` ("plan" or "measured") and ``perturbed``: {"NAME*0.8": residual, ...} for
    every parameter of ``labels`` at 0.8 and 1.2 times its value."""
    from ..simulation.compiled import prepare

    sp = Spliced(plant, plan, source)
    pvals = plant.parameter_vector(plan.parameters)
    robust = tuple(plan.robust)
    sensitivities = sensitivities and bool(robust) and sp.exact_sensitivity
    prepare(plant, [()])
    sim = _run(sp, plant, pvals, window)
    out = {"sways": {}}
    for name in plant.sways:
        f = sway_figures(sim.t, plant.sway_numeric(sim.x.T, name, pvals), sp.duration,
                         window)
        out["sways"][name] = {"transient_peak": f.transient_peak,
                              "transient_rms": f.transient_rms,
                              "residual_peak": f.residual_peak,
                              "unit": plant.sways[name].unit}
    cost_sway = plan.options.get("sway") or plant.cost_sway
    out.update(residual_sway=out["sways"][cost_sway]["residual_peak"],
               sway_unit=plant.sways[cost_sway].unit, sway_measure=cost_sway)
    if perturbation:
        out["perturbation"] = dict(perturbation)
        out["residual_sway_perturbed"] = _residual(
            sp, plant, plant.parameter_vector(_perturbed(plan.parameters, perturbation)),
            window, cost_sway, pvals)
    whole = {"duration_s": sp.duration, "switch_time_s": sp.t_s if source else None,
             "start": "plan" if source is not None else "measured", "perturbed": {}}
    for name in labels:
        for factor in (0.8, 1.2):
            p1 = plant.parameter_vector(_perturbed(plan.parameters, {name: factor}))
            whole["perturbed"][f"{name}*{factor:g}"] = _residual(sp, plant, p1, window,
                                                                 cost_sway, pvals)
    out["whole_move"] = whole
    if sensitivities:
        end, peak = _sensitivities(sp, plant, robust, pvals)
        out["sensitivity_norm_tf"] = max(end.values())
        out["sensitivity_ratio_tf"] = max(end[k] / peak[k] for k in end)
    else:
        out["sensitivity_norm_tf"] = out["sensitivity_ratio_tf"] = None
    return out
