"""The planning service and the simulated plant as real nodes in separate processes."""
import math
import time

import numpy as np
import pytest

from ros_support import call, execute_and_wait, paced_move, spin_until

from robust_traj.simulation.verify import sway_peaks
from robust_traj.planning.planner import Planner
from robust_traj.service.motion import plan_motion
from robust_traj.service.request import MotionRequest
from robust_traj.ros.convert import samples_from_msg, seconds
from robust_traj.models.scenarios import load_scenario

ROBUST = {"crane": ["L1"], "beam": ["m_p"], "joint": ["k"]}


@pytest.mark.parametrize("plant", ["crane", "beam", "joint"])
@pytest.mark.parametrize("robust", [False, True], ids=["nominal", "robust"])
def test_round_trip(ros_system, plant, robust):
    sc = load_scenario(plant)
    req = ros_system.request(plant=plant,
                             uncertain_parameters=ROBUST[plant] if robust else [])
    res = call(ros_system.node, ros_system.client, req)
    assert res.success, res.message
    traj = res.trajectory
    s = samples_from_msg(traj)
    duration = sc.duration_for(robust)
    dt = sc.trajectory_sample_period
    # points every sample_period from 0 to the duration, strictly increasing
    assert s.t[0] == 0.0 and s.t[-1] == pytest.approx(duration, abs=1e-9)
    assert np.all(np.diff(s.t) > 0)
    assert np.allclose(np.diff(s.t), dt, atol=1e-9)
    # rest at the end, at the goal
    assert s.positions[0] == pytest.approx(sc.start, abs=1e-9)
    assert s.positions[-1] == pytest.approx(sc.goal, abs=1e-6)
    assert abs(s.velocities[-1]) < 1e-6 and abs(s.velocities[0]) < 1e-9
    # positions, velocities, accelerations consistent, by fourth-order rules away from
    # the ends (where the reference has boundary layers of the lag's width, 2 ms, finer
    # than the points): Simpson's for v over pairs of intervals, Hermite's corrected
    # trapezoid for p (measured at 10 ms: 2e-4 and 1.4e-7 for the beam, whose 14 Hz mode
    # is the fastest content; an off-by-one point gives about 1e-2)
    a, v, p = s.accelerations, s.velocities, s.positions
    distance = abs(sc.goal - sc.start)
    inner2 = (s.t[:-2] > 0.05) & (s.t[2:] < duration - 0.05)
    dv = v[2:] - v[:-2]
    simpson = dt / 3 * (a[:-2] + 4 * a[1:-1] + a[2:])
    assert np.max(np.abs(dv - simpson)[inner2]) < 1e-3 * np.max(np.abs(dv))
    inner = (s.t[:-1] > 0.05) & (s.t[1:] < duration - 0.05)
    hermite_error = np.abs(np.diff(p) - (dt / 2 * (v[1:] + v[:-1])
                                         + dt**2 / 12 * (a[:-1] - a[1:])))
    assert np.max(hermite_error[inner]) < 1e-6 * distance
    assert np.max(hermite_error) < 3e-5 * distance
    if plant == "joint":
        assert s.effort is not None and len(s.effort) == len(s.t)
    else:
        assert s.effort is None
    # predictions are re-simulated figures
    assert math.isfinite(res.predicted_peak_sway) and res.predicted_peak_sway > 0
    # nominal residual: below 1e-3 mm (crane, beam), 1e-6 rad (joint)
    assert res.predicted_residual_sway < 1e-6
    # robust or not, the predictions with the scenario's uncertain parameter at -+20 %
    assert list(res.perturbation_labels) == [f"{ROBUST[plant][0]}*{f}" for f in (0.8, 1.2)]
    assert res.predicted_worst_residual_sway == max(res.perturbed_residual_sway)
    # the plan is published on the latched plan topic with the same id
    plan = spin_until(ros_system.node, lambda: next(
        (p for p in ros_system.plans if p.plan_id == res.plan_id), None), 10)
    assert plan is not None and plan.trajectory.header.frame_id == res.plan_id
    assert plan.resolved.duration == pytest.approx(duration)
    assert plan.predicted_residual_sway == res.predicted_residual_sway


def test_the_service_names_the_redundant_parameters(ros_system):
    """``uncertain_parameters: [L1, L2]``: L2's end conditions are implied by L1's to first
    order; the plan is robust to both, and the response says which was dropped."""
    res = call(ros_system.node, ros_system.client,
               ros_system.request(plant="crane", uncertain_parameters=["L1", "L2"]))
    assert res.success, res.message
    assert list(res.redundant_parameters) == ["L2"] and "L2 is redundant" in res.message
    assert set(res.perturbation_labels) >= {"L1*0.8", "L1*1.2", "L2*0.8", "L2*1.2"}
    one = call(ros_system.node, ros_system.client,
               ros_system.request(plant="crane", uncertain_parameters=["L1"]))
    assert one.success and list(one.redundant_parameters) == []


def test_plant_node_matches_offline_simulation(ros_system):
    """A robust crane plan executed by the plant node (L1 + 20 %, config/plant.yaml)
    measures the transient peak and residual sway of the offline re-simulation of the
    same plan on the same plant, within max(1 %, 1e-3 mm)."""
    res = call(ros_system.node, ros_system.client,
               ros_system.request(plant="crane", uncertain_parameters=["L1"]))
    assert res.success, res.message
    summary = execute_and_wait(ros_system, res.trajectory, res.plan_id)
    assert summary is not None, ros_system.plant.output()
    params = dict(zip(summary.parameter_names, summary.parameter_values))
    assert params["L1"] == pytest.approx(0.47 * 1.2)
    # offline: the same request planned here, re-simulated with solve_ivp on that plant
    sc = {n: load_scenario(n) for n in ("crane",)}
    offline = plan_motion(Planner(), MotionRequest("crane", uncertain_parameters=["L1"]), sc)
    plant = offline.resolved.plant
    ref = sway_peaks(plant, plant.parameter_vector(params), offline.plan,
                     summary.residual_window, summary.sway_name)
    assert summary.sway_name == "physical" and summary.sway_unit == "m"
    for measured, expected in ((summary.transient_peak_sway, ref["transient_peak"]),
                               (summary.residual_peak_sway, ref["residual_peak"])):
        assert abs(measured - expected) <= max(0.01 * expected, 1e-6), (measured, expected)
    # robustness shows live: well above the nominal residual, below the worst predicted
    assert summary.has_prediction
    assert summary.residual_peak_sway <= summary.predicted_worst_residual_sway * 1.0001


BAD = [
    (dict(plant="gantry"), "plant"),
    (dict(plant="crane", parameter_names=["L9"], parameter_values=[1.0]), "parameter_names"),
    (dict(plant="crane", parameter_names=["L1", "L2"], parameter_values=[0.5]),
     "parameter_values"),
    (dict(plant="crane", parameter_names=["L1"], parameter_values=[float("nan")]),
     "parameter_values"),
    (dict(plant="crane", beta=float("inf")), "beta"),
    (dict(plant="crane", goal_position=float("nan")), "goal_position"),
    (dict(plant="crane", duration=-1.0), "duration"),
    (dict(plant="crane", sample_period=-0.001), "sample_period"),
    (dict(plant="crane", max_input=-1.0), "max_input"),
    (dict(plant="joint", max_input=0.05), "max_input"),  # cannot move 0.1 rad in 2 s
    (dict(plant="crane", uncertain_parameters=["nope"]), "uncertain_parameters"),
    (dict(plant="crane", parameter_names=["L1"], parameter_values=[-0.4]), "L1"),
    (dict(plant="crane", sway_measure="angle"), "sway_measure"),
    (dict(plant="crane", method="zvd/trapezoid"), "method"),
    (dict(plant="joint", method="zvd"), "method"),
    (dict(plant="crane", method="zvd", max_input=0.5), "max_input"),
]


@pytest.mark.parametrize("fields,named", BAD, ids=[b[1] + str(i) for i, b in enumerate(BAD)])
def test_bad_request_is_refused_and_node_keeps_serving(ros_system, fields, named):
    res = call(ros_system.node, ros_system.client, ros_system.request(**fields))
    assert not res.success
    assert named in res.message, res.message
    assert len(res.trajectory.points) == 0 and res.plan_id == ""
    assert ros_system.planner.alive()


@pytest.mark.parametrize("plant, robust", [("crane", ["L1"]), ("beam", ["m_p"])])
def test_shaper_baseline_round_trip_and_plan_message(ros_system, plant, robust):
    """method="zvd": the ZVD-shaped poly5 move comes back like a plan (points every
    sample period, at the goal at rest, predictions with the perturbed parameter) and
    its Plan message records the method; the robust plan's transient peak is smaller
    (and, for the crane, its worst residual at +-20 %)."""
    sc = load_scenario(plant)
    res = call(ros_system.node, ros_system.client,
               ros_system.request(plant=plant, uncertain_parameters=robust, method="zvd"))
    assert res.success, res.message
    assert "ZVD-shaped poly5" in res.message
    s = samples_from_msg(res.trajectory)
    assert np.allclose(np.diff(s.t), sc.trajectory_sample_period, atol=1e-9)
    assert s.positions[-1] == pytest.approx(sc.goal, abs=1e-9) and abs(s.velocities[-1]) < 1e-9
    assert len(res.perturbed_residual_sway) == 2 and res.cost == res.effort > 0
    plan = spin_until(ros_system.node, lambda: next(
        (m for m in ros_system.plans if m.plan_id == res.plan_id), None), 10)
    assert plan is not None and plan.resolved.method == "zvd/poly5"
    assert plan.request.method == "zvd"
    rob = call(ros_system.node, ros_system.client,
               ros_system.request(plant=plant, uncertain_parameters=robust))
    assert rob.success and rob.predicted_peak_sway < res.predicted_peak_sway
    if plant == "crane":  # (the beam's ZVD, robust to both modes, leaves less at +-20 %)
        assert rob.predicted_worst_residual_sway < res.predicted_worst_residual_sway


def test_valid_request_after_bad_ones(ros_system):
    res = call(ros_system.node, ros_system.client, ros_system.request(plant="joint"))
    assert res.success, res.message


def test_twenty_concurrent_requests_are_all_answered(ros_system):
    """Twenty requests sent at once (a mix of plants and settings) all come back, and a
    quick request is answered while a long robust solve is still running.  The long one
    is a 60 s move with beta = 20 (0.9 s in process, 15 times a nominal joint request):
    the plain robust crane request takes 0.09 s now, about as long as the quick ones,
    and finished first in a CI run."""
    node, client = ros_system.node, ros_system.client
    slow = client.call_async(ros_system.request(plant="crane", uncertain_parameters=["L1"],
                                                beta=20.0, duration=60.0))
    fields = [dict(plant="joint"), dict(plant="joint", duration=2.5),
              dict(plant="crane"), dict(plant="beam"),
              dict(plant="joint", uncertain_parameters=["k"])]
    futures = [client.call_async(ros_system.request(**fields[i % len(fields)]))
               for i in range(19)]
    first_quick = {}

    def done():
        if futures[0].done() and "t" not in first_quick:
            first_quick["slow_done"] = slow.done()
            first_quick["t"] = time.monotonic()
        return all(f.done() for f in futures) and slow.done()
    assert spin_until(node, done, 300), "not every request was answered"
    results = [f.result() for f in futures] + [slow.result()]
    assert all(r.success for r in results), [r.message for r in results if not r.success]
    assert first_quick["slow_done"] is False  # answered while the robust solve ran
    assert len({r.plan_id for r in results}) == 20


def test_execute_plan_command_sends_a_published_plan(ros_system):
    """`execute_plan PLAN_ID --wait` (the path from `ros2 service call` to a move) takes
    the plan from the latched topic, the plant executes it and the summary is printed."""
    import subprocess
    import sys
    from pathlib import Path

    from ros_support import ros_env
    res = call(ros_system.node, ros_system.client, ros_system.request(plant="crane"))
    assert res.success, res.message
    exe = Path(sys.executable).parent / "execute_plan"
    ros_system.reset_plant()
    out = subprocess.run([str(exe), res.plan_id, "--wait", "--timeout", "60"],
                         env=ros_env(ros_system.domain_id), capture_output=True, text=True,
                         timeout=120)
    assert out.returncode == 0, out.stdout + out.stderr
    assert f"sent plan {res.plan_id}" in out.stdout
    assert "residual peak" in out.stdout
    summary = spin_until(ros_system.node, lambda: next(
        (m for m in ros_system.summaries if m.plan_id == res.plan_id), None), 30)
    assert summary is not None
    missing = subprocess.run([str(exe), "no-such-plan", "--timeout", "3"],
                             env=ros_env(ros_system.domain_id), capture_output=True,
                             text=True, timeout=60)
    assert missing.returncode == 1 and "no plan" in missing.stderr


def test_plant_streams_sway_and_joint_states(ros_system):
    """During a move the plant publishes every sway measure with its unit and every
    coordinate, stamped with simulation time.

    The streams are best effort (sensor-data QoS): at ``rate_factor`` 0 a move's samples
    leave in a burst and a loaded machine drops most of them, as a real network may. The
    move here is paced (``ros2 param set /plant rate_factor 4``) so that the count and the
    peak are the stream's, not the luck of a burst."""
    _, summary, (n_sway, n_js) = paced_move(ros_system)
    assert summary is not None and summary.status == "done"
    # the stream's samples may still be queued behind the summary: take them too
    count = [-1]

    def settled():
        done = len(ros_system.sway) == count[0]
        count[0] = len(ros_system.sway)
        return done and count[0] > n_sway
    spin_until(ros_system.node, settled, 10)
    # this move's samples: from its start to the end of its residual window
    end = seconds(summary.header.stamp)
    begin = end - summary.duration - summary.residual_window - 1e-6

    def of_this_move(messages):
        return [m for m in messages if begin <= seconds(m.header.stamp) <= end + 1e-6]
    sway = of_this_move(ros_system.sway[n_sway:])
    js = of_this_move(ros_system.joint_states[n_js:])
    published = (summary.duration + summary.residual_window) * 100.0  # publish_rate, Hz
    assert len(sway) > 0.5 * published and len(js) > 0.5 * published, \
        (len(sway), len(js), published)
    assert list(sway[-1].names) == ["physical", "paper"] and list(sway[-1].units) == ["m", "m"]
    assert list(js[-1].name) == ["th1", "th2", "cart"]
    stamps = [seconds(m.header.stamp) for m in sway]
    assert all(b > a for a, b in zip(stamps, stamps[1:]))
    peak = max(abs(m.values[0]) for m in sway)
    assert 0.02 < peak < 0.04  # the nominal plan's transient on the L1 + 20 % crane
    assert max(m.actuated_position for m in sway) == pytest.approx(0.3, abs=1e-3)


def test_plant_refuses_a_malformed_trajectory_and_keeps_running(ros_system):
    from trajectory_msgs.msg import JointTrajectory, JointTrajectoryPoint
    bad = JointTrajectory()
    bad.joint_names = ["cart"]
    bad.points = [JointTrajectoryPoint(positions=[0.0], velocities=[0.0],
                                       accelerations=[0.0])]
    bad.header.frame_id = "malformed-1"
    ros_system.trajectory_pub.publish(bad)
    assert spin_until(ros_system.node, lambda: "malformed-1 refused" in
                      ros_system.plant.output(), 15), ros_system.plant.output()
    refusal = spin_until(ros_system.node, lambda: next(
        (m for m in ros_system.summaries if m.plan_id == "malformed-1"), None), 15)
    assert refusal.status == "refused" and "at least two points" in refusal.message
    assert ros_system.plant.alive()


@pytest.mark.parametrize("executable, params, named", [
    ("plant_node", ["-p", "publish_rate:=0.0"], "publish_rate"),
    ("plant_node", ["-p", "step:=-0.001"], "step"),
    ("plant_node", ["-p", "rate_factor:=-1.0"], "rate_factor"),
    ("plant_node", ["-p", "plant:=no_such_plant"], "no_such_plant"),
    ("plant_node", ["-p", "model:=full"], "model: must be one of planning, evaluation"),
    ("planner_node", ["-p", "joint_names:=['crane']"], "joint_names"),
    ("planner_node", ["-p", "plan_history:=0"], "plan_history: must be >= 1"),
    ("planner_node", ["-p", "tolerance:=0"], "tolerance: must be > 0"),
    ("planner_node", ["-p", "time_limit:=abc"], "time_limit"),
    ("plant_node", ["-p", "start_tolerance:=0"], "start_tolerance: must be > 0"),
    ("plant_node", ["-p", "queue_size:=0"], "queue_size: must be >= 1"),
    ("bag_recorder", ["-p", "drain_time:=0"], "drain_time: must be > 0"),
    ("bag_recorder", ["-p", "storage:=zip"], "storage: must be one of mcap, sqlite3"),
], ids=["publish_rate", "step", "rate_factor", "plant", "model", "joint_names", "plan_history",
        "tolerance", "time_limit", "start_tolerance", "queue_size", "drain_time",
        "storage"])
def test_node_with_unusable_parameters_exits_2_with_one_line(tmp_path, executable, params,
                                                             named):
    """A node whose parameters cannot work says which one, without a traceback, and exits
    with status 2 (a separate process on a domain of its own)."""
    import subprocess
    import sys
    from pathlib import Path

    from ros_support import pick_domain_id, ros_env
    exe = Path(sys.executable).parent / executable
    out = subprocess.run([str(exe), "--ros-args", *params], env=ros_env(pick_domain_id()),
                         capture_output=True, text=True, timeout=120)
    text = out.stdout + out.stderr
    assert out.returncode == 2, text
    assert "cannot start" in text and named in text, text
    assert "Traceback" not in text, text
