"""Several uncertain parameters and input bounds: which end conditions a set asks for,
the plans robust to a set, and bounds on |v| (estimated, binding or not, too tight).

Which end conditions a set of uncertain parameters asks for is decided before any solve,
on the augmented system linearised at rest at the request's parameter values
(``end_conditions.robust_end_conditions``); every residual figure here is re-simulated
with solve_ivp (rtol 1e-10) through the nonlinear model."""
import numpy as np
import pytest

from robust_traj.errors import InputError
from robust_traj.models import Beam, Crane, Joint
from robust_traj.models.scenarios import load_scenario
from robust_traj.planning.planner import BINDS_MARGIN, Planner
from robust_traj.planning.end_conditions import robust_end_conditions
from robust_traj.planning.linearised import linearise
from robust_traj.planning.sensitivities import augment, conserved_combinations
from robust_traj.service.motion import plan_motion
from robust_traj.service.request import MotionRequest
from robust_traj.simulation.verify import sway_peaks

from fd_support import end_ratios

MODELS = {"crane": Crane, "beam": lambda: Beam(1), "joint": Joint}
MOVES = {"crane": dict(start=0.0, goal=0.3, duration=3.0),
         "beam": dict(start=0.0, goal=0.4, duration=1.0),
         "joint": dict(start=0.1, goal=0.0, duration=3.75)}
WINDOW = {"crane": 3.0, "beam": 2.0, "joint": 10.0}
slow = pytest.mark.slow


def ends(model, robust, params=None):
    plant = MODELS[model]()
    move = MOVES[model]
    return robust_end_conditions(plant, robust, plant.parameter_vector(params),
                                 move["start"], move["goal"])


def worst_residual(plant, plan, window, name):
    """Worst residual sway with ``name`` at -20 % and +20 %, re-simulated."""
    p0 = plant.parameter_vector(plan.parameters)
    out = []
    for factor in (0.8, 1.2):
        changed = dict(plan.parameters)
        changed[name] *= factor
        out.append(sway_peaks(plant, plant.parameter_vector(changed), plan, window,
                              plant.cost_sway, reference=p0)["residual_peak"])
    return max(out)


# ------------------------------------------------------------------ the decision
# Each vibration mode whose frequency moves with a parameter gives two end conditions
# (position and rate of the mode's frequency derivative); any parameter that moves the
# same modes asks for the same two again.  The crane and the one-element beam have two
# modes (4 conditions), the joint one (2; its rigid-body combinations are conserved); a
# drive lag adds one condition of its own (its real pole), the rest of its sensitivity is
# fixed by the rest-to-rest conditions.
@pytest.mark.parametrize("model,robust,planned,redundant,conditions", [
    ("crane", ("L1", "L2"), ("L1",), ("L2",), {"L1": 4, "L2": 0}),
    ("crane", ("L2", "L1"), ("L2",), ("L1",), {"L2": 4, "L1": 0}),
    ("crane", ("m1", "m2"), ("m1",), ("m2",), {"m1": 4, "m2": 0}),
    ("crane", ("L1", "g"), ("L1",), ("g",), {"L1": 4, "g": 0}),
    ("crane", ("tau",), ("tau",), (), {"tau": 1}),
    ("crane", ("tau", "L1"), ("L1", "tau"), (), {"tau": 1, "L1": 4}),
    ("crane", ("g", "L1", "L2", "m1", "m2", "tau"), ("g", "tau"), ("L1", "L2", "m1", "m2"),
     {"g": 4, "L1": 0, "L2": 0, "m1": 0, "m2": 0, "tau": 1}),
    ("beam", ("m_p", "E"), ("m_p",), ("E",), {"m_p": 4, "E": 0}),
    ("beam", ("m_p", "tau"), ("m_p", "tau"), (), {"m_p": 4, "tau": 1}),
    ("beam", ("rho", "L", "b", "h"), ("rho",), ("L", "b", "h"),
     {"rho": 4, "L": 0, "b": 0, "h": 0}),
    ("joint", ("k",), ("k",), (), {"k": 2}),
])
def test_redundant_parameters_are_found_in_the_request_order(model, robust, planned,
                                                             redundant, conditions):
    e = ends(model, robust)
    assert e.requested == robust
    assert e.planned == planned and e.redundant == redundant
    assert e.conditions == conditions
    assert ("redundant" in e.note()) == bool(redundant)


def test_the_rank_gap_is_wide():
    """The threshold RANK_TOL (1e-8 of the largest singular value of the normalised
    frequency samples) sits in a wide gap: the smallest kept singular value and the
    largest dropped one, measured 0.33 and 1.4e-15 on the crane (L1, L2), 0.033 and
    3.3e-14 on the beam (m_p, tau), 9.8e-4 and 4.1e-13 on a three-element beam (m_p, E)."""
    for plant, robust in ((Crane(), ("L1", "L2")), (Beam(1), ("m_p", "tau")),
                          (Beam(3), ("m_p", "E"))):
        s = linearise(plant, plant.parameter_vector(), 0.0, robust).singular_values
        kept, dropped = s[s > 1e-8], s[s <= 1e-8]
        assert kept[-1] > 1e-4 and dropped.size and dropped[0] < 1e-11, (robust, s)


def test_conserved_combinations_are_a_special_case():
    """The joint's J1 S_q1 + J2 S_q2 and J1 S_w1 + J2 S_w2 (found on the nonlinear model
    by ``conserved_combinations``) vanish on every reachable end sensitivity of the
    linearisation, at the request's J1 = 2; the kept conditions K act on the rest."""
    j = Joint()
    p = j.parameter_vector({"J1": 2.0})
    lin = linearise(j, p, 0.1, ("k",))
    R = lin.reachable_sensitivities()
    C = conserved_combinations(augment(j, ("k",)), p)["k"]
    assert R.shape == (4, 2) and C.shape == (2, 4)
    assert np.max(np.abs(C @ R)) <= 1e-10 * np.max(np.abs(R))
    K, W = lin.end_rows()
    assert K.shape == (2, 4) and W.shape == (2, 4)
    assert np.linalg.matrix_rank(K @ R) == 2  # K S = 0 with S reachable means S = 0


@pytest.mark.parametrize("robust,params,needle", [
    (("J1",), {}, "dq1/dJ1 + dq2/dJ1 = 0.1"),
    (("J2",), {}, "dq1/dJ2 + dq2/dJ2 = 0.1"),
    (("k", "J1"), {}, "no plan can be robust to J1"),
    (("J2", "k"), {}, "no plan can be robust to J2"),
    # at the request's values: J1 S_q1 + J2 S_q2 = -(q1(tf) - q1(0)) = 0.1 with J1 = 2
    (("J1",), {"J1": 2.0}, "dq1/dJ1 + 0.5 dq2/dJ1 = 0.05"),
])
def test_an_unreachable_set_is_refused_before_any_problem_is_built(robust, params, needle):
    """A torque-driven joint's end angle depends on its inertia whatever the torque:
    (J1 q1 + J2 q2)'' = u.  The solver stalled on it; now it is refused at once."""
    planner = Planner()
    with pytest.raises(InputError) as exc:
        planner.plan(Joint(), params, **MOVES["joint"], robust=robust)
    assert exc.value.field == "robust"
    assert needle in exc.value.message, exc.value.message
    assert "whatever its input and duration" in exc.value.message
    assert planner._problems == {}  # no problem built, nothing compiled or solved


def test_a_parameter_named_twice_is_refused():
    with pytest.raises(InputError, match="named twice"):
        ends("crane", ("L1", "L1"))


# ------------------------------------------------------------------ plans of the sets
@pytest.mark.parametrize("model,robust", [
    ("crane", ("L1", "L2")),
    pytest.param("crane", ("L1", "g"), marks=slow),
    pytest.param("crane", ("m1", "m2"), marks=slow),
    pytest.param("beam", ("m_p", "E"), marks=slow),
])
def test_a_plan_robust_to_the_kept_parameter_is_robust_to_the_redundant_one(planner, model,
                                                                            robust):
    """Re-simulated at -20 % and +20 % of each named parameter, the plan leaves the
    residual a plan robust to that parameter alone leaves: measured within 0.06 %
    (crane L2: 1.0265 against 1.0259 mm; g 6.7931 / 6.7919 mm; m2 equal; beam E 12.21
    mm equal), 1 % allowed; and at least half what the nominal plan leaves (measured 2.5
    times less for g, whose +-20 % moves both frequencies by 9-10 %, 5.3 for L2)."""
    plant = MODELS[model]()
    move, window = MOVES[model], WINDOW[model]
    plan = planner.plan(plant, **move, robust=robust)
    assert plan.success, plan.message
    assert plan.robust == robust and plan.diagnostics.redundant == robust[1:]
    assert plan.diagnostics.robust_planned == robust[:1]
    assert f"{robust[1]} is redundant" in plan.message
    # S(tf) by central differences of the re-simulated plant (fd_support), not by the
    # planner's sensitivity equation: the planned parameter's vanishes; the redundant
    # one's to first order only (its conditions are implied at rest: measured 1.0e-3 of
    # max |D| for L2, where the nominal plan leaves order one)
    ratios = end_ratios(plant, plan, robust)
    assert ratios[robust[0]] <= 1e-5, ratios
    assert ratios[robust[1]] <= 3e-3, ratios
    nominal = planner.plan(plant, **move)
    for name in robust:
        alone = planner.plan(plant, **move, robust=(name,))
        assert alone.success, alone.message
        r_set, r_alone = (worst_residual(plant, p, window, name) for p in (plan, alone))
        r_nominal = worst_residual(plant, nominal, window, name)
        assert r_set <= 1.01 * r_alone, (name, r_set, r_alone)
        assert 2 * r_set <= r_nominal, (name, r_set, r_nominal)


@pytest.mark.parametrize("model,robust", [
    ("beam", ("tau",)),
    ("beam", ("m_p", "tau")),
    pytest.param("crane", ("tau",), marks=slow),
    pytest.param("crane", ("L1", "tau"), marks=slow),
])
def test_a_lag_is_planned_with_its_one_independent_condition(planner, model, robust):
    """Robust to the lag tau alone failed ("no convergence in 30 Newton iterations"):
    six of its seven end conditions are fixed by the rest-to-rest ones.  With those left
    free the plan converges, ends with every sensitivity small (re-simulated) and leaves
    each parameter's +-20 % residual at most 4 times what a plan robust to it alone
    leaves and at most half the nominal plan's.  Measured: beam (m_p, tau): m_p 0.950 mm
    (alone 0.840, nominal 7.60), tau 0.056 mm (alone 0.016, nominal 0.151); crane
    (L1, tau): L1 1.719 mm (alone 1.717, nominal 6.913), tau 2.2e-5 mm (alone 9.2e-6,
    nominal 1.0e-4): a plan robust to several parameters is not as robust to each as a
    plan made for that one alone, to second order."""
    plant = MODELS[model]()
    move, window = MOVES[model], WINDOW[model]
    plan = planner.plan(plant, **move, robust=robust)
    assert plan.success, plan.message
    assert plan.diagnostics.redundant == () and plan.diagnostics.end_conditions["tau"] == 1
    # S(tf) by central differences of the re-simulated plant (fd_support), not through
    # the sensitivity equation the planner solved
    ratios = end_ratios(plant, plan, robust)
    assert max(ratios.values()) <= 1e-3, ratios
    nominal = planner.plan(plant, **move)
    for name in robust:
        alone = planner.plan(plant, **move, robust=(name,))
        r_set, r_alone = (worst_residual(plant, q, window, name) for q in (plan, alone))
        assert r_set <= 4 * r_alone, (name, r_set, r_alone)
        assert 2 * r_set <= worst_residual(plant, nominal, window, name), name


# ------------------------------------------------------------------ bounds
def test_a_bound_that_does_not_bind_gives_the_unbounded_plan(planner):
    j = Joint()
    free = planner.plan(j, **MOVES["joint"], robust=("k",))
    assert free.success
    peak = Planner._peak(free)
    for u_max in (1e9, 1.001 * peak):
        plan = planner.plan(j, **MOVES["joint"], robust=("k",), u_max=u_max)
        assert plan.success, plan.message
        assert plan.diagnostics.bound_active is False and plan.options["u_max"] == u_max
        assert "does not bind" in plan.message
        assert plan.cost == free.cost and np.array_equal(plan.v, free.v)
    active = planner.plan(j, **MOVES["joint"], robust=("k",), u_max=0.9 * peak)
    assert active.success and active.diagnostics.bound_active is True
    assert Planner._peak(active) <= 0.9 * peak * (1 + 1e-6)


@pytest.mark.parametrize("model,robust", [("joint", ("k",)), ("crane", ("L1",)),
                                          ("crane", ())])
def test_the_least_energy_estimate_against_the_unbounded_plan(planner, model, robust):
    """The linearised move of least energy (a least-squares input on 400 pieces) peaks
    within 10 % of the nonlinear unbounded plan the TPBVP solver finds (measured: joint
    7 %, crane 2 %, nominal crane 0.4 %): BINDS_MARGIN = 1.25 leaves room for it."""
    plant = MODELS[model]()
    move = MOVES[model]
    e = planner.end_conditions(plant, robust, plant.parameter_vector(), move["start"],
                               move["goal"])
    free = planner.plan(plant, **move, robust=robust)
    assert free.success, free.message
    estimate = e.min_energy_peak(move["duration"])
    assert estimate == pytest.approx(Planner._peak(free), rel=0.1)
    assert estimate * 1.1 < BINDS_MARGIN * Planner._peak(free)


def test_a_bound_that_surely_binds_is_solved_bounded_at_once(planner):
    """The joint robust to k with |u| <= 2.5 in 3.75 s (the unbounded plan peaks at 4.43):
    no unbounded attempt; near the unbounded peak, or with beta > 0, it is tried first."""
    j = Joint()
    move = dict(MOVES["joint"], duration=3.75)
    free = planner.plan(j, **move, robust=("k",))
    tight = planner.plan(j, **move, robust=("k",), u_max=2.5)
    assert tight.success, tight.message
    assert tight.diagnostics.unbounded_first is False and tight.diagnostics.bound_active
    assert Planner._peak(free) > 2.5 >= Planner._peak(tight) * (1 - 1e-6)
    near = planner.plan(j, **move, robust=("k",), u_max=0.95 * Planner._peak(free))
    assert near.success and near.diagnostics.unbounded_first is True
    weighted = planner.plan(j, **move, robust=("k",), u_max=2.5, beta=1.0)
    assert weighted.success and weighted.diagnostics.unbounded_first is True


def test_a_robust_bound_too_tight_for_the_time_is_refused_with_the_bound_needed():
    """The joint robust to k with |u| <= 3 in 3 s stalled; the linearised problem needs
    7.435 Nm (its minimum-peak input; the unbounded plan peaks at 13.45)."""
    planner = Planner()
    with pytest.raises(InputError) as exc:
        planner.plan(Joint(), start=0.1, goal=0.0, duration=3.0, robust=("k",), u_max=3.0)
    assert exc.value.field == "u_max"
    msg = exc.value.message
    assert "robust to k" in msg and "in 3 s" in msg and "at least 7.43" in msg, msg
    assert planner._problems == {}


@pytest.mark.parametrize("model,robust,duration", [
    ("joint", ("k",), 3.0),
    ("joint", ("k",), 3.75),
    ("joint", (), 2.0),
    pytest.param("crane", ("L1",), 3.0, marks=slow),
    pytest.param("crane", (), 3.0, marks=slow),
    pytest.param("beam", ("m_p",), 1.0, marks=slow),
])
def test_the_bound_estimate_against_the_planner(planner, model, robust, duration):
    """The estimate is the dual lower bound of the linearised minimum-peak problem; the
    primal (400 constant pieces) is within 1.2 % of it.  2 % above it the planner
    converges with the bound active (measured: every case here, also at 1.0001 for the
    joint; the crane and the beam stall at 1.0001 and the message says why); 1 % below
    it the request is refused."""
    plant = MODELS[model]()
    move = dict(MOVES[model], duration=duration)
    pvals = plant.parameter_vector()
    e = planner.end_conditions(plant, robust, pvals, move["start"], move["goal"])
    lower, upper = e.min_peak(duration)
    assert lower <= upper <= 1.012 * lower
    need = Planner.bound_needed(plant, e, move["start"], move["goal"], duration, pvals)
    assert need == pytest.approx(lower, rel=1e-12)  # tighter than the rigid-body bound
    assert need > plant.min_input_bound(move["goal"] - move["start"], duration, pvals)
    with pytest.raises(InputError, match="at least"):
        planner.plan(plant, **move, robust=robust, u_max=0.99 * need)
    plan = planner.plan(plant, **move, robust=robust, u_max=1.02 * need)
    assert plan.success, plan.message
    assert plan.diagnostics.bound_active is True
    assert 0.99 * 1.02 * need <= Planner._peak(plan) <= 1.02 * need * (1 + 1e-6)


# ------------------------------------------------------------------ the service
def test_the_service_runs_the_same_checks(planner):
    scenarios = {n: load_scenario(n) for n in ("crane", "joint")}
    two = plan_motion(planner, MotionRequest("crane", uncertain_parameters=["L1", "L2"]),
                      scenarios)
    assert two.success, two.message
    assert two.redundant == ("L2",) and "L2 is redundant" in two.message
    assert set(two.perturbed) == {"L1*0.8", "L1*1.2", "L2*0.8", "L2*1.2"}
    assert max(two.perturbed.values()) < 2e-3  # measured 1.72 mm (L1*0.8)
    inertia = plan_motion(planner, MotionRequest("joint", uncertain_parameters=["J1"]),
                          scenarios)
    assert not inertia.success and inertia.samples is None
    assert inertia.message.startswith("bad request: uncertain_parameters: no plan can be "
                                      "robust to J1"), inertia.message
    tight = plan_motion(planner, MotionRequest("joint", uncertain_parameters=["k"],
                                               duration=3.0, max_input=3.0), scenarios)
    assert not tight.success
    assert tight.message.startswith("bad request: max_input: a bound of 3 Nm") and \
        "at least 7.43" in tight.message, tight.message
    wide = plan_motion(planner, MotionRequest("crane", uncertain_parameters=["L1"],
                                              max_input=1e9), scenarios)
    assert wide.success and "does not bind" in wide.message, wide.message
