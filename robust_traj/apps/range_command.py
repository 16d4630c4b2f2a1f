"""``robust-traj plan --robust-range NAME=REL ... --residual-tol TOL``: the command's part
of the range plan (``verified.range_planner``), and ``compare --range``'s."""
from __future__ import annotations

from ..errors import InputError


def parse_range(items, flag="--robust-range") -> dict:
    """``NAME=REL`` items of ``flag`` -> {name: rel}."""
    out = {}
    for item in items or ():
        name, sep, rel = item.partition("=")
        if not sep or not name.strip():
            raise InputError(flag, f"expected NAME=REL, got {item!r}")
        if name.strip() in out:
            raise InputError(flag, f"{name.strip()} given twice")
        try:
            out[name.strip()] = float(rel)
        except ValueError:
            raise InputError(flag, f"{name.strip()}: REL must be a number, "
                             f"got {rel!r}") from None
    return out


def range_plan(sc, plant, params, args, kw):
    """``plan --robust-range NAME=REL ... --residual-tol TOL [--u-max U] [--speed-max V]
    [--shortest]`` (``verified.range_planner``, ``verified.range_shortest``): (the range
    plan, the shortest search or None).  A failed search gives a failed RangePlan with
    the search's status and message at its longest refused duration."""
    from ..verified.range_planner import RangePlan, check_range, plan_over_range
    from ..verified.range_shortest import shortest_over_range
    from .shortest_command import check_shortest_flags

    if not args.robust_range:
        raise InputError("--residual-tol", "goes with --robust-range NAME=REL")
    ranges = parse_range(args.robust_range)
    if args.residual_tol is None:
        raise InputError("--residual-tol", "--robust-range needs the tolerance of the "
                         "residual sway (--residual-tol TOL, in the sway's unit)")
    for flag, given in (("--nominal", args.nominal),
                        ("--robust", args.robust is not None), ("--smooth", args.smooth),
                        ("--beta", args.beta is not None),
                        ("--cost-form", args.cost_form is not None)):
        if given:
            raise InputError(flag, "does not apply to --robust-range (a least-effort plan "
                             "with the residual bounded over the range)")
    common = dict(start=kw["start"], goal=kw["goal"], window=sc.residual_window,
                  u_max=kw["u_max"], speed_max=kw.get("speed_max"))
    try:
        if args.shortest:
            check_shortest_flags(args, kw)
            if kw.get("start_state") is not None:
                raise InputError("--shortest", "the shortest range plan is planned from "
                                 "rest: leave out the re-plan's flags")
            search = shortest_over_range(plant, params, ranges, args.residual_tol,
                                         **common)
            if search.range_plan is not None:
                return search.range_plan, search
            names, rels, tol = check_range(plant, ranges, args.residual_tol)
            failed = RangePlan(False, search.message, None, names, rels, tol,
                               plant.cost_sway, plant.sways[plant.cost_sway].unit,
                               search.refused, status=search.status)
            return failed, search
        return plan_over_range(plant, params, ranges, args.residual_tol,
                               duration=args.tf if args.tf is not None
                               else sc.duration_for(tuple(ranges)),
                               start_state=kw.get("start_state"), **common), None
    except InputError as exc:  # the library's names as the command's flags
        flag = {"residual_tolerance": "--residual-tol", "u_max": "--u-max",
                "duration": "--tf", "speed_max": "--speed-max"}.get(exc.field, exc.field)
        if flag.startswith("robust_range"):
            flag = "--robust-range"
        raise type(exc)(flag, exc.message) from None  # InfeasibleError stays one


def compare_range(args) -> int:
    """``compare CASE --range NAME=REL ... --residual-tol TOL [--points N] [--out DIR]
    [--json]``: the range plan beside the first-order robust plan and the EI and ZVD
    shapers (``studies.range_study``), instead of the papers' comparison."""
    import json

    from ..errors import require
    from ..studies.range_study import range_comparison, range_markdown, write_range_outputs

    ranges, tolerance = range_flags(args)
    if args.shortest is not None:
        raise InputError("--shortest", "compare --range and --shortest are separate runs")
    if args.out:
        require("matplotlib", "compare --out (its figures)")
    try:
        result = range_comparison(args.case, ranges, tolerance,
                                  points=args.points or 41)
    except InputError as exc:
        flag = {"residual_tolerance": "--residual-tol"}.get(exc.field, exc.field)
        raise InputError("--range" if flag.startswith("robust_range") else flag,
                         exc.message) from None
    files = write_range_outputs(result, args.out) if args.out else []
    if args.json:
        print(json.dumps(result, indent=2))
    else:
        print(range_markdown(result))
        if files:
            print(f"wrote {', '.join(files)}")
    return 0


def range_flags(args):
    """``(ranges, tolerance)`` of ``--range NAME=REL ... --residual-tol TOL`` (compare,
    sweep), checked: each needs the other."""
    if not args.range:
        raise InputError("--residual-tol", "goes with --range NAME=REL")
    ranges = parse_range(args.range, "--range")
    if args.residual_tol is None:
        raise InputError("--residual-tol", "--range needs the residual tolerance "
                         "(--residual-tol TOL, in the sway's unit)")
    return ranges, args.residual_tol


def sweep_range(args):
    """``range_flags`` of ``sweep``, None without ``--range`` and ``--residual-tol``."""
    if not args.range and args.residual_tol is None:
        return None
    return range_flags(args)
