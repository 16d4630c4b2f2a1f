#!/usr/bin/env python3
"""Benchmark: the range plan against the first-order robust plan of the same move (issue
22, section 1), on the crane, 0 -> 0.3 m in 3 s, residual tolerance 1 mm over

- L1 +-20 % (41 grid plants), target: range / robust <= 10;
- L1 and L2 +-20 % (9 x 9 grid plants), target <= 30.

In one process, interleaved so that both see the same load, median of REPEATS after one
untimed call of each (the compiled functions built and loaded beforehand, as in
``bench/planner.py``):

- ``robust``: ``Planner.plan(..., robust=("L1",))`` from the default guess (cold);
- ``range``: ``plan_over_range`` (cold: nothing kept from an earlier call but the
  compiled functions).

Then, outside the timings, what the plan is worth:

- the effort against an independent solve of the same problem (one parameter): IPOPT on
  the nonlinear plants (``planning.ensemble.solve_ensemble``, Hermite-Simpson
  collocation, a quadratic reference per interval) at the plants the plan holds at its
  tolerance (the grid's within 3 % of it, the planning model, the points between the
  grid's the QP took), each within the same (1 - MARGIN) tol; and the figure of the
  earlier IPOPT range planner, 0.030258;
- the worst residual on a dense grid re-simulated through the nonlinear model
  (compiled DOP853, ``range_planner.grid_residuals``): 161 values of L1, 21 x 21 of (L1,
  L2), none of them the planner's;
- the effort on a finer mesh of the reference (``MESH_INTERVALS`` 400 against 40);
- the shortest range plan within |v| <= 0.5 m/s^2 (L1 +-20 %): its duration and search
  time.

Run from the repository root:  .venv/bin/python bench/range.py [--repeats N] [--json]
The last lines printed are ``ratio_1_parameters: X`` and ``ratio_2_parameters: Y``.
"""
from __future__ import annotations

import argparse
import json
import statistics
import sys
import time
from pathlib import Path

sys.path.insert(0, str(Path(__file__).resolve().parent.parent))  # run from a fresh clone

import numpy as np  # noqa: E402

from robust_traj.models.scenarios import load_scenario  # noqa: E402
from robust_traj.planning.ensemble import solve_ensemble  # noqa: E402
from robust_traj.planning.planner import Planner  # noqa: E402
import robust_traj.verified.range_planner as rp  # noqa: E402
import robust_traj.verified.range_problem as rpb  # noqa: E402
from robust_traj.verified.range_shortest import shortest_over_range  # noqa: E402

REPEATS = 7
TOL = 1e-3
IPOPT_EFFORT_L1 = 0.030258  # the IPOPT range planner's (docs/cli.md, before issue 22)
CASES = [("L1 +-20 %", {"L1": 0.2}, 10.0, 161),
         ("L1, L2 +-20 %", {"L1": 0.2, "L2": 0.2}, 30.0, 21)]


def timed(fn):
    t0 = time.perf_counter()
    out = fn()
    return time.perf_counter() - t0, out


def dense_grid(rels, points):
    axes = [np.linspace(1 - r, 1 + r, points) for r in rels]
    grid = np.array(np.meshgrid(*axes, indexing="ij")).reshape(len(rels), -1).T
    return grid


def case(planner, sc, label, ranges, target, dense, repeats):
    plant = sc.plant()
    move = dict(start=sc.start, goal=sc.goal, duration=sc.duration)

    def robust():
        return planner.plan(plant, sc.parameters, robust=("L1",), **move)

    def ranged():
        return rp.plan_over_range(plant, sc.parameters, ranges, TOL,
                                  window=sc.residual_window, **move)

    robust().require()
    first = ranged()
    assert first.success, first.message
    t_robust, t_range = [], []
    for _ in range(repeats):
        t_robust.append(timed(robust)[0])
        dt, out = timed(ranged)
        t_range.append(dt)
    ratio = statistics.median(t_range) / statistics.median(t_robust)
    # the effort against IPOPT (one parameter: on more, dozens of stacked plants) on the
    # plants the plan holds at its tolerance: the grid's within 3 % of it, the planning
    # model, and the points between the grid's that the QP took
    names = tuple(ranges)
    ens, t_ip, P = None, 0.0, np.zeros((0, 0))
    if len(names) == 1:
        near = first.grid[first.residuals >= 0.97 * TOL]
        extra = first.samples[len(first.grid) + (0 if np.any(np.all(first.grid == 1.0,
                                                                      axis=1)) else 1):]
        held = np.vstack([np.ones((1, 1)), near, extra])
        P = rp._values(plant, sc.parameters, names, held)
        t_ip, ens = timed(lambda: solve_ensemble(
            plant, P, np.full(len(P), (1 - rp.MARGIN) * TOL), exact=False,
            window=sc.residual_window, time_limit=600.0, **move))
    # the dense grid, re-simulated
    grid = dense_grid([ranges[n] for n in names], dense)
    t_sim, res = timed(lambda: rp.grid_residuals(plant, first.plan, sc.parameters, names,
                                                 grid, sc.residual_window,
                                                 plant.cost_sway, dt=rp.GRID_DT))
    # the mesh
    saved = rpb.MESH_INTERVALS
    rpb.MESH_INTERVALS = 400
    try:
        fine = ranged()
    finally:
        rpb.MESH_INTERVALS = saved
    return {"case": label, "robust_ms": 1e3 * statistics.median(t_robust),
            "range_ms": 1e3 * statistics.median(t_range), "ratio": ratio,
            "target": target, "effort": first.effort,
            "effort_ipopt": ens.plan.effort if ens and ens.plan.success else None,
            "ipopt_plants": len(P), "ipopt_s": t_ip,
            "ipopt_status": ens.status if ens else "not run",
            "effort_400_intervals": fine.effort, "worst_planner": first.worst,
            "dense_points": len(grid), "dense_worst": float(res.max()),
            "dense_worst_at": grid[int(np.argmax(res))].tolist(), "dense_s": t_sim,
            "qp_solves": sum(r["qp_solves"] for r in first.rounds),
            "rounds": len(first.rounds)}


def main(argv=None) -> int:
    ap = argparse.ArgumentParser(description=__doc__.splitlines()[0])
    ap.add_argument("--repeats", type=int, default=REPEATS)
    ap.add_argument("--json", action="store_true")
    args = ap.parse_args(argv)
    sc = load_scenario("crane")
    planner = Planner()
    rows = [case(planner, sc, *c, args.repeats) for c in CASES]
    t_s, sh = timed(lambda: shortest_over_range(
        sc.plant(), sc.parameters, {"L1": 0.2}, TOL, start=sc.start, goal=sc.goal,
        window=sc.residual_window, u_max=0.5))
    shortest = {"duration_s": sh.duration, "refused_s": sh.refused,
                "refused_by": sh.refused_by, "range_plans": sh.evaluations,
                "search_s": t_s}
    if args.json:
        print(json.dumps({"cases": rows, "shortest": shortest}, indent=2))
        return 0
    for r in rows:
        ip = r["ipopt_status"] if r["effort_ipopt"] is None else f"{r['effort_ipopt']:.6g}"
        print(f"{r['case']}: robust {r['robust_ms']:.1f} ms, range {r['range_ms']:.1f} ms "
              f"({r['qp_solves']} QPs, {r['rounds']} rounds): ratio {r['ratio']:.2f} "
              f"(target <= {r['target']:g})")
        print(f"  effort {r['effort']:.6g}; IPOPT on the {r['ipopt_plants']} plants at the "
              f"tolerance {ip} ({r['ipopt_s']:.1f} s); 400 intervals "
              f"{r['effort_400_intervals']:.6g}")
        print(f"  worst residual: planner {1e3 * r['worst_planner']:.5f} mm; re-simulated "
              f"on {r['dense_points']} other points {1e3 * r['dense_worst']:.5f} mm at "
              f"{r['dense_worst_at']} ({r['dense_s']:.1f} s)")
    print(f"  (the IPOPT range planner's effort over L1 +-20 % was {IPOPT_EFFORT_L1})")
    print(f"shortest range plan within |v| <= 0.5 (L1 +-20 %): {sh.duration:g} s, "
          f"{sh.refused:g} s refused ({sh.refused_by}); {sh.evaluations} range plans in "
          f"{t_s:.2f} s")
    for r, (_, ranges, _, _) in zip(rows, CASES):
        print(f"ratio_{len(ranges)}_parameters: {r['ratio']:.2f}")
    return 0


if __name__ == "__main__":
    sys.exit(main())
