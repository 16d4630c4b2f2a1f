"""The ``robust-traj`` command.

    robust-traj plan SCENARIO [--robust NAME ...] [--nominal] [--beta B] [--gamma G]
                     [--u-max U] [--speed-max V] [--tf T | --shortest] [--start X0] [--goal X1]
                     [--set NAME=VALUE ...]
                     [--smooth] [--cost-form squared|paper] [--json] [--out FILE.csv]
    robust-traj plan SCENARIO --robust-range NAME=REL [...] --residual-tol TOL [--tf T]
                     [--u-max U] [--start X0] [--goal X1] [--set NAME=VALUE ...] [--json]
                     [--out FILE.csv]
    robust-traj compare crane|beam|joint [--out DIR] [--json] [--points N] [--shortest U
                     [--speed-max V]]
    robust-traj compare crane|beam --range NAME=REL [...] --residual-tol TOL [--points N]
                     [--out DIR] [--json]
    robust-traj compare hoist [--u-max U [U_H]] [--out DIR] [--json]
    robust-traj compare crane --tradeoff --u-max U [--points N] [--out DIR] [--json]
    robust-traj sweep crane|beam|joint [--profile LABEL | --range NAME=REL ... --residual-tol TOL]
                     (--grid NAME=LO:HI:N ... | --monte-carlo N [--spread NAME=REL ...])
                     [--out DIR] [--workers N]
    robust-traj analyze-bag BAG [--json] [--plot FILE.png] [--topics TOPIC ...] [--settle X]
                     [--window W]
    robust-traj identify BAG --scenario S --parameter NAME [--set NAME=VALUE ...] [--json]
                     [--topics TOPIC ...] [--window W] [--min-peak X] [--modes K]

Exit codes: 0 plan found and verified (analyze-bag: analysed), 1 the solve failed, 2 bad
input (analyze-bag: a bag that cannot be analysed).  ``plan --json`` prints ``"status"``,
a name of ``robust_traj.status`` (SUCCESS, INVALID_REQUEST, INFEASIBLE, NOT_CONVERGED,
TIME_LIMIT), also for input refused with exit 2 (INVALID_REQUEST or INFEASIBLE).
"""
from __future__ import annotations

import argparse
import csv
import json
import math
import sys

import numpy as np

from ..errors import (InfeasibleError, InputError, MissingDependencyError, RobustTrajError,
                      require)
from ..status import INFEASIBLE, INVALID_REQUEST
from .identify_command import add_identify_parser


def _parse_set(items):
    out = {}
    for item in items or ():
        if "=" not in item:
            raise InputError("--set", f"expected NAME=VALUE, got {item!r}")
        name, value = item.split("=", 1)
        try:
            out[name.strip()] = float(value)
        except ValueError:
            raise InputError(name.strip(), f"value must be a number, got {value!r}") from None
    return out


def _json_safe(obj):
    if isinstance(obj, float) and not math.isfinite(obj):
        return None
    if isinstance(obj, dict):
        return {k: _json_safe(v) for k, v in obj.items()}
    if isinstance(obj, (list, tuple)):
        return [_json_safe(v) for v in obj]
    return obj


def write_profile_csv(path, plant, plan, dt):
    """t, v and the actuated coordinate's input, velocity and position every ``dt`` (with
    several inputs the four columns of every joint, suffixed by its name)."""
    t, at = plan.sample(dt)
    x = at["x"]
    if getattr(plant, "n_inputs", 1) > 1:
        header, columns = ["t"], [t]
        for k, (pi, vi, ii) in enumerate(plant.actuated):
            name = plant.joint_names[k]
            header += [f"v_{name}", f"a_{name}", f"velocity_{name}", f"position_{name}"]
            columns += [at["v"][:, k], x[:, ii], x[:, vi], x[:, pi]]
        with open(path, "w", newline="") as fh:
            w = csv.writer(fh)
            w.writerow(header)
            for row in zip(*columns):
                w.writerow([f"{value:.10g}" for value in row])
        return
    a = x[:, plant.input_index] if plant.input_index is not None else at["v"]
    name = "a" if plant.input_unit == "m/s^2" else "u"
    with open(path, "w", newline="") as fh:
        w = csv.writer(fh)
        w.writerow(["t", "v", name, "velocity", "position"])
        for row in zip(t, at["v"], a, x[:, plant.velocity_index], x[:, plant.position_index]):
            w.writerow([f"{value:.10g}" for value in row])


def _plan_inputs(args):
    """(scenario, plant, parameters, robust, duration, plan keywords, start state, source
    plan) of ``plan``'s flags; a re-plan's (``--from``, ``--start-state``) checked first."""
    from ..models.scenarios import load_scenario
    from .replan_command import check_replan_flags, start_state_of

    check_replan_flags(args)
    sc = load_scenario(args.scenario)
    plant = sc.plant()
    args.overrides = _parse_set(args.set)
    params = {**sc.parameters, **args.overrides}
    st = source = None
    if args.from_file is not None or args.start_state is not None:
        st, source, params = start_state_of(args, plant, params)
    robust = () if args.nominal else tuple(args.robust if args.robust is not None
                                           else sc.robust)
    duration = args.tf if args.tf is not None else sc.duration_for(robust)
    several = getattr(plant, "n_inputs", 1) > 1
    if several:
        _single_input_flags(args, plant)
    u_max = sc.u_max if args.u_max is None else _values(args.u_max, "--u-max", several)
    start = st.position if st is not None else sc.start if args.start is None else \
        _values(args.start, "--start", several)
    goal = sc.goal if args.goal is None else _values(args.goal, "--goal", several)
    kw = dict(start=start, goal=goal, robust=robust,
              beta=sc.beta if args.beta is None else args.beta,
              gamma=sc.gamma if args.gamma is None else args.gamma, u_max=u_max,
              smooth=args.smooth or sc.smooth, cost_form=args.cost_form or sc.cost_form)
    if args.speed_max is not None:
        kw["speed_max"] = args.speed_max
    if st is not None:
        kw["start_state"] = st
    weights = args.input_weights if args.input_weights is not None else sc.input_weights
    if weights is not None:
        kw["input_weights"] = tuple(weights)
    return sc, plant, params, robust, duration, kw, st, source


def _values(values, flag: str, several: bool):
    """A flag's values: one number for a single-input plant (InputError for more), the
    list for a plant with several inputs."""
    if several:
        return list(values)
    if len(values) != 1:
        raise InputError(flag, f"takes one value for a single-input plant, got {len(values)}")
    return values[0]


def _single_input_flags(args, plant):
    """InputError for the flags a plant with several inputs cannot take yet."""
    for flag, given in (("--robust-range", args.robust_range),
                        ("--residual-tol", args.residual_tol is not None),
                        ("--speed-max", args.speed_max is not None),
                        ("--smooth", args.smooth),
                        ("--from", args.from_file is not None),
                        ("--start-state", args.start_state is not None)):
        if given:
            raise InputError(flag, f"the {plant.name} has {plant.n_inputs} inputs: "
                                   f"{flag} is planned for single-input plants only")


def _solve(args, sc, plant, params, robust, duration, kw):
    """(plan, duration, robust, shortest search or None, range plan or None)."""
    from ..planning.planner import Planner
    from ..planning.result import PlanResult

    search = rng = None
    if args.robust_range or args.residual_tol is not None:
        from .range_command import range_plan
        rng, search = range_plan(sc, plant, params, args, kw)
        robust, duration = rng.names, rng.duration
        plan = rng.plan if rng.success else PlanResult(
            False, rng.message, plant.name, dict(params), robust, {}, kw["start"],
            kw["goal"], duration, status=rng.status)
    elif args.shortest:
        from .shortest_command import shortest_search
        search = shortest_search(Planner(), plant, params, args, kw)
        plan, duration = search.plan, search.duration
    else:
        plan = Planner().plan(plant, params, duration=duration, **kw)
    return plan, duration, robust, search, rng


def _checks(sc, plant, plan, source, out):
    """The re-simulated figures into ``out``: of the plan, or of a re-plan's whole move
    (apps.replan_command)."""
    from ..simulation.verify import check_plan

    if plan.start_state is not None:
        from ..verified.replan_check import whole_move_check
        check = whole_move_check(plant, plan, source, sc.residual_window, sc.perturbation,
                                 labels=plan.robust or sc.robust)
        out["whole_move"] = check["whole_move"]
    else:
        check = check_plan(plant, plan, sc.residual_window, sc.perturbation)
    out.update(v_max=plan.v_max, residual_sway=check["residual_sway"],
               sway_unit=check["sway_unit"], sway_measure=check["sway_measure"],
               residual_window_s=sc.residual_window,
               sensitivity_norm_tf=check["sensitivity_norm_tf"],
               sensitivity_ratio_tf=check["sensitivity_ratio_tf"],
               residual_sway_perturbed=check.get("residual_sway_perturbed"),
               perturbation=check.get("perturbation"), sways=check["sways"])
    if sc.evaluation_options is not None and plan.start_state is None:
        # the scenario judges plans on another model (a re-plan: on the planning model)
        ev = check_plan(sc.evaluation_plant(), plan, sc.residual_window,
                        sc.perturbation, sensitivities=False)
        out["evaluation"] = {
            "model_options": {**sc.model_options, **sc.evaluation_options},
            "residual_sway": ev["residual_sway"],
            "residual_sway_perturbed": ev.get("residual_sway_perturbed"),
            "sways": ev["sways"]}


def _joints(sc, plant, plan, robust) -> dict:
    """A plan of several inputs: ``joints`` (per actuated joint its name, coordinate,
    start, goal, peak reference and unit, and its drive's peak speed), and
    ``residual_sway_at``: the re-simulated residual with every robust (or scenario
    perturbed) parameter at x 0.8 and x 1.2."""
    from ..simulation.verify import sway_peaks

    t = np.linspace(0.0, plan.duration, 16 * len(plan.t))
    peaks = np.max(np.abs(plan.v_poly(t)), axis=0)
    speeds = np.max(np.abs(plan.state_spline(t)), axis=0)
    joints = []
    for k, (pi, vi, _) in enumerate(plant.actuated):
        joints.append({"name": plant.joint_names[k], "coordinate": plant.state_names[pi],
                       "start": float(plan.start[k]), "goal": float(plan.goal[k]),
                       "v_max": float(peaks[k]), "v_unit": plant.input_units[k],
                       "peak_speed": float(speeds[vi])})
    pvals = plant.parameter_vector(plan.parameters)
    at = {}
    sway = plan.options.get("sway") or plant.cost_sway
    for name in dict.fromkeys(tuple(robust) + tuple(sc.perturbation)):
        at[name] = {}
        for factor in (0.8, 1.2):
            changed = dict(plan.parameters, **{name: plan.parameters[name] * factor})
            p1 = plant.parameter_vector(changed)
            at[name][f"{factor:g}"] = sway_peaks(plant, p1, plan, sc.residual_window, sway,
                                                 reference=pvals)["residual_peak"]
    return {"joints": joints, "residual_sway_at": at}


def cmd_plan(args) -> int:
    sc, plant, params, robust, duration, kw, st, source = _plan_inputs(args)
    plan, duration, robust, search, rng = _solve(args, sc, plant, params, robust,
                                                 duration, kw)
    found = plan.diagnostics
    out = {"success": plan.success, "status": plan.status, "message": plan.message,
           "scenario": sc.name, "robust": list(robust), "duration_s": duration,
           "smooth": bool(kw["smooth"]), "cost": plan.cost,
           "effort": plan.effort, "solve_time_s": plan.solve_time_s,
           "mesh_nodes": plan.mesh_nodes, "newton_iterations": plan.newton_iterations,
           "v_max": math.nan, "v_unit": plant.input_unit, "residual_sway": math.nan,
           "sway_unit": None, "sensitivity_norm_tf": math.nan,
           "redundant": list(found.redundant), "robust_planned": list(found.robust_planned),
           "end_conditions": dict(found.end_conditions),
           "u_max": plan.options.get("u_max"),
           "bound_active": found.bound_active,
           "u_max_needed": found.u_max_needed,
           "speed_max": plan.options.get("speed_max"),
           "speed_bound_active": found.speed_bound_active,
           "peak_speed": math.nan if found.peak_speed is None else found.peak_speed}
    if st is not None:
        out.update(switch_time_s=st.switch_time, start_state=st.as_dict())
    if plan.success and found.peak_speed is None:
        from ..planning.speed_bound import peak_speed
        out["peak_speed"] = peak_speed(plan, plant)
    if search is not None:
        out["shortest"] = {k: v for k, v in search.summary().items() if k != "trials"}
    if rng is not None:
        out["range"] = rng.summary()
    if plan.success:
        _checks(sc, plant, plan, source, out)
        if getattr(plant, "n_inputs", 1) > 1:
            out.update(_joints(sc, plant, plan, robust))
        if args.out:
            write_profile_csv(args.out, plant, plan, args.dt)
            out["profile_csv"] = args.out
        if args.save:
            from ..planning.plan_file import save_plan
            save_plan(plan, args.save)
            out["plan_file"] = args.save
    if args.json:
        print(json.dumps(_json_safe(out), indent=2))
    else:
        _print_summary(out)
    return 0 if plan.success else 1


def _print_shortest(out):
    """The shortest search's line (a range plan's: the rigid floor and its range plans)."""
    sh = out["shortest"]
    speed = f" and |x'| <= {sh['speed_max']:g}" if sh.get("speed_max") else ""
    bound = ", ".join(f"{b:g}" for b in sh["u_max"]) if isinstance(
        sh["u_max"], (list, tuple)) else f"{sh['u_max']:g}"
    if "range" in out:
        floor = (f"the rigid move needs {sh['estimate_s']:g} s; {sh['evaluations']} "
                 f"range plans")
    else:
        floor = (f"the bound estimate allows {sh['estimate_s']:g} s; "
                 f"{sh['evaluations']} plans and {sh['estimates']} estimates")
    print(f"shortest move under |v| <= {bound}{speed}: {sh['duration_s']:g} s "
          f"({sh['refused_s']:g} s refused: {sh['refused_by']}; {floor} in "
          f"{sh['search_time_s']:.2f} s)")


def _print_summary(out):
    if not out["success"]:
        print(f"plan FAILED: {out['message']}")
        return
    if "shortest" in out:
        _print_shortest(out)
    kind = 'robust to ' + ', '.join(out['robust']) if out['robust'] else 'nominal'
    if "range" in out:
        kind = "range (" + ", ".join(f"{n} +-{100 * r:g} %" for n, r in zip(
            out["range"]["parameters"], out["range"]["half_widths"])) + ")"
    smooth = "smooth " if out.get("smooth") else ""
    print(f"{out['scenario']}: {smooth}{kind} plan, {out['duration_s']:g} s ({out['message']})")
    if "joints" in out:
        print(f"  cost {out['cost']:.6g}, effort {out['effort']:.6g}")
        for j in out["joints"]:
            print(f"  joint {j['name']} ({j['coordinate']}): {j['start']:g} -> "
                  f"{j['goal']:g}, peak reference {j['v_max']:.4g} {j['v_unit']}, peak "
                  f"speed {j['peak_speed']:.4g}")
    else:
        print(f"  cost {out['cost']:.6g}, effort {out['effort']:.6g}, "
              f"peak reference {out['v_max']:.4g} {out['v_unit']}, peak speed "
              f"{out['peak_speed']:.4g}" + (f" (bound {out['speed_max']:g})"
                                             if out.get("speed_max") else ""))
    steps = "QP solves" if "range" in out else "Newton iterations"
    print(f"  solve {out['solve_time_s'] * 1e3:.1f} ms on {out['mesh_nodes']} mesh nodes "
          f"({out['newton_iterations']} {steps})")
    scale, unit = (1e3, "mm") if out["sway_unit"] == "m" else (1.0, out["sway_unit"])
    for name, s in out["sways"].items():
        print(f"  sway '{name}': transient peak {s['transient_peak'] * scale:.4g} {unit}, "
              f"residual peak {s['residual_peak'] * scale:.3g} {unit} "
              f"(re-simulated, {out['residual_window_s']:g} s after the move)")
    if out.get("perturbation"):
        pert = ", ".join(f"{k} x {v:g}" for k, v in out["perturbation"].items())
        print(f"  residual with {pert}: {out['residual_sway_perturbed'] * scale:.4g} {unit}")
    for name, at in out.get("residual_sway_at", {}).items():
        print(f"  residual with {name} x 0.8: {at['0.8'] * scale:.4g} {unit}, x 1.2: "
              f"{at['1.2'] * scale:.4g} {unit}")
    if "evaluation" in out:
        ev = out["evaluation"]
        opts = ", ".join(f"{k} {v}" for k, v in ev["model_options"].items())
        line = (f"  on the evaluation model ({opts}): residual peak "
                f"{ev['residual_sway'] * scale:.4g} {unit}")
        if ev.get("residual_sway_perturbed") is not None:
            line += f", {ev['residual_sway_perturbed'] * scale:.4g} {unit} with {pert}"
        print(line)
    if "range" in out:
        rg = out["range"]
        print(f"  worst residual over the range {rg['worst_residual'] * scale:.4g} {unit} "
              f"(tolerance {rg['residual_tolerance'] * scale:g} {unit}; "
              f"{rg['grid_points']} grid points, linearised with the nonlinear "
              f"remainder), {len(rg['samples'])} plants in the QP, "
              f"{sum(r['qp_solves'] for r in rg['rounds'])} QP solves in "
              f"{len(rg['rounds'])} round{'' if len(rg['rounds']) == 1 else 's'}")
    if out["redundant"]:
        print(f"  redundant: {', '.join(out['redundant'])} (end conditions implied by "
              f"{', '.join(out['robust_planned']) or 'the rest-to-rest ones'})")
    if "whole_move" in out:
        wm = out["whole_move"]
        since = (f"{out['switch_time_s']:g} s into the plan it re-plans"
                 if wm["start"] == "plan" else "a measured state")
        pert = ", ".join(f"{k} {v * scale:.4g} {unit}" for k, v in wm["perturbed"].items())
        print(f"  the whole move (from {since}; {wm['duration_s']:g} s), re-simulated: "
              f"the figures above" + (f"; residual with {pert}" if pert else ""))
    if out["robust"] and out["sensitivity_norm_tf"] is not None:
        print(f"  |S(tf)| = {out['sensitivity_norm_tf']:.3g} "
              f"({out['sensitivity_ratio_tf']:.2g} of max |S|)")


def cmd_compare(args) -> int:
    from .hoist_command import check_compare_flags, compare_hoist
    if args.case == "hoist":
        return compare_hoist(args, _json_safe)
    if args.tradeoff:
        from .tradeoff_command import compare_tradeoff
        return compare_tradeoff(args, _json_safe)
    check_compare_flags(args)
    if args.range or args.residual_tol is not None:
        from .range_command import compare_range
        return compare_range(args)
    if args.out:
        require("matplotlib", "compare --out (its figures)")
    from .shortest_command import check_shortest_comparison, shortest_comparison_of
    check_shortest_comparison(args)
    from ..studies.compare import Comparison
    cmp = Comparison(args.case, points=args.points).run()
    rows = cmp.rows()
    shortest = shortest_comparison_of(args)
    if args.out:
        from pathlib import Path
        from ..studies.plots import comparison_figures
        out = Path(args.out)
        out.mkdir(parents=True, exist_ok=True)
        (out / f"{args.case}_tables.md").write_text(cmp.markdown() + shortest[1])
        (out / f"{args.case}_rows.json").write_text(json.dumps(_json_safe(
            {"rows": rows, **shortest[0]}), indent=2))
        figures = comparison_figures(cmp, out)
    if args.json:
        print(json.dumps(_json_safe({"rows": rows, **shortest[0]}), indent=2))
    else:
        print(cmp.markdown() + shortest[1])
        if args.out:
            print(f"wrote {args.out}/{args.case}_tables.md, {args.case}_rows.json and "
                  f"{len(figures)} figures")
    return 0


def cmd_sweep(args) -> int:
    if args.out:
        require("matplotlib", "sweep --out (its figure)")
    from ..studies.sweeps import run_sweep, write_outputs
    from .range_command import sweep_range
    res = run_sweep(args.case, args.profile, grid=args.grid or (),
                    montecarlo=args.monte_carlo or 0, spread=args.spread or (),
                    sway=args.sway, seed=args.seed, workers=args.workers, dt=args.dt,
                    progress=not args.quiet, ranged=sweep_range(args))
    files = write_outputs(res, args.out) if args.out else []
    scale, unit = (1e3, "mm") if res.unit == "m" else (1.0, res.unit)
    for key in ("transient_peak", "residual_peak"):
        v = res.values[key] * scale
        print(f"{res.profile}, {key.replace('_', ' ')} '{res.sway}' [{unit}]: "
              f"min {v.min():.4g}, median {np.median(v):.4g}, p95 {np.percentile(v, 95):.4g}, "
              f"max {v.max():.4g}")
    print(f"{len(res.samples)} samples in {res.elapsed_s:.1f} s on {res.workers} workers"
          + (f"; wrote {', '.join(files)}" if files else ""))
    return 0


def _add_replan_arguments(p):
    p.add_argument("--save", metavar="FILE.json", help="write the plan to a plan file "
                   "(a later --from re-plans from it)")
    p.add_argument("--from", dest="from_file", metavar="FILE.json", help="re-plan from "
                   "the state of the plan in FILE (--save) at --at T_S; parameters "
                   "default to the file's")
    p.add_argument("--at", type=float, metavar="T_S", help="with --from: the time in that "
                   "plan (s after its start) the re-plan takes over")
    p.add_argument("--start-state", metavar="NAME=VALUE,...", help="plan from a measured "
                   "state: every state of the plant by name (not with --from)")


def _add_plan_parser(sub):
    """The ``plan`` command's flags."""
    p = sub.add_parser("plan", help="plan a move and verify it by re-simulation")
    p.add_argument("scenario", help="built-in scenario (crane, beam, joint) or a YAML path")
    p.add_argument("--robust", nargs="*", action="extend", metavar="NAME",
                   help="uncertain parameters (default: the scenario's; repeated flags "
                   "accumulate: --robust L1 --robust L2 is --robust L1 L2)")
    p.add_argument("--nominal", action="store_true", help="plan without robustness")
    p.add_argument("--beta", type=float, help="weight of the sway term")
    p.add_argument("--gamma", type=float, help="scale inside the exponential")
    p.add_argument("--u-max", type=float, nargs="+", metavar="U", help="bound on |v| (> 0; "
                   "leave out for none); one per input for a plant with several (the hoist: "
                   "cart, cable), or one for all")
    p.add_argument("--speed-max", type=float, metavar="V", help="bound on the actuated "
                   "speed |x'| (m/s or rad/s, > 0; leave out for none); with --shortest "
                   "the search keeps both bounds")
    p.add_argument("--tf", type=float, help="duration of the move, s")
    p.add_argument("--shortest", action="store_true", help="the shortest duration (to 1 "
                   "ms) with a plan within --u-max; duration_s is the one found")
    p.add_argument("--robust-range", action="append", metavar="NAME=REL",
                   help="plan so that the residual sway stays below --residual-tol for "
                   "every value of NAME in nominal x (1 +- REL), at the least effort "
                   "(repeatable: every combination)")
    p.add_argument("--residual-tol", type=float, metavar="TOL", help="the residual "
                   "tolerance of --robust-range, in the sway's unit (m, rad)")
    p.add_argument("--start", type=float, nargs="+", metavar="X0", help="start position "
                   "of the actuated coordinate; one per actuated joint (the hoist: cart "
                   "position and cable length)")
    p.add_argument("--goal", type=float, nargs="+", metavar="X1", help="goal position of "
                   "the actuated coordinate; one per actuated joint")
    p.add_argument("--input-weights", type=float, nargs="+", metavar="W", help="with "
                   "several inputs, the effort weights of the inputs after the first (the "
                   "hoist's w_h in 1/2 (v^2 + w_h v_h^2); default: the scenario's)")
    p.add_argument("--set", action="append", metavar="NAME=VALUE",
                   help="override a plant parameter (repeatable)")
    p.add_argument("--smooth", action="store_true", help="reference starting and ending at zero")
    p.add_argument("--cost-form", choices=("squared", "paper"), help="sway term "
                   "beta*exp(gamma*s^2) (squared, default) or beta*exp((gamma*s)^2) (paper)")
    p.add_argument("--json", action="store_true", help="print one JSON object")
    p.add_argument("--out", metavar="FILE.csv", help="write the sampled profile")
    p.add_argument("--dt", type=float, default=0.001, help="sample period of --out, s")
    _add_replan_arguments(p)
    p.set_defaults(func=cmd_plan)


def build_parser() -> argparse.ArgumentParser:
    ap = argparse.ArgumentParser(prog="robust-traj", description="Robust rest-to-rest "
                                 "motion planning for underactuated machines.")
    sub = ap.add_subparsers(dest="command", required=True)
    _add_plan_parser(sub)

    c = sub.add_parser("compare", help="the papers' comparisons: shapers vs TPBVP, tables "
                       "and figures")
    c.add_argument("case", choices=("crane", "crane-paper", "beam", "beam-paper", "joint",
                                    "hoist"),
                   help="crane-paper: TPBVP rows smooth with a fitted jerk weight; "
                        "beam-paper: the beam with the paper's reduced forcing, on one "
                        "element (docs/reproduction.md); hoist: ZVD strategies against "
                        "the robust plan while hoisting (docs/cli.md)")
    c.add_argument("--out", metavar="DIR", help="write tables (markdown, JSON) and PNG figures")
    c.add_argument("--json", action="store_true", help='print {"rows": [...]}')
    c.add_argument("--points", type=int, help="points of the sensitivity curves")
    c.add_argument("--shortest", type=float, metavar="U", help="also the shortest robust "
                   "move and the shortest ZV, ZVD and EI shaped poly5 moves under |v| <= U")
    c.add_argument("--speed-max", type=float, metavar="V", help="with --shortest: under "
                   "the speed bound |x'| <= V too")
    c.add_argument("--u-max", type=float, nargs="+", metavar="U", help="hoist: the "
                   "bounds on the cart's and the cable's acceleration references (m/s^2; "
                   "one for both; default 0.5 0.3); --tradeoff: the bound |v| <= U")
    c.add_argument("--tradeoff", action="store_true", help="instead (crane, with --u-max "
                   "U): the shortest move per frequency band (+-10, 20, 35, 50 %% of the "
                   "first mode) of ZV, ZVD, EI, EI2, EI3 and the range plan "
                   "(docs/tradeoff.md); --points: plants per band (default 41)")
    c.add_argument("--range", action="append", metavar="NAME=REL", help="instead: the "
                   "range plan beside the first-order robust plan, EI and ZVD over NAME x "
                   "(1 +- REL) (crane, beam; with --residual-tol)")
    c.add_argument("--residual-tol", type=float, metavar="TOL", help="the range plan's "
                   "residual tolerance (sway's unit)")
    c.set_defaults(func=cmd_compare)

    w = sub.add_parser("sweep", help="sensitivity curves / Monte Carlo of one profile")
    w.add_argument("case", choices=("crane", "beam", "joint"))
    w.add_argument("--profile", help="a row label of `compare` (default: the last one)")
    w.add_argument("--grid", action="append", metavar="NAME=LO:HI:N",
                   help="sweep a parameter (repeatable: the full grid)")
    w.add_argument("--monte-carlo", type=int, metavar="N", help="N random samples")
    w.add_argument("--spread", action="append", metavar="NAME=REL",
                   help="uniform +-REL around nominal (default: every parameter but tau, "
                   "g at 0.1)")
    w.add_argument("--sway", help="sway measure (crane default: paper)")
    w.add_argument("--seed", type=int, default=0)
    w.add_argument("--workers", type=int, help="processes (default: all cores)")
    w.add_argument("--dt", type=float, default=1e-3, help="output sample period, s")
    w.add_argument("--out", metavar="DIR", help="write CSV and PNG")
    w.add_argument("--quiet", action="store_true", help="no progress bar")
    w.add_argument("--range", action="append", metavar="NAME=REL", help="sweep the range "
                   "plan of NAME x (1 +- REL) instead of a profile (with --residual-tol)")
    w.add_argument("--residual-tol", type=float, metavar="TOL", help="the range plan's "
                   "residual tolerance (sway's unit)")
    w.set_defaults(func=cmd_sweep)
    add_analyze_bag_parser(sub)
    add_identify_parser(sub, _json_safe, _parse_set)
    return ap


def cmd_analyze_bag(args) -> int:
    from ..bags.analysis import analyze_bag
    from ..bags.report import format_report

    result = analyze_bag(args.bag, topics=args.topics, sway=args.sway, settle=args.settle,
                         window=args.window, motion_tol=args.motion_tol, hold=args.hold,
                         plot=args.plot)
    print(json.dumps(_json_safe(result), indent=2) if args.json else format_report(result))
    if result["skipped_messages"]:
        print(f"robust-traj: warning: skipped {result['skipped_messages']} bad message(s)",
              file=sys.stderr)
    return 0


def add_analyze_bag_parser(sub):
    p = sub.add_parser("analyze-bag", help="per-move sway figures of a recorded ROS 2 bag")
    p.add_argument("bag", help="bag directory (metadata.yaml) or .mcap / .db3 file")
    p.add_argument("--json", action="store_true", help='print {"moves": [...], ...}')
    p.add_argument("--plot", metavar="FILE.png", help="draw sway against time, moves marked")
    p.add_argument("--topics", nargs="+", metavar="TOPIC",
                   help="use only these topics (default: found by message type)")
    p.add_argument("--sway", metavar="NAME", help="sway measure (default: the plan's)")
    p.add_argument("--settle", type=float, help="settling threshold in the sway's unit "
                   "(default 0.001: 1 mm, 1 mrad)")
    p.add_argument("--window", type=float, help="residual window, s (default: the "
                   "summary's or plan's, else 3)")
    p.add_argument("--motion-tol", type=float, default=1e-5, help="actuated-coordinate "
                   "change that counts as motion (moves found without MoveSummary)")
    p.add_argument("--hold", type=float, default=0.5, help="s at rest that end a motion")
    p.set_defaults(func=cmd_analyze_bag)


def main(argv=None) -> int:
    args = build_parser().parse_args(argv)
    try:
        return args.func(args)
    except InputError as exc:
        if getattr(args, "json", False):
            status = INFEASIBLE if isinstance(exc, InfeasibleError) else INVALID_REQUEST
            print(json.dumps({"success": False, "status": status, "message": str(exc),
                              "field": exc.field}))
        print(f"robust-traj: error: {exc}", file=sys.stderr)
        return 2
    except MissingDependencyError as exc:
        print(f"robust-traj: error: {exc}", file=sys.stderr)
        return 2
    except RobustTrajError as exc:
        print(f"robust-traj: error: {exc}", file=sys.stderr)
        return 1


if __name__ == "__main__":
    sys.exit(main())
