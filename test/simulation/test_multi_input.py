"""Simulators with several inputs (the hoist: the cart's and the cable's acceleration
references): a vector PPoly through solve_ivp and through the compiled DOP853 chunks,
the batch, the sensitivities against finite differences of re-simulations."""
from types import SimpleNamespace

import numpy as np
import pytest
from numpy.polynomial import polynomial as P
from scipy.interpolate import PPoly

from robust_traj.models import Hoist
from robust_traj.planning.sensitivities import augment
from robust_traj.simulation.simulate import (simulate, simulate_batch, simulate_compiled,
                                             simulate_sensitivities,
                                             simulate_sensitivities_compiled)
from robust_traj.simulation.verify import plan_reference

HOIST = Hoist()
TF = 3.0
START, GOAL = (0.0, 0.8), (0.3, 0.47)  # the hoist scenario's move


def _quintic_acceleration(distance, tf):
    """y'' of the rest-to-rest quintic y = D (10 s^3 - 15 s^4 + 6 s^5), s = t / tf, as a
    power series in t (lowest power first)."""
    return np.array([0.0, 60.0, -180.0 / tf, 120.0 / tf**2]) * distance / tf**3


def _vector_ppoly(series, breaks):
    """The polynomials ``series`` (power series in t) as one vector PPoly on ``breaks``:
    coefficients (k, intervals, len(series)), Taylor expansions at each left break."""
    k = max(len(s) for s in series)
    c = np.zeros((k, len(breaks) - 1, len(series)))
    for j, s in enumerate(series):
        q = np.pad(np.asarray(s, float), (0, k - len(s)))
        for d in range(k):
            c[k - 1 - d, :, j] = P.polyval(np.asarray(breaks[:-1]), q) / np.prod(
                np.arange(1, d + 1))
            q = np.pad(P.polyder(q), (0, 1))
    return PPoly(c, np.asarray(breaks, float))


@pytest.fixture(scope="module")
def reference():
    D = np.subtract(GOAL, START)
    return _vector_ppoly([_quintic_acceleration(D[0], TF), _quintic_acceleration(D[1], TF)],
                         np.linspace(0.0, TF, 7))


def test_the_vector_reference_is_the_plans(reference):
    """``plan_reference`` of a vector PPoly gives one value per input, equal to the PPoly
    (and to the quintics it was built from); a scalar PPoly keeps its float path."""
    v = plan_reference(SimpleNamespace(v_poly=reference))
    for t in (0.0, 0.3, 1.0, 1.5, 2.99, TF):
        out = v(t)
        assert isinstance(out, np.ndarray) and out.shape == (2,)
        assert np.allclose(out, reference(t), rtol=1e-14, atol=1e-15)
    assert v(1.2)[1] == pytest.approx(P.polyval(1.2, _quintic_acceleration(-0.33, TF)))
    scalar = PPoly(reference.c[:, :, 0], reference.x)
    w = plan_reference(SimpleNamespace(v_poly=scalar))(1.2)
    assert isinstance(w, float) and w == pytest.approx(float(scalar(1.2)), rel=1e-14)


def test_two_inputs_solve_ivp_and_compiled_agree(reference):
    """The scenario's move (0.3 m of travel, the cable from 0.8 m to 0.47 m in 3 s, quintic
    references) and 1 s after: ``simulate`` (solve_ivp through numpy) and
    ``simulate_compiled`` (fixed DOP853 steps in C, on the PPoly's breaks) agree to 1e-6
    of each state's range; the rigid coordinates end at the goal; ``v`` is (T, 2)."""
    p = HOIST.parameter_vector()
    x0 = HOIST.rest_state(START)
    a = simulate(HOIST, p, plan_reference(SimpleNamespace(v_poly=reference)), TF,
                 t_end=TF + 1.0, x0=x0, dt=1e-3)
    b = simulate_compiled(HOIST, p, reference, TF, t_end=TF + 1.0, x0=x0, dt=1e-3,
                          breakpoints=reference.x)
    assert np.array_equal(a.t, b.t) and a.v.shape == b.v.shape == (len(a.t), 2)
    assert np.allclose(a.v, b.v, rtol=1e-14, atol=1e-15)
    assert not a.v[a.t >= TF].any()
    scale = np.max(np.abs(a.x), axis=0)
    assert np.all(np.max(np.abs(a.x - b.x), axis=0) <= 1e-6 * scale)
    assert a.x[-1, 4] == pytest.approx(GOAL[0], abs=1e-9)
    assert a.x[-1, 7] == pytest.approx(GOAL[1], abs=1e-9)
    assert np.max(np.abs(a.x[:, 0])) > 1e-3  # it swings


def test_batch_of_two_inputs_is_each_simulation(reference):
    """``simulate_batch`` of the hoist at two parameter sets equals ``simulate`` of each
    (one error control for both): the mechanical states to 1e-7 of their range, the
    lagged inputs to 1e-5 (after the move, the 2 ms lag's state between solve_ivp's steps
    is the least accurate: 4e-7 m/s^2 from rtol 1e-13, as for the crane)."""
    ref = plan_reference(SimpleNamespace(v_poly=reference))
    P2 = np.array([HOIST.parameter_vector(), HOIST.parameter_vector({"L2": 0.5, "dL": -0.1})])
    x0 = HOIST.rest_state(START)
    t, Y = simulate_batch(HOIST, P2, ref, TF, t_end=TF + 0.5, x0=x0, dt=1e-2)
    lags = [i for _, _, i in HOIST.actuated]
    for k in range(2):
        one = simulate(HOIST, P2[k], ref, TF, t_end=TF + 0.5, x0=x0, dt=1e-2)
        assert np.array_equal(t, one.t)
        error = np.max(np.abs(Y[k].T - one.x), axis=0) / np.max(np.abs(one.x), axis=0)
        assert np.all(np.delete(error, lags) <= 1e-7) and np.all(error[lags] <= 1e-5)


def test_sensitivities_match_finite_differences(reference):
    """The planner's ``augment`` builds the hoist's sensitivities to L2 and dL (the
    pendulum's rows only: the drives do not depend on them); S from
    ``simulate_sensitivities`` (and its compiled twin) equals central differences of
    re-simulations at mu (1 +- 1e-5) over the whole move, to 1e-7 of max |S| (measured
    6e-10 and 2e-9; the drives' lags slowed to 20 ms, which only makes solve_ivp at
    rtol 1e-12 eight times faster).  The compiled S agree with it to 1e-6."""
    aug = augment(HOIST, ["L2", "dL"])
    assert aug.rows == {"L2": [0, 1, 2, 3], "dL": [0, 1, 2, 3]}
    p = HOIST.parameter_vector({"dL": 0.05, "tau": 0.02, "tau_h": 0.02})  # dL != 0: mu (1 +- 1e-5)
    x0 = HOIST.rest_state(START)
    ref = plan_reference(SimpleNamespace(v_poly=reference))
    tol = dict(rtol=1e-12, atol=1e-14)
    t, S = simulate_sensitivities(HOIST, ["L2", "dL"], p, ref, TF, x0=x0, dt=1e-2, **tol)
    tc, Sc = simulate_sensitivities_compiled(HOIST, ["L2", "dL"], p, reference, TF, x0=x0,
                                             dt=1e-2, breakpoints=reference.x)
    assert np.array_equal(t, tc)
    for name in ("L2", "dL"):
        j = HOIST.parameter_names.index(name)
        h = p[j] * 1e-5
        runs = []
        for sign in (1, -1):
            q = p.copy()
            q[j] += sign * h
            runs.append(simulate(HOIST, q, ref, TF, x0=x0, dt=1e-2, **tol).x)
        fd = (runs[0] - runs[1]) / (2 * h)
        scale = np.max(np.abs(S[name]))
        assert scale > 0.1
        assert np.max(np.abs(fd - S[name])) < 1e-7 * scale, name
        assert np.max(np.abs(Sc[name] - S[name])) < 1e-6 * scale, name
