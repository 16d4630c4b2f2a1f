"""The ``robust-traj`` command: real solves and bad input of every kind, run as a
separate process (exit code 2, one clear message naming the field, no traceback)."""
import csv
import json
import os
import subprocess
import sys
from pathlib import Path

import pytest

ROOT = Path(__file__).resolve().parents[2]


def run(*args, timeout=300):
    env = dict(os.environ, PYTHONPATH=str(ROOT))
    return subprocess.run([sys.executable, "-m", "robust_traj.apps.cli", *args],
                          capture_output=True, text=True, timeout=timeout, env=env, cwd=ROOT)


def test_plan_json_and_csv(tmp_path):
    out = tmp_path / "profile.csv"
    proc = run("plan", "crane", "--json", "--out", str(out))
    assert proc.returncode == 0, proc.stderr
    data = json.loads(proc.stdout)
    for key in ("success", "message", "cost", "effort", "solve_time_s", "mesh_nodes", "v_max",
                "residual_sway", "sway_unit", "sensitivity_norm_tf"):
        assert key in data, key
    assert data["success"] is True and data["robust"] == ["L1"]
    assert data["sway_unit"] == "m" and data["residual_sway"] < 1e-6
    assert data["residual_sway_perturbed"] < 2.5e-3
    rows = list(csv.reader(out.open()))
    assert rows[0] == ["t", "v", "a", "velocity", "position"]
    last = [float(x) for x in rows[-1]]
    assert last[0] == pytest.approx(3.0) and last[4] == pytest.approx(0.3, abs=1e-9)
    assert abs(last[3]) < 1e-9
    assert len(rows) == 3002


def test_plan_text_summary_joint_bounded():
    proc = run("plan", "joint", "--u-max", "2.5")
    assert proc.returncode == 0, proc.stderr
    assert "robust to k" in proc.stdout and "deflection" in proc.stdout


def test_plan_overrides(tmp_path):
    proc = run("plan", "beam", "--nominal", "--set", "m_p=0.02", "--tf", "1.2", "--goal", "0.3",
               "--json")
    data = json.loads(proc.stdout)
    assert proc.returncode == 0 and data["success"] and data["robust"] == []
    assert data["duration_s"] == 1.2


@pytest.mark.parametrize("args,field", [
    (["plan", "tower"], "scenario"),
    (["plan", "crane", "--set", "L3=1"], "L3"),
    (["plan", "crane", "--robust", "L9"], "L9"),
    (["plan", "crane", "--tf", "0"], "duration"),
    (["plan", "crane", "--tf", "-3"], "duration"),
    (["plan", "crane", "--goal", "nan"], "goal"),
    (["plan", "crane", "--beta", "inf"], "beta"),
    (["plan", "crane", "--set", "m1=0"], "m1"),
    (["plan", "crane", "--set", "m2=-0.2"], "m2"),
    (["plan", "crane", "--set", "L1=0"], "L1"),
    (["plan", "joint", "--set", "J2=-1"], "J2"),
    (["plan", "crane", "--set", "L2=nan"], "L2"),
    (["plan", "crane", "--u-max", "0"], "u_max"),
    (["plan", "crane", "--u-max", "-1"], "u_max"),
    (["plan", "crane", "--u-max", "0.1"], "u_max"),  # 0.3 m in 3 s needs >= 0.133 m/s^2
    (["plan", "joint", "--robust", "J1"], "robust"),  # no torque profile can be robust to J1
    (["plan", "joint", "--robust", "k", "--robust", "J2"], "robust"),
    (["plan", "crane", "--robust", "L1", "--robust", "L1"], "robust"),  # named twice
    # robust to k in 3 s needs |u| >= 7.435 Nm on the linearised joint (issue 13 section 2)
    (["plan", "joint", "--robust", "k", "--tf", "3", "--u-max", "3"], "u_max"),
    (["plan", "crane", "--set", "L1"], "--set"),
])
def test_bad_input_is_one_clear_error(args, field):
    proc = run(*args)
    assert proc.returncode == 2, (proc.stdout, proc.stderr)
    assert "Traceback" not in proc.stderr
    assert field in proc.stderr
    assert proc.stderr.strip().count("\n") == 0  # one line


def test_bad_input_json_mode_says_success_false():
    proc = run("plan", "crane", "--set", "m1=-1", "--json")
    assert proc.returncode == 2
    data = json.loads(proc.stdout)
    assert data["success"] is False and data["field"] == "m1"


def test_scenario_file_of_the_same_form(tmp_path):
    text = (ROOT / "config/scenarios/crane.yaml").read_text().replace("goal: 0.3", "goal: 0.2")
    path = tmp_path / "mycrane.yaml"
    path.write_text(text)
    proc = run("plan", str(path), "--nominal", "--json")
    assert proc.returncode == 0, proc.stderr
    assert json.loads(proc.stdout)["success"]
    bad = tmp_path / "bad.yaml"
    bad.write_text(text.replace("move:", "mvoe:"))
    proc = run("plan", str(bad))
    assert proc.returncode == 2 and "mvoe" in proc.stderr


def test_argparse_errors_exit_2():
    proc = run("plan", "crane", "--beta", "lots")
    assert proc.returncode == 2


@pytest.mark.parametrize("missing, args, extra", [
    ("rosbags", ["analyze-bag", "run1"], "bags"),
    ("matplotlib", ["analyze-bag", "run1", "--plot", "sway.png"], "plot"),
    ("matplotlib", ["compare", "crane", "--out", "OUT"], "plot"),
    ("matplotlib", ["sweep", "crane", "--grid", "L1=0.4:0.5:2", "--out", "OUT"], "plot"),
])
def test_missing_optional_package_is_one_line_naming_the_extra(tmp_path, missing, args, extra):
    """A pip install without the extra (the package made unimportable here): one error
    line that names the package and the pip extra, exit 2, before any work is done."""
    out = tmp_path / "out"
    args = [str(out) if a == "OUT" else a for a in args]
    code = (f"import sys; sys.modules[{missing!r}] = None\n"
            "from robust_traj.apps.cli import main\nsys.exit(main(sys.argv[1:]))")
    env = dict(os.environ, PYTHONPATH=str(ROOT))
    proc = subprocess.run([sys.executable, "-c", code, *args], capture_output=True,
                          text=True, timeout=120, env=env, cwd=tmp_path)
    assert proc.returncode == 2, proc.stderr
    lines = proc.stderr.strip().splitlines()
    assert len(lines) == 1 and "Traceback" not in proc.stderr, proc.stderr
    assert missing in lines[0] and f"'.[{extra}]'" in lines[0], lines[0]
    assert not out.exists() and not proc.stdout


def test_repeated_robust_flags_accumulate():
    """argparse kept the last --robust only: `--robust L1 --robust L2` planned L2 alone."""
    from robust_traj.apps.cli import build_parser
    parse = build_parser().parse_args
    assert parse(["plan", "crane", "--robust", "L1", "--robust", "L2", "g"]).robust == \
        ["L1", "L2", "g"]
    assert parse(["plan", "crane", "--robust", "L1", "L2"]).robust == ["L1", "L2"]
    assert parse(["plan", "crane"]).robust is None  # the scenario's


def test_plan_robust_to_both_lengths_reports_the_redundant_one():
    proc = run("plan", "crane", "--robust", "L1", "--robust", "L2", "--json")
    assert proc.returncode == 0, proc.stderr
    data = json.loads(proc.stdout)
    assert data["success"] and data["robust"] == ["L1", "L2"]
    assert data["redundant"] == ["L2"] and data["robust_planned"] == ["L1"]
    assert data["end_conditions"] == {"L1": 4, "L2": 0}
    assert "L2 is redundant" in data["message"]
    assert data["residual_sway_perturbed"] < 2.5e-3  # L1 x 1.2: 1.50 mm, as robust to L1
    text = run("plan", "crane", "--robust", "m1", "m2")
    assert text.returncode == 0, text.stderr
    assert "redundant: m2 (end conditions implied by m1)" in text.stdout


def test_a_bound_that_does_not_bind_gives_the_unbounded_plan():
    """max_input 1e9 stalled after 26 s (the saturation of so wide a bound is all
    round-off); it is the unbounded plan, and says so."""
    bounded = run("plan", "crane", "--u-max", "1e9", "--json")
    assert bounded.returncode == 0, bounded.stdout + bounded.stderr
    free = json.loads(run("plan", "crane", "--json").stdout)
    data = json.loads(bounded.stdout)
    assert data["success"] and data["bound_active"] is False and data["u_max"] == 1e9
    assert "does not bind" in data["message"]
    assert data["cost"] == pytest.approx(free["cost"], rel=1e-12)
    assert data["v_max"] == pytest.approx(free["v_max"], rel=1e-12)


@pytest.mark.slow  # about 25 s: two solve_ivp runs of the 23-state model through numpy
def test_plan_reports_the_residual_on_the_scenarios_evaluation_model():
    """``plan beam5`` plans on the two-mode reduction of the five-element beam and reports
    the residual of the same plan on the full five-element model too (the scenario's
    evaluation model), as an independent solve_ivp of the full model's numpy right-hand
    side driven by the plan's v(t) gives it (peaks by numpy over the residual window)."""
    import numpy as np

    from robust_traj.models import make_plant
    from robust_traj.models.scenarios import load_scenario
    from robust_traj.planning.planner import Planner
    from robust_traj.simulation.simulate import simulate
    from robust_traj.simulation.verify import plan_reference

    proc = run("plan", "beam5", "--json")
    assert proc.returncode == 0, proc.stderr
    data = json.loads(proc.stdout)
    ev = data["evaluation"]
    assert ev["model_options"] == {"elements": 5, "modes": 0}
    sc = load_scenario("beam5")
    plan = Planner().plan(sc.plant(), sc.parameters, start=sc.start, goal=sc.goal,
                          duration=sc.duration, robust=sc.robust)
    assert plan.success and plan.effort == pytest.approx(data["effort"], rel=1e-9)
    full = make_plant("beam", elements=5, modes=0)
    assert full.n_states > sc.plant().n_states
    window = sc.residual_window

    def residual(params):
        pv = full.parameter_vector(params)
        sim = simulate(full, pv, plan_reference(plan), plan.duration,
                       t_end=plan.duration + window, x0=full.rest_state(sc.start, pv),
                       breakpoints=plan.v_poly.x)
        after = sim.t > plan.duration + 1e-6
        return float(np.max(np.abs(full.sway_numeric(sim.x[after].T, "tip", pv))))

    nominal = residual(dict(sc.parameters))
    perturbed = residual({**sc.parameters, "m_p": sc.parameters["m_p"] * 1.2})
    assert ev["residual_sway"] == pytest.approx(nominal, rel=2e-2)
    assert ev["residual_sway_perturbed"] == pytest.approx(perturbed, rel=2e-3)
    # the reduced model's own residual is the planner's (about zero); the full one's is not
    assert data["residual_sway"] < 1e-8 < 1e-6 < ev["residual_sway"]
