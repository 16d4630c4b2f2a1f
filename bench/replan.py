#!/usr/bin/env python3
"""Benchmark: a re-plan from a running plan's state against a rest-to-rest plan of the
same duration, for the crane (robust to L1), the beam (m_p) and the joint (k).

Each plant's scenario move is planned once (the running plan).  At 40 % of it the goal
moves half as far again, to be reached in the scenario's duration.  In one process, so
that the figures are ratios on the same (shared) machine, interleaved, median of REPEATS
after one untimed call of each (the problem structures built and compiled beforehand):

- ``rest cold``: ``Planner.plan`` from rest at the switch's position to the new goal, from
  the default guess;
- ``replan cold``: ``StartState.from_plan`` at the switch time plus ``Planner.plan`` from
  that state, from the moving guess (``guesses.moving_guess``);
- ``rest warm`` / ``replan warm``: the same with ``warm_start`` = the plan of a
  neighbouring request solved before, the one from a switch 10 ms earlier (an operator
  moving the goal again): for the rest-to-rest plan, from rest where the running plan
  was then; for the re-plan, from its state then.

The target (issue 20): replan / rest <= 2, cold and warm.

Run from the repository root:  .venv/bin/python bench/replan.py [--repeats N] [--json]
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
from robust_traj.planning.start_state import StartState  # noqa: E402

REPEATS = 7
TARGET = 2.0


def timed(fn):
    t0 = time.perf_counter()
    out = fn()
    return time.perf_counter() - t0, out


def case(planner, name, repeats):
    sc = load_scenario(name)
    plant = sc.plant()
    tf = sc.duration_for(sc.robust)
    first = planner.plan(plant, sc.parameters, start=sc.start, goal=sc.goal, duration=tf,
                         robust=sc.robust)
    first.require()
    t_s, goal = 0.4 * tf, sc.goal + 0.5 * (sc.goal - sc.start)
    kw = dict(goal=goal, duration=tf, robust=sc.robust)

    def rest(at=t_s, warm=None):
        position = StartState.from_plan(plant, first, at).position
        return planner.plan(plant, sc.parameters, start=position, warm_start=warm, **kw)

    def replan(at=t_s, warm=None):
        st = StartState.from_plan(plant, first, at)
        return planner.plan(plant, sc.parameters, start_state=st, warm_start=warm, **kw)

    rest0, replan0 = rest(), replan()  # untimed: the structures built, caches warm
    previous, previous_rest = replan(t_s - 0.01), rest(t_s - 0.01)
    for plan in (rest0, replan0, previous, previous_rest):
        plan.require()
    times = {"rest cold": [], "replan cold": [], "rest warm": [], "replan warm": []}
    for _ in range(repeats):
        for key, fn in (("rest cold", rest), ("replan cold", replan),
                        ("rest warm", lambda: rest(warm=previous_rest)),
                        ("replan warm", lambda: replan(warm=previous))):
            dt, plan = timed(fn)
            plan.require()
            times[key].append(dt)
    med = {k: statistics.median(v) for k, v in times.items()}
    return {"plant": name, "robust": list(sc.robust), "switch_s": t_s, "goal": goal,
            "duration_s": tf, "nodes_rest": rest0.mesh_nodes,
            "nodes_replan": replan0.mesh_nodes,
            **{k.replace(" ", "_") + "_ms": 1e3 * v for k, v in med.items()},
            "ratio_cold": med["replan cold"] / med["rest cold"],
            "ratio_warm": med["replan warm"] / med["rest warm"]}


def main():
    ap = argparse.ArgumentParser(description=__doc__.splitlines()[0])
    ap.add_argument("--repeats", type=int, default=REPEATS)
    ap.add_argument("--json", action="store_true")
    ap.add_argument("--plants", nargs="*", default=["crane", "beam", "joint"])
    args = ap.parse_args()
    planner = Planner(background=False)
    rows = [case(planner, name, args.repeats) for name in args.plants]
    if args.json:
        print(json.dumps(rows, indent=2))
    else:
        print(f"{'plant':6} {'rest cold':>10} {'replan cold':>12} {'ratio':>6} "
              f"{'rest warm':>10} {'replan warm':>12} {'ratio':>6}  (ms, median of "
              f"{args.repeats})")
        for r in rows:
            print(f"{r['plant']:6} {r['rest_cold_ms']:10.2f} {r['replan_cold_ms']:12.2f} "
                  f"{r['ratio_cold']:6.2f} {r['rest_warm_ms']:10.2f} "
                  f"{r['replan_warm_ms']:12.2f} {r['ratio_warm']:6.2f}")
    worst = max(max(r["ratio_cold"], r["ratio_warm"]) for r in rows)
    print(f"worst_replan_ratio: {worst:.3f} (target <= {TARGET:g})")


if __name__ == "__main__":
    main()
