"""ROS-free parts of the service and the plant: request checks, sampling, the rebuilt
reference, the fixed-step plant, the move monitor."""
import math

import numpy as np
import pytest

from robust_traj.errors import InputError
from robust_traj.evaluation.move_monitor import MoveMonitor
from robust_traj.evaluation.plant_simulator import PlantSimulator
from robust_traj.evaluation.trajectory import SampledReference, TrajectorySamples
from robust_traj.evaluation.verify import sway_peaks
from robust_traj.models import make_plant
from robust_traj.planning.request import MotionRequest, plan_motion, resolve_request
from robust_traj.scenarios import load_scenario

SCENARIOS = {n: load_scenario(n) for n in ("crane", "beam", "joint")}


def test_quintic_rebuild_is_exact_for_a_quintic():
    P = np.polynomial.Polynomial([0.1, 0.2, -0.3, 0.5, 0.7, -0.4])
    t = np.linspace(0.0, 1.0, 11)
    s = TrajectorySamples(t, P(t), P.deriv(1)(t), P.deriv(2)(t))
    ref = SampledReference(s, use_effort=False)
    tt = np.linspace(0.0, 1.0, 1001)
    assert np.max(np.abs(ref(tt) - P.deriv(2)(tt))) < 1e-11
    assert ref(-0.1) == 0.0 and ref(1.1) == 0.0


def test_effort_is_a_cubic_spline_through_the_points():
    """A cubic torque profile is reproduced exactly (not-a-knot spline); three points
    are joined linearly."""
    t = np.linspace(0.0, 2.0, 9)
    cubic = np.polynomial.Polynomial([0.5, -1.0, 2.0, -0.7])
    ref = SampledReference(TrajectorySamples(t, None, None, None, cubic(t)), True)
    tt = np.linspace(0.0, 2.0, 401)
    assert np.max(np.abs(ref(tt) - cubic(tt))) < 1e-12
    t3 = np.array([0.0, 1.0, 3.0])
    ref3 = SampledReference(TrajectorySamples(t3, None, None, None,
                                              np.array([0.0, 2.0, -2.0])), True)
    assert ref3(0.5) == pytest.approx(1.0) and ref3(2.0) == pytest.approx(0.0)


def test_rebuild_refuses_bad_points():
    with pytest.raises(InputError, match="increase"):
        SampledReference(TrajectorySamples(np.array([0.0, 0.0]), np.zeros(2), np.zeros(2),
                                           np.zeros(2)), False)
    with pytest.raises(InputError, match="non-finite"):
        SampledReference(TrajectorySamples(np.array([0.0, 1.0]), np.zeros(2),
                                           np.array([0.0, np.nan]), np.zeros(2)), False)


def test_move_monitor_on_a_sine():
    """s = A sin(2 pi t / P) over a move of whole periods: peak A, RMS A / sqrt(2); after
    the move s = A/10 sin(...): residual peak A/10."""
    A, period, T, W, dt = 2.0, 0.5, 1.0, 1.0, 1e-4
    mon = MoveMonitor(10.0, T, W)
    t = np.arange(0.0, T + W + dt / 2, dt)
    s = np.where(t <= T, A, A / 10) * np.sin(2 * np.pi * t / period)
    for ti, si in zip(t, s):
        mon.add(10.0 + ti, si)
    assert mon.finished(10.0 + T + W)
    f = mon.figures()
    assert f.transient_peak == pytest.approx(A, rel=1e-6)
    assert f.transient_rms == pytest.approx(A / math.sqrt(2), rel=1e-3)
    assert f.residual_peak == pytest.approx(A / 10, rel=1e-6)


@pytest.mark.parametrize("fields,named", [
    (dict(plant="nope"), "plant"),
    (dict(plant="crane", parameter_names=["L1"], parameter_values=[]), "parameter_values"),
    (dict(plant="crane", parameter_names=["x"], parameter_values=[1.0]), "parameter_names"),
    (dict(plant="crane", duration=float("nan")), "duration"),
    (dict(plant="crane", sample_period=2.0), "sample_period"),
    (dict(plant="crane", start_position=0.2, goal_position=0.2), "goal_position"),
    (dict(plant="crane", uncertain_parameters=["L1", "L1"]), "uncertain_parameters"),
    (dict(plant="crane", method="zvd/cubic"), "method"),
    (dict(plant="crane", method="pid"), "method"),
    (dict(plant="joint", method="zvd"), "method"),
])
def test_resolve_request_names_the_bad_field(fields, named):
    with pytest.raises(InputError) as err:
        resolve_request(MotionRequest(**fields), SCENARIOS)
    assert err.value.field.startswith(named)


def test_resolve_request_defaults():
    r = resolve_request(MotionRequest("joint", uncertain_parameters=["k"]), SCENARIOS)
    assert (r.start, r.goal, r.duration, r.sample_period) == (0.1, 0.0, 3.75, 0.01)
    assert r.gamma == SCENARIOS["joint"].gamma and r.u_max is None and r.beta == 0.0


def test_failed_or_bad_request_carries_no_samples(planner):
    out = plan_motion(planner, MotionRequest("joint", max_input=0.05), SCENARIOS)
    assert not out.success and out.samples is None and "max_input" in out.message
    assert math.isnan(out.predicted_worst_residual)


def test_plant_simulator_executes_a_plan_like_the_offline_simulation(planner):
    """The fixed-step plant driven by the rebuilt reference of the sampled plan matches
    solve_ivp on the exact plan (beam, m_p + 50 %, two-element simulated model)."""
    out = plan_motion(planner, MotionRequest("beam", uncertain_parameters=["m_p"]), SCENARIOS)
    assert out.success, out.message
    plant2 = make_plant("beam", elements=2)
    params = dict(out.plan.parameters, m_p=out.plan.parameters["m_p"] * 1.5)
    pv = plant2.parameter_vector(params)
    sim = PlantSimulator(plant2, pv, window=2.0)
    assert sim.submit(out.samples, "a") == "started"
    assert sim.submit(out.samples, "b").startswith("queued")
    finished = []
    while len(finished) < 2:
        finished += sim.step()
    first, second = finished
    assert (first.plan_id, second.plan_id) == ("a", "b")
    # offline: the planning model's plan, but simulated on the two-element plant
    plan = out.plan
    ref = sway_peaks(plant2, pv, plan, 2.0, "tip")
    assert first.figures['tip'].transient_peak == pytest.approx(ref["transient_peak"], rel=1e-3)
    assert first.figures['tip'].residual_peak == pytest.approx(ref["residual_peak"], rel=1e-2)
    assert sim.reset(0.0) == 0 and not sim.busy


def test_plant_simulator_refuses_unexecutable_trajectories():
    joint = make_plant("joint")
    sim = PlantSimulator(joint, joint.parameter_vector(), window=1.0)
    t = np.linspace(0, 1, 3)
    with pytest.raises(InputError, match="effort"):
        sim.submit(TrajectorySamples(t, t, t, t, None))
    with pytest.raises(InputError, match="time_from_start 0"):
        sim.submit(TrajectorySamples(t + 1, t, t, t, t))


def test_long_intervals_step_in_bounded_blocks():
    """A 20 ms interval of the crane needs 100 RK4 steps (tau = 2 ms): it runs as 13
    calls of the 8-step block, not one 100-step function, and lands where twenty 1 ms
    intervals (5 steps each) land."""
    from robust_traj.evaluation import stepper
    plant = SCENARIOS["crane"].plant()
    pv = plant.parameter_vector(SCENARIOS["crane"].parameters)
    fp = stepper.FixedStepPlant(plant, pv)
    assert fp.substeps(0.02) == 100 and stepper.blocks(100) == (13, 8)
    assert stepper.blocks(5) == (1, 5)
    c = np.array([0.4, -3.0, 20.0, -150.0])  # v(s) on [0, 20 ms]
    x0 = plant.rest_state(0.0, pv)
    long = fp.advance(x0, c, 0.02)
    x = x0
    for k in range(20):
        s0 = 1e-3 * k  # the same cubic, re-expanded about s0
        ck = np.array([c[0] + s0 * (c[1] + s0 * (c[2] + s0 * c[3])),
                       c[1] + s0 * (2 * c[2] + 3 * s0 * c[3]), c[2] + 3 * s0 * c[3], c[3]])
        x = fp.advance(x, ck, 1e-3)
    assert np.max(np.abs(long - x)) <= 1e-9 * np.max(np.abs(x))
    assert np.max(np.abs(x - x0)) > 1e-6  # it moved
    assert all(k[2] <= stepper.MAX_BLOCK for k in stepper._ADVANCE)
    with pytest.raises(ValueError):
        stepper.advance_function(plant, stepper.MAX_BLOCK + 1)


def test_default_point_spacing_executes_like_1ms_points(planner):
    """The service's default spacing (move.sample_period, 10 ms) against 1 ms points of
    the same robust crane plan, both executed by the plant on its 1 ms grid: transient
    peak and worst perturbed residual agree within 1e-5 (measured: 0 and 1.5e-6)."""
    sc = SCENARIOS["crane"]
    assert sc.trajectory_sample_period == 0.01
    coarse = plan_motion(planner, MotionRequest("crane", uncertain_parameters=["L1"]),
                         SCENARIOS)
    fine = plan_motion(planner, MotionRequest("crane", uncertain_parameters=["L1"],
                                              sample_period=0.001), SCENARIOS)
    assert coarse.success and fine.success
    assert len(coarse.samples.t) == 301 and len(fine.samples.t) == 3001
    assert coarse.predicted_peak == pytest.approx(fine.predicted_peak, rel=1e-5)
    assert coarse.predicted_worst_residual == pytest.approx(fine.predicted_worst_residual,
                                                            rel=1e-5)


@pytest.mark.parametrize("name, robust, spacing", [
    ("crane", ["L1"], 0.01), ("beam", ["m_p"], 0.0025), ("joint", ["k"], 0.0075)])
def test_one_pass_execution_equals_stepping(planner, name, robust, spacing):
    """``finish_move`` (the predictions' path) gives the states, time and figures that
    calling ``step`` until the move is reported (the node's path) gives: spacings that
    split into 1 ms segments evenly (crane), unevenly (joint: 7.5 ms in 8 pieces) and
    not at all (beam: 2.5 ms in 3 pieces), a queued second move started from the first's
    end state."""
    out = plan_motion(planner, MotionRequest(name, uncertain_parameters=robust,
                                             sample_period=spacing), SCENARIOS)
    assert out.success, out.message
    plant = out.resolved.plant
    pv = plant.parameter_vector(dict(out.plan.parameters,
                                     **{robust[0]: out.plan.parameters[robust[0]] * 1.2}))
    sims = [PlantSimulator(plant, pv, window=1.5, initial_position=out.plan.start)
            for _ in range(2)]
    for sim in sims:
        sim.submit(out.samples, "a")
        sim.submit(out.samples, "b")
    stepped = []
    while not stepped:
        stepped = sims[0].step()
    passed = sims[1].finish_move()
    assert passed.plan_id == stepped[0].plan_id == "a"
    assert sims[1].t == sims[0].t
    assert np.max(np.abs(sims[1].x - sims[0].x)) <= 1e-12 * np.max(np.abs(sims[0].x))
    for sway, fig in stepped[0].figures.items():
        other = passed.figures[sway]
        assert other.samples == fig.samples
        assert (other.transient_peak, other.residual_peak) == (fig.transient_peak,
                                                                fig.residual_peak)
        assert other.transient_rms == pytest.approx(fig.transient_rms, rel=1e-12)
    # the queued move runs from where the first ended, by either path
    assert sims[0].active.plan_id == sims[1].active.plan_id == "b"
    assert sims[1].finish_move().figures[plant.cost_sway].residual_peak > 0



def test_shaped_baseline_through_the_service_body(planner):
    """method="zvd" returns the ZVD-shaped poly5 move, sampled exactly (goal reached at
    rest) and verified like a plan: its predictions (1 ms points, the plant's execution)
    match solve_ivp on the exact shaped profile within 0.2 % (transient) and 1 % (residual
    with L1 + 20 %); the robust plan beats it on both the transient and the worst
    residual at +-20 %."""
    from robust_traj.baselines.profiles import shaped_profile
    from robust_traj.evaluation.simulate import simulate
    from robust_traj.models.modes import linearised_modes
    req = dict(plant="crane", uncertain_parameters=["L1"], sample_period=0.001)
    zvd = plan_motion(planner, MotionRequest(**req, method="zvd"), SCENARIOS)
    assert zvd.success, zvd.message
    assert "ZVD-shaped poly5" in zvd.message and zvd.resolved.as_request().method == "zvd/poly5"
    s = zvd.samples
    assert s.positions[-1] == pytest.approx(0.3, abs=1e-12) and abs(s.velocities[-1]) < 1e-12
    assert zvd.plan.cost == zvd.plan.effort > 0
    sc, plant = SCENARIOS["crane"], zvd.resolved.plant
    p0 = plant.parameter_vector(sc.parameters)
    ref = shaped_profile("poly5", "ZVD", linearised_modes(plant, p0), 0.3, 3.0)
    # effort: 1/2 int v^2 on a fine trapezoid grid
    tt = np.linspace(0.0, 3.0, 300001)
    assert zvd.plan.effort == pytest.approx(0.5 * np.trapezoid(ref.accel(tt) ** 2, tt),
                                            rel=1e-6)
    p1 = plant.parameter_vector(dict(sc.parameters, L1=0.47 * 1.2))
    for pv, key, figure, rel in ((p0, "transient_peak", zvd.predicted_peak, 2e-3),
                                 (p1, "residual_peak", zvd.perturbed["L1*1.2"], 1e-2)):
        sim = simulate(plant, pv, ref, 3.0, t_end=6.0, dt=5e-4, breakpoints=ref.breakpoints)
        sway = plant.sway_numeric(sim.x.T, "physical", pv)
        window = sim.t >= 3.0 if key == "residual_peak" else sim.t <= 3.0
        assert figure == pytest.approx(np.max(np.abs(sway[window])), rel=rel), key
    robust = plan_motion(planner, MotionRequest(**req), SCENARIOS)
    assert robust.predicted_peak < zvd.predicted_peak
    assert robust.predicted_worst_residual < zvd.predicted_worst_residual


@pytest.mark.parametrize("fields, named", [
    (dict(method="zvd", max_input=0.5), "max_input"),
    (dict(method="zvd", duration=2.4), "duration"),
    (dict(method="zvd", duration=3.0005), "duration"),
])
def test_shaped_baseline_refusals(planner, fields, named):
    """A shaper cannot respect a bound or fit its delay into a short move: refused."""
    out = plan_motion(planner, MotionRequest("crane", **fields), SCENARIOS)
    assert not out.success and out.samples is None and f"{named}:" in out.message
