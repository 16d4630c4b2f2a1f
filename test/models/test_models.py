"""Plant models: frequencies from the papers, numeric RHS == CasADi RHS, energy."""
import casadi as ca
import numpy as np
import pytest

from robust_traj.simulation.simulate import simulate
from robust_traj.models import Beam, Crane, Hoist, Joint, make_plant
from robust_traj.errors import InputError


def test_crane_linearised_frequencies():
    c = Crane()
    A = ca.Function("A", [c.x, c.v, c.p], [ca.jacobian(c.f[2:4], c.x[0:2])])
    w = np.sort(np.sqrt(-np.linalg.eigvals(np.array(A(np.zeros(7), 0, c.parameter_vector())))))
    assert w[0] == pytest.approx(3.640, abs=0.002)
    assert w[1] == pytest.approx(9.017, abs=0.002)


def test_beam_frequencies_calibrated_by_rho_3500():
    """Calibration, not validation: the default density rho = 3500 kg/m^3 (textbook
    aluminium is 2700) was chosen so that one element gives the paper's 1.53 / 14.34 Hz.
    Only E/rho matters and it scales every frequency alike, so the fit sets the first
    frequency; the second, the two-element upper modes (the paper's 33.2 and 87.7 Hz)
    and the refinement bound follow from the model."""
    f1 = Beam(1).frequencies_hz()
    assert f1[0] == pytest.approx(1.534, abs=0.002)
    assert f1[1] == pytest.approx(14.34, abs=0.02)
    f2 = Beam(2).frequencies_hz()
    # the paper's unmodelled upper modes of the two-element evaluation model
    assert f2[2] == pytest.approx(33.2, abs=0.2) and f2[3] == pytest.approx(87.7, abs=0.2)
    # a refinement cannot raise the frequencies (Rayleigh-Ritz)
    assert np.all(f2[:2] <= f1 + 1e-9)


def test_beam_forcings_static_tip_compliance():
    """Tip deflection per unit cart acceleration at rest, K_ff^-1 c (tip dof): the
    consistent coupling gives the exact cantilever value rho A L^4 / 8EI + m_p L^3 / 3EI
    (15.52 mm per m/s^2) on any mesh; the paper's reduced form M_ff J_f gives 0.8145 of it
    on one element, with the same frequencies."""
    from robust_traj.models.beam import element_matrices
    E, rho, L, b, h, m_p = (Beam(1).parameter_vector()[:6])
    EI, rA = E * b * h**3 / 12, rho * b * h
    exact = rA * L**4 / (8 * EI) + m_p * L**3 / (3 * EI)
    assert exact == pytest.approx(15.52e-3, abs=0.01e-3)

    def compliance(n, forcing):
        M, K, c = element_matrices(E, rho, L, b, h, m_p, n, forcing=forcing)
        return np.linalg.solve(K, c)[-2]
    for n in (1, 2, 4):
        assert compliance(n, "consistent") == pytest.approx(exact, rel=1e-12)
    assert compliance(1, "clamped") / exact == pytest.approx(0.8145, abs=5e-4)
    assert 0.8145 < compliance(2, "clamped") / exact < 1.0  # closer as the mesh refines
    assert np.allclose(Beam(1, forcing="clamped").frequencies_hz(), Beam(1).frequencies_hz())
    assert Beam(1, forcing="clamped").structure != Beam(1).structure
    with pytest.raises(InputError, match="forcing"):
        Beam(1, forcing="lumped")


@pytest.mark.parametrize("plant", [Crane(), Crane(lag=False), Beam(1), Beam(3),
                                   Beam(2, forcing="clamped"), Joint(),
                                   Joint(lag=True), Hoist()], ids=lambda p: str(p.structure))
def test_numeric_rhs_matches_casadi(plant):
    f = plant.function()
    p = plant.parameter_vector()
    rng = np.random.default_rng(3)
    for _ in range(5):
        x = rng.normal(scale=0.4, size=plant.n_states)
        if plant.name == "hoist":
            x[7] = 0.5 + abs(x[7])  # the cable length, L1 = l + dL > 0
        v = rng.normal() if plant.n_inputs == 1 else rng.normal(size=plant.n_inputs)
        ref = np.array(f(x, v, p)).ravel()
        assert np.allclose(plant.rhs_numeric(x, v, p), ref, rtol=1e-10, atol=1e-10)


def test_sway_outputs_have_units():
    assert Crane().sways["physical"].unit == "m" and Crane().sways["paper"].unit == "m"
    assert Beam().sways["tip"].unit == "m"
    assert Joint().sways["deflection"].unit == "rad"


def test_crane_sway_measures():
    c = Crane()
    p = c.parameter_vector()
    x = np.array([0.1, -0.05, 0, 0, 0, 0, 0])
    assert c.sway_numeric(x, "physical", p) == pytest.approx(0.47 * np.sin(0.1)
                                                             + 0.391 * np.sin(0.05))
    p2 = c.parameter_vector({"L1": 0.47 * 1.2})
    # the paper measure keeps the reference (planning) L1
    assert c.sway_numeric(x, "paper", p2, reference=p) == pytest.approx(
        0.47 * np.sin(0.1) + 0.391 * np.sin(-0.05))


def test_joint_energy_uses_the_cubic_springs_potential():
    """Free motion conserves T + k (d^2/2 + d^4/4): a wrong potential (the paper's
    printed one) would drift with the large deflection used here."""
    j = Joint()
    p = j.parameter_vector({"k": 1.3})
    x0 = np.array([0.0, 0.6, 0.0, 0.0])
    sim = simulate(j, p, lambda t: 0.0, 5.0, x0=x0, dt=0.01)
    E = j.energy(sim.x.T, p)
    assert np.ptp(E) < 1e-8 * E[0]
    assert E[0] == pytest.approx(1.3 * (0.36 / 2 + 0.6**4 / 4))


def test_model_options_are_checked():
    with pytest.raises(InputError, match="elements"):
        Beam(0)
    with pytest.raises(InputError, match="model"):
        make_plant("tower")


@pytest.mark.parametrize("name,value", [("m1", -0.1), ("L2", 0.0), ("g", float("nan")),
                                        ("tau", float("inf"))])
def test_bad_parameter_values_name_the_field(name, value):
    with pytest.raises(InputError, match=name):
        Crane().parameter_vector({name: value})
