"""The opt-in damping of the beam (``Beam(damping=True)``: Rayleigh, C = c_M M + c_K K on
the elastic coordinates) and of the hoist (``Hoist(damping=True)``: c1 on th1', c2 on
th2', as the crane's): unchanged without it (the hash of the expressions of before), CasADi
f == the numeric right-hand sides, the damped eigenvalues against the Rayleigh closed form,
a free vibration decaying as they say, and the energy lost equal to the damping's work."""
import hashlib

import numpy as np
import pytest
from pendulum_support import assert_decay_has_modes, pendulum_energy
from scipy.integrate import simpson

from robust_traj.bags.sinusoids import fit_damped_sinusoids
from robust_traj.models import Beam, Hoist, make_plant
from robust_traj.models.beam import element_matrices
from robust_traj.models.modes import damping_for_ratios, linearised_modes
from robust_traj.simulation.simulate import simulate

# sha256 of str(plant.f) before the damping option existed (main at 40920fe)
UNDAMPED_BEAM_F = {
    (): "457be2df5c4e4b13e3e7f3a6e431621ee08d83dedb3e43d134adcfdd2e251f2a",
    (("lag", False),): "eaa80fead821b4dddb3cf1fa4896723c7b9aff33e7fec8b13065bdceefc57e82",
    (("elements", 2),): "041f551930f043ebacedea53e3eca1107f774baa756221c0d91783dce3f662e3",
    (("elements", 5), ("modes", 2)):
        "061f13775b28963a52e529e5e9f826f08f300669ed64a40d56024ed78d7f33e5"}
UNDAMPED_HOIST_F = "a67393941caa15c8cc327f2d9c8fc86d1c6f990bf0e463c21df917964a1e2efe"
BEAM_DAMPING = {"c_M": 0.3, "c_K": 1e-3}  # zeta 0.0204 (9.64 rad/s) and 0.0467 (90.1)
HOIST_DAMPING = {"c1": 0.03, "c2": 0.01}


@pytest.mark.parametrize("options", list(UNDAMPED_BEAM_F))
def test_beam_without_the_option_is_unchanged(options):
    kw = dict(options)
    for b in (Beam(**kw), Beam(**kw, damping=False), make_plant("beam", **kw)):
        assert hashlib.sha256(str(b.f).encode()).hexdigest() == UNDAMPED_BEAM_F[options]
        assert "damping" not in b.structure and b.damping_parameters == ()
        assert "c_M" not in b.parameter_names
    d = Beam(**kw, damping=True)
    assert d.structure[-1] == "damping" and d.structure[:-1] == Beam(**kw).structure
    assert d.parameter_names[-2:] == ["c_M", "c_K"] == list(d.damping_parameters)
    assert d.nominal_parameters()["c_M"] == 0.0 == d.nominal_parameters()["c_K"]


def test_hoist_without_the_option_is_unchanged():
    for h in (Hoist(), Hoist(damping=False), make_plant("hoist")):
        assert hashlib.sha256(str(h.f).encode()).hexdigest() == UNDAMPED_HOIST_F
        assert h.structure == ("hoist",) and h.damping_parameters == ()
        assert h.parameter_names == ["L2", "m1", "m2", "g", "tau", "tau_h", "dL"]
    d = make_plant("hoist", damping=True)
    assert d.structure == ("hoist", "damping")
    assert d.parameter_names[-2:] == ["c1", "c2"] == list(d.damping_parameters)


@pytest.mark.parametrize("plant,values", [
    (Beam(damping=True), BEAM_DAMPING), (Beam(lag=False, damping=True), BEAM_DAMPING),
    (Beam(elements=3, modes=2, damping=True), BEAM_DAMPING),
    (Hoist(damping=True), HOIST_DAMPING)], ids=["beam", "beam-nolag", "beam3-modal", "hoist"])
def test_numeric_rhs_and_batch_match_casadi(plant, values):
    rng = np.random.default_rng(7)
    P = np.column_stack([plant.parameter_vector({k: v * (1 + 0.5 * j) for k, v in
                                                 values.items()}) for j in range(3)])
    X = rng.normal(scale=0.3, size=(plant.n_states, 3))
    v = 0.4
    if plant.name == "hoist":
        X[7] += 0.6
        v = np.array([0.3, -0.2])
    batch = plant.batch_rhs(P)(X, v)
    for k in range(3):
        ref = np.array(plant.function()(X[:, k], v, P[:, k])).ravel()
        scale = np.max(np.abs(ref))
        assert np.allclose(plant.rhs_numeric(X[:, k], v, P[:, k]), ref, atol=1e-13 * scale)
        assert np.allclose(batch[:, k], ref, atol=1e-13 * scale)


@pytest.mark.parametrize("elements,modes", [(1, 0), (3, 0), (5, 2)])
def test_beam_ratios_are_the_rayleigh_closed_form(elements, modes):
    """The damped eigenvalues' omega and zeta: omega the undamped clamped frequencies
    (``frequencies_hz``, Rayleigh damping keeps the modes), zeta_k = c_M / (2 omega_k)
    + c_K omega_k / 2, to 1e-9; ``damping_for_ratios`` inverts it for two ratios."""
    b = Beam(elements=elements, modes=modes, damping=True)
    p = b.parameter_vector(BEAM_DAMPING)
    w = 2 * np.pi * Beam(elements=elements, modes=modes).frequencies_hz()
    got = linearised_modes(b, p)
    assert len(got) == len(w)
    for (om, z), wk in zip(got, w):
        assert om == pytest.approx(wk, rel=1e-9)
        assert z == pytest.approx(0.3 / (2 * wk) + 1e-3 * wk / 2, rel=1e-9)
    # two target ratios: the 2 x 2 linear system of the closed form
    zt = np.array([0.02, 0.05])
    A = np.array([[1 / (2 * w[0]), w[0] / 2], [1 / (2 * w[1]), w[1] / 2]])
    cM, cK = np.linalg.solve(A, zt)
    r = damping_for_ratios(b, b.parameter_vector(), zt)
    assert r["values"]["c_M"] == pytest.approx(cM, rel=1e-6)
    assert r["values"]["c_K"] == pytest.approx(cK, rel=1e-6)


def test_beam_free_vibration_decays_as_the_eigenvalues_say():
    """The one-element beam released from its static deflection under 1 m/s^2 of cart
    acceleration (cart at rest): the two damped sinusoids fitted to 3 s of tip deflection
    have the damped eigenvalues' omega and zeta (the model is linear: to 1e-5)."""
    b = Beam(damping=True)
    p = b.parameter_vector(BEAM_DAMPING)
    M, K, c = element_matrices(*p[:6], 1)
    x0 = b.rest_state(0.0, p)
    x0[:2] = -np.linalg.solve(K, c)
    sim = simulate(b, p, lambda t: 0.0, 0.0, t_end=3.0, x0=x0, dt=1e-3)
    tip = b.sway_numeric(sim.x.T, "tip", p)
    fit = fit_damped_sinusoids(sim.t, tip, 2, offset=False)
    assert fit is not None and fit.success
    for m, (w, z) in zip(fit.modes, linearised_modes(b, p)):
        assert m.omega == pytest.approx(w, rel=1e-5)
        assert m.zeta == pytest.approx(z, rel=1e-5)


def test_beam_energy_lost_equals_the_work_of_the_damping():
    """Two elements, cart at rest, released from a deflection with velocity: E(0) - E(t)
    = int u'^T C u' dt, C = c_M M + c_K K (the element matrices), to 1e-6 (measured
    1.4e-7: Simpson on 0.1 ms of the 88 Hz top mode's power); undamped the energy stays
    within 1e-8 (the integrator's drift, rtol 1e-10: 4e-9)."""
    b = Beam(elements=2, damping=True)
    p = b.parameter_vector(BEAM_DAMPING)
    M, K, _ = element_matrices(*p[:6], 2)
    C = BEAM_DAMPING["c_M"] * M + BEAM_DAMPING["c_K"] * K
    x0 = b.rest_state(0.0, p)
    x0[:4] = [0.01, 0.02, 0.03, 0.03]
    x0[4:8] = [0.1, -0.2, 0.3, 0.1]
    for pv, damped in ((p, True), (b.parameter_vector(), False)):
        sim = simulate(b, pv, lambda t: 0.0, 0.0, t_end=2.0, x0=x0, dt=1e-4)
        X = sim.x.T
        U, dU = X[:4], X[4:8]
        E = 0.5 * np.einsum("it,ij,jt->t", dU, M, dU) + 0.5 * np.einsum("it,ij,jt->t", U, K, U)
        if not damped:
            assert np.ptp(E) < 1e-8 * E[0]
            continue
        power = np.einsum("it,ij,jt->t", dU, C, dU)
        for k in (5000, 20000):
            work = simpson(power[:k + 1], x=sim.t[:k + 1])
            assert E[0] - E[k] == pytest.approx(work, rel=1e-6)
        assert E[-1] < 0.5 * E[0]


def hoist_free(plant, pvals, length, th=(0.01, 0.0), t_end=12.0, dt=0.01):
    x0 = plant.rest_state((0.0, length), pvals)
    x0[0], x0[1] = th
    return simulate(plant, pvals, lambda t: np.zeros(2), 0.0, t_end=t_end, x0=x0, dt=dt)


@pytest.mark.parametrize("length", [0.47, 0.8])
def test_hoist_free_swing_decays_as_the_damped_eigenvalues_say(length):
    """At a fixed cable length (0.47 m, 0.8 m; cart and hoist at rest), from th1 = 0.01
    rad: the fitted damped sinusoids of the physical sway have the omega and zeta of the
    damped linearisation at that length (``linearised_modes(position=)``), to 1e-4 and
    5e-3 (the small-amplitude nonlinearity), and the damped crane's with L1 = l."""
    from robust_traj.models import Crane
    h = Hoist(damping=True)
    p = h.parameter_vector(HOIST_DAMPING)
    modes = linearised_modes(h, p, position=(0.0, length))
    c = Crane(damping=True)
    crane = linearised_modes(c, c.parameter_vector({"L1": length, **HOIST_DAMPING}))
    assert np.allclose(modes, crane, rtol=1e-9)
    sim = hoist_free(h, p, length)
    assert np.max(np.abs(sim.x[:, 4:])) == pytest.approx(length, rel=1e-15)  # l fixed
    assert_decay_has_modes(sim.t, h.sway_numeric(sim.x.T, "physical", p), modes)


def hoist_energy(X, pvals):
    """T + V of the pendulum, cart and cable at rest (X: (n, T)); L1 = l + dL."""
    L2, m1, m2, g, dL = pvals[0], pvals[1], pvals[2], pvals[3], pvals[6]
    return pendulum_energy(X, X[7] + dL, L2, m1, m2, g)


def test_hoist_energy_lost_equals_the_work_of_the_damping_torques():
    """A large free swing (th1 = 0.6, th2 = -0.4 rad) at 0.7 m of cable, cart and hoist at
    rest, c1 = 0.03, c2 = 0.01, dL = 0.05 m: E(0) - E(t) = int c1 th1'^2 + c2 th2'^2 dt to
    1e-7 of it; undamped the energy stays within 1e-9."""
    h = Hoist(damping=True)
    p = h.parameter_vector({**HOIST_DAMPING, "dL": 0.05})
    for pv, damped in ((p, True), (h.parameter_vector({"dL": 0.05}), False)):
        sim = hoist_free(h, pv, 0.7, th=(0.6, -0.4), t_end=5.0, dt=1e-3)
        X = sim.x.T
        E = hoist_energy(X, pv)
        if not damped:
            assert np.ptp(E) < 1e-9 * abs(E[0])
            continue
        power = pv[7] * X[2] ** 2 + pv[8] * X[3] ** 2
        for k in (1000, 5000):
            assert E[0] - E[k] == pytest.approx(simpson(power[:k + 1], x=sim.t[:k + 1]),
                                                rel=1e-7)
        rest = hoist_energy(h.rest_state((0.0, 0.7), pv)[:, None], pv)[0]
        assert E[0] - E[-1] > 0.3 * (E[0] - rest)


def test_hoist_energy_balance_while_hoisting():
    """Hoisting at a constant 0.1 m/s (from 0.8 m, cart at rest, th1 = 0.3 rad): the
    energy of the pendulum (T + V with L1 = l + dL, written here) changes by the hoist's
    work less the damping's, E(t) - E(0) = int F_l l' - c1 th1'^2 - c2 th2'^2 dt, with F_l
    the l row of Lagrange's equations of that T and V (CasADi, evaluated on the simulated
    accelerations), to 1e-6 of the hoist's work, of which the damping's is 3.7 %."""
    import casadi as ca
    h = Hoist(damping=True)
    p = h.parameter_vector({**HOIST_DAMPING, "dL": 0.05})
    L2, m1, m2, g, dL = p[0], p[1], p[2], p[3], p[6]
    q = ca.SX.sym("q", 4)  # y, l, th1, th2
    dq = ca.SX.sym("dq", 4)
    ddq = ca.SX.sym("ddq", 4)
    L1 = q[1] + dL
    r1 = ca.vertcat(q[0] + L1 * ca.sin(q[2]), -L1 * ca.cos(q[2]))
    r2 = r1 + ca.vertcat(L2 * ca.sin(q[2] + q[3]), -L2 * ca.cos(q[2] + q[3]))
    v1, v2 = ca.jtimes(r1, q, dq), ca.jtimes(r2, q, dq)
    T = 0.5 * m1 * ca.dot(v1, v1) + 0.5 * m2 * ca.dot(v2, v2)
    V = g * (m1 * r1[1] + m2 * r2[1])
    p_l = ca.gradient(T, dq)[1]
    F_l = ca.jtimes(p_l, q, dq) + ca.jtimes(p_l, dq, ddq) - ca.gradient(T, q)[1] \
        + ca.gradient(V, q)[1]
    rows = ca.Function("rows", [q, dq, ddq], [F_l, T + V])
    x0 = h.rest_state((0.0, 0.8), p)
    x0[0], x0[8] = 0.3, -0.1
    sim = simulate(h, p, lambda t: np.zeros(2), 0.0, t_end=3.0, x0=x0, dt=1e-3)
    X = sim.x
    assert X[-1, 7] == pytest.approx(0.5, rel=1e-9) and np.max(np.abs(X[:, 4:7])) == 0.0
    F, E = np.empty(len(X)), np.empty(len(X))
    for k, x in enumerate(X):
        dx = h.rhs_numeric(x, np.zeros(2), p)
        out = rows([x[4], x[7], x[0], x[1]], [x[5], x[8], x[2], x[3]],
                   [dx[5], dx[8], dx[2], dx[3]])
        F[k], E[k] = float(out[0]), float(out[1])
    hoist = F * X[:, 8]
    damp = p[7] * X[:, 2] ** 2 + p[8] * X[:, 3] ** 2
    for k in (1000, 3000):
        w_h = simpson(hoist[:k + 1], x=sim.t[:k + 1])
        w_d = simpson(damp[:k + 1], x=sim.t[:k + 1])
        assert E[k] - E[0] == pytest.approx(w_h - w_d, abs=1e-6 * abs(w_h))
    assert w_d > 0.03 * abs(w_h)  # measured 0.037: the balance resolves it 3e4 times over
