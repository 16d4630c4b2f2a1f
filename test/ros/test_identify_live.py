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
