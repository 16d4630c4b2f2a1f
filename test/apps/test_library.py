"""The library's front door, ``robust_traj.plan``: the same plans as the service and the
CLI for the same request, ``at_time`` against evaluations of its own, the shortest and
range requests reaching their planners, bad arguments as ValueErrors naming the keyword,
and failed plans as statuses with no samples.  No ROS."""
from __future__ import annotations

import json
import math
import os
import re
import subprocess
import sys
import threading
from pathlib import Path

import numpy as np
import pytest

import robust_traj as rt
from robust_traj.api.library import shared_planner
from robust_traj.errors import InputError, PlanningError
from robust_traj.models.scenarios import builtin_names, load_scenario
from robust_traj.service.gate import Gate
from robust_traj.service.motion import plan_motion
from robust_traj.service.request import MotionRequest

ROOT = Path(__file__).resolve().parents[2]
SCENARIOS = {n: load_scenario(n) for n in builtin_names()}


@pytest.fixture(scope="module")
def crane():
    return rt.plan("crane", robust=["L1"], tf=3.0)


def _python(code: str, timeout=120):
    env = dict(os.environ, PYTHONPATH=str(ROOT))
    return subprocess.run([sys.executable, "-c", code], capture_output=True, text=True,
                          timeout=timeout, env=env, cwd=ROOT)


def test_import_loads_nothing_until_a_name_is_used():
    """``import robust_traj`` imports no submodule, numpy or ROS; ``rt.plan`` then loads
    the front door, still without ROS; ``__version__`` is package.xml's, installed or
    not (read from the source's package.xml)."""
    out = _python("import sys, robust_traj as rt\n"
                  "pre = lambda: sorted(m for m in sys.modules if m.split('.')[0] in "
                  "('robust_traj', 'numpy', 'scipy', 'rclpy', 'robust_traj_interfaces'))\n"
                  "print(pre()); rt.plan; rt.SUCCESS; print(any(m.startswith(('rclpy', "
                  "'robust_traj.ros')) for m in sys.modules)); print(rt.__version__)")
    assert out.returncode == 0, out.stderr
    first, ros, version = out.stdout.split("\n")[:3]
    assert first == "['robust_traj']" and ros == "False", out.stdout
    xml = re.search(r"<version>(.*)</version>", (ROOT / "package.xml").read_text()).group(1)
    assert version == xml == rt.__version__
    bare = subprocess.run(  # -S: no site-packages, so no installed distribution
        [sys.executable, "-S", "-c", "import robust_traj as rt; print(rt.__version__)"],
        capture_output=True, text=True, timeout=60,
        env=dict(os.environ, PYTHONPATH=str(ROOT)), cwd="/")
    assert bare.returncode == 0 and bare.stdout.strip() == xml, (bare.stdout, bare.stderr)
    assert {"plan", "Plan", "Status", "SUCCESS", "__version__"} <= set(dir(rt))
    with pytest.raises(AttributeError):
        rt.no_such_name  # noqa: B018


def test_plan_is_the_services_plan_and_the_clis(crane):
    """The same request through ``plan``, ``plan_motion`` and ``robust-traj plan --json``:
    the same effort and cost (to 1e-12), samples and reference."""
    planner, _ = shared_planner()
    svc = plan_motion(planner, MotionRequest("crane", uncertain_parameters=["L1"],
                                             duration=3.0), SCENARIOS)
    assert crane.success and crane.status == rt.SUCCESS == "SUCCESS" and svc.success
    assert crane.effort == pytest.approx(svc.plan.effort, rel=1e-12, abs=0)
    assert crane.cost == pytest.approx(svc.plan.cost, rel=1e-12, abs=0)
    np.testing.assert_array_equal(crane.samples.position, svc.samples.positions)
    np.testing.assert_array_equal(crane.samples.reference, svc.samples.accelerations)
    assert crane.peak == svc.predicted_peak and crane.perturbed == svc.perturbed
    assert crane.worst_residual == max(crane.perturbed.values()) < 2.5e-3
    assert crane.duration == 3.0 and crane.robust == ("L1",) and len(crane.samples) == 301
    assert crane.result is crane.motion.plan
    env = dict(os.environ, PYTHONPATH=str(ROOT))
    proc = subprocess.run([sys.executable, "-m", "robust_traj.apps.cli", "plan", "crane",
                           "--robust", "L1", "--tf", "3", "--json"], capture_output=True,
                          text=True, timeout=300, env=env, cwd=ROOT)
    assert proc.returncode == 0, proc.stderr
    cli = json.loads(proc.stdout)
    assert cli["status"] == "SUCCESS"
    assert crane.effort == pytest.approx(cli["effort"], rel=1e-12, abs=0)
    assert crane.cost == pytest.approx(cli["cost"], rel=1e-12, abs=0)


def test_at_time_agrees_with_its_samples_and_their_integrals(crane):
    """At the sample times ``at_time`` is the samples; its velocity and position are the
    integrals of its acceleration from the start at rest (5-point Gauss-Legendre on each
    interval of the plan's mesh, to 1e-12); vectorised and scalar; t outside [0, duration]
    refused naming ``t``."""
    s = crane.samples
    at = crane.at_time(s.t)
    for name in ("position", "velocity", "acceleration", "reference"):
        np.testing.assert_allclose(getattr(at, name), getattr(s, name), rtol=0,
                                   atol=1e-12, err_msg=name)
    mesh = crane.result.v_poly.x  # the plan's mesh (fine where the reference is steep)
    g, w = np.polynomial.legendre.leggauss(5)  # exact for degree 9 on each interval
    h = np.diff(mesh)
    q = crane.at_time(0.5 * (mesh[1:] + mesh[:-1])[:, None] + 0.5 * h[:, None] * g)
    vel = np.concatenate([[0.0], np.cumsum(0.5 * h * (q.acceleration @ w))])
    pos = s.position[0] + np.concatenate([[0.0], np.cumsum(0.5 * h * (q.velocity @ w))])
    got = crane.at_time(mesh)
    np.testing.assert_allclose(got.velocity, vel, rtol=0, atol=1e-12)
    np.testing.assert_allclose(got.position, pos, rtol=0, atol=1e-12)
    one = crane.at_time(1.2)
    assert isinstance(one.position, float) and one.t == 1.2
    three = crane.at_time([0.5, 1.2, 2.0])
    assert (one.position, one.velocity) == (three.position[1], three.velocity[1])
    assert crane.at_time(np.zeros((2, 3))).position.shape == (2, 3)
    assert crane.at_time(3.0).velocity == pytest.approx(0.0, abs=1e-9)
    for bad in (-0.01, 3.01, [1.0, 4.0], math.nan, "soon"):
        with pytest.raises(InputError) as exc:
            crane.at_time(bad)
        assert exc.value.field == "t"


def test_at_time_of_a_torque_driven_plan_and_a_shaped_one():
    """The joint (torque-driven): ``reference`` is the torque, the position's derivative
    is the velocity and the velocity's the acceleration (central differences); a
    shaper's plan is evaluated on its profile."""
    joint = rt.plan("joint", robust=["k"])
    assert joint.success and joint.input_unit == "Nm"
    t = np.linspace(0.1, joint.duration - 0.1, 50)
    h = 1e-5
    a, lo, hi = joint.at_time(t), joint.at_time(t - h), joint.at_time(t + h)
    np.testing.assert_allclose((hi.position - lo.position) / (2 * h), a.velocity,
                               rtol=0, atol=1e-6)
    np.testing.assert_allclose((hi.velocity - lo.velocity) / (2 * h), a.acceleration,
                               rtol=0, atol=1e-5)
    np.testing.assert_array_equal(joint.samples.reference,
                                  joint.at_time(joint.samples.t).reference)
    assert not np.allclose(a.reference, a.acceleration)
    zvd = rt.plan("crane", method="zvd")
    assert zvd.success and zvd.effort == pytest.approx(zvd.result.effort)
    np.testing.assert_allclose(zvd.at_time(zvd.samples.t).position, zvd.samples.position,
                               rtol=0, atol=1e-12)


def test_shortest_reaches_the_shortest_search():
    """``shortest=True`` is the shortest-duration search: the robust crane under 0.5
    m/s^2 in 2.631 s, 2.630 s refused, the reference within the bound."""
    r = rt.plan("crane", shortest=True, u_max=0.5)
    assert r.success and r.duration == pytest.approx(2.631), r.message
    assert "shortest (within 0.5 m/s^2)" in r.message and "2.63 s refused" in r.message
    assert r.motion.resolved.shortest and len(r.samples) == round(2.631 / 0.01) + 1
    assert np.max(np.abs(r.samples.reference)) <= 0.5 * (1 + 1e-2)


def test_a_range_request_reaches_the_range_planner():
    """``robust_range`` with ``residual_tol`` is the range planner's: out of the
    ordinary ``time_limit`` it answers TIME_LIMIT (its RangePlan kept for experts), no
    samples; the former ``range_time_limit`` is an unknown keyword."""
    r = rt.plan("crane", robust_range={"L1": 0.1}, residual_tol=2e-3, time_limit=1e-6)
    assert r.status == rt.TIME_LIMIT and not r.success, r.message
    assert r.motion.ranged is not None and r.motion.ranged.names == ("L1",)
    assert len(r.samples) == 0 and math.isnan(r.effort)
    with pytest.raises(TypeError, match="range_time_limit"):
        rt.plan("crane", robust_range={"L1": 0.1}, residual_tol=2e-3, range_time_limit=1)


def test_a_range_plan_meets_its_tolerance():
    """L1 +-10 % within 2 mm: the range plan, its worst residual over the
    range's fine grid and at its ends within the tolerance, no first-order robust set."""
    r = rt.plan("crane", robust_range={"L1": 0.1}, residual_tol=2e-3)
    assert r.success, r.message
    assert r.message.startswith("crane: range (L1 +-10 %) plan") and r.robust == ()
    assert r.range_worst_residual <= 2e-3 and max(r.perturbed.values()) <= 2e-3 * 1.001
    assert set(r.perturbed) == {"L1*0.9", "L1*1.1"}


@pytest.mark.parametrize("kw, field", [
    (dict(plant="gantry"), "plant"),
    (dict(plant=3), "plant"),
    (dict(tf=-1.0), "tf"),
    (dict(tf="3 s"), "tf"),
    (dict(params={"L9": 1.0}), "params"),
    (dict(params={"L1": -1.0}), "params[L1]"),
    (dict(params=[("L1", 1.0)]), "params"),
    (dict(robust="L1"), "robust"),
    (dict(robust=["L9"]), "robust"),
    (dict(robust=["L1"], nominal=True), "nominal"),
    (dict(robust_range={"L1": 0.2}), "residual_tol"),
    (dict(residual_tol=1e-3), "residual_tol"),
    (dict(robust_range={"L1": 1.5}, residual_tol=1e-3), "robust_range"),
    (dict(shortest=True), "u_max"),
    (dict(shortest=True, u_max=0.5, tf=3.0), "tf"),
    (dict(smooth=1), "smooth"),
    (dict(u_max=0.0), "u_max"),
    (dict(goal=0.0, start=0.0), "goal"),
    (dict(method="zzv"), "method"),
    (dict(sway="angle"), "sway"),
    (dict(time_limit=0.0), "time_limit"),
    (dict(sample_period=10.0), "sample_period"),
])
def test_bad_arguments_raise_a_value_error_naming_the_keyword(kw, field):
    kw = dict(kw)
    with pytest.raises(ValueError) as exc:
        rt.plan(kw.pop("plant", "crane"), **kw)
    assert isinstance(exc.value, rt.InputError) and exc.value.field == field, exc.value
    assert str(exc.value).startswith(f"{field}: ")


@pytest.mark.parametrize("kw, status, words", [
    (dict(tf=3.0, u_max=0.01), "INFEASIBLE", "u_max: a bound of 0.01 m/s^2 cannot move"),
    (dict(tf=3.0, speed_max=0.01), "INFEASIBLE", "speed_max: a speed bound of 0.01"),
    (dict(goal=30.0, tf=3.0, robust=[]), "NOT_CONVERGED", "the TPBVP solve failed"),
    (dict(gate=Gate(residual_tolerance=1e-9)), "NOT_VERIFIED", "did not verify"),
    (dict(robust=["L1"], beta=20.0, time_limit=1e-6), "TIME_LIMIT",
     "unknown whether a plan exists"),
])
def test_a_failed_plan_is_a_status_and_no_samples(kw, status, words):
    """A request no plan meets, or that fails to converge, to verify or in time: success
    False, its status, a message, NaN figures and empty samples; ``at_time`` raises."""
    r = rt.plan("crane", **kw)
    assert not r.success and r.status == status and words in r.message, r.message
    assert len(r.samples) == 0 and all(len(getattr(r.samples, f)) == 0 for f in
                                       ("t", "position", "velocity", "acceleration",
                                        "reference"))
    assert math.isnan(r.effort) and math.isnan(r.duration) and math.isnan(r.peak)
    assert r.result is None
    with pytest.raises(PlanningError):
        r.at_time(1.0)


def test_the_cli_json_carries_the_same_status_names():
    """``robust-traj plan --json`` refusing a bound no plan meets: exit 2 as before, with
    ``status`` INFEASIBLE; an unknown parameter INVALID_REQUEST."""
    env = dict(os.environ, PYTHONPATH=str(ROOT))

    def cli(*args):
        return subprocess.run([sys.executable, "-m", "robust_traj.apps.cli", "plan",
                               "crane", *args, "--json"], capture_output=True, text=True,
                              timeout=300, env=env, cwd=ROOT)
    tight = cli("--u-max", "0.01")
    assert tight.returncode == 2 and json.loads(tight.stdout)["status"] == "INFEASIBLE"
    bad = cli("--set", "L9=1")
    assert bad.returncode == 2 and json.loads(bad.stdout)["status"] == "INVALID_REQUEST"


def test_calls_share_one_planner_and_run_from_threads():
    """One planner per process; two threads planning at once get the same plan."""
    assert shared_planner()[0] is shared_planner()[0]
    out = []
    threads = [threading.Thread(target=lambda: out.append(rt.plan("beam")))
               for _ in range(2)]
    for t in threads:
        t.start()
    for t in threads:
        t.join(300)
    assert len(out) == 2 and all(r.success for r in out)
    assert out[0].effort == out[1].effort
