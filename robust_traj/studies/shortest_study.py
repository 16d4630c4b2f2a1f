"""The shortest moves under one bound on |v|: the robust planner's (``planning.shortest_move``)
beside the shortest ZV, ZVD and EI shaped poly5 moves of the same distance on the same
plant (``compare CASE --shortest U``).

The shortest shaped move is the smallest duration on the shapers' impulse grid (1 ms)
whose shaped profile peaks within the bound: the shaper's delay is a minimum duration and
the compressed profile's peak falls as the duration grows, so bisection finds it.  Each
move is re-simulated on the nonlinear model, as the service predicts it
(``service.motion.predict``, the trajectory sampled every 1 ms): its residual sway on the
nominal plant and the worst with each of the scenario's robust parameters at -+20 %.
"""
from __future__ import annotations

import math
import time

from ..errors import InputError
from ..models.scenarios import load_scenario
from ..planning.planner import Planner
from ..planning.shortest_move import on_grid, shortest_plan
from ..service.motion import predict
from ..shaping.shaped_plan import shaped_plan
from ..trajectory.sampling import sample_plan

SHAPERS = ("ZV", "ZVD", "EI")


def shortest_shaped(plant, params, start, goal, shaper, profile, u_max,
                    impulse_period=1e-3, speed_max=None):
    """(duration, ShapedPlan, evaluations): the shortest ``shaper``-shaped ``profile``
    move within ``u_max`` (and within ``speed_max``: the shapers' positive impulses
    average the speed, so its peak falls as the duration grows too), to
    ``impulse_period``."""
    evaluations = 0

    def feasible(T):
        nonlocal evaluations
        evaluations += 1
        try:
            return shaped_plan(plant, params, start, goal, T, (shaper, profile), (),
                               impulse_period, u_max, speed_max)
        except InputError:  # shorter than the delay, or over the bound
            return None

    res = impulse_period
    lo, hi = 0.0, on_grid(2 * math.sqrt(abs(goal - start) / u_max), res)
    best = feasible(hi)
    while best is None:
        lo, hi = hi, on_grid(2 * hi, res)
        best = feasible(hi)
    while hi - lo > 1.5 * res:
        mid = on_grid((lo + hi) / 2, res)
        got = feasible(mid)
        if got is None:
            lo = mid
        else:
            hi, best = mid, got
    return hi, best, evaluations


def shortest_comparison(case: str, u_max: float, planner: Planner | None = None,
                        speed_max: float | None = None) -> dict:
    """The shortest robust move of scenario ``case`` (its move, robust to its robust
    set) and the shortest ZV, ZVD and EI shaped poly5 moves under ``u_max`` (and the
    speed bound ``speed_max``): rows with the duration, the time the robust move saves
    against each, and the search's figures."""
    sc = load_scenario(case)
    plant, params = sc.plant(), dict(sc.parameters)
    planner = planner or Planner()
    found = shortest_plan(planner, plant, params, u_max=u_max, start=sc.start,
                          goal=sc.goal, robust=sc.robust, beta=sc.beta, gamma=sc.gamma,
                          cost_form=sc.cost_form, speed_max=speed_max)
    label = f"TPBVP robust to {', '.join(sc.robust)}" if sc.robust else "TPBVP nominal"
    sway = plant.cost_sway
    unit = plant.sways[sway].unit

    def residuals(plan):
        pred = predict(plant, params, sc.start, sample_plan(plant, plan, 1e-3), sway,
                       sc.residual_window, sc.robust)
        return dict(residual=pred["residual"],
                    worst_residual_20=max([pred["residual"], *pred["perturbed"].values()]))

    rows = [dict(method=label, duration_s=found.duration if found.success else math.nan,
                 evaluations=found.evaluations, search_time_s=found.time_s,
                 estimate_s=found.estimate, refused_s=found.refused,
                 **(residuals(found.plan) if found.success else {}))]
    for shaper in SHAPERS:
        t0 = time.perf_counter()
        T, plan, n = shortest_shaped(plant, params, sc.start, sc.goal, shaper, "poly5",
                                     u_max, sc.sample_period, speed_max)
        saved = T - rows[0]["duration_s"]
        rows.append(dict(method=f"{shaper}, poly5", duration_s=T, evaluations=n,
                         search_time_s=time.perf_counter() - t0, saved_s=saved,
                         saved_percent=100 * saved / T, **residuals(plan)))
    return dict(case=sc.name, u_max=u_max, speed_max=speed_max,
                speed_unit=f"{plant.position_unit}/s", unit=plant.input_unit,
                distance=sc.goal - sc.start, sway=sway, sway_unit=unit,
                perturbed=list(sc.robust), rows=rows)


def shortest_markdown(result: dict) -> str:
    """The comparison as a markdown table."""
    speed = (f" and |x'| <= {result['speed_max']:g} {result['speed_unit']}"
             if result.get("speed_max") else "")
    lines = [f"### Shortest moves of {result['distance']:g} under |v| <= "
             f"{result['u_max']:g} {result['unit']}{speed} ({result['case']})", "",
             f"| method | shortest duration [s] | robust move saves [s] | [%] | "
             f"evaluations | residual [{result['sway_unit']}] | worst residual, "
             f"{'/'.join(result['perturbed'])} -+20 % [{result['sway_unit']}] |",
             "|---|---|---|---|---|---|---|"]
    for r in result["rows"]:
        saved = (f"{r['saved_s']:.3f} | {r['saved_percent']:.1f}" if "saved_s" in r
                 else "– | –")
        res = (f"{r['residual']:.3g} | {r['worst_residual_20']:.3g}" if "residual" in r
               else "– | –")
        lines.append(f"| {r['method']} | {r['duration_s']:.3f} | {saved} | "
                     f"{r['evaluations']} | {res} |")
    return "\n".join(lines) + "\n"
