"""What the shortest move's search needed from the solver (bvp/solver.py): mapped
functions evaluated in blocks of a few fixed sizes (creating a map of a new size per mesh
refinement cost up to a third of a solve), and intervals at the round-off scale left
out of the error test (``H_MIN``: near the shortest duration the mesh used to grow past
its limit chasing a corner 1e-10 of the move wide)."""
import casadi as ca
import numpy as np
import pytest

from robust_traj.models import Crane
from robust_traj.bvp import solver as solver_module

PARAMS = {"L1": 0.47, "L2": 0.391, "m1": 0.192, "m2": 0.203, "g": 9.81, "tau": 0.002}


def test_chunks_cover_every_point_once():
    chunk, least = solver_module.CHUNK, solver_module.MIN_CHUNK
    for n in (1, least - 1, least, least + 1, chunk - 1, chunk, chunk + 1, 3 * chunk + 77):
        blocks = solver_module.CollocationSolver._chunks(n)
        covered = np.concatenate([np.arange(first, first + size)
                                  for first, size, _ in blocks])
        assert np.array_equal(covered, np.arange(n))
        widths = {w for _, _, w in blocks}
        assert all(w == chunk or (w >= least and w & (w - 1) == 0) for w in widths)
        assert all(size <= w for _, size, w in blocks)


def test_blockwise_evaluation_matches_the_function_point_by_point(planner):
    """Every kind, over point counts that need padding and several blocks, gives what
    the unmapped CasADi function gives at each point."""
    plant = Crane()
    prob = planner.problem(plant, ("L1",), True)
    solver, ocp = prob.solver, prob.ocp
    pvals = plant.parameter_vector(PARAMS)
    P = ocp.runtime_vector(pvals, 2.8, 0.0, 500.0, 1e-9, 0.5, 1.0)
    rng = np.random.default_rng(3)
    for n in (5, solver_module.CHUNK + 3):
        s = np.sort(np.concatenate([[0.0, 1.0], rng.uniform(0, 1, n - 1)]))
        Y = rng.normal(scale=0.1, size=(n + 1, ocp.m))
        F = solver.rhs_at(Y, P)
        ref = np.array([np.asarray(solver._base["rhs"](Y[k], P)).ravel()
                        for k in range(n + 1)])
        np.testing.assert_allclose(F, ref, rtol=1e-13, atol=1e-13)
        r, J = solver.colloc(s, Y, P)
        h = np.diff(s)
        Fn, Jn = solver._call("node", n + 1, [Y, P], [(n + 1, ocp.m),
                                                      (n + 1, solver.jac_sparsity.nnz())])
        for k in (0, n // 2, n - 1):
            Ja, Jb = (ca.DM(solver.jac_sparsity, Jn[j]) for j in (k, k + 1))
            rk, Jk = solver._base["colloc"](Y[k], Y[k + 1], Fn[k], Fn[k + 1], Ja, Jb,
                                            h[k], P)
            np.testing.assert_allclose(r[k], np.asarray(rk).ravel(), rtol=1e-12,
                                       atol=1e-12)
            np.testing.assert_allclose(J[k].ravel(), np.asarray(Jk).ravel(order="F"),
                                       rtol=1e-12, atol=1e-12)
        err = solver.errors(s, Y, P)
        assert err.shape == (n,) and np.all(np.isfinite(err))
        np.testing.assert_allclose(solver.residuals(s, Y, P).ravel(),
                                   r.ravel(), rtol=1e-10, atol=1e-12)


def test_a_bound_near_the_shortest_duration_converges_directly(planner, monkeypatch):
    """Robust crane under 0.5 m/s^2 in 2.635 s (0.2 % above the bound estimate's 2.630
    s): the direct bounded solve converges at tol 1e-6.  Without ``H_MIN`` its mesh
    refinement chases the corners of the saturation in the end layer and fails."""
    plant = Crane()
    kw = dict(goal=0.3, duration=2.635, robust=("L1",), u_max=0.5, bound_check=False,
              continuation=False, max_nodes=8000)
    plan = planner.plan(plant, PARAMS, **kw)
    assert plan.success, plan.message
    assert plan.max_error <= 1e-6 and len(plan.continuation) == 1
    assert planner._peak(plan) <= 0.5 * (1 + 1e-6)
    # corners resolved down to H_MIN, never below (no split makes parts shorter)
    assert solver_module.H_MIN * 2.635 * (1 - 1e-9) <= np.min(np.diff(plan.t)) \
        < solver_module.H_MIN * 2.635 * 2
    monkeypatch.setattr(solver_module, "H_MIN", 0.0)
    again = planner.plan(plant, PARAMS, **kw)
    assert not again.success and "nodes" in again.message


def test_a_corner_shorter_than_two_h_min_ends_the_refinement(planner):
    """Robust crane under 0.5 m/s^2 in 2.7 s at tol 1e-7: its saturation's corner in the
    end layer is left with intervals of 1.4e-8 a little above tol.  They count as
    resolved (a split would make parts shorter than H_MIN): three refinements; splitting
    them took eight, five of them for one to three such intervals each."""
    plan = planner.plan(Crane(), PARAMS, goal=0.3, duration=2.7, robust=("L1",),
                        u_max=0.5, tol=1e-7)
    assert plan.success, plan.message
    assert plan.refinements <= 4 and plan.max_error <= 1e-7, plan.refinements
    assert planner._peak(plan) <= 0.5 * (1 + 1e-6)


@pytest.mark.parametrize("flag", ["bound_check", "continuation"])
def test_plan_flags_default_to_the_checked_path(planner, flag):
    """``bound_check=False`` skips the estimate's refusal and the unbounded plan (the
    bound is then simply active), ``continuation`` keeps its default."""
    plant = Crane()
    plan = planner.plan(plant, PARAMS, goal=0.3, duration=3.0, robust=("L1",), u_max=1e9,
                        **{flag: True})
    assert plan.success and plan.diagnostics.bound_active is False
    if flag == "bound_check":
        forced = planner.plan(plant, PARAMS, goal=0.3, duration=3.0, robust=("L1",),
                              u_max=1.0, bound_check=False)
        assert forced.success and forced.diagnostics.bound_active is True
        assert forced.diagnostics.u_max_needed is None
        assert planner._peak(forced) < 1.0
