"""The range QP (``planning.range_qp``, DAQP through CasADi's conic) against what does
not share its code: a quadrature of the effort, the KKT conditions of its optimum (the
multipliers by least squares: a convex QP's global optimum), scipy's SLSQP on the same
QP, HiGHS (scipy's linprog) on its constraints for the infeasible case, and IPOPT on a
different transcription of the nonlinear problem (``ensemble.solve_ensemble``)."""
import numpy as np
import pytest
from scipy.integrate import quad, trapezoid  # np.trapezoid is numpy >= 2 only
from scipy.optimize import linprog, minimize

from robust_traj.models.scenarios import load_scenario
from robust_traj.planning.ensemble import solve_ensemble
from robust_traj.planning.linear_plants import dyadic_mesh, linearise_samples
from robust_traj.planning.range_qp import RangeQP, effort_matrix
from robust_traj.status import INFEASIBLE, SUCCESS
from robust_traj.verified.range_planner import (MARGIN, _values, plan_over_range,
                                                range_grid, range_problem)

CRANE = load_scenario("crane")
TOL, REL = 1e-3, 0.2  # the crane over L1 +-20 %, 1 mm, 3 s
MOVE = dict(start=CRANE.start, goal=CRANE.goal, duration=CRANE.duration,
            window=CRANE.residual_window)


def _problem(u_max=None):
    plant = CRANE.plant()
    prob = range_problem(plant, CRANE.parameters, ("L1",), range_grid((REL,)), **MOVE,
                         sway=plant.cost_sway, u_max=u_max)
    return prob, np.full(prob.lin.K, (1 - MARGIN) * TOL)


def _all_rows(qp, delta, tols):
    """Every residual row as ``-1 <= A v + b <= 1`` (A (K (M+1), N+1), b)."""
    A = (qp.R / tols[:, None, None]).reshape(-1, qp.R.shape[-1])
    b = ((qp.c + np.einsum("kmi,ki->km", qp.G, delta)) / tols[:, None]).ravel()
    return A, b


@pytest.fixture(scope="module")
def crane_qp():
    prob, tols = _problem()
    sol = prob.qp.solve(tols)
    assert sol.status == "solved", sol.message
    return prob, tols, sol


# ------------------------------------------------------------------ effort_matrix

def test_effort_matrix_is_the_integral_of_the_piecewise_linear_square():
    rng = np.random.default_rng(0)
    for t in (np.r_[0.0, np.sort(rng.uniform(0, 2.0, 15)), 2.0], dyadic_mesh(3.0, 0.002, 20, 1)):
        v = rng.normal(size=len(t))
        exact = sum(quad(lambda s: 0.5 * np.interp(s, t, v) ** 2, a, b, epsabs=0,
                         epsrel=1e-13)[0] for a, b in zip(t[:-1], t[1:]))
        Q = effort_matrix(t)
        assert 0.5 * v @ Q @ v == pytest.approx(exact, rel=1e-12)
        assert np.allclose(Q, Q.T) and np.all(np.linalg.eigvalsh(Q) > 0)
    # and a fine trapezoid on the crane's mesh, for the plan's own v
    prob, _ = _problem()
    t = prob.lin.t
    v = np.sin(np.pi * t / t[-1]) * np.cos(5 * t)
    fine = np.linspace(0, t[-1], 400001)
    trap = trapezoid(0.5 * np.interp(fine, t, v) ** 2, fine)
    assert 0.5 * v @ effort_matrix(t) @ v == pytest.approx(trap, rel=1e-9)


# ------------------------------------------------------------------ optimality

def _kkt(qp, v, delta, tols, u_max=None, at=1e-6):
    """The KKT certificate of ``v`` for the QP with every row: primal feasibility, and
    multipliers of the end equalities (free), of the rows at their bound and of the
    bounds at u_max (by least squares on Q v = -(E' nu + A_act' lam + lam_u)): the
    residual relative to |Q v| and each multiplier times the side of its row (> 0: it
    pushes the row inward)."""
    A, b = _all_rows(qp, delta, tols)
    s = A @ v + b
    assert np.max(np.abs(s)) <= 1 + 1e-8
    assert np.max(np.abs(qp.E @ v - qp.e)) < 1e-10
    rows = np.flatnonzero(np.abs(s) > 1 - at)
    cols = [qp.E.T, A[rows].T]
    sides = [np.sign(s[rows])]
    if u_max is not None:
        assert np.max(np.abs(v)) <= u_max * (1 + 1e-10)
        bound = np.flatnonzero(np.abs(v) > u_max * (1 - at))
        cols.append(np.eye(len(v))[:, bound])
        sides.append(np.sign(v[bound]))
    M = np.hstack(cols)
    g = qp.Q @ v
    x, *_ = np.linalg.lstsq(M, -g, rcond=None)
    residual = np.linalg.norm(M @ x + g) / np.linalg.norm(g)
    return residual, x[len(qp.e):] * np.concatenate(sides), rows


def test_the_qp_optimum_meets_the_kkt_conditions(crane_qp):
    """The QP with every row (41 plants x 144 times) at the solve's own corrections,
    solved once by DAQP: a KKT point (so the convex QP's global optimum).  Measured: 8
    rows at their bound (L1 x 0.8, 0.96, 0.98, 1.02, 1.2), residual 4e-13 of |Q v|,
    every multiplier on the inward side (the smallest 4e-4).  The exchange's own v (on
    578 of the rows, met within FEASIBILITY) has its effort within 1e-4."""
    prob, tols, sol = crane_qp
    qp = prob.qp
    v, status = qp._qp(np.ones(qp.c.shape, bool), sol.delta, tols)
    assert status == "solved"
    residual, signed, rows = _kkt(qp, v, sol.delta, tols)
    assert len(rows) >= 4
    assert residual < 1e-9
    assert np.all(signed > 0), signed
    effort = 0.5 * v @ qp.Q @ v
    assert sol.effort == pytest.approx(effort, rel=1e-4)
    assert np.all(sol.scaled <= 1 + 1e-3)


def test_the_bounded_qp_optimum_meets_the_kkt_conditions():
    """As above with u_max 0.3 (below the unbounded plan's peak 0.44): the bounds at
    u_max among the active constraints, their multipliers inward too.  Measured: 7 rows
    and 15 nodes at the bound, residual 4e-13, the smallest multiplier 1e-5; effort
    0.030814."""
    prob, tols = _problem(u_max=0.3)
    qp = prob.qp
    sol = qp.solve(tols)
    assert sol.status == "solved", sol.message
    v, status = qp._qp(np.ones(qp.c.shape, bool), sol.delta, tols)
    assert status == "solved"
    assert np.sum(np.abs(v) > 0.3 * (1 - 1e-6)) >= 1
    residual, signed, rows = _kkt(qp, v, sol.delta, tols, u_max=0.3)
    assert residual < 1e-9
    assert np.all(signed > 0), signed


def _small_qp(u_max):
    """Three plants (L1 x 1, 0.8, 1.2), 31 nodes, rows every 0.8 / omega_max."""
    plant = CRANE.plant()
    P = _values(plant, CRANE.parameters, ("L1",), np.array([[1.0], [0.8], [1.2]]))
    t = dyadic_mesh(CRANE.duration, float(P[0, plant.parameter_names.index("tau")]), 12, 1)
    lin = linearise_samples(plant, P, t, CRANE.goal, plant.cost_sway)
    e0 = np.array([plant.rest_state(CRANE.start, p) - plant.rest_state(CRANE.goal, p)
                   for p in P])
    return RangeQP(lin, e0, CRANE.residual_window, u_max, 0.8)


@pytest.mark.parametrize("u_max", [None, pytest.param(0.4, marks=pytest.mark.slow)])
def test_the_qp_optimum_matches_slsqp(u_max):
    """DAQP's optimum with every row against scipy's SLSQP on the same QP (in w = L' v,
    Q = L L', for a well-scaled Hessian), from v = 0: efforts equal to 1e-9 (measured
    1e-13 unbounded and with u_max 0.4, active), the nodal values to 1e-7.  (The bounded
    case is slow: 2-3 s of SLSQP; the KKT test above covers the bounds.)"""
    qp = _small_qp(u_max)
    tols = np.full(qp.lin.K, TOL)
    delta = np.zeros((qp.lin.K, qp.lin.n))
    v, status = qp._qp(np.ones(qp.c.shape, bool), delta, tols)
    assert status == "solved"
    A, b = _all_rows(qp, delta, tols)
    S = np.linalg.inv(np.linalg.cholesky(qp.Q).T)  # v = S w
    AS, ES = A @ S, qp.E @ S
    cons = [{"type": "eq", "fun": lambda w: ES @ w - qp.e, "jac": lambda w: ES},
            {"type": "ineq", "fun": lambda w: np.r_[1 - AS @ w - b, 1 + AS @ w + b],
             "jac": lambda w: np.vstack([-AS, AS])}]
    if u_max is not None:
        cons.append({"type": "ineq", "fun": lambda w: np.r_[u_max - S @ w, u_max + S @ w],
                     "jac": lambda w: np.vstack([-S, S])})
    res = minimize(lambda w: 0.5 * w @ w, np.zeros(len(v)), jac=lambda w: w,
                   constraints=cons, method="SLSQP", options={"ftol": 1e-15, "maxiter": 500})
    x = S @ res.x
    assert np.max(np.abs(A @ x + b)) <= 1 + 1e-7 and np.max(np.abs(qp.E @ x - qp.e)) < 1e-9
    assert 0.5 * x @ qp.Q @ x == pytest.approx(0.5 * v @ qp.Q @ v, rel=1e-9)
    assert np.max(np.abs(x - v)) < 1e-7 * np.max(np.abs(v))
    if u_max is not None:
        assert np.max(np.abs(v)) == pytest.approx(u_max, rel=1e-9)  # the bound is active


def test_without_rows_the_qp_is_the_closed_form():
    """No rows: the least effort with the end equalities alone, v = Q^-1 E' (E Q^-1 E')^-1 e."""
    qp = _small_qp(None)
    tols = np.full(qp.lin.K, TOL)
    v, status = qp._qp(np.zeros(qp.c.shape, bool), np.zeros((qp.lin.K, qp.lin.n)), tols)
    assert status == "solved"
    Qi = np.linalg.inv(qp.Q)
    closed = Qi @ qp.E.T @ np.linalg.solve(qp.E @ Qi @ qp.E.T, qp.e)
    assert np.max(np.abs(v - closed)) < 1e-9 * np.max(np.abs(closed))


# ------------------------------------------------------------------ infeasibility

def test_an_infeasible_tolerance_is_infeasible_for_highs_too():
    """1 mm over L1 +-20 % in 3 s with |v| <= 0.2: not refused before solving (the
    bound of ``range_bound`` does not rule it out), DAQP finds the QP infeasible, and so
    does HiGHS on the same constraints with every row (the end equalities, the bounds, the
    rows at the failing QP's corrections).  HiGHS's least max |v| over those
    constraints is 0.2023 (so 0.2 is 1 % short), and the planner succeeds at 0.205."""
    plant = CRANE.plant()
    out = plan_over_range(plant, CRANE.parameters, {"L1": REL}, TOL, **MOVE, u_max=0.2)
    assert out.status == INFEASIBLE and not out.success
    assert "QP" in out.message and "refused before solving" not in out.message
    prob, tols = _problem(u_max=0.2)
    qp = prob.qp
    sol = qp.solve(tols)
    assert sol.status == "infeasible", sol.message
    delta = np.zeros((prob.lin.K, prob.lin.n)) if sol.delta is None else sol.delta
    A, b = _all_rows(qp, delta, tols)
    n = A.shape[1]
    lp = linprog(np.zeros(n), A_ub=np.vstack([A, -A]), b_ub=np.r_[1 - b, 1 + b],
                 A_eq=qp.E, b_eq=qp.e, bounds=[(-0.2, 0.2)] * n, method="highs")
    assert lp.status == 2, lp.message
    # the least bound that admits a point: min s, |v_i| <= s, the same rows
    z = np.zeros((len(A), 1))
    eye, one = np.eye(n), np.ones((n, 1))
    lp = linprog(np.r_[np.zeros(n), 1.0],
                 A_ub=np.vstack([np.hstack([A, z]), np.hstack([-A, z]),
                                 np.hstack([eye, -one]), np.hstack([-eye, -one])]),
                 b_ub=np.r_[1 - b, 1 + b, np.zeros(2 * n)],
                 A_eq=np.hstack([qp.E, np.zeros((len(qp.e), 1))]), b_eq=qp.e,
                 bounds=[(None, None)] * n + [(0, None)], method="highs")
    assert lp.status == 0 and 0.2 < lp.fun < 0.205, lp.fun
    above = plan_over_range(plant, CRANE.parameters, {"L1": REL}, TOL, **MOVE, u_max=0.205)
    assert above.status == SUCCESS and above.worst <= TOL


# ------------------------------------------------------------------ against IPOPT

def test_the_effort_matches_the_ipopt_ensemble():
    """plan_over_range's effort (QP on the 41 grid plants, linearised with the
    remainder) against IPOPT on the nonlinear plants (Hermite-Simpson, v quadratic per
    interval: ``solve_ensemble``) at the plants where the QP's rows are active and the
    planning model, at the same tolerances (1 - MARGIN) tol.  Measured 0.0302752 against
    0.0302770 (6e-5)."""
    plant = CRANE.plant()
    out = plan_over_range(plant, CRANE.parameters, {"L1": REL}, TOL, **MOVE)
    assert out.status == SUCCESS
    factors = np.array([[1.0], [0.8], [0.96], [0.98], [1.02], [1.2]])
    P = _values(plant, CRANE.parameters, ("L1",), factors)
    ens = solve_ensemble(plant, P, np.full(len(P), (1 - MARGIN) * TOL), **MOVE,
                         exact=False)
    assert ens.plan.success, ens.status
    assert np.all(ens.linear_residual <= (1 - MARGIN) * TOL * (1 + 1e-6))
    assert out.effort == pytest.approx(ens.plan.effort, rel=1e-3)
