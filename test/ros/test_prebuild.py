"""planner_node's ``prebuild`` parameter: entries parsed into requests, a bad plant
refused (the node then says ``cannot start: prebuild: ...``)."""
from __future__ import annotations

import pytest

from robust_traj.models.scenarios import builtin_names, load_scenario
from robust_traj.ros.planner_node import PARAMETERS, parse_prebuild


def test_prebuild_entries():
    scenarios = {n: load_scenario(n) for n in builtin_names()}
    out = parse_prebuild(["crane:L1", "", "joint", "beam: m_p, tau"], scenarios)
    assert [label for label, _ in out] == ["crane:L1", "joint", "beam: m_p, tau"]
    assert [(r.plant, r.uncertain_parameters) for _, r in out] == \
        [("crane", ["L1"]), ("joint", []), ("beam", ["m_p", "tau"])]
    with pytest.raises(ValueError, match="prebuild: unknown plant 'cran'"):
        parse_prebuild(["cran:L1"], scenarios)
    spec = {p.name: p for p in PARAMETERS}["prebuild"]
    assert not spec.live and spec.descriptor().read_only
