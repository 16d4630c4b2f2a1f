#!/usr/bin/env python3
"""Benchmark: the planner's collocation solver against scipy.integrate.solve_bvp.

For each problem the problem structure is built (and its functions compiled, or loaded
from the on-disk cache) once, outside the timings.  Then, in this one process:

* ours, cold: ``Planner.plan`` from the default initial guess (poly5 move, rest zero);
  median wall-clock time of the whole ``plan`` call over REPEATS runs, after one untimed
  first call (which sets up the mapped functions for the mesh sizes met; its time is
  printed too);
* ours, warm: ``plan(..., warm_start=<the cold result>)``, median over REPEATS runs; the
  script reports whether the warm-started solve converged by itself, or failed and
  ``plan`` recovered by its continuation from the default guess, or failed outright;
* the Newton configurations against each other (CONFIGS), cold and warm, interleaved run
  by run in this process on the same problem structure: the default (the block LU of
  ``bvp.abd`` with Jacobian reuse), the banded LU (LAPACK dgbtrf) with the same
  Newton iteration, and the banded LU without Jacobian reuse (the earlier Newton
  iteration: a fresh Jacobian every iteration, no factors kept for a warm start); their
  ratios, and the largest relative cost difference between them.  Also one Newton system
  (the Jacobian at the cold result) factored and solved by both linear solvers, its
  median time and the relative difference of the two solutions;
* for comparison, the same cold plans with the previous default collocation scheme,
  ``Planner(scheme="hermite-simpson")``, at TOL and at the planner's default tol
  (printed, not used in the speedup);
* solve_bvp: ``scipy.integrate.solve_bvp`` on the same TPBVP (the same CasADi right-hand
  side, its exact Jacobian, the same linear boundary conditions and the same initial
  guess), tol=1e-7, max_nodes=20000; median of 3 runs, or a single run when one run
  takes more than 10 s; BLAS limited to one thread for both solvers.

Both solvers are given the same tolerance (TOL); the two error measures are alike (the
collocation residual relative to 1 + |f|) though not identical.  The effort
integral(1/2 v^2 dt) of both solutions is compared; a relative difference above 1e-3 is
flagged as a mismatch.  A problem that either method fails is left out of the speedup.

Compiled functions are cached on disk under $ROBUST_TRAJ_CACHE (default
~/.cache/robust_traj); the script prints whether each problem's library was compiled now
or loaded from that cache.

Run from the repository root:  .venv/bin/python bench/planner.py   (or: make bench)
The last line printed is ``speedup_vs_solve_bvp: X`` (geometric mean over the problems
both methods solved).
"""
from __future__ import annotations

import math
import os
import platform
import statistics
import sys
import time
from pathlib import Path

sys.path.insert(0, str(Path(__file__).resolve().parent.parent))  # run from a fresh clone

import casadi as ca  # noqa: E402
import numpy as np  # noqa: E402
import scipy  # noqa: E402
from scipy.integrate import solve_bvp  # noqa: E402

from robust_traj.models import Beam, Crane, Joint  # noqa: E402
from robust_traj.native.codegen import cache_dir  # noqa: E402
from robust_traj.planning.planner import Planner  # noqa: E402
from robust_traj.bvp import abd
from robust_traj.native import compiled_map  # noqa: E402
from robust_traj.bvp.newton import linear_solver, single_threaded_blas  # noqa: E402

TOL = 1e-7            # for both solvers
DEFAULT_TOL = 1e-6    # the planner's default, timed as well for reference
REPEATS = 7           # timed runs of ours (cold and warm); >= 5
BVP_REPEATS = 3       # timed runs of solve_bvp, unless one run takes > BVP_SINGLE_S
BVP_SINGLE_S = 10.0
BVP_MAX_NODES = 20000
MISMATCH = 1e-3

# name, plant factory, robust, start, goal, duration, beta, u_max
PROBLEMS = [
    ("robust crane, beta=0", Crane, ("L1",), 0.0, 0.3, 3.0, 0.0, None),
    ("robust crane, beta=20", Crane, ("L1",), 0.0, 0.3, 3.0, 20.0, None),
    ("robust beam (1 element)", lambda: Beam(1), ("m_p",), 0.0, 0.4, 1.0, 0.0, None),
    ("bounded robust joint, u_max=2.5", Joint, ("k",), 0.1, 0.0, 3.75, 0.0, 2.5),
]


def cpu_model() -> str:
    try:
        with open("/proc/cpuinfo") as fh:
            for line in fh:
                if line.lower().startswith("model name"):
                    return line.split(":", 1)[1].strip()
    except OSError:
        pass
    return platform.processor() or "unknown"


def median_ms(times):
    return 1e3 * statistics.median(times)


# ---------------------------------------------------------------------- solve_bvp side
class ScipyTPBVP:
    """The planner's TPBVP in solve_bvp's form: vectorised fun, exact fun_jac, bc, bc_jac."""

    def __init__(self, ocp, P, bc):
        self.ocp, self.m = ocp, ocp.m
        self.P = np.asarray(P, float)
        y, Ps = ca.SX.sym("y", ocp.m), ca.SX.sym("P", ocp.P.shape[0])
        F = ocp.rhs(y, Ps)
        self._f = ca.Function("f", [y, Ps], [F])
        self._J = ca.Function("J", [y, Ps], [ca.densify(ca.jacobian(F, y))])
        self._maps = {}
        (self.Al, self.bl), (self.Ar, self.br) = bc
        nl, nr = self.Al.shape[0], self.Ar.shape[0]
        self.dbc_a = np.vstack([self.Al, np.zeros((nr, self.m))])
        self.dbc_b = np.vstack([np.zeros((nl, self.m)), self.Ar])

    def _map(self, kind, n):
        f = self._maps.get((kind, n))
        if f is None:
            base = self._f if kind == "f" else self._J
            f = self._maps[(kind, n)] = base.map(n, "serial")
        return f

    def fun(self, s, Y):
        n = Y.shape[1]
        return np.asarray(self._map("f", n)(Y, self.P))

    def fun_jac(self, s, Y):
        m, n = self.m, Y.shape[1]
        out = np.asarray(self._map("J", n)(Y, self.P))  # (m, n*m): column k*m+j = dF/dy_j at k
        return out.reshape(m, n, m).transpose(0, 2, 1)  # (m, m, n)

    def bc(self, ya, yb):
        return np.concatenate([self.Al @ ya - self.bl, self.Ar @ yb - self.br])

    def bc_jac(self, ya, yb):
        return self.dbc_a, self.dbc_b

    def solve(self, s, Y):
        # with BLAS limited to one thread, as our solver runs (see single_threaded_blas)
        with single_threaded_blas():
            return solve_bvp(self.fun, self.bc, s, Y.T.copy(), fun_jac=self.fun_jac,
                             bc_jac=self.bc_jac, tol=TOL, max_nodes=BVP_MAX_NODES)

    def effort(self, sol, tf, n_gauss=5):
        """integral(1/2 v^2 dt), v from ocp.pointwise on sol.sol: Gauss-Legendre with
        n_gauss points on every interval of the final mesh."""
        x = sol.x
        g, w = np.polynomial.legendre.leggauss(n_gauss)
        h = np.diff(x)
        pts = (x[:-1, None] + h[:, None] * (g[None, :] + 1) / 2).ravel()
        wts = (h[:, None] * w[None, :] / 2).ravel()
        Y = sol.sol(pts)
        v = np.asarray(self.ocp.pointwise.map(Y.shape[1])(Y, self.P))[0]
        return float(tf * np.sum(wts * 0.5 * v**2))


# ---------------------------------------------------------------------- the benchmark
# Newton configurations timed against each other in the same run: (linear solver of the
# Newton steps, Jacobian reuse, a refined mesh started on the interpolated Jacobian
# blocks, evaluation threads: None the default of compiled_map); the first is the default
CONFIGS = [("block", True, True, None), ("banded", True, True, None),
           ("banded", False, False, None), ("block", True, False, None),
           ("block", True, True, 2)]
CONFIG_LABELS = {CONFIGS[0]: "the block LU (default)",
                 CONFIGS[1]: "the banded LU",
                 CONFIGS[2]: "the banded LU, no Jacobian reuse (the previous Newton)",
                 CONFIGS[3]: "the block LU, exact Jacobian on refined meshes",
                 CONFIGS[4]: "the default on two evaluation threads"}
LINEAR_REPEATS = 15


def configure(solver, config):
    (solver.linear_solver, solver.jacobian_reuse, solver.approximate_start,
     solver.threads) = config


def time_linear_solvers(prob, plant, plan, tf, beta, u_max, start, goal):
    """Factor and solve one Newton system (the Jacobian at the plan's solution, the
    residual at a perturbed one) with both linear solvers, interleaved: median ms of
    each and the relative difference of the two solutions."""
    ocp, solver = prob.ocp, prob.solver
    pvals = plant.parameter_vector()
    P = ocp.runtime_vector(pvals, tf, beta, 500.0, 1e-9, u_max or 1.0, 1.0)
    bc = ocp.boundary_conditions(start, goal, pvals)
    s, Y = plan.solution
    Yp = Y * (1 + 1e-6 * np.random.default_rng(0).standard_normal(Y.shape))
    r, J = solver.colloc(s, Yp, P)
    left, right = solver._bc_residual(Yp, bc)
    R = np.concatenate([left, r.ravel(), right])
    out = {"nodes": len(s)}
    solvers = {kind: linear_solver(kind, solver.m) for kind in ("block", "banded")}
    out["note"] = solvers["block"][1]
    times = {kind: [] for kind in solvers}
    x = {}
    with single_threaded_blas():
        for _ in range(LINEAR_REPEATS):
            for kind, (lin, _) in solvers.items():
                t0 = time.perf_counter()
                x[kind] = lin.factor(J, bc).solve(R)
                times[kind].append(time.perf_counter() - t0)
    for kind in solvers:
        out[f"{kind}_ms"] = median_ms(times[kind])
    out["rel"] = float(np.max(np.abs(x["block"] - x["banded"])) / np.max(np.abs(x["banded"])))
    return out


def time_plans(pl, plant, kw, tol, repeats=REPEATS):
    """Median ms of ``repeats`` cold plans after one untimed call, and the last result."""
    r = pl.plan(plant, None, tol=tol, **kw)
    times = []
    for _ in range(repeats):
        t0 = time.perf_counter()
        r = pl.plan(plant, None, tol=tol, **kw)
        times.append(time.perf_counter() - t0)
    return median_ms(times), r


def run_problem(pl, pl_hs, name, make_plant, robust, start, goal, tf, beta, u_max):
    """The row of one problem: its build, ours cold and warm per Newton configuration, at
    the default tolerance and with Hermite-Simpson, and solve_bvp."""
    plant = make_plant()
    bounded = u_max is not None
    row = dict(name=name)
    known = len(pl._problems)
    t0 = time.perf_counter()
    prob = pl.problem(plant, robust, bounded, smooth=False)
    row["build_s"] = time.perf_counter() - t0
    row["reused"] = len(pl._problems) == known
    row["codegen"] = dict(prob.solver.codegen)
    row["m"] = prob.ocp.m
    kw = dict(start=start, goal=goal, duration=tf, robust=robust, beta=beta, u_max=u_max)

    # ours: first (untimed in the median) call, then the cold and the warm timings of
    # every Newton configuration, interleaved run by run (the default first)
    solver = prob.solver
    t0 = time.perf_counter()
    first = pl.plan(plant, None, tol=TOL, **kw)
    row["first_ms"] = 1e3 * (time.perf_counter() - t0)
    row["ours_ok"] = first.success
    row["ours_msg"] = first.message
    if first.success:
        time_configs(pl, solver, plant, kw, first, row)
        row["linear"] = time_linear_solvers(prob, plant, first, tf, beta, u_max, start, goal)
        time_other_tolerances(pl, pl_hs, plant, robust, bounded, kw, row)
    time_solve_bvp(pl, prob, plant, start, goal, tf, beta, u_max, row)
    return row


def time_configs(pl, solver, plant, kw, first, row):
    """Cold and warm medians of every Newton configuration (CONFIGS), interleaved run by
    run, into ``row``; the default's figures also as ours."""
    for config in CONFIGS:  # the mapped functions exist now; each config once untimed
        configure(solver, config)
        pl.plan(plant, None, tol=TOL, **kw)
    cold = {c: [] for c in CONFIGS}
    warm = {c: [] for c in CONFIGS}
    last, last_warm, status = {}, {}, {c: set() for c in CONFIGS}
    for _ in range(REPEATS):
        for config in CONFIGS:
            configure(solver, config)
            t0 = time.perf_counter()
            res = pl.plan(plant, None, tol=TOL, **kw)
            cold[config].append(time.perf_counter() - t0)
            last[config] = res
            if not res.success:
                row["ours_ok"] = False
                row["ours_msg"] = f"a repeat ({CONFIG_LABELS[config]}) failed: {res.message}"
    for _ in range(REPEATS):
        for config in CONFIGS:
            configure(solver, config)
            t0 = time.perf_counter()
            w = pl.plan(plant, None, tol=TOL, warm_start=first, **kw)
            warm[config].append(time.perf_counter() - t0)
            last_warm[config] = w
            # "direct": the warm-started solve itself converged; "continuation": it
            # failed and plan() recovered by continuation from the default guess
            status[config].add("failed" if not w.success else
                               "direct" if len(w.continuation) == 1 else "continuation")
    configure(solver, CONFIGS[0])
    ref = last[CONFIGS[0]]
    row["configs"] = {}
    for config in CONFIGS:
        r, w, st = last[config], last_warm[config], status[config]
        row["configs"][config] = dict(
            cold_ms=median_ms(cold[config]), warm_ms=median_ms(warm[config]),
            its=r.newton_iterations, nodes=r.mesh_nodes, warm_its=w.newton_iterations,
            warm_status="failed" if "failed" in st else
            "continuation" if "continuation" in st else "direct",
            cost_rel=abs(r.cost - ref.cost) / abs(ref.cost),
            effort_rel=abs(r.effort - ref.effort) / abs(ref.effort))
    d = row["configs"][CONFIGS[0]]
    w = last_warm[CONFIGS[0]]
    row.update(ours_ms=d["cold_ms"], ours_min_ms=1e3 * min(cold[CONFIGS[0]]),
               warm_ms=d["warm_ms"], warm_status=d["warm_status"],
               warm_msg=w.continuation[0][2], warm_its=w.newton_iterations,
               nodes=first.mesh_nodes, its=first.newton_iterations,
               refinements=first.refinements, effort=first.effort,
               steps=len(first.continuation))


def time_other_tolerances(pl, pl_hs, plant, robust, bounded, kw, row):
    """Into ``row``: ours at the planner's default tolerance, and the previous default
    scheme (Hermite-Simpson, same planner code and options) at TOL and at that."""
    pl.plan(plant, None, tol=DEFAULT_TOL, **kw)
    dflt = []
    for _ in range(REPEATS):
        t0 = time.perf_counter()
        r = pl.plan(plant, None, tol=DEFAULT_TOL, **kw)
        dflt.append(time.perf_counter() - t0)
    row.update(default_ms=median_ms(dflt), default_ok=r.success, default_nodes=r.mesh_nodes)
    pl_hs.problem(plant, robust, bounded, smooth=False)  # build/compile: not timed
    for tol, key in ((TOL, "hs"), (DEFAULT_TOL, "hs_default")):
        ms, r = time_plans(pl_hs, plant, kw, tol)
        row.update({f"{key}_ms": ms, f"{key}_ok": r.success, f"{key}_nodes": r.mesh_nodes,
                    f"{key}_effort": r.effort})


def time_solve_bvp(pl, prob, plant, start, goal, tf, beta, u_max, row):
    """Into ``row``: solve_bvp on the same TPBVP from the same initial guess, and its
    effort's difference from ours and the speedup when both solved it."""
    ocp = prob.ocp
    pvals = plant.parameter_vector()
    P = ocp.runtime_vector(pvals, tf, beta, 500.0, 1e-9, u_max or 1.0, 1.0)
    bc = ocp.boundary_conditions(start, goal, pvals)
    s, Y = pl.initial_guess(prob, plant, pvals, start, goal, tf, smooth=False)
    row["guess_nodes"] = len(s)
    sp = ScipyTPBVP(ocp, P, bc)
    times = []
    sol = None
    for _ in range(BVP_REPEATS):
        t0 = time.perf_counter()
        sol = sp.solve(s, Y)
        times.append(time.perf_counter() - t0)
        if times[-1] > BVP_SINGLE_S or not sol.success:
            break
    row.update(bvp_ok=bool(sol.success), bvp_msg=sol.message, bvp_ms=median_ms(times),
               bvp_runs=len(times), bvp_nodes=len(sol.x), bvp_rms=float(np.max(sol.rms_residuals)))
    if sol.success:
        row["bvp_effort"] = sp.effort(sol, tf)
        if row["ours_ok"]:
            row["rel"] = abs(row["effort"] - row["bvp_effort"]) / abs(row["bvp_effort"])
            row["speedup"] = row["bvp_ms"] / row["ours_ms"]


def fmt(x, spec):
    return format(x, spec) if isinstance(x, (int, float)) and math.isfinite(x) else "-"


def main():
    t_all = time.perf_counter()
    print_header()
    pl = Planner()  # the default scheme
    pl_hs = Planner(scheme="hermite-simpson")
    print(f"ours: scheme {pl.scheme}; for comparison also scheme {pl_hs.scheme}")
    print()
    rows = []
    for spec in PROBLEMS:
        row = run_problem(pl, pl_hs, *spec)
        rows.append(row)
        print_problem(row, pl_hs)
    speedups = print_speedup_table(rows)
    print_scheme_table(rows, pl, pl_hs)
    print_config_table(rows)
    print_footer(rows, speedups, t_all)


def print_header():
    print(f"# robust_traj planner vs scipy.integrate.solve_bvp  "
          f"({time.strftime('%Y-%m-%d')}, Python {platform.python_version()}, "
          f"numpy {np.__version__}, scipy {scipy.__version__}, casadi {ca.__version__})")
    print(f"tolerance {TOL:g} for both; ours: median of {REPEATS} runs after one untimed "
          f"first call; solve_bvp: median of {BVP_REPEATS} runs (1 if a run takes > "
          f"{BVP_SINGLE_S:g} s), max_nodes {BVP_MAX_NODES}")
    cache_env = "set" if os.environ.get("ROBUST_TRAJ_CACHE") else "unset, default"
    print(f"compiled-function cache: {cache_dir()} (ROBUST_TRAJ_CACHE={cache_env})")
    print()


def compiled_how(row) -> str:
    """Where the problem's compiled functions came from."""
    cg = row["codegen"]
    if row["reused"]:
        return "problem structure reused from the earlier problem (same Planner)"
    if cg.get("compiled") and cg.get("cached"):
        return f"loaded from the cache ({cg.get('library')})"
    if cg.get("compiled"):
        return f"compiled now in {cg.get('compile_time_s', 0.0):.1f} s ({cg.get('library')})"
    return f"NOT compiled ({cg.get('reason', '?')}): interpreted CasADi functions"


def print_problem(row, pl_hs):
    """One problem's section."""
    print(f"## {row['name']}  (m = {row['m']} ODEs, guess mesh {row['guess_nodes']} nodes)")
    print(f"  build: {row['build_s']:.2f} s (not timed), compiled functions: "
          f"{compiled_how(row)}")
    if row["ours_ok"]:
        print_ours(row, pl_hs)
    else:
        print(f"  ours: FAILED ({row['ours_msg']})")
    if row["bvp_ok"]:
        print(f"  solve_bvp: median {row['bvp_ms']:.1f} ms over {row['bvp_runs']} run(s), "
              f"{row['bvp_nodes']} nodes, max rms residual {row['bvp_rms']:.2e}")
    else:
        print(f"  solve_bvp: FAILED after {row['bvp_ms'] / 1e3:.1f} s ({row['bvp_msg']}; "
              f"{row['bvp_nodes']} nodes)")
    if "rel" in row:
        flag = "  MISMATCH" if row["rel"] > MISMATCH else ""
        print(f"  effort: ours {row['effort']:.9g}, solve_bvp {row['bvp_effort']:.9g}, "
              f"rel diff {row['rel']:.1e}{flag}")
    print(flush=True)


def print_ours(row, pl_hs):
    """Ours in one problem's section: cold, warm, per configuration, the linear solvers,
    the other tolerance and scheme."""
    print(f"  ours: first call {row['first_ms']:.1f} ms, "
          f"cold median {row['ours_ms']:.1f} ms (min {row['ours_min_ms']:.1f}), "
          f"{row['nodes']} nodes, {row['its']} Newton its,"
          f" {row['refinements']} refinements, {row['steps'] - 1} continuation steps")
    ws = row["warm_status"]
    print(f"  ours, warm start from that result: median {row['warm_ms']:.1f} ms, "
          f"{row['warm_its']} Newton its, " + (
              "converged directly" if ws == "direct" else
              f"the warm-started solve FAILED ({row['warm_msg']}); plan() recovered by "
              f"continuation from the default guess" if ws == "continuation" else
              f"FAILED ({row['warm_msg']})"))
    print(f"  Newton configurations, interleaved in this run (medians of {REPEATS}):")
    base = row["configs"][CONFIGS[0]]
    for config in CONFIGS:
        c = row["configs"][config]
        ratio = "" if config == CONFIGS[0] else (
            f"; vs the default: cold x{c['cold_ms'] / base['cold_ms']:.2f}, "
            f"warm x{c['warm_ms'] / base['warm_ms']:.2f}")
        print(f"    {CONFIG_LABELS[config]}: cold {c['cold_ms']:.2f} ms ({c['its']} its), "
              f"warm {c['warm_ms']:.2f} ms ({c['warm_its']} its"
              + ("" if c["warm_status"] == "direct" else f", {c['warm_status']}")
              + f"), cost rel diff {c['cost_rel']:.1e}{ratio}")
    lin = row["linear"]
    print(f"  one Newton system ({lin['nodes']} nodes), factor + solve: block "
          f"{lin['block_ms']:.2f} ms, banded {lin['banded_ms']:.2f} ms "
          f"(x{lin['banded_ms'] / lin['block_ms']:.2f}); solutions agree to "
          f"{lin['rel']:.1e} (relative)" + (f"  [{lin['note']}]" if lin["note"] else ""))
    print(f"  ours at the default tol {DEFAULT_TOL:g}: median {row['default_ms']:.1f} ms, "
          f"{row['default_nodes']} nodes" + ("" if row["default_ok"] else " (FAILED)"))
    for key, tol in (("hs", TOL), ("hs_default", DEFAULT_TOL)):
        print(f"  {pl_hs.scheme} at tol {tol:g}: median {row[key + '_ms']:.1f} ms, "
              f"{row[key + '_nodes']} nodes, effort {row[key + '_effort']:.9g}"
              + ("" if row[key + "_ok"] else " (FAILED)"))


def print_speedup_table(rows) -> list:
    """The table ours against solve_bvp; the speedups of the problems both solved."""
    print("| problem | ours ms (cold guess) | warm ms | nodes | solve_bvp ms | solve_bvp nodes "
          "| effort ours | effort solve_bvp | rel diff | speedup |")
    print("|---|---:|---:|---:|---:|---:|---:|---:|---:|---:|")
    speedups = []
    for r in rows:
        if r["ours_ok"]:
            warm = fmt(r["warm_ms"], ".1f")
            if r["warm_status"] == "failed":
                warm = f"FAILED ({warm})"
            elif r["warm_status"] == "continuation":
                warm = f"{warm} (direct solve failed; via continuation)"
            ours = [fmt(r["ours_ms"], ".1f"), warm, str(r["nodes"])]
        else:
            ours = ["FAILED", "-", "-"]
        bvp = [fmt(r["bvp_ms"], ".0f"), str(r["bvp_nodes"])] if r["bvp_ok"] else \
            [f"FAILED ({r['bvp_ms'] / 1e3:.1f} s)", "-"]
        rel = "-"
        if "rel" in r:
            rel = f"{r['rel']:.1e}" + (" MISMATCH" if r["rel"] > MISMATCH else "")
        sp = fmt(r.get("speedup"), ".1f")
        if "speedup" in r:
            speedups.append(r["speedup"])
        print("| " + " | ".join([r["name"], *ours, *bvp, fmt(r.get("effort"), ".6g"),
                                 fmt(r.get("bvp_effort"), ".6g"), rel, sp]) + " |")
    print()
    return speedups


def print_scheme_table(rows, pl, pl_hs):
    """The table of both schemes at both tolerances."""
    print(f"| problem | {pl.scheme} ms, tol {TOL:g} | nodes | {pl.scheme} ms, tol {DEFAULT_TOL:g} "
          f"| nodes | {pl_hs.scheme} ms, tol {TOL:g} | nodes | {pl_hs.scheme} ms, tol "
          f"{DEFAULT_TOL:g} | nodes |")
    print("|---|---:|---:|---:|---:|---:|---:|---:|---:|")
    for r in rows:
        if r["ours_ok"]:
            print("| " + " | ".join([r["name"], fmt(r["ours_ms"], ".1f"), str(r["nodes"]),
                                     fmt(r["default_ms"], ".1f"), str(r["default_nodes"]),
                                     fmt(r["hs_ms"], ".1f"), str(r["hs_nodes"]),
                                     fmt(r["hs_default_ms"], ".1f"),
                                     str(r["hs_default_nodes"])]) + " |")
    print()


def print_config_table(rows):
    """The table of the Newton configurations against the default."""
    print("| problem | block cold ms | block warm ms | banded cold ms | banded warm ms "
          "| banded/block cold | banded/block warm | previous Newton cold ms | warm ms "
          "| previous/block cold | warm | exact refined cold ms | exact refined/block cold "
          "| two threads cold ms | two threads/default cold | cost rel diff |")
    print("|---|---:|---:|---:|---:|---:|---:|---:|---:|---:|---:|---:|---:|---:|---:|---:|")
    for r in rows:
        if not r["ours_ok"]:
            continue
        c = [r["configs"][config] for config in CONFIGS]
        cells = [r["name"], fmt(c[0]["cold_ms"], ".2f"), fmt(c[0]["warm_ms"], ".2f"),
                 fmt(c[1]["cold_ms"], ".2f"), fmt(c[1]["warm_ms"], ".2f"),
                 fmt(c[1]["cold_ms"] / c[0]["cold_ms"], ".2f"),
                 fmt(c[1]["warm_ms"] / c[0]["warm_ms"], ".2f"),
                 fmt(c[2]["cold_ms"], ".2f"), fmt(c[2]["warm_ms"], ".2f"),
                 fmt(c[2]["cold_ms"] / c[0]["cold_ms"], ".2f"),
                 fmt(c[2]["warm_ms"] / c[0]["warm_ms"], ".2f"),
                 fmt(c[3]["cold_ms"], ".2f"), fmt(c[3]["cold_ms"] / c[0]["cold_ms"], ".2f"),
                 fmt(c[4]["cold_ms"], ".2f"), fmt(c[4]["cold_ms"] / c[0]["cold_ms"], ".2f"),
                 fmt(max(x["cost_rel"] for x in c), ".1e")]
        print("| " + " | ".join(cells) + " |")
    print()


def print_footer(rows, speedups, t_all):
    """The largest effort difference, the kernel, the failures, the machine and the
    speedups (the last line: ``speedup_vs_solve_bvp``)."""
    rels = [r["rel"] for r in rows if "rel" in r]
    if rels:
        print(f"largest effort difference from solve_bvp: {max(rels):.1e} (relative)")
    kernel = abd.info()
    print("block LU kernel: " + ("loaded from the cache" if kernel.get("cached") else
                                 f"compiled now in {kernel.get('compile_time_s', 0):.2f} s"
                                 if kernel.get("compiled") else
                                 f"NOT available ({kernel.get('reason', '?')}), banded used")
          + (f" ({kernel['library']})" if kernel.get("library") else ""))
    bad_warm = [r["name"] for r in rows if r["ours_ok"] and r["warm_status"] != "direct"]
    if bad_warm:
        print("warm start from the converged result did not converge directly: "
              + "; ".join(bad_warm))
    failed = [r["name"] for r in rows if not (r["ours_ok"] and r["bvp_ok"])]
    if failed:
        print("left out of the speedup (a method failed): " + "; ".join(failed))
    print(f"CPU: {cpu_model()} ({os.cpu_count()} logical CPUs); total benchmark time "
          f"{time.perf_counter() - t_all:.0f} s; evaluation threads (default): "
          f"{compiled_map.THREADS}, C loop: "
          + ("yes" if compiled_map.driver() is not None else "NO (CasADi maps)"))
    # the same speedup for the other Newton configurations, from their cold medians
    for config in CONFIGS[1:]:
        sp = [r["bvp_ms"] / r["configs"][config]["cold_ms"] for r in rows if "speedup" in r]
        if sp:
            print(f"speedup over solve_bvp with {CONFIG_LABELS[config]}: "
                  f"{math.exp(sum(map(math.log, sp)) / len(sp)):.1f}")
    gm = math.exp(sum(map(math.log, speedups)) / len(speedups)) if speedups else math.nan
    print(f"speedup_vs_solve_bvp: {gm:.1f}")


if __name__ == "__main__":
    main()
