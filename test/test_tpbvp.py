"""Mesh refinement of the collocation solver (no solves)."""
import numpy as np

from robust_traj.planning.tpbvp import observed_order, refine


def test_refine_keeps_the_old_nodes_and_splits_by_the_error():
    s = np.array([0.0, 0.5, 0.7, 1.0])
    err = np.array([1e-3, 1e-9, 1e-4])
    s_new, parent, split = refine(s, err, 1e-6)
    assert np.all(np.diff(s_new) > 0)
    assert set(s).issubset(set(s_new))
    # k = ceil((err / (tol/3))^(1/3)): 15 and 7 parts; the accurate interval stays whole
    assert list(np.bincount(parent)) == [15, 1, 7]
    assert list(split[parent == 0]) == [15] * 15
    # uniform children
    assert np.allclose(np.diff(s_new[:16]), 0.5 / 15)


def test_slow_decay_splits_more():
    s = np.array([0.0, 1.0])
    err = np.array([1e-3])
    k3 = len(refine(s, err, 1e-6)[0]) - 1
    k1 = len(refine(s, err, 1e-6, order=1.0)[0]) - 1
    assert k3 == 15 and k1 == 32  # capped at max_split


def test_observed_order():
    # err fell by 2^3 over a split in 2: order 3; by 2 only: order 1; no split: default
    p = observed_order(np.array([1.0, 4.0, 5.0]), np.array([8.0, 8.0, 5.0]),
                       np.array([2, 2, 1]))
    assert np.allclose(p, [3.0, 1.0, 3.0])


# ---------------------------------------------------------------------- real solves
import casadi as ca  # noqa: E402
import pytest  # noqa: E402

from robust_traj.planning.tpbvp import CollocationSolver  # noqa: E402

W = 3 * np.pi


def _known_solution_problem(scheme):
    """u'' = -sin(u) + g(s) on [0, 1] with the exact solution u = sin(W s) + s (s is a
    state, s' = 1, to keep the right-hand side autonomous); u(0) = 0, s(0) = 0,
    u(1) = 1 + sin(W)."""
    y, P = ca.SX.sym("y", 3), ca.SX.sym("P", 1)
    u, du, s = y[0], y[1], y[2]
    exact = ca.sin(W * s) + s
    g = -W**2 * ca.sin(W * s) + ca.sin(exact)
    rhs = ca.Function("rhs", [y, P], [ca.vertcat(du, -ca.sin(u) + g, 1)])
    solver = CollocationSolver(rhs, 3, 1, "known_" + scheme.replace("-", ""), compile=False, scheme=scheme)
    bc = ((np.array([[1.0, 0, 0], [0, 0, 1.0]]), np.zeros(2)),
          (np.array([[1.0, 0, 0]]), np.array([1 + np.sin(W)])))
    return solver, bc


def _exact(s):
    return np.column_stack([np.sin(W * s) + s, W * np.cos(W * s) + 1, s])


# The interpolant's error between the nodes, max |y(s) - exact| on 2001 points, is
# measured at 2.1e-4 (W/n)^6 for MIRK6's quintic and 0.0215 (W/n)^4 for
# Hermite-Simpson's cubic on n = 16, 32, 64; the bounds leave a factor of about 5.
# Plain linear interpolation of the same nodes (0.40 at n = 16) fails them by four
# orders of magnitude (MIRK6) or 30 times (Hermite-Simpson), and the cubic Hermite
# interpolant through MIRK6's nodes (2.9e-3 at n = 16) fails the quintic's bound.
INTERPOLANT_BOUND = {"mirk6": 1e-3, "hermite-simpson": 0.1}


@pytest.mark.parametrize("scheme,order", [("mirk6", 6), ("hermite-simpson", 4)])
def test_empirical_order_on_a_problem_with_known_solution(scheme, order):
    solver, bc = _known_solution_problem(scheme)
    P = np.zeros(1)
    errs, est, between = [], [], []
    ns = (16, 32, 64)
    for n in ns:
        s = np.linspace(0, 1, n + 1)
        ok, Y, _, msg = solver.newton(s, _exact(s) * 0.9, P, bc)
        assert ok, msg
        errs.append(np.max(np.abs(Y - _exact(s))))
        F, G = solver.derivatives(Y, P)
        est.append(np.max(solver.errors(s, Y, P, F, G)))  # (scaled: ratios only)
        # the interpolant between the nodes is as accurate as the nodes' order allows
        fine = np.linspace(0, 1, 2001)
        between.append(np.max(np.abs(solver.interpolant(s, Y, F, G)(fine) - _exact(fine))))
        assert between[-1] <= INTERPOLANT_BOUND[scheme] * (W / n) ** order, (n, between[-1])
    p = np.log2(np.array(errs[:-1]) / np.array(errs[1:]))
    assert np.all(np.abs(p - order) < 0.3), p
    p_between = np.log2(np.array(between[:-1]) / np.array(between[1:]))
    assert np.all(np.abs(p_between - order) < 0.3), p_between
    q = np.log2(np.array(est[:-1]) / np.array(est[1:]))  # the estimate's decay: order - 1
    assert np.all(np.abs(q - (order - 1)) < 0.4), q


@pytest.mark.parametrize("scheme", ["mirk6", "hermite-simpson"])
def test_interval_jacobian_matches_finite_differences(scheme):
    solver, bc = _known_solution_problem(scheme)
    P = np.zeros(1)
    s = np.array([0.0, 0.13, 0.3])
    rng = np.random.default_rng(0)
    Y = _exact(s) + 0.1 * rng.standard_normal((3, 3))
    r, J = solver.colloc(s, Y, P)
    assert np.allclose(r, solver.residuals(s, Y, P), atol=1e-13)
    eps = 1e-6
    for i in range(2):          # interval
        for side in range(2):   # d/dy_i, d/dy_{i+1}
            for c in range(3):
                Yp, Ym = Y.copy(), Y.copy()
                Yp[i + side, c] += eps
                Ym[i + side, c] -= eps
                fd = (solver.residuals(s, Yp, P)[i] - solver.residuals(s, Ym, P)[i]) / (2 * eps)
                assert np.allclose(J[i, side * 3 + c], fd, atol=1e-7), (i, side, c)
