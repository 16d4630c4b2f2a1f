"""Robust over a range (issue 13, section 4): the range plan (``verified.range_planner``)
beside the first-order robust plan and the EI and ZVD shapers, on the crane (L1 +-20 %)
and the beam (m_p +-50 %): ``compare CASE --range NAME=REL --residual-tol TOL``.

Every profile moves the scenario's stroke in the same duration and is re-simulated here,
independently of the planner's own checks: ``simulate_batch`` (solve_ivp, DOP853, rtol
1e-10, the numpy right-hand side) through the nonlinear planning model on a fine grid of
the range (``points`` values per parameter, every combination), the residual peak of the
cost sway over the scenario's window after the move (``measures.sway``).  For the beam the
same grid is also run on the scenario's evaluation model (two elements), and a second
range plan is designed on that model.  The figures: the worst residual over the range and
where, the effort ``int 1/2 v^2 dt``, the peak reference and the nominal transient peak.
"""
from __future__ import annotations

import itertools
import time
from pathlib import Path

import numpy as np

from ..errors import InputError
from ..measures.sway import sway_figures
from ..models.scenarios import load_scenario
from ..planning.planner import Planner
from ..planning.reference import PlanReference
from ..shaping.shaped_plan import shaped_plan
from ..verified.range_planner import plan_over_range
from ..simulation.simulate import simulate_batch

SHAPERS = ("EI", "ZVD")


def _grid(names, rels, points):
    axes = [np.linspace(1 - r, 1 + r, points) for r in rels]
    return np.array(list(itertools.product(*axes))) if names else np.zeros((1, 0))


def residuals_over(plant, sc, names, grid, reference, duration, breakpoints):
    """Residual peak of ``reference`` on ``plant`` at every row of ``grid`` (factors of the
    scenario's values of ``names``), and the nominal transient peak (grid row nearest 1)."""
    p0 = plant.parameter_vector(sc.parameters)
    P = np.tile(p0, (len(grid), 1))
    for j, n in enumerate(names):
        P[:, plant.parameter_names.index(n)] *= grid[:, j]
    sway = plant.cost_sway
    t, Y = simulate_batch(plant, P, reference, duration, t_end=duration + sc.residual_window,
                          x0=plant.rest_state(sc.start, p0), dt=5e-4,
                          breakpoints=breakpoints, outputs=lambda X: plant.sway_numeric(
                              X.transpose(1, 0, 2), sway, P.T[:, :, None])[:, None, :])
    figs = [sway_figures(t, Y[k, 0], duration, sc.residual_window) for k in range(len(P))]
    nominal = int(np.argmin(np.linalg.norm(grid - 1.0, axis=1)))
    return np.array([f.residual_peak for f in figs]), figs[nominal].transient_peak


def range_comparison(case: str, ranges: dict, tolerance: float, points: int = 41,
                     u_max: float | None = None, progress=None) -> dict:
    """The comparison of the module docstring, as a dict (the JSON of ``compare --range``)."""
    if case not in ("crane", "beam"):
        raise InputError("--range", "the range comparison is for crane and beam (the "
                                    "shapers shape an acceleration)")
    if int(points) != points or points < 3:
        raise InputError("--points", f"at least 3 grid points, got {points}")
    t0 = time.perf_counter()
    sc = load_scenario(case)
    plant, eval_plant = sc.plant(), sc.evaluation_plant()
    names = tuple(ranges)
    duration = sc.duration_for(names)
    kw = dict(start=sc.start, goal=sc.goal, duration=duration)
    ranged = plan_over_range(plant, sc.parameters, ranges, tolerance,
                             window=sc.residual_window, u_max=u_max, **kw)
    if not ranged.success:
        raise InputError("--residual-tol", ranged.message)
    rels = ranged.half_widths
    grid = _grid(names, rels, int(points))
    profiles = [("range plan", PlanReference(ranged.plan), ranged.plan.effort,
                 ranged.plan.v_poly.x)]
    richer = eval_plant.structure != plant.structure
    if richer:  # the beam: the same range plan designed on the evaluation model
        on_eval = plan_over_range(eval_plant, sc.parameters, ranges, tolerance,
                                  window=sc.residual_window, u_max=u_max, **kw)
        if not on_eval.success:
            raise InputError("--residual-tol", f"on the evaluation model: {on_eval.message}")
        profiles.append(("range plan, designed on the evaluation model",
                         PlanReference(on_eval.plan), on_eval.plan.effort,
                         on_eval.plan.v_poly.x))
    robust = Planner().plan(plant, sc.parameters, robust=names, gamma=sc.gamma,
                            cost_form=sc.cost_form, **kw)
    if not robust.success:
        raise InputError("--range", f"the first-order robust plan failed: {robust.message}")
    profiles.append((f"first-order robust ({', '.join(names)})", PlanReference(robust),
                     robust.effort, robust.v_poly.x))
    for shaper in SHAPERS:
        sp = shaped_plan(plant, sc.parameters, sc.start, sc.goal, duration,
                         (shaper, "poly5"), names, sc.sample_period)
        profiles.append((f"{shaper} poly5", sp.reference, sp.effort,
                         sp.reference.breakpoints))
    rows = []
    for label, ref, effort, breaks in profiles:
        res, peak = residuals_over(plant, sc, names, grid, ref, duration, breaks)
        k = int(np.argmax(res))
        row = {"profile": label, "worst_residual": float(res[k]),
               "worst_at": {n: float(grid[k, j]) for j, n in enumerate(names)},
               "meets_tolerance": bool(res[k] <= tolerance), "effort": float(effort),
               "v_max": float(np.max(np.abs(ref.accel(np.linspace(0, duration, 20001))))),
               "transient_peak": float(peak), "residuals": res.tolist()}
        if richer:  # the beam's two-element evaluation model
            ev, _ = residuals_over(eval_plant, sc, names, grid, ref, duration, breaks)
            row.update(worst_residual_evaluation_model=float(ev.max()),
                       meets_tolerance_evaluation_model=bool(ev.max() <= tolerance),
                       residuals_evaluation_model=ev.tolist())
        rows.append(row)
        if progress:
            progress(label)
    unit = plant.sways[plant.cost_sway].unit
    return {"case": case, "ranges": dict(zip(names, rels)), "residual_tolerance": tolerance,
            "sway": plant.cost_sway, "sway_unit": unit, "duration_s": duration,
            "grid_factors": grid.tolist(), "rows": rows, "range_plan": ranged.summary(),
            "elapsed_s": time.perf_counter() - t0}


def range_markdown(result: dict) -> str:
    """The table of a ``range_comparison``."""
    scale, unit = (1e3, "mm") if result["sway_unit"] == "m" else (1.0, result["sway_unit"])
    rng = ", ".join(f"{n} +-{100 * r:g} %" for n, r in result["ranges"].items())
    beam = "worst_residual_evaluation_model" in result["rows"][0]
    head = (f"### {result['case']}: residual over {rng} (tolerance "
            f"{result['residual_tolerance'] * scale:g} {unit}, {result['duration_s']:g} s, "
            f"{len(result['grid_factors'])} grid points, re-simulated by solve_ivp)\n\n"
            f"| profile | worst residual [{unit}] | at | meets | effort | peak v | "
            f"transient peak [{unit}] |"
            + (f" worst on the evaluation model [{unit}] (meets) |" if beam else "")
            + "\n|---|---|---|---|---|---|---|" + ("---|" if beam else "") + "\n")
    lines = []
    for r in result["rows"]:
        at = ", ".join(f"{n} x {f:.3g}" for n, f in r["worst_at"].items())
        lines.append(f"| {r['profile']} | {r['worst_residual'] * scale:.4g} | {at} | "
                     f"{'yes' if r['meets_tolerance'] else 'no'} | {r['effort']:.4g} | "
                     f"{r['v_max']:.4g} | {r['transient_peak'] * scale:.4g} |"
                     + (f" {r['worst_residual_evaluation_model'] * scale:.4g} "
                        f"({'yes' if r['meets_tolerance_evaluation_model'] else 'no'}) |"
                        if beam else ""))
    rp = result["range_plan"]
    rounds = len(rp["rounds"])
    foot = (f"\nRange plan: {len(rp['samples'])} plants in its QP, {rounds} "
            f"round{'' if rounds == 1 else 's'}, {rp['solve_time_s']:.2f} s.\n")
    return head + "\n".join(lines) + "\n" + foot


def range_figure(result: dict, path) -> str:
    """Residual against the (first) range parameter for every profile (dotted: on the
    evaluation model), tolerance marked; the right panel zoomed to the tolerance."""
    from .plots import pyplot
    plt = pyplot()
    scale, unit = (1e3, "mm") if result["sway_unit"] == "m" else (1.0, result["sway_unit"])
    name = next(iter(result["ranges"]))
    grid = np.asarray(result["grid_factors"])
    x = 100 * (grid[:, 0] - 1)
    tol = result["residual_tolerance"] * scale
    fig, axes = plt.subplots(1, 2, figsize=(12, 4.8))
    for ax, top in zip(axes, (None, 2.5 * tol)):
        for i, r in enumerate(result["rows"]):
            color = f"C{i}"
            for key, style, what in (("residuals", "-", ""),
                                     ("residuals_evaluation_model", ":",
                                      ", evaluation model")):
                if key not in r:
                    continue
                y = np.asarray(r[key]) * scale
                xx = x
                if grid.shape[1] > 1:  # several parameters: the worst over the others
                    keys = np.round(grid[:, 0], 12)
                    xs = np.unique(keys)
                    y = np.array([y[keys == k].max() for k in xs])
                    xx = 100 * (xs - 1)
                ax.plot(xx, y, style, color=color, label="_nolegend_" if what else
                        f"{r['profile']} (effort {r['effort']:.3g})")
        ax.axhline(tol, color="k", ls="--", lw=1, label=f"tolerance {tol:g} {unit}")
        if "residuals_evaluation_model" in result["rows"][0]:
            ax.plot([], [], ":", color="gray", label="dotted: on the evaluation model")
        ax.set_xlabel(f"{name} error [%]")
        ax.set_ylabel(f"residual sway [{unit}]")
        if top is not None:
            ax.set_ylim(0, top)
            ax.set_title("zoomed to the tolerance")
        else:
            ax.set_title(f"{result['case']}: residual over the range")
        ax.grid(alpha=0.3)
    axes[0].legend(fontsize=8)
    fig.tight_layout()
    fig.savefig(path, dpi=120)
    plt.close(fig)
    return str(path)


def write_range_outputs(result: dict, out_dir) -> list[str]:
    """``{case}_range.md``, ``.json`` and ``.png`` in ``out_dir``."""
    import json
    out = Path(out_dir)
    out.mkdir(parents=True, exist_ok=True)
    stem = out / f"{result['case']}_range"
    Path(f"{stem}.md").write_text(range_markdown(result))
    Path(f"{stem}.json").write_text(json.dumps(result, indent=2))
    return [f"{stem}.md", f"{stem}.json", range_figure(result, f"{stem}.png")]
