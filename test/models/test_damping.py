"""The opt-in viscous damping of the crane (``Crane(damping=True)``, c1 on th1', c2 on th2')
and the elastic joint (``Joint(damping=True)``, c across the spring):
unchanged without it, CasADi f == the numeric right-hand sides, the free swing decaying
as the damped linearised model's eigenvalues say, the energy lost equal to the work of the
damping torques, and the damping values for given ratios."""
import hashlib
import math

import numpy as np
import pytest
from pendulum_support import assert_decay_has_modes, pendulum_energy
from scipy.integrate import simpson

from robust_traj.errors import InputError
from robust_traj.models import Crane, Joint, make_plant
from robust_traj.models.modes import damping_for_ratios, linearised_modes
from robust_traj.simulation.simulate import simulate

# sha256 of str(Crane(lag).f) before the damping option existed (and with it off)
UNDAMPED_F = {True: "7f1500322b5f269ae8de78eda57be6362ec541a4ea7bed5f6527fcb72541b18a",
              False: "dc7e4753bcebb3de32d21b1a71787e3eebde76b322acb74bde2bf1f6381bd92b"}
DAMPED = {"c1": 0.035, "c2": 0.004}  # N m s/rad: zeta 0.0200 and 0.0702 (below)


@pytest.mark.parametrize("lag", [True, False])
def test_without_the_option_the_model_is_unchanged(lag):
    """damping=False (the default): the same expression (hash of before), parameters and
    structure key as the undamped crane's."""
    for c in (Crane(lag=lag), Crane(lag=lag, damping=False),
              make_plant("crane", lag=lag, damping=False)):
        assert hashlib.sha256(str(c.f).encode()).hexdigest() == UNDAMPED_F[lag]
        assert c.structure == ("crane", lag)
        assert c.parameter_names == ["L1", "L2", "m1", "m2", "g"] + (["tau"] if lag else [])
        assert c.damping_parameters == ()
    d = make_plant("crane", lag=lag, damping=True)
    assert d.structure == ("crane", lag, "damping")
    assert d.parameter_names[-2:] == ["c1", "c2"] and d.damping_parameters == ("c1", "c2")
    assert d.nominal_parameters()["c1"] == 0.0 == d.nominal_parameters()["c2"]


def test_damping_values_are_checked():
    c = Crane(damping=True)
    with pytest.raises(InputError, match="c1"):
        c.parameter_vector({"c1": -0.01})
    with pytest.raises(InputError, match="c1"):
        Crane().parameter_vector({"c1": 0.01})  # not a parameter without the option


@pytest.mark.parametrize("lag", [True, False])
def test_numeric_rhs_and_batch_match_casadi(lag):
    c = Crane(lag=lag, damping=True)
    f = c.function()
    rng = np.random.default_rng(5)
    P = np.column_stack([c.parameter_vector({"c1": 0.03 * k, "c2": 0.02 * (3 - k)})
                         for k in range(4)])
    X = rng.normal(scale=0.5, size=(c.n_states, 4))
    v = 0.7
    batch = c.batch_rhs(P)(X, v)
    for k in range(4):
        ref = np.array(f(X[:, k], v, P[:, k])).ravel()
        assert np.allclose(c.rhs_numeric(X[:, k], v, P[:, k]), ref, rtol=1e-12, atol=1e-12)
        assert np.allclose(batch[:, k], ref, rtol=1e-12, atol=1e-12)


def test_zero_damping_gives_the_undamped_dynamics():
    """c1 = c2 = 0: the damped model's f equals the undamped one's at random states (to
    round-off), and its modes are the undamped ones, zeta 0."""
    c, d = Crane(), Crane(damping=True)
    p, pd = c.parameter_vector(), d.parameter_vector()
    rng = np.random.default_rng(2)
    for _ in range(5):
        x, v = rng.normal(scale=0.5, size=7), rng.normal()
        assert np.allclose(np.array(d.function()(x, v, pd)).ravel(),
                           np.array(c.function()(x, v, p)).ravel(), rtol=1e-13, atol=1e-13)
        assert np.array_equal(d.rhs_numeric(x, v, pd), c.rhs_numeric(x, v, p))
    assert linearised_modes(d, pd) == linearised_modes(c, p)


def free_swing(plant, pvals, th1=0.01, t_end=12.0, dt=0.01):
    x0 = plant.rest_state(0.0, pvals)
    x0[0] = th1
    return simulate(plant, pvals, lambda t: 0.0, 0.0, t_end=t_end, x0=x0, dt=dt)


def test_free_swing_decays_as_the_damped_eigenvalues_say():
    """A free swing from th1 = 0.01 rad (cart at rest) with c1 = 0.035, c2 = 0.004: the
    linearised model's eigenvalues give omega 3.641 and 9.017 rad/s with zeta 0.0200 and
    0.0702; the two damped sinusoids fitted (``bags.sinusoids``) to the simulated
    physical sway over 12 s have those ratios within 0.5 % and frequencies within 1e-4
    (measured: zeta within 2e-4 relative; the small-amplitude nonlinearity)."""
    c = Crane(damping=True)
    p = c.parameter_vector(DAMPED)
    modes = linearised_modes(c, p)
    assert [z for _, z in modes] == pytest.approx([0.0200, 0.0702], abs=5e-4)
    sim = free_swing(c, p)
    fit = assert_decay_has_modes(sim.t, c.sway_numeric(sim.x.T, "physical", p), modes)
    for m, (w, z) in zip(fit.modes, modes):
        print(f"omega {m.omega / w - 1:.2e}, zeta {m.zeta / z - 1:.2e}")


def energy(plant, X, pvals):
    """T + V of the pendulum with the cart at rest (X: (n, T))."""
    L1, L2, m1, m2, g = pvals[:5]
    return pendulum_energy(X, L1, L2, m1, m2, g)


def test_energy_lost_equals_the_work_of_the_damping_torques():
    """A large free swing (th1 = 0.6 rad, th2 = -0.4 rad, cart at rest) with c1 = 0.05,
    c2 = 0.02 over 5 s: E(0) - E(t) = int c1 th1'^2 + c2 th2'^2 dt to 1e-7 of the energy
    lost, at every sample (Simpson on 1 ms); undamped, the energy stays within 1e-9."""
    c = Crane(damping=True)
    p = c.parameter_vector({"c1": 0.05, "c2": 0.02})
    x0 = c.rest_state(0.0, p)
    x0[0], x0[1] = 0.6, -0.4
    sim = simulate(c, p, lambda t: 0.0, 0.0, t_end=5.0, x0=x0, dt=0.001)
    X = sim.x.T
    assert np.max(np.abs(X[4:])) == 0.0  # the cart stays at rest
    E = energy(c, X, p)
    power = p[6] * X[2] ** 2 + p[7] * X[3] ** 2
    lost = E[0] - E
    for k in (1000, 2500, 5000):
        work = simpson(power[:k + 1], x=sim.t[:k + 1])
        assert lost[k] == pytest.approx(work, rel=1e-7)
    assert lost[-1] > 0.5 * (E[0] - energy(c, np.zeros((4, 1)), p)[0])  # most is lost
    p0 = c.parameter_vector()
    E0 = energy(c, simulate(c, p0, lambda t: 0.0, 0.0, t_end=5.0, x0=x0, dt=0.01).x.T, p0)
    assert np.ptp(E0) < 1e-9 * abs(E0[0])


def test_damping_for_ratios():
    """The damping values giving modal ratios: (0.0200, 0.0702) gives back c1 = 0.035,
    c2 = 0.004 to 1e-6; ratios no c >= 0 gives (2 % on both modes: c1 alone damps the
    second mode more than the first) leave a mismatch, the values stay >= 0."""
    c = Crane(damping=True)
    p = c.parameter_vector(DAMPED)
    zetas = [z for _, z in linearised_modes(c, p)]
    r = damping_for_ratios(c, c.parameter_vector(), zetas)
    assert r["values"]["c1"] == pytest.approx(0.035, rel=1e-6)
    assert r["values"]["c2"] == pytest.approx(0.004, rel=1e-6)
    assert r["mismatch"] < 1e-10
    r = damping_for_ratios(c, c.parameter_vector(), [0.02, 0.02])
    assert r["mismatch"] > 1e-3 and min(r["values"].values()) >= 0.0
    with pytest.raises(ValueError, match="damping"):
        damping_for_ratios(Crane(), Crane().parameter_vector(), [0.02])
    assert math.isfinite(r["zeta"][0])


# ----------------------------------------------------------------- the elastic joint
UNDAMPED_JOINT_F = {
    True: "13b8b500af29ff0afaa2b29544038f66a3a8110fc9aa64357e788496e8d7d291",
    False: "46c3d363354de38b44b73a87c28c733477e650b2088d69387c6af0442ad312ea"}


@pytest.mark.parametrize("lag", [True, False])
def test_joint_without_the_option_is_unchanged_and_with_it_matches(lag):
    """Joint(damping=False): the expression (hash of before), parameters and structure of
    the undamped joint; Joint(damping=True): c after the others, f == rhs_numeric ==
    batch_rhs at random states."""
    j = Joint(lag=lag, damping=False)
    assert hashlib.sha256(str(j.f).encode()).hexdigest() == UNDAMPED_JOINT_F[lag]
    assert j.structure == ("joint", lag) == Joint(lag=lag).structure
    assert j.parameter_names == ["J1", "J2", "k"] + (["tau"] if lag else [])
    d = make_plant("joint", lag=lag, damping=True)
    assert d.structure == ("joint", lag, "damping") and d.parameter_names[-1] == "c"
    P = np.column_stack([d.parameter_vector({"c": 0.1 * k, "k": 1.3}) for k in range(3)])
    X = np.random.default_rng(4).normal(scale=0.5, size=(d.n_states, 3))
    batch = d.batch_rhs(P)(X, 0.4)
    for k in range(3):
        ref = np.array(d.function()(X[:, k], 0.4, P[:, k])).ravel()
        assert np.allclose(d.rhs_numeric(X[:, k], 0.4, P[:, k]), ref, rtol=1e-12, atol=1e-12)
        assert np.allclose(batch[:, k], ref, rtol=1e-12, atol=1e-12)


def test_joint_mode_and_energy_balance():
    """J1 = 1, J2 = 2, k = 1.3, c = 0.05: the linearised mode is the closed form omega =
    sqrt(k / J), zeta = c / (2 sqrt(k J)), J = J1 J2 / (J1 + J2) (to 1e-12); a free
    vibration from d = 0.6 rad (cubic spring) loses the energy int c d'^2 dt (to 1e-7;
    32 % of it in 5 s)."""
    j = Joint(damping=True)
    p = j.parameter_vector({"J2": 2.0, "k": 1.3, "c": 0.05})
    J = 2.0 / 3.0
    (w, z), = linearised_modes(j, p)
    assert w == pytest.approx(math.sqrt(1.3 / J), rel=1e-12)
    assert z == pytest.approx(0.05 / (2 * math.sqrt(1.3 * J)), rel=1e-12)
    sim = simulate(j, p, lambda t: 0.0, 0.0, t_end=5.0, x0=np.array([0.0, 0.6, 0, 0]),
                   dt=0.001)
    X = sim.x.T
    E = j.energy(X, p)
    power = 0.05 * (X[3] - X[2]) ** 2
    for k in (1000, 5000):
        assert E[0] - E[k] == pytest.approx(simpson(power[:k + 1], x=sim.t[:k + 1]),
                                            rel=1e-7)
    assert E[-1] < 0.7 * E[0]  # 32 % lost in 5 s
