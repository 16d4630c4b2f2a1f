"""Mesh refinement of the collocation solver (no solves)."""
import numpy as np

from robust_traj.bvp.hermite import hermite_on_grid
from robust_traj.bvp.mesh import interpolate, observed_order, refine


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


def test_refine_makes_no_part_shorter_than_h_min():
    """With ``h_min`` an interval is split into at most h / h_min parts (two for one
    2.5 h_min long, where 15 were asked for); without it, into the parts asked for."""
    s = np.array([0.0, 2.5e-8, 6e-8, 1.0])
    err = np.full(3, 1e-3)
    _, parent, _ = refine(s, err, 1e-6)
    assert list(np.bincount(parent)) == [15, 15, 15]
    s_new, parent, _ = refine(s, err, 1e-6, h_min=1e-8)
    assert list(np.bincount(parent)) == [2, 3, 15]
    assert np.min(np.diff(s_new)) >= 1e-8 * (1 - 1e-12)


def test_slow_decay_splits_more():
    s = np.array([0.0, 1.0])
    err = np.array([1e-3])
    k3 = len(refine(s, err, 1e-6)[0]) - 1
    k1 = len(refine(s, err, 1e-6, order=1.0)[0]) - 1
    assert k3 == 15 and k1 == 32  # capped at max_split


def _poly_and_derivatives(coef, x):
    P = np.polynomial.polynomial
    return [P.polyval(x, P.polyder(coef, k, axis=0) if k else coef).T for k in range(3)]


def test_the_refined_mesh_gets_the_hermite_interpolant_exactly_on_polynomials():
    """A polynomial of the interpolant's degree (cubic through y, y'; quintic through
    y, y', y'') is reproduced at the nodes of a refined mesh and on a grid of every
    interval to round-off, and the old nodes keep their values bit for bit; one degree
    higher is not reproduced."""
    rng = np.random.default_rng(3)
    s = np.sort(np.concatenate([[0.0, 1.0], rng.random(20)]))
    s_new, parent, _ = refine(s, rng.random(len(s) - 1) * 1e-5, 1e-6)
    old = np.isin(s_new, s)
    for degree, quintic in ((3, False), (5, True)):
        for deg in (degree, degree + 1):
            coef = rng.standard_normal((deg + 1, 3))
            Y, F, G = _poly_and_derivatives(coef, s)
            out = interpolate(s, Y, F, G if quintic else None, s_new, parent)
            truth = _poly_and_derivatives(coef, s_new)[0]
            assert np.array_equal(out[old], Y[np.searchsorted(s, s_new[old])])
            gap = np.max(np.abs(out - truth))
            assert (gap < 1e-13) if deg == degree else (gap > 1e-8), (degree, deg, gap)
            # the plan's quadrature points: every interval at theta = 1/4, 1/2, 3/4
            thetas = np.array([0.25, 0.5, 0.75])
            grid = hermite_on_grid(s, Y, F, G if quintic else None, thetas)
            at = (s[:-1] + np.outer(thetas, np.diff(s))).ravel()
            gap = np.max(np.abs(grid - _poly_and_derivatives(coef, at)[0]))
            assert (gap < 1e-13) if deg == degree else (gap > 1e-8), (degree, deg, gap)


def test_observed_order():
    # err fell by 2^3 over a split in 2: order 3; by 2 only: order 1; no split: default
    p = observed_order(np.array([1.0, 4.0, 5.0]), np.array([8.0, 8.0, 5.0]),
                       np.array([2, 2, 1]))
    assert np.allclose(p, [3.0, 1.0, 3.0])


# ---------------------------------------------------------------------- real solves
import casadi as ca  # noqa: E402
import pytest  # noqa: E402

from robust_traj.bvp.solver import CollocationSolver  # noqa: E402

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
    solver = CollocationSolver(rhs, 3, 1, "known_" + scheme.replace("-", ""), compile=False,
                               scheme=scheme)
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
        res = solver.newton(s, _exact(s) * 0.9, P, bc)
        ok, Y, msg = res.ok, res.Y, res.message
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


@pytest.mark.parametrize("scheme", ["mirk6", "hermite-simpson"])
def test_interpolated_blocks_approach_the_exact_ones_as_h_cubed(scheme):
    """The "approx" blocks (stage Jacobians interpolated between the nodes') against the
    exact blocks (checked against finite differences above): the difference decays like
    h^3 on a nonlinear problem, and vanishes where J is constant (a linear problem)."""
    solver, _ = _known_solution_problem(scheme)
    P = np.zeros(1)
    diffs = []
    for n in (8, 16, 32):
        s = np.linspace(0, 1, n + 1)
        Y = _exact(s)
        _, exact = solver.colloc(s, Y, P)
        diffs.append(np.max(np.abs(solver.approximate_blocks(s, Y, P) - exact)))
    p = np.log2(np.array(diffs[:-1]) / np.array(diffs[1:]))
    assert np.all(np.abs(p - 3) < 0.3), (diffs, p)
    y, Pl = ca.SX.sym("y", 2), ca.SX.sym("P", 1)
    linear = CollocationSolver(ca.Function("lin", [y, Pl], [ca.vertcat(y[1], -9 * y[0])]),
                               2, 1, "linear_" + scheme.replace("-", ""), compile=False,
                               scheme=scheme)
    s = np.linspace(0, 1, 9)
    Y = np.column_stack([np.sin(3 * s), 3 * np.cos(3 * s)])
    _, exact = linear.colloc(s, Y, P)
    assert np.max(np.abs(linear.approximate_blocks(s, Y, P) - exact)) < 1e-14


@pytest.mark.parametrize("scheme", ["mirk6", "hermite-simpson"])
def test_a_refined_mesh_starts_from_the_interpolated_blocks(scheme):
    """With ``approximate_start`` every refined mesh's Newton begins with simplified
    steps with the interpolated blocks: the same meshes and solution (to 1e-10) as with
    exact Jacobians there, and fewer exact Jacobians evaluated."""
    solver, bc = _known_solution_problem(scheme)
    P = np.zeros(1)
    s = np.linspace(0, 1, 9)
    runs = {}
    for flag in (True, False):
        solver.approximate_start = flag
        runs[flag] = solver.solve(s, _exact(s) * 0.9, P, bc, tol=1e-8)
        assert runs[flag].success, runs[flag].message
    on, off = runs[True], runs[False]
    assert on.refinements >= 1 and on.refinements == off.refinements
    assert np.array_equal(on.s, off.s)
    assert np.max(np.abs(on.Y - off.Y)) < 1e-10
    assert on.approximations == on.refinements and off.approximations == 0
    assert on.jacobians < off.jacobians


@pytest.mark.parametrize("scheme", ["mirk6", "hermite-simpson"])
def test_a_coarse_start_stops_the_first_newton_early_and_ends_the_same(scheme):
    """``coarse_start``: the first mesh's Newton stops once its algebraic error is below
    tol (``loose``); the meshes and the solution (to 1e-12; the solutions are 4e-12 and
    1e-11 from the exact one) are those of the ordinary solve, in fewer Newton
    iterations.  Where
    the first mesh meets tol after all, the iteration resumes and ends where the
    ordinary one does (to 1e-12)."""
    solver, bc = _known_solution_problem(scheme)
    P = np.zeros(1)
    s = np.linspace(0, 1, 9)
    guess = _exact(s) * 0.5 + 0.1
    runs = {flag: solver.solve(s, guess, P, bc, tol=1e-8, coarse_start=flag)
            for flag in (False, True)}
    plain, coarse = runs[False], runs[True]
    assert plain.success and coarse.success, (plain.message, coarse.message)
    assert coarse.refinements == plain.refinements >= 1
    assert coarse.s.shape == plain.s.shape and np.max(np.abs(coarse.s - plain.s)) < 1e-12
    assert np.max(np.abs(coarse.Y - plain.Y)) < 1e-12
    assert coarse.newton_iterations < plain.newton_iterations
    # a tolerance the first mesh (64 intervals) meets: resumed to the ordinary end
    s = np.linspace(0, 1, 65)
    runs = {flag: solver.solve(s, _exact(s) * 0.5 + 0.1, P, bc, tol=1e-2,
                               coarse_start=flag) for flag in (False, True)}
    assert runs[True].refinements == runs[False].refinements == 0
    assert np.max(np.abs(runs[True].Y - runs[False].Y)) < 1e-12


def test_newton_loose_stops_within_its_bound():
    """``newton.newton`` with ``loose``: it ends early (``loose`` set) at an iterate
    within about ``loose`` of the fully converged one."""
    solver, bc = _known_solution_problem("mirk6")
    P = np.zeros(1)
    s = np.linspace(0, 1, 33)
    guess = _exact(s) * 0.5 + 0.1
    tight = solver.newton(s, guess, P, bc)
    early = solver.newton(s, guess, P, bc, loose=1e-6)
    assert tight.ok and not tight.loose
    assert early.ok and early.loose and early.iterations < tight.iterations
    scale = 1 + np.max(np.abs(tight.Y), axis=0)
    gap = np.max(np.abs(early.Y - tight.Y) / scale)
    assert 1e-15 < gap < 1e-6, gap


# ---------------------------------------------------------------------- linear solvers
from robust_traj.bvp import abd  # noqa: E402
from robust_traj.bvp.newton import BandedLU, linear_solver  # noqa: E402

needs_kernel = pytest.mark.skipif(abd.library() is None,
                                  reason="no C compiler for the block LU kernel")


def _random_abd(rng, N, m, nl):
    """Blocks like a collocation Jacobian's on a mesh of N intervals (-I and I plus
    random couplings of size 2/N, so that the solution stays of order one), random
    boundary-condition matrices, the dense matrix and a right-hand side."""
    J = 2.0 / N * rng.standard_normal((N, 2 * m, m))
    J[:, :m] -= np.eye(m)
    J[:, m:] += np.eye(m)
    Al, Ar = rng.standard_normal((nl, m)), rng.standard_normal((m - nl, m))
    n = (N + 1) * m
    A = np.zeros((n, n))
    A[:nl, :m] = Al
    for k in range(N):
        A[nl + k * m:nl + (k + 1) * m, k * m:(k + 2) * m] = J[k].T
    A[nl + N * m:, N * m:] = Ar
    bc = ((Al, np.zeros(nl)), (Ar, np.zeros(m - nl)))
    return J, bc, A, rng.standard_normal(n)


@needs_kernel
@pytest.mark.parametrize("N,m,nl", [(1, 3, 1), (7, 4, 2), (30, 6, 0), (25, 5, 5), (40, 8, 3)])
def test_block_lu_solves_like_the_dense_and_the_banded_lu(N, m, nl):
    rng = np.random.default_rng(N * 100 + m * 10 + nl)
    J, bc, A, b = _random_abd(rng, N, m, nl)
    exact = np.linalg.solve(A, b)
    block = abd.BlockLU(m).factor(J, bc).solve(b)
    banded = BandedLU(m).factor(J, bc).solve(b)
    size = np.max(np.abs(exact))
    assert np.linalg.cond(A) < 1e6
    assert np.max(np.abs(block - exact)) <= 1e-10 * size
    assert np.max(np.abs(block - banded)) <= 1e-10 * size
    # a wrong solve fails these bounds: the same system with one block changed
    J2 = J.copy()
    J2[N // 2, 0, 0] += 1.0
    assert np.max(np.abs(abd.BlockLU(m).factor(J2, bc).solve(b) - exact)) > 1e-6 * size


@needs_kernel
def test_block_lu_reports_a_singular_matrix():
    rng = np.random.default_rng(1)
    J, bc, A, b = _random_abd(rng, 6, 4, 2)
    (Al, bl), right = bc
    redundant = ((np.vstack([Al[:1], Al[:1]]), bl), right)  # two equal left conditions
    # (the elimination of the second by the first leaves an exact zero here; the banded
    # LU, pivoting on an interval row first, leaves round-off)
    assert abd.BlockLU(4).factor(J, redundant) is None
    J0 = J.copy()
    J0[3] = 0.0  # an interval whose residual does not depend on its nodes
    assert abd.BlockLU(4).factor(J0, bc) is None


def test_block_solver_falls_back_to_the_banded_lu_without_the_kernel(monkeypatch):
    monkeypatch.setattr(abd, "library", lambda: None)
    solver, note = linear_solver("block", 3)
    assert isinstance(solver, BandedLU) and "banded" in note
    with pytest.raises(ValueError):
        linear_solver("sparse", 3)


@needs_kernel
def test_a_compiler_that_refuses_the_cpu_flag_gets_the_portable_kernel(monkeypatch):
    """The kernel is compiled for this CPU; where the compiler refuses the flag it is
    compiled without it (a flag no compiler knows stands in for an unsupported one),
    and solves as the dense LU does, to the last bit as the CPU's build does (no fused
    multiply-adds: the same operations)."""
    native = abd.library()
    assert native is not None
    # the crane's sizes (m = 22, 11 left conditions), where the row updates vectorise
    J, bc, A, rhs = _random_abd(np.random.default_rng(5), 30, 22, 11)
    x_native = abd.BlockLU(22).factor(J, bc).solve(rhs)
    monkeypatch.setattr(abd, "_library", None)
    monkeypatch.setattr(abd, "_info", {})
    monkeypatch.setattr(abd, "NATIVE", ("-march=no-such-cpu-anywhere",))
    portable = abd.library()
    assert portable is not None and abd.info()["compiled"], abd.info()
    assert abd.info()["library"] != getattr(native, "_name", None)
    x = abd.BlockLU(22).factor(J, bc).solve(rhs)
    assert np.allclose(x, np.linalg.solve(A, rhs), rtol=1e-9, atol=1e-11)
    assert np.array_equal(x, x_native)


@needs_kernel
@pytest.mark.parametrize("scheme", ["mirk6", "hermite-simpson"])
def test_newton_iterates_agree_between_block_and_banded_lu(scheme):
    """The same Newton system solved by both (to 1e-10 relative), then the same iterates
    and solution from a poor guess."""
    solver, bc = _known_solution_problem(scheme)
    P = np.zeros(1)
    s = np.linspace(0, 1, 41) ** 1.3
    Y0 = _exact(s) * 0.7 + 0.05
    r, J = solver.colloc(s, Y0, P)
    left, right = solver._bc_residual(Y0, bc)
    R = np.concatenate([left, r.ravel(), right])
    x_block = abd.BlockLU(3).factor(J, bc).solve(R)
    x_banded = BandedLU(3).factor(J, bc).solve(R)
    assert np.max(np.abs(x_block - x_banded)) <= 1e-10 * np.max(np.abs(x_banded))
    runs = {}
    for kind in ("block", "banded"):
        solver.linear_solver = kind
        runs[kind] = solver.newton(s, Y0, P, bc)
        assert runs[kind].ok, runs[kind].message
    assert runs["block"].iterations == runs["banded"].iterations
    assert runs["block"].jacobians == runs["banded"].jacobians
    assert np.max(np.abs(runs["block"].Y - runs["banded"].Y)) <= 1e-12 * np.max(np.abs(Y0))


@pytest.mark.parametrize("kind", ["block", "banded"])
def test_a_warm_start_on_the_same_mesh_reuses_the_last_factors(kind):
    """Restarting from a converged solution on its own mesh takes one simplified step
    with the factors the solve ended with (no Jacobian), also from a perturbed start;
    on another mesh, or with reuse off, the Jacobian is evaluated again."""
    if kind == "block" and abd.library() is None:
        pytest.skip("no C compiler for the block LU kernel")
    solver, bc = _known_solution_problem("mirk6")
    solver.linear_solver = kind
    P = np.zeros(1)
    s = np.linspace(0, 1, 33)
    first = solver.solve(s, _exact(s) * 0.9, P, bc, tol=1e-4)
    assert first.success and first.jacobians >= 1
    again = solver.solve(first.s, first.Y, P, bc, tol=1e-4)
    assert again.success and again.jacobians == 0 and again.newton_iterations == 1
    assert np.max(np.abs(again.Y - first.Y)) < 1e-10
    nudged = solver.solve(first.s, first.Y + 1e-4 * np.sin(7 * first.s)[:, None], P, bc,
                          tol=1e-4)
    assert nudged.success and nudged.jacobians == 0 and nudged.newton_iterations > 1
    assert np.max(np.abs(nudged.Y - first.Y)) < 1e-9
    other = first.s.copy()
    other[1] *= 1.01
    assert solver.solve(other, first.Y, P, bc, tol=1e-4).jacobians >= 1
    solver.jacobian_reuse = False
    plain = solver.solve(first.s, first.Y, P, bc, tol=1e-4)
    assert plain.jacobians == 1 and np.max(np.abs(plain.Y - first.Y)) < 1e-10


@needs_kernel
def test_a_plan_costs_the_same_with_block_and_banded_lu():
    """A whole robust plan (joint, bounded: refinements and several Newton iterations),
    with interpreted functions, by both linear solvers."""
    from robust_traj.models import Joint
    from robust_traj.planning.planner import Planner
    pl = Planner(compile=False)
    joint = Joint()
    kw = dict(start=0.1, goal=0.0, duration=3.75, robust=("k",), u_max=2.5)
    prob = pl.problem(joint, ("k",), bounded=True)
    plans = {}
    for kind in ("banded", "block"):
        prob.solver.linear_solver = kind
        plans[kind] = pl.plan(joint, **kw)
        assert plans[kind].success, plans[kind].message
    a, b = plans["banded"], plans["block"]
    assert (a.mesh_nodes, a.newton_iterations) == (b.mesh_nodes, b.newton_iterations)
    assert b.cost == pytest.approx(a.cost, rel=1e-9)


def test_newton_ends_at_the_round_off_floor_of_its_residual():
    """A residual that cannot be evaluated more accurately than ~1e-9 (like an
    ill-conditioned system's round-off) and a Jacobian 0.1 % wrong (so that simplified
    steps are taken and stop contracting at that floor): Newton ends by a full step below
    the floor's 1e-8 instead of stalling in the monotonicity test (with a 1e-10
    threshold, 2 of these 20 runs failed and others took up to 10 iterations)."""
    from robust_traj.bvp.newton import newton
    N, m, nl = 10, 3, 1
    J, bc, A, b = _random_abd(np.random.default_rng(5), N, m, nl)
    exact = np.linalg.solve(A, b)
    for seed in range(20):
        noise = np.random.default_rng(seed)

        def residual(Yk):
            return A @ (Yk.ravel() - exact) + 3e-9 * noise.standard_normal(len(b))

        res = newton(lambda Yk: (residual(Yk), J * 1.001), residual, BandedLU(m),
                     exact.reshape(N + 1, m) + 1.0, bc)
        assert res.ok, (seed, res.message)
        assert res.iterations <= 6, seed
        assert np.max(np.abs(res.Y.ravel() - exact)) < 1e-6
