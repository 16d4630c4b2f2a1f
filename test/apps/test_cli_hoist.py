"""``robust-traj plan hoist``: the crane hoisting while it travels (two inputs), run as a
separate process; every residual is re-simulated."""
import csv
import json

import pytest

from test_cli import run


@pytest.fixture(scope="module")
def plans():
    """The scenario's robust plan (L2) and the nominal plan of the same move."""
    out = {}
    for kind, flags in (("robust", ()), ("nominal", ("--nominal",))):
        proc = run("plan", "hoist", "--json", *flags)
        assert proc.returncode == 0, proc.stderr
        out[kind] = json.loads(proc.stdout)
    return out


def test_the_robust_hoist_plan_leaves_no_residual_and_a_third_of_the_nominal_at_20_percent(
        plans):
    """Robust to the rigging length L2: below 1e-5 m at nominal (measured 5e-11 m); with L2
    at x0.8 and x1.2 at most a third of what the nominal plan leaves (measured 0.97 and
    1.01 mm against 5.6 and 6.3 mm)."""
    robust, nominal = plans["robust"], plans["nominal"]
    assert robust["success"] and robust["robust"] == ["L2"]
    assert robust["residual_sway"] < 1e-5
    for factor in ("0.8", "1.2"):
        r = robust["residual_sway_at"]["L2"][factor]
        n = nominal["residual_sway_at"]["L2"][factor]
        assert 0 < r <= n / 3, (factor, r, n)
    assert robust["residual_sway_perturbed"] == robust["residual_sway_at"]["L2"]["1.2"]


def test_the_hoist_json_names_both_joints_with_their_moves_and_peaks(plans):
    data = plans["robust"]
    names = [j["name"] for j in data["joints"]]
    assert names == ["cart", "hoist"]
    cart, hoist = data["joints"]
    assert (cart["start"], cart["goal"]) == (0.0, 0.3)
    assert (hoist["start"], hoist["goal"]) == (0.8, 0.47)
    assert cart["coordinate"] == "y" and hoist["coordinate"] == "l"
    assert data["v_max"] == pytest.approx([cart["v_max"], hoist["v_max"]], rel=1e-3)
    assert 0.1 < hoist["peak_speed"] < 0.3 and 0.1 < cart["peak_speed"] < 0.3


def test_goal_per_joint_bounds_per_input_and_the_profile_csv(tmp_path):
    """--goal and --u-max take one value per joint; the CSV has four columns per joint and
    ends at rest at the goal."""
    out = tmp_path / "hoist.csv"
    proc = run("plan", "hoist", "--json", "--goal", "0.25", "0.5", "--u-max", "0.8", "0.4",
               "--out", str(out))
    assert proc.returncode == 0, proc.stderr
    data = json.loads(proc.stdout)
    assert [j["goal"] for j in data["joints"]] == [0.25, 0.5]
    assert all(j["v_max"] <= b * (1 + 1e-6) for j, b in zip(data["joints"], (0.8, 0.4)))
    rows = list(csv.reader(out.open()))
    assert rows[0] == ["t", "v_cart", "a_cart", "velocity_cart", "position_cart",
                       "v_hoist", "a_hoist", "velocity_hoist", "position_hoist"]
    last = [float(x) for x in rows[-1]]
    assert last[4] == pytest.approx(0.25, abs=1e-9) and last[8] == pytest.approx(0.5, abs=1e-9)


@pytest.mark.parametrize("flags, field", [
    (("--goal", "0.3"), "goal"),
    (("--u-max", "0.5", "0.5", "0.5"), "u_max"),
    (("--robust-range", "L2=0.2", "--residual-tol", "0.001"), "--robust-range"),
    (("--smooth",), "--smooth"),
    (("--speed-max", "0.2"), "--speed-max"),
])
def test_what_the_hoist_cannot_take_is_refused_by_name(flags, field):
    proc = run("plan", "hoist", *flags)
    assert proc.returncode == 2, (proc.stdout, proc.stderr)
    assert field in proc.stderr and "Traceback" not in proc.stderr
