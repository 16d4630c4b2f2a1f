#!/usr/bin/env python3
"""Beams with more elements: the robust beam move planned on the full
n-element model, on its modal reduction (``Beam(n, modes=k)``: k modes plus a static
correction, ``models/modal.py``) and on one element (the 2023 paper's way), every plan
re-simulated on the full n-element plant.

For n = 2, 3, 5, 10 elements: each plan's solve time (median of ``--repeats`` cold
``plan()`` calls from the default guess, after one untimed call that builds and compiles
the problem; its time is printed as "build"), its mesh, and on the full n-element plant
the residual tip sway at the nominal m_p and at m_p x 0.8 and x 1.2 (the worse of the two)
and the transient peak.  Times are printed as ratios in the same run: the speed-up of
each reduced plan over the full-model plan of the same n (where that converges), and
each time against the baseline, the full two-element plan.

The move is the beam scenario's: 0 -> 0.4 m in 1 s, robust to m_p, beta = 0, residual
window 2 s.

Run from the repository root:  .venv/bin/python bench/beam_elements.py [--full 2,3,5]
(``--full``: the element counts whose full model is planned; default 2, 3, 5 -- the
full 10-element model is not attempted, it fails from 5 elements on).
"""
from __future__ import annotations

import argparse
import statistics
import sys
import time
from pathlib import Path

ROOT = Path(__file__).resolve().parent.parent
sys.path.insert(0, str(ROOT))

MOVE = dict(start=0.0, goal=0.4, duration=1.0, robust=("m_p",))
WINDOW = 2.0
ELEMENTS = (2, 3, 5, 10)
MODES = (1, 2, 3)


def timed_plan(planner, plant, repeats, time_limit):
    t0 = time.perf_counter()
    planner.problem(plant, MOVE["robust"])
    build = time.perf_counter() - t0
    first = planner.plan(plant, **MOVE, time_limit=time_limit)
    if not first.success:
        return first, build, first.solve_time_s
    times = []
    for _ in range(repeats):
        t0 = time.perf_counter()
        plan = planner.plan(plant, **MOVE, time_limit=time_limit)
        times.append(time.perf_counter() - t0)
    return plan, build, statistics.median(times)


def figures(full, plan):
    from robust_traj.simulation.verify import sway_peaks
    p0 = full.parameter_vector(plan.parameters)
    out = {}
    for fac in (1.0, 0.8, 1.2):
        pv = full.parameter_vector({**plan.parameters, "m_p": plan.parameters["m_p"] * fac})
        out[fac] = sway_peaks(full, pv, plan, WINDOW, "tip", reference=p0)
    return {"res_nom": out[1.0]["residual_peak"] * 1e3,
            "res_pm20": max(out[0.8]["residual_peak"], out[1.2]["residual_peak"]) * 1e3,
            "res_p20": out[1.2]["residual_peak"] * 1e3,
            "peak": out[1.0]["transient_peak"] * 1e3}


def main() -> int:
    ap = argparse.ArgumentParser(description=__doc__.splitlines()[0])
    ap.add_argument("--full", default="2,3,5", help="element counts planned on the full model")
    ap.add_argument("--repeats", type=int, default=3)
    ap.add_argument("--time-limit", type=float, default=60.0)
    args = ap.parse_args()
    full_ns = {int(s) for s in args.full.split(",") if s}

    from robust_traj.models import Beam
    from robust_traj.planning.planner import Planner

    planner = Planner()
    rows = []
    one, b1, t1 = timed_plan(planner, Beam(1), args.repeats, args.time_limit)
    print(f"one element: {one.message}, build {b1:.2f} s, solve {t1:.4f} s, "
          f"{one.mesh_nodes} nodes", flush=True)
    base = None
    for n in ELEMENTS:
        full = Beam(n)
        f_hz = full.frequencies_hz()
        print(f"\n{n} elements: {2 * n} dofs, frequencies {f_hz[0]:.3f} {f_hz[1]:.3f} "
              f"{f_hz[2]:.2f} ... {f_hz[-1]:.1f} Hz", flush=True)
        cases = [("full", full)] if n in full_ns else []
        cases += [(f"k={k}", Beam(n, modes=k)) for k in MODES if k < 2 * n]
        t_full = None
        for label, plant in cases:
            plan, build, t = timed_plan(planner, plant, args.repeats, args.time_limit)
            row = dict(n=n, plan=label, ok=plan.success, build=build, time=t,
                       nodes=plan.mesh_nodes if plan.success else None, msg=plan.message)
            if plan.success:
                row.update(figures(full, plan))
                if label == "full":
                    t_full = t
                    base = t if n == 2 else base
                row["speedup"] = t_full / t if t_full and label != "full" else None
            rows.append(row)
            print(f"  {label:5} {plan.message[:90]}, build {build:.1f} s, solve {t:.4f} s",
                  flush=True)
        row = dict(n=n, plan="1 el.", ok=True, build=b1, time=t1, nodes=one.mesh_nodes,
                   speedup=None, **figures(full, one))
        rows.append(row)

    print("\nresidual / transient tip sway on the full n-element plant, mm "
          "(+-20 %: the worse of m_p x 0.8 and x 1.2)")
    print("| n | plan | solve s | vs full 2-el. | speed-up vs full | nodes | residual nominal "
          "| residual m_p x1.2 | residual +-20 % | transient peak |")
    print("|---|---|---|---|---|---|---|---|---|---|")
    for r in rows:
        if not r["ok"]:
            print(f"| {r['n']} | {r['plan']} | {r['time']:.3g} (failed) | | | | "
                  f"{r['msg'][:60]} | | | |")
            continue
        ratio = f"{r['time'] / base:.3g}" if base else ""
        sp = f"{r['speedup']:.3g}" if r.get("speedup") else ""
        print(f"| {r['n']} | {r['plan']} | {r['time']:.4g} | {ratio} | {sp} | {r['nodes']} | "
              f"{r['res_nom']:.4g} | {r['res_p20']:.4g} | {r['res_pm20']:.4g} | "
              f"{r['peak']:.4g} |")
    return 0


if __name__ == "__main__":
    sys.exit(main())
