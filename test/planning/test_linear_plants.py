"""The sampled plants of the range QP (``planning.linear_plants``) against independent
numerics: scipy's ``expm`` for the batched exponentials, solve_ivp of the linear system
``e' = A e + B v(t)`` (the same piecewise-linear v, integrated interval by interval) for
the exact discretisation, finite differences of the numpy right-hand side for the
Jacobians, and solve_ivp of the full nonlinear model (``plant.rhs_numeric``) for the
remainder's first-order correction of the end state."""
import numpy as np
import pytest
from scipy.integrate import solve_ivp
from scipy.linalg import expm

from robust_traj.models import Crane
from robust_traj.models.scenarios import load_scenario
from robust_traj.planning.linear_plants import (batched_expm_at, dyadic_mesh,
                                                linearise_samples)
from robust_traj.verified.range_planner import MARGIN, range_grid, range_problem

CRANE = load_scenario("crane")
BEAM = load_scenario("beam")
RTOL = 1e-12  # the independent integrations' (DOP853)


def _samples(sc, name, factors):
    plant = sc.plant() if sc is BEAM else Crane()
    p0 = plant.parameter_vector(sc.parameters)
    P = np.tile(p0, (len(factors), 1))
    P[:, plant.parameter_names.index(name)] *= factors
    return plant, P


def _lin(sc, name, factors, n_mid=20, per_level=1):
    plant, P = _samples(sc, name, factors)
    tau = float(P[0, plant.parameter_names.index("tau")])
    t = dyadic_mesh(sc.duration, tau, n_mid, per_level)
    return linearise_samples(plant, P, t, sc.goal, plant.cost_sway)


def _piecewise_linear(t, v):
    return lambda s: np.interp(s, t, v)


def _integrate_nodes(rhs, t, x0):
    """The state at every node of ``t``, solve_ivp interval by interval (the reference is
    smooth inside each)."""
    out = [np.asarray(x0, float)]
    for a, b in zip(t[:-1], t[1:]):
        sol = solve_ivp(rhs, (a, b), out[-1], method="DOP853", rtol=RTOL, atol=1e-15)
        assert sol.success, sol.message
        out.append(sol.y[:, -1])
    return np.array(out)


# ------------------------------------------------------------------ batched_expm_at

def _rel(a, b):
    return float(np.max(np.abs(a - b)) / np.max(np.abs(b)))


@pytest.mark.parametrize("widths", [
    [0.01, 0.02, 0.04, 0.08, 0.01, 0.32],   # dyadic, repeated, a level skipped
    [0.32, 0.04, 0.01],                      # dyadic, unsorted
    [0.01, 0.03, 0.05],                      # not dyadic: each on its own (scipy)
    [0.1, 0.1 * (1 + 1e-3)],                 # 1e-3 off a power of two: not dyadic
    [0.1, 0.2 * (1 + 1e-8), 0.4],            # 1e-8 off: not dyadic either (squarings
])                                           # would give expm at 0.2, 1e-7 off here)
def test_batched_expm_matches_scipy_on_random_matrices(widths):
    rng = np.random.default_rng(1)
    Z = rng.normal(size=(4, 6, 6)) * np.array([1.0, 3.0, 10.0, 30.0])[:, None, None]
    out = batched_expm_at(Z, widths)
    assert out.shape == (4, len(widths), 6, 6)
    for k in range(4):
        for j, w in enumerate(widths):
            assert _rel(out[k, j], expm(Z[k] * w)) < 1e-11, (k, w)


def test_batched_expm_scales_large_norms():
    """||Z w|| in the hundreds (squarings by the dozen): still scipy's to ~1e-10, on a
    stable matrix (whose exponential is small) and a skew one (norm 1)."""
    rng = np.random.default_rng(2)
    S = rng.normal(size=(5, 5))
    skew = (S - S.T) * 40.0
    stable = -np.eye(5) * 50.0 + S * 5.0
    Z = np.array([skew, stable])
    widths = [0.5, 1.0, 4.0]
    out = batched_expm_at(Z, widths)
    for k in range(2):
        for j, w in enumerate(widths):
            ref = expm(Z[k] * w)
            err = np.max(np.abs(out[k, j] - ref))
            assert err < 1e-9 * max(1.0, np.max(np.abs(ref))), (k, w, err)


def test_batched_expm_of_the_plants_augmented_matrices():
    """The crane's and the beam's augmented [[A, B, 0], [0, 0, 1], [0, 0, 0]] on their
    dyadic meshes' widths (the drive lag's -1/tau makes them stiff)."""
    for sc, name in ((CRANE, "L1"), (BEAM, "m_p")):
        lin = _lin(sc, name, [0.8, 1.0, 1.2])
        n = lin.n
        Z = np.zeros((lin.K, n + 2, n + 2))
        Z[:, :n, :n], Z[:, :n, n], Z[:, n, n + 1] = lin.A, lin.B, 1.0
        h = np.diff(lin.t)
        widths = h.min() * 2.0 ** np.unique(np.round(np.log2(h / h.min())))
        assert len(widths) >= 4
        out = batched_expm_at(Z, widths)
        for k in range(lin.K):
            for j, w in enumerate(widths):
                assert _rel(out[k, j], expm(Z[k] * w)) < 1e-11, (sc.name, k, w)


# ------------------------------------------------------------------ dyadic_mesh

@pytest.mark.parametrize("tf, layer, n_mid, per_level", [
    (3.0, 0.002, 50, 1), (3.0, 0.002, 100, 2), (1.0, 0.02, 50, 1), (2.0, 0.3, 10, 3),
    (1.0, 1e-5, 20, 2)])
def test_dyadic_mesh(tf, layer, n_mid, per_level):
    t = dyadic_mesh(tf, layer, n_mid, per_level)
    h = np.diff(t)
    assert t[0] == 0.0 and t[-1] == tf and np.all(h > 0)
    assert h.sum() == pytest.approx(tf, rel=1e-14)
    ratio = h / h.min()
    assert np.allclose(ratio, 2.0 ** np.round(np.log2(ratio)), rtol=1e-9, atol=0)
    levels = len(np.unique(np.round(np.log2(ratio)))) - 1
    assert h.min() < layer / 4
    # one level fewer (its h a little wider) would not have gone below layer / 4
    fewer = tf / (n_mid + 2 * per_level * (1 - 2.0 ** -(levels - 1))) / 2 ** (levels - 1)
    assert fewer >= layer / 4
    big = np.isclose(h, h.max(), rtol=1e-9)
    assert big.sum() == n_mid
    middle = np.flatnonzero(big)
    assert np.all(np.diff(middle) == 1)  # the uniform intervals in one block, in the middle
    assert len(h) == n_mid + 2 * per_level * levels
    assert np.allclose(h, h[::-1], rtol=1e-9)  # graded alike towards both ends
    assert np.all(np.diff(h[:middle[0] + 1]) >= -1e-15)  # widening towards the middle


def test_dyadic_mesh_without_a_layer_is_uniform():
    t = dyadic_mesh(3.0, 0.0, 40)
    assert len(t) == 41 and t[-1] == 3.0
    assert np.allclose(np.diff(t), 3.0 / 40, rtol=1e-12)


# ------------------------------------------------------------------ the discretisation

def _fd_jacobians(plant, p, x, eps=1e-6):
    n = len(x)
    A = np.empty((n, n))
    for j in range(n):
        d = np.zeros(n)
        d[j] = eps
        A[:, j] = (plant.rhs_numeric(x + d, 0.0, p) - plant.rhs_numeric(x - d, 0.0, p)) / (2 * eps)
    B = (plant.rhs_numeric(x, eps, p) - plant.rhs_numeric(x, -eps, p)) / (2 * eps)
    return A, B


@pytest.mark.parametrize("sc, name", [(CRANE, "L1"), (BEAM, "m_p")], ids=["crane", "beam"])
def test_jacobians_match_finite_differences(sc, name):
    lin = _lin(sc, name, [0.8, 1.0, 1.3])
    for k, (p, x) in enumerate(zip(lin.P, lin.rest())):
        A, B = _fd_jacobians(lin.plant, p, x)
        scale = np.max(np.abs(lin.A[k]))
        assert np.max(np.abs(A - lin.A[k])) < 1e-7 * scale
        assert np.max(np.abs(B - lin.B[k])) < 1e-7 * np.max(np.abs(lin.B[k]))


@pytest.mark.parametrize("sc, name", [(CRANE, "L1"), (BEAM, "m_p")], ids=["crane", "beam"])
def test_terminal_map_and_node_deviations_match_solve_ivp(sc, name):
    """``e_N = Psi_0 e0 + T v`` and the forward recursion at every node against solve_ivp
    of e' = A e + B v(t) with v linear between the nodes; ``Psi_i`` against the closed
    form expm(A (tf - t_i))."""
    lin = _lin(sc, name, [0.8, 1.2])
    rng = np.random.default_rng(3)
    t = lin.t
    v = rng.normal(size=len(t))
    e0 = rng.normal(size=(lin.K, lin.n)) * 1e-2
    nodes = lin.node_deviations(e0, v)
    end = lin.end_deviation(e0, v)
    vf = _piecewise_linear(t, v)
    for k in range(lin.K):
        A, B = lin.A[k], lin.B[k]
        ref = _integrate_nodes(lambda s, e: A @ e + B * vf(s), t, e0[k])
        scale = np.max(np.abs(ref))
        assert np.max(np.abs(nodes[k] - ref)) < 1e-9 * scale
        assert np.max(np.abs(end[k] - ref[-1])) < 1e-9 * scale
        # the terminal map alone (e0 = 0) and the propagators alone (v = 0)
        ref_v = _integrate_nodes(lambda s, e: A @ e + B * vf(s), t, np.zeros(lin.n))[-1]
        assert np.max(np.abs(lin.T[k] @ v - ref_v)) < 1e-9 * np.max(np.abs(ref_v))
        for i in (0, 1, len(t) // 2, len(t) - 2, len(t) - 1):
            closed = expm(A * (t[-1] - t[i]))
            assert _rel(lin.Psi[k, i], closed) < 3e-10, i  # measured 5e-11


def test_terminal_map_columns_are_the_hat_functions_responses():
    """Column i of T: the end state left by v the hat function of node i (1 there, 0 at
    the other nodes), by solve_ivp on the crane's stiffest end layer and its middle."""
    lin = _lin(CRANE, "L1", [1.0])
    A, B = lin.A[0], lin.B[0]
    t = lin.t
    for i in (0, 1, 3, len(t) // 2, len(t) - 1):
        hat = np.zeros(len(t))
        hat[i] = 1.0
        vf = _piecewise_linear(t, hat)
        lo, hi = max(i - 1, 0), min(i + 1, len(t) - 1)
        # the hat is 0 outside [t_lo, t_hi]: integrate there, then the free response
        seg = _integrate_nodes(lambda s, e: A @ e + B * vf(s), t[lo:hi + 1], np.zeros(lin.n))
        ref = expm(A * (t[-1] - t[hi])) @ seg[-1]
        assert np.max(np.abs(lin.T[0][:, i] - ref)) < 1e-9 * np.max(np.abs(ref)), i


# ------------------------------------------------------------------ the remainder

@pytest.fixture(scope="module")
def crane_range_plan():
    """The QP's plan of the crane over L1 +-20 %, 1 mm, 3 s (range_planner's problem)."""
    plant = CRANE.plant()
    prob = range_problem(plant, CRANE.parameters, ("L1",), range_grid((0.2,)),
                         start=CRANE.start, goal=CRANE.goal, duration=CRANE.duration,
                         window=CRANE.residual_window, sway=plant.cost_sway)
    sol = prob.qp.solve(np.full(prob.lin.K, (1 - MARGIN) * 1e-3))
    assert sol.status == "solved", sol.message
    return prob, sol


def _nonlinear_end(plant, p, t, v, x0):
    vf = _piecewise_linear(t, v)
    return _integrate_nodes(lambda s, x: plant.rhs_numeric(x, float(vf(s)), p), t, x0)[-1]


def test_remainder_correction_matches_the_nonlinear_model(crane_range_plan):
    """x_lin(tf) + delta against solve_ivp of the full nonlinear crane under the plan's
    v, at every eighth grid plant (the planning model and both ends of the range among
    them).  Measured: the end state off by 3-8e-6 without delta and 1-3e-7 with (the
    trapezoid on the mesh's intervals and the neglected second order); the residual
    rows (the sway over the window, what the QP bounds at 1 mm) off by 0.9-1.2e-6 m
    without and up to 5e-8 m with (40 mesh intervals), at most 5 % of it."""
    prob, sol = crane_range_plan
    lin, plant, G = prob.lin, prob.plant, prob.qp.G
    end = lin.end_deviation(prob.e0, sol.v)
    rest = lin.rest()
    factors = prob.factors[:, 0]
    picked = list(range(0, lin.K, 8)) + [int(np.argmin(factors)), int(np.argmax(factors))]
    for k in sorted(set(picked)):
        x0 = prob.e0[k] + rest[k]
        exact = _nonlinear_end(plant, lin.P[k], lin.t, sol.v, x0) - rest[k]
        without = np.max(np.abs(end[k] - exact))
        with_delta = np.max(np.abs(end[k] + sol.delta[k] - exact))
        assert 1e-6 < without < 1e-4, (factors[k], without)
        assert with_delta < 0.15 * without and with_delta < 5e-7, (factors[k], with_delta)
        rows_without = np.max(np.abs(G[k] @ (end[k] - exact)))
        rows_with = np.max(np.abs(G[k] @ (end[k] + sol.delta[k] - exact)))
        assert 5e-7 < rows_without < 1e-5, (factors[k], rows_without)
        assert rows_with < 0.08 * rows_without and rows_with < 1e-7, (factors[k], rows_with)
        # sol.delta is that of sol.v itself (the fixed point's last step), to the Picard
        # iteration's settling (another call starts from the last one's trajectory)
        assert np.allclose(prob.qp.correction(sol.v, np.full(lin.K, (1 - MARGIN) * 1e-3))[k],
                           sol.delta[k], rtol=0, atol=1e-10)


def test_the_beam_is_linear_and_its_remainder_is_zero():
    """The beam's right-hand side is linear in (x, v) (by the numpy model, at random
    states far from rest), so its remainder and delta vanish; the linearised end state is
    then the nonlinear model's."""
    lin = _lin(BEAM, "m_p", [0.5, 1.0, 1.5])
    plant = lin.plant
    rng = np.random.default_rng(4)
    for k, (p, rest) in enumerate(zip(lin.P, lin.rest())):
        f0 = plant.rhs_numeric(rest, 0.0, p)
        assert np.max(np.abs(f0)) < 1e-12  # rest is an equilibrium
        for _ in range(3):
            e = rng.normal(size=lin.n) * np.r_[np.full(lin.n - 3, 0.1), 1.0, 1.0, 10.0]
            u = rng.normal() * 10
            f = plant.rhs_numeric(rest + e, u, p)
            lin_f = lin.A[k] @ e + lin.B[k] * u
            assert np.max(np.abs(f - lin_f)) < 1e-9 * np.max(np.abs(f))
    t = lin.t
    v = 10 * np.sin(2 * np.pi * t / t[-1])
    e0 = np.array([plant.rest_state(BEAM.start, p) - r for p, r in zip(lin.P, lin.rest())])
    delta = lin.remainder_correction(e0, v)
    end = lin.end_deviation(e0, v)
    assert np.max(np.abs(delta)) < 1e-12 * np.max(np.abs(end))
    exact = _nonlinear_end(plant, lin.P[2], t, v, e0[2] + lin.rest()[2]) - lin.rest()[2]
    assert np.max(np.abs(end[2] - exact)) < 1e-9 * np.max(np.abs(exact))


def test_a_mesh_that_is_not_dyadic():
    """Random nodes (every width its own exponential, scipy's): the terminal map still
    matches solve_ivp."""
    plant, P = _samples(CRANE, "L1", [1.1])
    rng = np.random.default_rng(5)
    t = np.r_[0.0, np.sort(rng.uniform(0, CRANE.duration, 25)), CRANE.duration]
    lin = linearise_samples(plant, P, t, CRANE.goal, plant.cost_sway)
    v = rng.normal(size=len(t))
    vf = _piecewise_linear(t, v)
    A, B = lin.A[0], lin.B[0]
    ref = _integrate_nodes(lambda s, e: A @ e + B * vf(s), t, np.zeros(lin.n))
    assert np.max(np.abs(lin.node_deviations(np.zeros((1, lin.n)), v)[0] - ref)) \
        < 1e-9 * np.max(np.abs(ref))
    assert np.max(np.abs(lin.T[0] @ v - ref[-1])) < 1e-9 * np.max(np.abs(ref[-1]))
