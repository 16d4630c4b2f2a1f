"""The library's re-planning: ``Plan.save`` / ``rt.load_plan``, ``rt.plan(...,
from_plan=, at=)`` and ``start_state={...}``, verified on the whole move re-simulated."""
import numpy as np
import pytest

import robust_traj as rt
from robust_traj.trajectory.sampling import sample_plan


@pytest.fixture(scope="module")
def first():
    p = rt.plan("crane", robust=["L1"], tf=3.0)
    assert p.success, p.message
    return p


@pytest.fixture(scope="module")
def replan(first):
    r = rt.plan("crane", goal=0.5, tf=2.5, from_plan=first, at=1.2)
    assert r.success, r.message
    return r


def test_replan_from_a_plan(first, replan):
    """From the plan at 1.2 s to 0.5 m in 2.5 s: the whole move leaves < 1e-5 m at nominal
    and < 2 mm with L1 at 0.8 and 1.2 times; the samples start at t = 0 at the plan's
    position at 1.2 s, end at the goal, and are sample_plan's; at_time agrees with them."""
    r = replan
    assert r.result.switch_time == 1.2 and r.duration == 2.5
    assert r.residual < 1e-5 and set(r.perturbed) == {"L1*0.8", "L1*1.2"}
    assert max(r.perturbed.values()) < 2e-3
    assert r.samples.t[0] == 0.0
    assert r.samples.position[0] == pytest.approx(first.at_time(1.2).position, abs=1e-9)
    assert r.samples.position[-1] == pytest.approx(0.5, abs=1e-9)
    s = sample_plan(r.motion.resolved.plant, r.result, r.motion.resolved.sample_period)
    assert np.array_equal(s.positions, r.samples.position)
    at = r.at_time(r.samples.t)
    assert np.array_equal(at.position, r.samples.position)
    assert np.array_equal(at.velocity, r.samples.velocity)


def test_saved_and_loaded_plan_replans_the_same(first, replan, tmp_path):
    """Plan.save then rt.load_plan: the re-plan from the loaded plan has the same samples
    to the last bit."""
    path = tmp_path / "p.json"
    first.save(path)
    loaded = rt.load_plan(path)
    again = rt.plan("crane", goal=0.5, tf=2.5, from_plan=loaded, at=1.2)
    assert again.success
    assert np.array_equal(again.samples.position, replan.samples.position)
    assert np.array_equal(again.samples.acceleration, replan.samples.acceleration)


def test_replan_from_a_measured_state(replan):
    """start_state with every crane state plans from it; its whole move is that re-plan."""
    x = dict(zip(replan.result.state_names, map(float, replan.result.start_state.x)))
    m = rt.plan("crane", goal=0.4, start_state=x)
    assert m.success and m.result.switch_time is None
    assert m.residual < 1e-5


@pytest.mark.parametrize("kw,field", [
    (dict(at=1.0), "at"),
    (dict(at=5.0, from_plan="first"), "at"),
    (dict(from_plan="first"), "at"),
    (dict(start_state={"th1": 0.0}), "start_state"),
    (dict(start_state={"th1": 0.0}, from_plan="first"), "start_state"),
    (dict(from_plan="first", at=1.0, shortest=True, u_max=0.5), "shortest"),
    (dict(from_plan="first", at=1.0, start=0.1), "start"),
    (dict(from_plan="first", at=1.0, robust_range={"L1": 0.2}, residual_tol=1e-3),
     "robust_range"),
    (dict(from_plan=object(), at=1.0), "from_plan"),
])
def test_replan_keywords_refused(first, kw, field):
    if kw.get("from_plan") == "first":
        kw["from_plan"] = first
    with pytest.raises(rt.InputError) as info:
        rt.plan("crane", goal=0.5, **kw)
    assert info.value.field == field
