#!/usr/bin/env python3
"""How the returned trajectory's point spacing changes what the plant executes.

For the robust plan of each built-in scenario, ``plan_motion`` samples the same plan every
1, 2, 5, 10 and 20 ms and re-simulates each sampled trajectory exactly as the plant node
executes it (the quintic rebuild between points, compiled RK4 on the plant's 1 ms grid):
transient peak, nominal residual and the worst residual with the uncertain parameter at
-20 % and +20 %, each relative to the 1 ms figure, and the size of the trajectory.  The
scenarios' default spacing (``move.sample_period``) is 10 ms.

Run from the repository root:  .venv/bin/python bench/point_spacing.py
"""
from __future__ import annotations

import sys
from pathlib import Path

ROOT = Path(__file__).resolve().parent.parent
sys.path.insert(0, str(ROOT))

SPACINGS = (0.001, 0.002, 0.005, 0.01, 0.02)


def main() -> int:
    from robust_traj.planning.planner import Planner
    from robust_traj.service.motion import plan_motion
    from robust_traj.service.request import MotionRequest
    from robust_traj.models.scenarios import load_scenario

    planner = Planner()
    print(f"{'plan':14} {'spacing':>8} {'points':>7} {'peak vs 1 ms':>13} "
          f"{'worst res. vs 1 ms':>19} {'nominal residual':>17}")
    for name in ("crane", "beam", "joint"):
        sc = load_scenario(name)
        fine = None
        for dt in SPACINGS:
            out = plan_motion(planner, MotionRequest(name, uncertain_parameters=list(sc.robust),
                                                     sample_period=dt), {name: sc})
            if not out.success:
                print(f"{name}: {out.message}")
                return 1
            fine = fine or out
            unit = out.resolved.plant.sways[out.resolved.sway].unit
            peak = out.predicted_peak / fine.predicted_peak - 1
            worst = out.predicted_worst_residual / fine.predicted_worst_residual - 1
            label = f"{name} ({', '.join(sc.robust)})"
            print(f"{label:14} {dt * 1e3:6g} ms {len(out.samples.t):7d} {peak:13.1e} "
                  f"{worst:19.1e} {out.predicted_residual:13.2e} {unit}")
    return 0


if __name__ == "__main__":
    sys.exit(main())
