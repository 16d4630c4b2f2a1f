"""``robust-traj plan --save`` / ``--from FILE --at T_S`` / ``--start-state``: a re-plan
from a saved plan's state, judged on the whole move re-simulated (the saved plan's
reference up to T_S, then the re-plan's), and the re-plan flags' refusals (exit 2,
naming the flag).  The command's main() runs in-process."""
import csv
import json

import numpy as np
import pytest

from robust_traj.apps.cli import main
from robust_traj.models.scenarios import load_scenario
from robust_traj.planning.plan_file import load_plan

CRANE_STATES = ("th1", "th2", "dth1", "dth2", "y", "dy", "a")


def run_json(capsys, *args):
    code = main(["plan", *args, "--json"])
    out = capsys.readouterr().out
    return code, json.loads(out.strip().splitlines()[0] if out.startswith("{\"") else out)


@pytest.fixture(scope="module")
def saved(tmp_path_factory):
    path = tmp_path_factory.mktemp("plans") / "f.json"
    assert main(["plan", "crane", "--save", str(path)]) == 0
    return path


@pytest.fixture(scope="module")
def replans(saved, tmp_path_factory):
    """(robust re-plan JSON, nominal re-plan JSON, CSV path) from the saved plan at 1.2 s
    to 0.5 m in 2.5 s."""
    import contextlib
    import io
    csv_path = tmp_path_factory.mktemp("csv") / "o.csv"
    outs = []
    for extra in (["--out", str(csv_path)], ["--nominal"]):
        buf = io.StringIO()
        with contextlib.redirect_stdout(buf):
            code = main(["plan", "crane", "--from", str(saved), "--at", "1.2", "--goal",
                         "0.5", "--tf", "2.5", "--json", *extra])
        assert code == 0, buf.getvalue()
        outs.append(json.loads(buf.getvalue()))
    return outs[0], outs[1], csv_path


def test_replan_from_saved_plan_whole_move(replans):
    """Robust re-plan at 1.2 s: success, switch_time_s 1.2, every crane state in
    start_state; the whole move (3.7 s) re-simulated leaves < 1e-5 m at nominal and at
    most a third of the nominal re-plan's residual with L1 at 0.8 and 1.2 times its value;
    S(tf) of the whole move is small."""
    robust, nominal, _ = replans
    assert robust["success"] and robust["status"] == "SUCCESS"
    assert robust["switch_time_s"] == 1.2
    assert tuple(robust["start_state"]) == CRANE_STATES
    wm = robust["whole_move"]
    assert wm["duration_s"] == pytest.approx(3.7) and wm["start"] == "plan"
    assert robust["residual_sway"] < 1e-5
    assert set(wm["perturbed"]) == {"L1*0.8", "L1*1.2"} == set(nominal["whole_move"]["perturbed"])
    for label, value in wm["perturbed"].items():
        assert value <= nominal["whole_move"]["perturbed"][label] / 3, label
    assert robust["residual_sway_perturbed"] == wm["perturbed"]["L1*1.2"]
    assert robust["sensitivity_norm_tf"] < 1e-6
    assert nominal["robust"] == [] and nominal["switch_time_s"] == 1.2


def test_replan_csv_starts_at_the_switch(saved, replans):
    """--out of a re-plan counts time from the switch: its first row is t = 0 at the
    saved plan's position at 1.2 s, its last at the goal at rest 2.5 s later."""
    rows = list(csv.reader(open(replans[2])))
    first, last = [float(x) for x in rows[1]], [float(x) for x in rows[-1]]
    source = load_plan(saved)
    y = source.state_spline(1.2)[load_scenario("crane").plant().position_index]
    assert first[0] == 0.0 and first[4] == pytest.approx(y, abs=1e-9)
    assert last[0] == pytest.approx(2.5) and last[4] == pytest.approx(0.5, abs=1e-9)


def test_start_state_measured(capsys):
    """--start-state with every crane state plans from it (a measured state: the whole
    move is the re-plan from that state); a missing or unknown name is refused with the
    plant's state names."""
    plant = load_scenario("crane").plant()
    x = plant.rest_state(0.1, plant.parameter_vector(load_scenario("crane").parameters))
    x[0], x[2] = 0.01, -0.02  # swinging
    spec = ",".join(f"{n}={float(v)!r}" for n, v in zip(CRANE_STATES, x))
    code, data = run_json(capsys, "crane", "--start-state", spec, "--goal", "0.4")
    assert code == 0 and data["success"], data
    assert data["switch_time_s"] is None and data["whole_move"]["start"] == "measured"
    assert np.allclose(list(data["start_state"].values()), x, rtol=0, atol=0)
    assert data["residual_sway"] < 1e-5
    for bad, text in ((spec.rsplit(",", 1)[0], "missing: a"),
                      (spec + ",z=1", "unknown state 'z'")):
        code = main(["plan", "crane", "--start-state", bad])
        err = capsys.readouterr().err
        assert code == 2 and "--start-state" in err and text in err, err
        assert "th1, th2, dth1, dth2, y, dy, a" in err


@pytest.mark.parametrize("args,flag,text", [
    (["--at", "3.5"], "--at", "outside the plan of"),
    (["--at", "-0.1"], "--at", "0 <= --at <= 3"),
    ([], "--at", "--from needs --at"),
    (["--at", "1", "--start", "0.1"], "--start", "leave out --start"),
    (["--at", "1", "--start-state", "th1=0"], "--start-state", "not both"),
])
def test_replan_flags_refused(capsys, saved, args, flag, text):
    code = main(["plan", "crane", "--from", str(saved), *args])
    err = capsys.readouterr().err
    assert code == 2 and f"error: {flag}: " in err and text in err, err


def test_at_without_from_and_wrong_plant_refused(capsys, saved):
    assert main(["plan", "crane", "--at", "1"]) == 2
    assert "--at: " in capsys.readouterr().err
    assert main(["plan", "joint", "--from", str(saved), "--at", "1"]) == 2
    err = capsys.readouterr().err
    assert "--from: " in err and "crane" in err, err


def test_shortest_replan_from_a_saved_plan(saved, capsys):
    """--shortest with --from: the shortest re-plan within --u-max, 1 ms shorter refused,
    ending at rest on the whole move."""
    code = main(["plan", "crane", "--from", str(saved), "--at", "1.2", "--goal", "0.5",
                 "--u-max", "0.5", "--shortest", "--json"])
    out = json.loads(capsys.readouterr().out)
    assert code == 0, out["message"]
    found = out["shortest"]
    assert found["refused_s"] == pytest.approx(found["duration_s"] - 1e-3)
    assert out["switch_time_s"] == 1.2 and out["residual_sway"] < 1e-5
