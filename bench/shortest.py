#!/usr/bin/env python3
"""Benchmark: the shortest robust move (planning/shortest_move.py) of the crane, 0 -> 0.3 m
robust to L1 under |v| <= U_MAX.

In one process, so that the figures are ratios on the same (shared) machine:

1. the problem structures (unbounded and bounded, robust to L1) built and compiled
   beforehand, untimed (a cold cache compiles them once);
2. ``single``: one bounded robust plan, cold (default guess), at 1.1 times the estimated
   shortest duration, where the bound binds (``Planner.plan`` as a user calls it: the
   bound estimate, the unbounded plan, the bounded one; median of REPEATS);
3. ``search``: ``shortest_plan`` to 1 ms (REPEATS runs on a fresh Planner each, problems
   kept: nothing warm from the runs before but the compiled code), median wall time, its
   plans and estimates counted and the duration found, the time split into the
   estimates, the trial plans and the plans at the caller's tolerance; the single plans
   and the searches interleaved;
4. the ratio search / single.

5. with ``--speed-max V``: the same search under the speed bound |x'| <= V too
   (median of REPEATS, fresh planners), beside the search under |v| alone.

Run from the repository root:  .venv/bin/python bench/shortest.py [--u-max U] [--json]
                               [--repeats N] [--others] [--speed-max V]
"""
from __future__ import annotations

import argparse
import json
import statistics
import sys
import time
from pathlib import Path

sys.path.insert(0, str(Path(__file__).resolve().parent.parent))  # run from a fresh clone

from robust_traj.models.scenarios import load_scenario  # noqa: E402
from robust_traj.planning.planner import Planner  # noqa: E402
from robust_traj.planning.shortest_move import TRIAL_TOL, shortest_plan  # noqa: E402

REPEATS = 3


def main(argv=None) -> int:
    ap = argparse.ArgumentParser(description=__doc__.splitlines()[0])
    ap.add_argument("--u-max", type=float, default=0.5)
    ap.add_argument("--repeats", type=int, default=REPEATS)
    ap.add_argument("--json", action="store_true")
    ap.add_argument("--others", action="store_true",
                    help="also the nominal crane, the joint and the beam (OTHERS)")
    ap.add_argument("--speed-max", type=float, help="also the search under |x'| <= V")
    args = ap.parse_args(argv)
    sc = load_scenario("crane")
    plant, params, robust = sc.plant(), dict(sc.parameters), ("L1",)
    move = dict(start=sc.start, goal=sc.goal, robust=robust)

    base = Planner(background=False)
    t0 = time.perf_counter()
    ends = base.end_conditions(plant, robust, plant.parameter_vector(params), sc.start,
                               sc.goal)
    for bounded in (False, True):
        base.problem(plant, ends.planned, bounded, False, sc.cost_form, None)
    if args.speed_max is not None:
        base.problem(plant, ends.planned, True, False, sc.cost_form, None, True)
    build = time.perf_counter() - t0

    def fresh():
        planner = Planner(background=False)
        planner._problems = base._problems  # compiled problems, no warm plans
        return planner

    def search_once(**kw):
        planner = fresh()
        t0 = time.perf_counter()
        found = shortest_plan(planner, plant, params, u_max=args.u_max, **move, **kw)
        return time.perf_counter() - t0, found

    def single_once():
        planner = fresh()
        t0 = time.perf_counter()
        plan = planner.plan(plant, params, duration=T_single, u_max=args.u_max, **move)
        assert plan.success and plan.diagnostics.bound_active, plan.message
        return time.perf_counter() - t0

    # interleaved, so that a change of the machine's load hits both alike
    searches = [search_once()]
    T_single = round(1.1 * searches[0][1].estimate, 3)
    singles = []
    for k in range(args.repeats):
        singles.append(single_once())
        if k:
            searches.append(search_once())
    single = statistics.median(singles)
    search = statistics.median(s for s, _ in searches)
    found = searches[0][1]
    out = dict(u_max=args.u_max, build_s=build, single_plan_s=single,
               single_duration_s=T_single, search_s=search,
               durations_found_s=[f.duration for _, f in searches],
               estimate_s=found.estimate, refused_s=found.refused,
               evaluations=[f.evaluations for _, f in searches],
               estimates=[f.estimates for _, f in searches],
               failed_plans_s=[round(sum(t[4] for t in f.trials if not t[1]), 3)
                               for _, f in searches],
               estimate_time_s=[round(f.estimate_time_s, 3) for _, f in searches],
               trial_plans_s=[round(sum(t[4] for t in f.trials if t[5] > 1e-6), 3)
                              for _, f in searches],
               full_tol_plans_s=[round(sum(t[4] for t in f.trials if t[5] <= 1e-6), 3)
                                 for _, f in searches],
               trials=[[(t[0], t[1], round(t[4], 3), t[5]) for t in f.trials]
                       for _, f in searches],
               ratio_search_to_single=search / single)
    if args.speed_max is not None:
        speed = [search_once(speed_max=args.speed_max) for _ in range(args.repeats)]
        out.update(speed_max=args.speed_max,
                   speed_search_s=statistics.median(t for t, _ in speed),
                   speed_durations_found_s=[f.duration for _, f in speed],
                   speed_evaluations=[f.evaluations for _, f in speed],
                   speed_estimate_s=speed[0][1].estimate)
    if args.json:
        print(json.dumps(out, indent=2))
        return 0
    print_report(args, out)
    return 0


def print_report(args, out):
    """The text report of ``main``'s figures ``out``."""
    build, T_single, single = out["build_s"], out["single_duration_s"], out["single_plan_s"]
    search, estimate = out["search_s"], out["estimate_s"]
    print(f"crane 0 -> 0.3 m robust to L1, |v| <= {args.u_max:g} m/s^2 "
          f"(problems built in {build:.2f} s, untimed)")
    print(f"  single bounded plan at {T_single:g} s: {single * 1e3:.0f} ms (median of "
          f"{args.repeats})")
    print(f"  search: {search:.2f} s (median of {args.repeats}); found "
          f"{out['durations_found_s']} s, estimate {estimate:g} s; plans "
          f"{out['evaluations']}, estimates {out['estimates']}; time in failed plans "
          f"{out['failed_plans_s']} s")
    print(f"  of which: estimates {out['estimate_time_s']} s, trial plans (tol "
          f"{TRIAL_TOL:g}) {out['trial_plans_s']} s, plans at tol 1e-6 "
          f"{out['full_tol_plans_s']} s")
    for k, trials in enumerate(out["trials"]):
        print(f"  search {k + 1}: " + ", ".join(
            f"{T:g}{'' if ok else ' refused'}{' (1e-6)' if tol <= 1e-6 else ''} {w:.2f}s"
            for T, ok, w, tol in trials))
    if args.speed_max is not None:
        print(f"  search under |x'| <= {args.speed_max:g} m/s too: "
              f"{out['speed_search_s']:.2f} s (median of {args.repeats}); "
              f"found {out['speed_durations_found_s']} s, "
              f"estimate {out['speed_estimate_s']:g} s; plans {out['speed_evaluations']}")
    if args.others:
        for line in others(args.repeats):
            print(line)
    print(f"ratio_search_to_single: {out['ratio_search_to_single']:.1f}")


OTHERS = (("crane", (), 0.5), ("joint", ("k",), 3.0), ("beam", ("m_p",), 3.0))


def others(repeats):
    """One line per further case of OTHERS: the search and a cold bounded plan at 1.1
    times its estimate (medians of ``repeats``, interleaved, fresh planners)."""
    for case, robust, u_max in OTHERS:
        sc = load_scenario(case)
        plant, params = sc.plant(), dict(sc.parameters)
        move = dict(start=sc.start, goal=sc.goal, robust=robust)
        base = Planner(background=False)
        ends = base.end_conditions(plant, robust, plant.parameter_vector(params),
                                   sc.start, sc.goal)
        for bounded in (False, True):
            base.problem(plant, ends.planned, bounded, False, sc.cost_form, None)
        searches, singles = [], []
        for _ in range(repeats):
            planner = Planner(background=False)
            planner._problems = base._problems
            t0 = time.perf_counter()
            found = shortest_plan(planner, plant, params, u_max=u_max, **move)
            searches.append((time.perf_counter() - t0, found))
            planner = Planner(background=False)
            planner._problems = base._problems
            t0 = time.perf_counter()
            plan = planner.plan(plant, params, duration=round(1.1 * found.estimate, 3),
                                u_max=u_max, **move)
            singles.append(time.perf_counter() - t0)
            assert plan.success, plan.message
        search = statistics.median(s for s, _ in searches)
        single = statistics.median(singles)
        f = searches[0][1]
        by = "the estimate" if f.refused < f.estimate else "a plan"
        what = f"robust to {', '.join(robust)}" if robust else "nominal"
        yield (f"  {case} {what}, |v| <= {u_max:g} {plant.input_unit}: "
               f"{[g.duration for _, g in searches]} s (estimate {f.estimate:g} s, "
               f"{f.refused:g} s refused by {by}); plans {f.evaluations}, estimates "
               f"{f.estimates}; search {search:.2f} s, single plan {single * 1e3:.0f} ms, "
               f"ratio {search / single:.1f}")


if __name__ == "__main__":
    sys.exit(main())
