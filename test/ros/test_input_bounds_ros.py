"""Through the real planner node: a parameter value out of its physical range is refused
naming ``parameter_values[NAME]`` and the range, and huge inputs (a 1 MB plant name, a
100 000-name uncertain_parameters list) give a short response message and short log
lines in the node's output."""
from __future__ import annotations

import pytest

from ros_support import call

pytestmark = pytest.mark.ros

LINE_LIMIT = 2000  # characters: a log line that echoes input through clip stays below


def test_a_nanometre_cable_is_refused_by_the_node(ros_system):
    """PlanMotion for the crane with L1 = 1e-9 m: success false, the message names the
    field and the physical lower bound (no 'internal error')."""
    res = call(ros_system.node, ros_system.client,
               ros_system.request(plant="crane", parameter_names=["L1"],
                                  parameter_values=[1.0e-9]))
    assert not res.success
    assert res.message.startswith("bad request: parameter_values[L1]: must be >= 0.001 m"), \
        res.message
    assert len(res.trajectory.points) == 0


@pytest.mark.parametrize("fields", [
    {"plant": "p" * 1_000_000},
    {"plant": "crane", "uncertain_parameters": ["L1"] * 100_000},
    {"plant": "crane", "uncertain_parameters": [f"x{i}" for i in range(100_000)]},
], ids=["1MB-plant-name", "100000-repeated-names", "100000-unknown-names"])
def test_huge_input_gives_short_messages_and_log_lines(ros_system, fields):
    """The refusal's message and every line the planner logged for it are short (the
    input is echoed through clip)."""
    before = len(ros_system.planner.output())
    res = call(ros_system.node, ros_system.client, ros_system.request(**fields))
    assert not res.success and res.message.startswith("bad request: ")
    assert len(res.message) < LINE_LIMIT, len(res.message)
    new = ros_system.planner.output()[before:]
    assert "plan refused" in new, new[-2000:]
    long = [len(line) for line in new.splitlines() if len(line) >= LINE_LIMIT]
    assert not long, long
