"""The beam's modal reduction (``Beam(n, modes=k)``, ``models/modal.py``): its
frequencies and static tip compliance against the full n-element model (numpy's
generalised eigenvalues of the full matrices, an independent computation), its numeric
right-hand side against its CasADi one, the reduced robust plans' S(tf) = 0 by finite
differences, and a robust plan on the reduced five-element model re-simulated on the
full five-element plant."""
import numpy as np
import pytest

from robust_traj.errors import InputError
from robust_traj.models import Beam, make_plant
from robust_traj.models.beam import element_matrices
from robust_traj.models.modes import linearised_modes
from robust_traj.models.scenarios import load_scenario
from robust_traj.simulation.verify import check_plan, sway_peaks

from fd_support import end_ratios

BEAM = dict(start=0.0, goal=0.4, duration=1.0)


def full_model(n, pvals):
    """Frequencies (Hz, ascending) and static tip compliance K^-1 c (the tip deflection
    is -K^-1 c a) of the full n-element beam, from its matrices."""
    M, K, c = element_matrices(*pvals[:6], n)
    lam = np.linalg.eigvals(np.linalg.solve(M, K)).real
    return np.sort(np.sqrt(lam)) / (2 * np.pi), np.linalg.solve(K, c)[-2]


def reduced_static_tip(plant, pvals):
    """The reduced model's static tip deflection at a = 1: q = -(M^-1 K)^-1 M^-1 c."""
    A, B = plant.matrices(pvals)
    x = np.zeros(plant.n_states)
    x[:A.shape[0]] = -np.linalg.solve(A, B)
    return float(plant.sway_numeric(x, "tip", pvals))


@pytest.mark.parametrize("n", [3, 5, 10])
@pytest.mark.parametrize("k", [1, 2, 3])
def test_reduced_frequencies_and_static_compliance(n, k):
    """At the nominal parameters (where the basis is computed) the k lowest frequencies
    are exact to 1e-9 and the static tip compliance to 1e-10; with m_p at -20 % and
    +20 % (the basis frozen, the matrices projected as functions of m_p) within 1e-4
    and 5e-4 (measured at most 5.8e-5 and 1.3e-4), with L at -20 % or +20 % (the
    basis's rotation rows scaled by L0 / L) within 3e-4 and 5e-4 (measured 1.9e-4 and
    2.3e-4).  The static correction's own
    frequency lies above mode k + 1's (Rayleigh-Ritz) and within 15 % of it (measured
    2-10 %).  Without the correction vector (modal truncation alone) the static
    compliance would miss the truncated modes' share, by more than 1e-5 (measured
    6.3e-5 to 1.1e-2), against 1e-10 with it: the test tells the two apart."""
    plant = Beam(n, modes=k)
    assert plant.structure == ("beam", n, True, "modes", k)
    assert plant.n_states == 2 * (k + 1) + 3
    cases = (({}, 1e-9, 1e-10), ({"m_p": 0.8}, 1e-4, 5e-4), ({"m_p": 1.2}, 1e-4, 5e-4),
             ({"L": 0.8}, 3e-4, 5e-4), ({"L": 1.2, "m_p": 0.8}, 3e-4, 5e-4))
    nominal = plant.nominal_parameters()
    for factor, f_tol, s_tol in cases:
        p = plant.parameter_vector({k: nominal[k] * f for k, f in factor.items()})
        f_full, s_full = full_model(n, p)
        # through the CasADi right-hand side's Jacobian, not the projected matrices
        f_red = np.array([w for w, _ in linearised_modes(plant, p)]) / (2 * np.pi)
        assert len(f_red) == k + 1
        assert np.allclose(f_red[:k], f_full[:k], rtol=f_tol, atol=0), (factor, f_red, f_full)
        assert f_full[k] * (1 - 1e-9) <= f_red[k] <= 1.15 * f_full[k]
        assert reduced_static_tip(plant, p) == pytest.approx(-s_full, rel=s_tol)
        assert np.allclose(plant.frequencies_hz(p), f_red, rtol=1e-9)
    # the same kept modes without the static vector miss part of the compliance
    p = plant.parameter_vector()
    M, K, c = element_matrices(*p[:6], n)
    T = plant.basis[:, :k]
    truncated = (T @ np.linalg.solve(T.T @ K @ T, T.T @ c))[-2]
    assert abs(truncated / full_model(n, p)[1] - 1) > 1e-5  # measured >= 6.3e-5


@pytest.mark.parametrize("plant", [Beam(5, modes=2), Beam(3, modes=1, lag=False),
                                   Beam(2, modes=3, forcing="clamped")],
                         ids=lambda p: str(p.structure))
def test_reduced_numeric_rhs_matches_casadi(plant):
    f = plant.function()
    p = plant.parameter_vector({"m_p": 0.013})
    rng = np.random.default_rng(5)
    for _ in range(5):
        x = rng.normal(scale=0.4, size=plant.n_states)
        v = rng.normal()
        ref = np.array(f(x, v, p)).ravel()
        assert np.allclose(plant.rhs_numeric(x, v, p), ref, rtol=1e-10, atol=1e-8)
        X = np.column_stack([x, 2 * x])
        out = plant.batch_rhs(np.column_stack([p, p]))(X, v)
        assert np.allclose(out[:, 0], ref, rtol=1e-10, atol=1e-8)


def test_modes_option_is_checked_and_in_the_structure():
    assert Beam(5).structure == ("beam", 5, True) and Beam(5).basis is None
    assert make_plant("beam", elements=5, modes=0).structure == Beam(5).structure
    assert Beam(5, modes=2).state_names[:3] == ("q1", "q2", "qs")
    for bad in (-1, 10, 1.5, "2", True):
        with pytest.raises(InputError, match="modes"):
            make_plant("beam", elements=5, modes=bad)


def test_beam5_scenario_plans_reduced_and_evaluates_on_the_full_model():
    sc = load_scenario("beam5")
    assert sc.plant().structure == ("beam", 5, True, "modes", 2)
    assert sc.evaluation_plant().structure == ("beam", 5, True)


@pytest.fixture(scope="module")
def five(planner):
    full = Beam(5)
    out = {}
    for label, plant in (("k1", Beam(5, modes=1)), ("k2", Beam(5, modes=2)),
                         ("one", Beam(1))):
        plan = planner.plan(plant, **BEAM, robust=("m_p",))
        assert plan.success, (label, plan.message)
        out[label] = plan
    return full, out


def full_residual(full, plan, factor):
    p0 = full.parameter_vector(plan.parameters)
    p = full.parameter_vector({"m_p": plan.parameters["m_p"] * factor})
    return sway_peaks(full, p, plan, 2.0, "tip", reference=p0)["residual_peak"]


def test_reduced_robust_plan_holds_on_the_full_five_element_plant(five):
    """The plans robust to m_p on one and two modes of the five-element beam, and the
    paper's one-element plan, re-simulated on the full five-element plant.  Measured
    (mm, bench/beam_elements.py): nominal residual 0.26 (one mode), 0.017 (two modes),
    0.54 (one element); m_p x 1.2: 1.06, 0.54, 1.04.  Two modes must leave a nominal
    residual below 0.05 mm and at m_p x 1.2 one below the one-element plan's; one mode a
    nominal one below the one-element plan's."""
    full, plans = five
    r = {k: (full_residual(full, p, 1.0), full_residual(full, p, 1.2) if k != "k1" else None)
         for k, p in plans.items()}
    assert r["k2"][0] < 0.05e-3, r
    assert r["k2"][1] < r["one"][1], r
    assert r["k1"][0] < r["one"][0], r
    assert r["k2"][0] < r["k1"][0], r


def test_reduced_robust_plans_end_with_zero_sensitivity_on_their_model(five):
    """The plans on one and two modes of the five-element beam meet S(tf) = 0 for m_p
    on the reduced model they were planned on, measured by central differences of the
    re-simulated reduced plant (fd_support: the parameter at m_p (1 +- 1e-4), no
    sensitivity equation): |D(tf)| at most 1e-5 of max |D| over the move."""
    _, plans = five
    for label in ("k1", "k2"):
        plan = plans[label]
        plant = Beam(5, modes=int(label[1]))
        ratios = end_ratios(plant, plan)
        assert ratios["m_p"] <= 1e-5, (label, ratios)


@pytest.mark.slow  # 7-15 s: the sensitivities re-simulated on the full plant
def test_check_plan_on_the_evaluation_plant(five):
    """The scenario's figures re-simulated on its evaluation plant, the full model:
    the reduced plan's S(tf) vanishes on the reduced model (the planner's conditions)
    but not exactly on the full one, whose residual check_plan reports."""
    sc = load_scenario("beam5")
    plan = five[1]["k2"]
    on_full = check_plan(sc.evaluation_plant(), plan, sc.residual_window, sc.perturbation)
    on_reduced = check_plan(sc.plant(), plan, sc.residual_window, sc.perturbation)
    assert on_reduced["residual_sway"] < 1e-9 and on_reduced["sensitivity_ratio_tf"] < 1e-6
    assert on_full["residual_sway"] == pytest.approx(full_residual(five[0], plan, 1.0),
                                                     rel=1e-6)
    assert 1e-9 < on_full["residual_sway"] < 0.05e-3
    assert on_full["residual_sway_perturbed"] == pytest.approx(
        full_residual(five[0], plan, 1.2), rel=1e-6)
