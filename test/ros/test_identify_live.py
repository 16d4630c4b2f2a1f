"""identify on bags recorded from live nodes: planner_node, plant_node with
config/plant.yaml (the demo's plant, L1 + 20 %) and two bag_recorders (mcap, sqlite3), a
robust and a nominal crane move (``test_bags_live.LiveRun``).  Slow: the run's set-up
takes about 20 s."""
import json
import subprocess
import sys
from pathlib import Path

import pytest
from test_bags_live import LiveRun

from robust_traj.bags.identify import identify_bag

pytestmark = pytest.mark.slow
BIN = Path(sys.executable).parent


@pytest.fixture(scope="module")
def live(tmp_path_factory):
    run = LiveRun(tmp_path_factory.mktemp("identify_live"))
    assert all(c == 0 for c in run.codes.values()), run.codes
    return run


@pytest.mark.parametrize("storage", ["mcap", "sqlite3"])
def test_live_bag_gives_the_plants_cable_length(live, storage):
    """The plant node's L1 (from its MoveSummary: 0.564) is identified within 1 % and
    within 3 sigma from each recorded bag, from both moves' residual windows; the command's
    JSON is the function's."""
    params = dict(zip(live.summaries[0].parameter_names, live.summaries[0].parameter_values))
    true = params["L1"]
    assert true == pytest.approx(0.564)
    r = identify_bag(live.bags[storage], "crane", "L1")
    assert r["estimate"] == pytest.approx(true, rel=0.01)
    assert abs(r["estimate"] - true) < 3 * r["sigma"]
    assert r["windows_used"] == 2
    assert {w["plan_id"] for w in r["windows"]} == {s.plan_id for s in live.summaries}
    out = subprocess.run([str(BIN / "robust-traj"), "identify", str(live.bags[storage]),
                          "--scenario", "crane", "--parameter", "L1", "--json"],
                         capture_output=True, text=True, timeout=120)
    assert out.returncode == 0, out.stderr
    assert json.loads(out.stdout)["estimate"] == pytest.approx(r["estimate"], rel=1e-12)
    print(f"{storage}: L1 {true} -> {r['estimate']:.6f} +- {r['sigma']:.2g} m, "
          f"{r['robust_range']}")


@pytest.mark.slow  # the whole demo, its range plan and re-plans included: about a minute
def test_demo_bag_identified_as_ci_checks(tmp_path):
    """``make demo``'s run (here into tmp_path, on a domain of its own) and .ci/run's check
    of its bag: ``robust-traj identify OUT/bag --scenario crane --parameter L1 --json``
    gives L1 within 1 % of the plant's 0.564, from every executed move's window that
    holds enough motion, and a range about the nominal that covers +20 %."""
    from ros_support import pick_domain_id, ros_env
    root = Path(__file__).resolve().parents[2]
    out = tmp_path / "demo"
    p = subprocess.run([sys.executable, "-m", "robust_traj.apps.demo", "--out", str(out)],
                       env=ros_env(pick_domain_id()), capture_output=True, text=True,
                       timeout=600, cwd=str(root))
    assert p.returncode == 0, p.stdout + p.stderr
    a = subprocess.run([str(BIN / "robust-traj"), "identify", str(out / "bag"), "--scenario",
                        "crane", "--parameter", "L1", "--json"], capture_output=True,
                       text=True, timeout=120)
    assert a.returncode == 0, a.stderr
    r = json.loads(a.stdout)
    assert abs(r["estimate"] / 0.564 - 1) < 0.01 and abs(r["estimate"] - 0.564) < 3 * r["sigma"]
    assert r["range"]["relative_about_nominal"] >= 0.2
    assert r["windows_used"] >= 4
    print(f"demo bag: L1 {r['estimate']:.6f} +- {r['sigma']:.2g} m from {r['windows_used']} "
          f"of {len(r['windows'])} windows, {r['robust_range']}")
