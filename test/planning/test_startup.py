"""Fast from the first answer: the compiled re-simulation agrees
with solve_ivp, built problems load without rebuilding, a library missing from the cache
is compiled in the background while the interpreted functions answer (a failed compile
falls back), and building one problem never blocks requests for a built one."""
from __future__ import annotations

import threading

import numpy as np
import pytest

from robust_traj.models import Crane, Joint
from robust_traj.models.scenarios import load_scenario
from robust_traj.bvp import built
from robust_traj.planning import planner as planner_module
from robust_traj.planning.planner import Planner
from robust_traj.simulation.verify import check_plan

from fd_support import end_ratios


def _figures(check: dict) -> dict:
    """{name: (value, scale)}: every re-simulated figure with the scale it is read at
    (the sway measure's transient peak; max |S| for |S(tf)|)."""
    out = {}
    for name, s in check["sways"].items():
        for k in ("transient_peak", "transient_rms", "residual_peak"):
            out[f"{name}.{k}"] = (s[k], s["transient_peak"])
    peak = check["sways"][check["sway_measure"]]["transient_peak"]
    out["residual_sway"] = (check["residual_sway"], peak)
    if "residual_sway_perturbed" in check:
        out["residual_sway_perturbed"] = (check["residual_sway_perturbed"], peak)
    norm, ratio = check["sensitivity_norm_tf"], check["sensitivity_ratio_tf"]
    out["sensitivity_norm_tf"] = (norm, norm / ratio if ratio else 1.0)
    out["sensitivity_ratio_tf"] = (ratio, 1.0)
    return out


@pytest.mark.parametrize("scenario", ["crane", "joint"])
def test_compiled_resimulation_agrees_with_solve_ivp(planner, scenario):
    """check_plan through compiled code against solve_ivp (DOP853, rtol 1e-10, the numpy
    right-hand side) on a robust plan: every figure within 1e-6 of its value, or of its
    scale for figures at the integrators' round-off floor (the residual on the planning
    model of a robust plan, about 1e-11 m, and |S(tf)|, about 4e-8 of max |S|)."""
    sc = load_scenario(scenario)
    plant = sc.plant()
    robust = tuple(sc.robust)
    plan = planner.plan(plant, sc.parameters, start=sc.start, goal=sc.goal,
                        duration=sc.duration_for(robust), robust=robust, beta=sc.beta,
                        gamma=sc.gamma, u_max=sc.u_max)
    assert plan.success, plan.message
    new = _figures(check_plan(plant, plan, sc.residual_window, sc.perturbation))
    old = _figures(check_plan(plant, plan, sc.residual_window, sc.perturbation,
                              compiled=False))
    assert new.keys() == old.keys()
    for name, (value, scale) in old.items():
        floor = 1e-6 * scale if abs(value) < 1e-6 * scale else 0.0
        assert abs(new[name][0] - value) <= max(1e-6 * abs(value), floor), \
            (name, new[name][0], value)
    # the perturbed residual (a physical figure) agrees far better than that: 4e-9
    # (crane) and 6e-8 (joint; against solve_ivp at rtol 1e-13 the compiled figure is
    # 1.4e-8 off, solve_ivp's at rtol 1e-10 4.3e-8)
    if "residual_sway_perturbed" in old:
        value = old["residual_sway_perturbed"][0]
        assert abs(new["residual_sway_perturbed"][0] - value) <= 1e-7 * value
    # both integrate the same sensitivity equation; that S(tf) vanishes is measured
    # apart from it, by central differences of the re-simulated plant (fd_support)
    ratios = end_ratios(plant, plan)
    assert max(ratios.values()) <= 1e-5, ratios


def test_per_structure_locks(monkeypatch):
    """A request for a built problem is answered while another structure builds (its
    build held until the first request is done: no timing)."""
    planner = Planner()
    crane = Crane()
    planner.problem(crane, ("L1",))  # built
    release, building = threading.Event(), threading.Event()

    class SlowProblem(planner_module.Problem):
        def __init__(self, *args, **kwargs):
            building.set()
            assert release.wait(120), "never released"
            super().__init__(*args, **kwargs)

    monkeypatch.setattr(planner_module, "Problem", SlowProblem)
    order = []
    slow = threading.Thread(target=lambda: (planner.problem(Joint(), ()),
                                            order.append("joint")))
    slow.start()
    assert building.wait(60)
    plan = planner.plan(crane, {}, start=0.0, goal=0.3, duration=3.0, robust=("L1",))
    order.append("crane")
    release.set()
    slow.join(120)
    assert plan.success, plan.message
    assert order == ["crane", "joint"]


def test_background_compile_switches_and_reloads(tmp_path, monkeypatch):
    """Empty cache: the first plan is answered with the interpreted functions while gcc
    compiles; after the switch the same plan (to round-off) comes from the compiled
    library, and a new planner loads it without building anything."""
    monkeypatch.setenv("ROBUST_TRAJ_CACHE", str(tmp_path))
    joint = Joint()
    kw = dict(start=0.1, goal=0.0, duration=2.0)
    p1 = Planner()
    prob = p1.problem(joint)
    assert not prob.solver.codegen["compiled"] and prob.solver.codegen.get("compiling")
    first = p1.plan(joint, {}, **kw)
    assert first.success, first.message
    # another planner (as another process would) meanwhile does not compile it again:
    # it waits for that library and switches too
    other = Planner().problem(joint)
    assert other.solver.codegen.get("reason") == "compiled by another process" \
        or other.solver.codegen["compiled"]
    assert prob.wait_compiled(600)
    assert prob.solver.codegen["compiled"], prob.solver.codegen
    assert other.wait_compiled(60) and other.solver.codegen["compiled"]
    again = p1.plan(joint, {}, **kw)
    assert again.cost == pytest.approx(first.cost, rel=1e-10)

    def no_build(*args, **kwargs):
        raise AssertionError("rebuilt the symbolic functions")

    monkeypatch.setattr(built, "build_functions", no_build)
    p2 = Planner()
    loaded = p2.problem(joint)
    assert loaded.solver.codegen["compiled"] and loaded.solver.codegen["cached"]
    third = p2.plan(joint, {}, **kw)
    assert third.cost == pytest.approx(first.cost, rel=1e-10)
    np.testing.assert_allclose(third.v, again.v, rtol=0, atol=1e-12)


def test_failed_background_compile_keeps_the_interpreted_functions(tmp_path, monkeypatch):
    monkeypatch.setenv("ROBUST_TRAJ_CACHE", str(tmp_path))
    monkeypatch.setenv("CC", "false")  # a "compiler" that always fails
    joint = Joint()
    p = Planner()
    prob = p.problem(joint)
    assert prob.wait_compiled(60)
    assert not prob.solver.codegen["compiled"]
    assert "compiler failed" in prob.solver.codegen["reason"]
    plan = p.plan(joint, {}, start=0.1, goal=0.0, duration=2.0)
    assert plan.success, plan.message
    assert not list(tmp_path.glob("*.so"))
