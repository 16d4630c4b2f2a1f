"""The hoist plant (the crane hoisting while it travels), checked against what does not
come from its own derivation: the crane at constant cable length, Newton's second law
for the two point masses, the energy the drives put in, the double pendulum's
closed-form normal modes and the adiabatic law of a pendulum whose cable is reeled in."""
import math

import numpy as np
import pytest
from scipy.integrate import solve_ivp

from robust_traj.errors import InputError
from robust_traj.models import Crane, Hoist, make_plant
from robust_traj.models.modes import linearised_modes
from robust_traj.models.scenarios import load_scenario
from robust_traj.simulation.simulate import simulate

HOIST = Hoist()
UP = np.array([0.0, 1.0])


def _random_states(rng, n, scale=0.5):
    X = rng.normal(scale=scale, size=(n, HOIST.n_states))
    X[:, 7] = 0.3 + np.abs(X[:, 7])  # a cable length that keeps L1 = l + dL > 0
    return X


def _kinematics(x, xdot, pvals):
    """Positions, velocities and accelerations of the hook (1) and payload (2), written
    from the geometry alone: e_r(phi) = (sin phi, -cos phi) along a cable, e_t(phi) =
    (cos phi, sin phi) across it, L1 = l + dL,

        r1 = (y, 0) + L1 e_r(phi1),  r2 = r1 + L2 e_r(phi2)
        r1'' = (y'', 0) + (L1'' - L1 phi1'^2) e_r1 + (2 L1' phi1' + L1 phi1'') e_t1
        r2'' = r1'' + L2 phi2'' e_t2 - L2 phi2'^2 e_r2

    with the accelerations y'' = a, L1'' = ah, phi'' from ``xdot``."""
    L2, dL = pvals[0], pvals[6]
    th1, th2, w1, w2, y, dy, a, ell, dl, ah = x
    p1, p2, d1, d2 = th1, th1 + th2, w1, w1 + w2
    dd1, dd2 = xdot[2], xdot[2] + xdot[3]
    L1 = ell + dL
    er1, er2 = np.array([math.sin(p1), -math.cos(p1)]), np.array([math.sin(p2), -math.cos(p2)])
    et1, et2 = np.array([math.cos(p1), math.sin(p1)]), np.array([math.cos(p2), math.sin(p2)])
    r1 = np.array([y, 0.0]) + L1 * er1
    r2 = r1 + L2 * er2
    v1 = np.array([dy, 0.0]) + dl * er1 + L1 * d1 * et1
    v2 = v1 + L2 * d2 * et2
    a1 = np.array([a, 0.0]) + (ah - L1 * d1**2) * er1 + (2 * dl * d1 + L1 * dd1) * et1
    a2 = a1 + L2 * dd2 * et2 - L2 * d2**2 * er2
    return dict(r1=r1, r2=r2, v1=v1, v2=v2, a1=a1, a2=a2, er1=er1, et1=et1, et2=et2)


def test_at_constant_cable_length_it_is_the_crane():
    """With the cable held (l' = 0, ah = 0, v1 = 0) the hoist's right-hand side is the
    crane's with L1 = l + dL, to 1e-12, at random states and offsets; the cable's rows
    stay at rest."""
    crane = Crane()
    rng = np.random.default_rng(5)
    for x in _random_states(rng, 20):
        x[8] = x[9] = 0.0
        dL = rng.uniform(-0.2, 0.2)
        p = HOIST.parameter_vector({"dL": dL, "L2": rng.uniform(0.1, 1.0),
                                    "m1": rng.uniform(0.1, 2.0), "m2": rng.uniform(0.1, 2.0)})
        pc = crane.parameter_vector({"L1": x[7] + dL, "L2": p[0], "m1": p[1], "m2": p[2]})
        v0 = rng.normal()
        out = HOIST.rhs_numeric(x, np.array([v0, 0.0]), p)
        assert np.allclose(out[:7], crane.rhs_numeric(x[:7], v0, pc), rtol=1e-12, atol=1e-12)
        assert np.array_equal(out[7:], [0.0, 0.0, 0.0])


def test_casadi_rhs_numeric_and_batch_agree():
    """CasADi's f (the planner's), ``rhs_numeric`` and ``batch_rhs`` (the simulators') at
    random states with both inputs non-zero, and the sway expression against
    ``sway_numeric``."""
    f = HOIST.function()
    rng = np.random.default_rng(6)
    p = HOIST.parameter_vector({"dL": -0.13, "tau_h": 0.03})
    X = _random_states(rng, 8)
    batch = HOIST.batch_rhs(np.tile(p[:, None], (1, len(X))))
    import casadi as ca
    sway = ca.Function("s", [HOIST.x, HOIST.p], [HOIST.sways["physical"].expr])
    v = rng.normal(size=2)
    B = batch(X.T, v)
    for k, x in enumerate(X):
        ref = np.array(f(x, v, p)).ravel()
        assert np.allclose(HOIST.rhs_numeric(x, v, p), ref, rtol=1e-12, atol=1e-12)
        assert np.allclose(B[:, k], ref, rtol=1e-12, atol=1e-12)
        assert HOIST.sway_numeric(x, "physical", p) == pytest.approx(float(sway(x, p)),
                                                                    abs=1e-14)
    assert np.allclose(HOIST.sway_numeric(X.T, "physical", p),
                       (X[:, 7] - 0.13) * np.sin(X[:, 0]) + 0.391 * np.sin(X[:, 0] + X[:, 1]))


def test_newton_across_the_cables():
    """Newton's second law for the point masses, with the geometry written here: the
    only forces on them are gravity and the two cables' pulls along themselves, so the
    payload's m2 (r2'' + g e_z) and both masses' m1 r1'' + m2 r2'' + M g e_z (the lower
    cable is internal) have no component across their cables.  Holds at random states,
    rates and inputs to 1e-12 (N per unit mass scale)."""
    rng = np.random.default_rng(7)
    p = HOIST.parameter_vector({"dL": 0.07})
    m1, m2, g = p[1], p[2], p[3]
    for x in _random_states(rng, 20):
        k = _kinematics(x, HOIST.rhs_numeric(x, rng.normal(size=2), p), p)
        total = m1 * k["a1"] + m2 * k["a2"] + (m1 + m2) * g * UP
        assert abs(total @ k["et1"]) < 1e-12
        assert abs(m2 * (k["a2"] + g * UP) @ k["et2"]) < 1e-12


def test_energy_changes_by_the_drives_work():
    """E = T + V of the two point masses (positions and velocities from the geometry,
    ``_kinematics``) changes by exactly the work of the drives, W = int (F_y y' + F_l l')
    dt.  The forces come from Newton: the net non-gravity force on the masses,
    F = m1 r1'' + m2 r2'' + M g e_z, is the upper cable's pull (the lower cable is
    internal); the trolley supplies its horizontal part F_y = F . e_x and the hoist its
    part along the cable F_l = F . e_r1 (and F . e_t1 = 0, above).  W is integrated with
    the state (solve_ivp, DOP853, rtol 1e-11) over 6 s of travel and hoisting under smooth
    references from a swinging start; |E - E(0) - W| <= 1e-11 J against an energy that
    varies by 1.87 J (measured 9e-13 J)."""
    p = HOIST.parameter_vector({"dL": 0.05, "tau": 0.05, "tau_h": 0.05})  # lags less stiff
    m1, m2, g = p[1], p[2], p[3]

    def ref(t):
        return np.array([0.8 * math.sin(2.0 * t) + 0.5 * math.sin(5.3 * t + 0.4),
                         -0.15 * 1.7**2 * math.cos(1.7 * t) + 0.1 * math.sin(3.1 * t)])

    def rhs(t, z):
        x = z[:10]
        xdot = HOIST.rhs_numeric(x, ref(t), p)
        k = _kinematics(x, xdot, p)
        F = m1 * k["a1"] + m2 * k["a2"] + (m1 + m2) * g * UP
        return np.append(xdot, F[0] * x[5] + (F @ k["er1"]) * x[8])

    def energy(x):
        k = _kinematics(x, np.zeros(10), p)
        return (0.5 * m1 * k["v1"] @ k["v1"] + 0.5 * m2 * k["v2"] @ k["v2"]
                + g * (m1 * k["r1"][1] + m2 * k["r2"][1]))

    x0 = np.array([0.3, -0.2, 0.1, -0.3, 0.0, 0.0, 0.0, 0.6, 0.0, 0.0])
    sol = solve_ivp(rhs, (0.0, 6.0), np.append(x0, 0.0), method="DOP853", rtol=1e-11,
                    atol=1e-13, dense_output=True)
    Z = sol.sol(np.linspace(0.0, 6.0, 1201))
    E = np.array([energy(z) for z in Z[:10].T])
    assert np.ptp(Z[7]) > 0.3 and np.max(np.abs(Z[0])) > 0.4  # it hoists and swings
    assert np.ptp(E) > 1.5
    assert np.max(np.abs(E - E[0] - Z[10])) < 1e-11


def _double_pendulum_omegas(L1, L2, m1, m2, g):
    """Normal modes of point masses m1 at L1 and m2 at L2 below it: the roots of
    m1 L1 L2 w^4 - M g (L1 + L2) w^2 + M g^2 = 0."""
    M = m1 + m2
    a, b, c = m1 * L1 * L2, -M * g * (L1 + L2), M * g**2
    disc = math.sqrt(b * b - 4 * a * c)
    return sorted(math.sqrt((-b + s * disc) / (2 * a)) for s in (-1, 1))


@pytest.mark.parametrize("length, dL", [(0.47, 0.0), (0.8, 0.0), (0.25, 0.1), (0.9, -0.4)])
def test_linearised_frequencies_are_the_double_pendulums(length, dL):
    """At rest with the cable at ``length`` the two modes are the closed-form double
    pendulum's at L1 = length + dL, to 1e-12 relative (3.640 and 9.017 rad/s at the
    crane's 0.47 m); the drives add only the rigid pairs and their lags."""
    p = HOIST.parameter_vector({"dL": dL})
    modes = linearised_modes(HOIST, p, position=(0.1, length))
    expected = _double_pendulum_omegas(length + dL, *p[:4])
    assert len(modes) == 2
    for (w, zeta), w_ref in zip(modes, expected):
        assert w == pytest.approx(w_ref, rel=1e-12) and zeta == 0.0
    if (length, dL) == (0.47, 0.0):
        assert expected == pytest.approx([3.640, 9.017], abs=1e-3)


def test_a_reeled_in_pendulum_follows_the_adiabatic_law():
    """A single pendulum (m2 -> 0: a 1e-9 kg payload on a 5 cm rigging, far from the
    hook's frequencies) whose cable is reeled in slowly from L1 = 0.8 m to 0.4 m over 60 s
    (a quintic of the length; the hook swings 40 times meanwhile) keeps its action:
    (L^2 th')' + g L th = 0 gives th_amplitude ~ L^(-3/4), 1.68 times larger.  The
    amplitude sqrt(th^2 + th'^2 L / g) at rest before and after agrees with the law to
    1e-6 (measured 6e-8; the law's L^(-1/2) or L^(-1) would be off by 16 % and 19 %)."""
    p = HOIST.parameter_vector({"dL": 0.1, "tau": 0.05, "L2": 0.05}, bounded=False)
    p[2] = 1e-9
    l0, l1, t_s, th = 0.7, 0.3, 5.0, 60.0

    def ref(t):
        s = (t - t_s) / th
        if s <= 0.0 or s >= 1.0:
            return np.zeros(2)
        return np.array([0.0, (l1 - l0) / th**2 * (60 * s - 180 * s**2 + 120 * s**3)])

    x0 = HOIST.rest_state((0.0, l0))
    x0[0], x0[1] = 1e-3, -1e-3  # the hook deflected, the payload hanging straight
    sim = simulate(HOIST, p, ref, t_s + th + 5.0, x0=x0, dt=0.01,
                   breakpoints=(t_s, t_s + th))
    X = sim.x.T
    L = X[7] + p[6]
    amplitude = np.sqrt(X[0]**2 + X[2]**2 * L / p[3])
    before = amplitude[sim.t < t_s].mean()
    after = amplitude[sim.t > t_s + th + 0.5].mean()
    assert L[-1] == pytest.approx(0.4, abs=1e-12)
    assert after / before == pytest.approx((L[-1] / 0.8) ** -0.75, rel=1e-6)


def test_interface():
    """The interface the planner is generalised against."""
    h = make_plant("hoist")
    assert (h.name, h.cost_sway, h.structure, h.n_inputs) == ("hoist", "physical",
                                                              ("hoist",), 2)
    assert h.actuated == ((4, 5, 6), (7, 8, 9))
    assert (h.position_index, h.velocity_index, h.input_index) == (4, 5, 6)
    assert h.state_names == ("th1", "th2", "dth1", "dth2", "y", "dy", "a", "l", "dl", "ah")
    assert h.parameter_names == ["L2", "m1", "m2", "g", "tau", "tau_h", "dL"]
    assert h.v.shape == (2, 1) and h.x.shape == (10, 1)
    assert h.home == (0.0, 0.47) and len(h.input_names) == len(h.input_units) == 2
    assert h.coordinates() == [("th1", 0, 2), ("th2", 1, 3), ("y", 4, 5), ("l", 7, 8)]
    assert list(h.sways) == ["physical"]
    c = Crane()  # the single-input defaults
    assert c.n_inputs == 1 and c.home == 0.0 and c.actuated == ((4, 5, 6),)
    assert c.input_names == ("acceleration reference",) and c.input_units == ("m/s^2",)
    with pytest.raises(InputError, match="model_options"):
        make_plant("hoist", lag=False)


def test_rest_state_takes_the_cart_and_cable_pair():
    x = HOIST.rest_state([0.2, 0.6])
    assert x[4] == 0.2 and x[7] == 0.6 and np.count_nonzero(x) == 2
    assert np.array_equal(HOIST.rest_state(np.array([0.2, 0.6])), x)
    for bad in (0.3, [0.1, 0.2, 0.3]):
        with pytest.raises(InputError, match=r"^start: .*\(cart, cable length\)"):
            HOIST.rest_state(bad)


def test_rigid_move_helpers():
    """guess_states fills both drives' chains from (T, 2) arrays; min_input_bound is one
    bang-bang bound per input; min_duration is the slowest drive's rigid time."""
    pos = np.array([[0.0, 0.8], [0.1, 0.7]])
    vel = np.array([[0.0, 0.0], [0.2, -0.1]])
    acc = np.array([[0.5, -0.3], [0.0, 0.1]])
    X = HOIST.guess_states(pos, vel, acc, HOIST.parameter_vector())
    assert np.array_equal(X[:, [4, 5, 6]], np.c_[pos[:, 0], vel[:, 0], acc[:, 0]])
    assert np.array_equal(X[:, [7, 8, 9]], np.c_[pos[:, 1], vel[:, 1], acc[:, 1]])
    assert not X[:, :4].any()
    assert HOIST.min_input_bound((0.3, -0.33), 3.0, None) == pytest.approx(
        (4 * 0.3 / 9, 4 * 0.33 / 9))
    with pytest.raises(InputError, match="distance"):
        HOIST.min_input_bound(0.3, 3.0, None)
    # the slowest drive's rigid time: |D| / V without an input bound; 2 sqrt(|D| / U);
    # |D| / V + V / U once the speed bound is reached
    assert HOIST.min_duration((0.3, -0.33), 0.5, None, None) == pytest.approx(0.33 / 0.5)
    assert HOIST.min_duration((0.3, -0.33), np.inf, (0.5, 0.3), None) == pytest.approx(
        2 * np.sqrt(0.33 / 0.3))
    assert HOIST.min_duration((0.3, -0.33), 0.2, (0.5, 0.3), None) == pytest.approx(
        0.33 / 0.2 + 0.2 / 0.3)


def test_parameter_ranges_and_the_signed_offset():
    """Every parameter is refused just outside its range, naming it; the encoder offset
    dL is signed ("real"): -0.5 .. 0.5 m in a request, any finite value as a derived
    one, never NaN."""
    for q in HOIST.parameters:
        assert q.minimum <= q.nominal <= q.maximum
        for value in (q.minimum - 1e-3 * max(1.0, abs(q.minimum)), q.maximum * 1.001 + 1e-9):
            with pytest.raises(InputError, match=rf"^{q.name}: must be"):
                HOIST.parameter_vector({q.name: value})
    assert HOIST.parameter("dL").kind == "real"
    assert HOIST.parameter_vector({"dL": -0.5})[6] == -0.5
    assert HOIST.parameter_vector({"dL": -3.0}, bounded=False)[6] == -3.0
    with pytest.raises(InputError, match="dL: must be finite"):
        HOIST.parameter_vector({"dL": float("nan")}, bounded=False)
    with pytest.raises(InputError, match="m1: must be > 0"):
        HOIST.parameter_vector({"m1": -1.0}, bounded=False)


def test_the_hoist_scenario_and_list_positions(tmp_path):
    """hoist.yaml: 0.3 m of travel while the cable goes from 0.8 m to 0.47 m in 3 s,
    robust to L2; a list must have one number per actuated coordinate, and a
    single-input plant keeps a number."""
    sc = load_scenario("hoist")
    assert (sc.model, sc.start, sc.goal, sc.duration) == ("hoist", (0.0, 0.8), (0.3, 0.47),
                                                          3.0)
    assert sc.robust == ("L2",) and sc.perturbation == {"L2": 1.2}
    assert sc.limits["position_max"] == 0.8 and isinstance(load_scenario("crane").start, float)
    cases = [("hoist", "[0.0, 0.8, 1.0]", r"move\.start: the hoist model has 2"),
             ("hoist", "0.0", r"move\.start: the hoist model has 2"),
             ("crane", "[0.0, 0.8]", r"move\.start: the crane model has one"),
             ("hoist", "[0.0, x]", r"move\.start\[1\]: must be a number")]
    for model, start, match in cases:
        goal = "[0.3, 0.47]" if model == "hoist" else "0.3"
        path = tmp_path / "s.yaml"
        path.write_text(f"model: {model}\nmove: {{start: {start}, goal: {goal}, "
                        f"duration: 3.0}}\n")
        with pytest.raises(InputError, match=match):
            load_scenario(str(path))
