#!/usr/bin/env python3
"""Benchmark: how fast the first answer comes.

In one run, as ratios (the machine is shared; absolute times are noisy):

* ``import``: ``python -c "import casadi, scipy.integrate"`` as a subprocess (median of
  REPEATS), the baseline of every ratio;
* ``cli warm``: ``robust-traj plan crane --json`` as a subprocess with the cache in
  ``$ROBUST_TRAJ_CACHE`` (or ~/.cache/robust_traj) already filled (one untimed run first
  fills it), median of REPEATS; target at most 3x the import;
* ``cli cold``: the same with ``ROBUST_TRAJ_CACHE`` a new empty folder (one run; target at
  most 10x the import);
* ``node warm``: ``planner_node`` started (warm cache) as a separate process; the first
  robust crane request (``{plant: crane, uncertain_parameters: [L1]}``) after its service
  appears, then REPEATS later ones (median); target first / later <= 3;
* ``node cold``: the same node on a new empty cache folder: the first request's round trip
  (target at most 10x the import).

``--skip-cold`` leaves out the two cold measurements (each compiles from scratch).
Run from the repository root:  .venv/bin/python bench/startup.py
"""
from __future__ import annotations

import argparse
import json
import os
import statistics
import subprocess
import sys
import tempfile
import time
from pathlib import Path

ROOT = Path(__file__).resolve().parent.parent
sys.path.insert(0, str(ROOT))
sys.path.insert(0, str(ROOT / "test"))
os.environ["ROS_AUTOMATIC_DISCOVERY_RANGE"] = "LOCALHOST"
PY = sys.executable
CLI = str(Path(PY).parent / "robust-traj")
REPEATS = 5


def wall(cmd, env=None) -> tuple[float, str]:
    t0 = time.perf_counter()
    proc = subprocess.run(cmd, capture_output=True, text=True, env=env, cwd=str(ROOT))
    dt = time.perf_counter() - t0
    if proc.returncode != 0:
        raise RuntimeError(f"{cmd} failed ({proc.returncode}):\n{proc.stderr[-2000:]}")
    return dt, proc.stdout


def env_with(cache=None) -> dict:
    env = dict(os.environ)
    if cache is not None:
        env["ROBUST_TRAJ_CACHE"] = str(cache)
    return env


def node_first_and_later(cache=None, later: int = REPEATS) -> tuple[float, list]:
    """(first round trip, later round trips) of the robust crane request to a freshly
    started planner_node."""
    from ros_support import ClientNode, NodeProcess, pick_domain_id, plan_request, ros_env
    from robust_traj_interfaces.srv import PlanMotion
    domain = pick_domain_id()
    env = ros_env(domain)
    if cache is not None:
        env["ROBUST_TRAJ_CACHE"] = str(cache)
    log = Path(tempfile.gettempdir()) / f"bench_startup_planner_{os.getpid()}.log"
    proc = NodeProcess("planner_node", ["--params-file", str(ROOT / "config/planner.yaml")],
                       env, log)
    try:
        with ClientNode(domain, "bench_startup") as client:
            req = plan_request(plant="crane", uncertain_parameters=["L1"])
            cl = client.node.create_client(PlanMotion, "plan_motion")
            if not cl.wait_for_service(timeout_sec=60):
                raise RuntimeError("planner_node did not come up:\n" + proc.output())
            times = []
            for _ in range(1 + later):
                t0 = time.perf_counter()
                future = cl.call_async(req)
                client.executor.spin_until_future_complete(future, timeout_sec=300)
                res = future.result()
                times.append(time.perf_counter() - t0)
                if res is None or not res.success:
                    raise RuntimeError(f"request failed: {res and res.message}")
            return times[0], times[1:]
    finally:
        code = proc.stop()
        if code not in (0, None):
            print(f"planner_node exited with {code}:\n{proc.output()[-2000:]}")


def main() -> int:
    ap = argparse.ArgumentParser()
    ap.add_argument("--skip-cold", action="store_true")
    ap.add_argument("--json", action="store_true", help="also print the figures as JSON")
    args = ap.parse_args()
    med = statistics.median
    out = {}
    wall([CLI, "plan", "crane", "--json"])  # fills the cache (untimed)
    imports, warm = [], []
    for _ in range(REPEATS):  # interleaved: both see the same load
        imports.append(wall([PY, "-c", "import casadi, scipy.integrate"])[0])
        warm.append(wall([CLI, "plan", "crane", "--json"])[0])
    base = med(imports)
    out["import_s"] = base
    out["cli_warm_s"] = med(warm)
    print(f"import casadi, scipy.integrate      {base:7.2f} s  (median of {REPEATS})")
    print(f"robust-traj plan crane --json, warm  {med(warm):7.2f} s  "
          f"ratio {med(warm) / base:5.2f}  (target <= 3)")
    if not args.skip_cold:
        with tempfile.TemporaryDirectory(prefix="rt_cold_") as cache:
            cold, _ = wall([CLI, "plan", "crane", "--json"], env_with(cache))
        out["cli_cold_s"] = cold
        print(f"robust-traj plan crane --json, cold  {cold:7.2f} s  "
              f"ratio {cold / base:5.2f}  (target <= 10)")
    first, later = node_first_and_later()
    out.update(node_first_s=first, node_later_s=med(later))
    print(f"planner_node warm: first request     {first:7.3f} s, later {med(later):.3f} s "
          f"(median of {len(later)}): ratio {first / med(later):5.2f}  (target <= 3)")
    if not args.skip_cold:
        with tempfile.TemporaryDirectory(prefix="rt_cold_") as cache:
            first_cold, later_cold = node_first_and_later(cache, later=1)
        out["node_cold_first_s"] = first_cold
        print(f"planner_node cold: first request     {first_cold:7.2f} s  "
              f"ratio to import {first_cold / base:5.2f}  (target <= 10)")
    # the import baseline again, after the load of the runs above
    after = med([wall([PY, "-c", "import casadi, scipy.integrate"])[0] for _ in range(3)])
    out["import_after_s"] = after
    print(f"import again (after the runs)        {after:7.2f} s")
    if args.json:
        print(json.dumps(out))
    return 0


if __name__ == "__main__":
    sys.exit(main())
