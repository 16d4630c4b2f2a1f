"""The plant node's stamps are on the caller's clock: simulation time counted from the
node's ROS time at start (the system clock, the one ``time.time()`` reads here), not
from a monotonic clock (seconds since boot) or from zero."""
import time

from ros_support import paced_move

from robust_traj.ros.convert import seconds

# before any node of this session was started (modules are imported at collection)
IMPORTED = time.time()
SLACK = 2.0  # s: start-up and delivery, generous (a lost epoch is off by years)


def test_summary_sway_and_joint_state_stamps_are_on_the_callers_clock(ros_system):
    """A move on the real plant process (paced at 4x): the epoch its summary implies,
    the summary's stamp less the simulated seconds to the end of its residual window
    (``start_time + duration + residual_window``), lies between this module's import,
    before the plant started, and now, on this process's clock; and every Sway and
    JointState message that came between the trajectory's publication and its summary
    is stamped within the move (from its start to the end of its window) on that same
    clock, within the slack."""
    _, summary, (n_sway, n_js) = paced_move(ros_system)
    sway = ros_system.sway[n_sway:]
    joint_states = ros_system.joint_states[n_js:]
    now = time.time()
    assert summary is not None and summary.duration > 0
    end_of_window = summary.start_time + summary.duration + summary.residual_window
    epoch = seconds(summary.header.stamp) - end_of_window
    assert IMPORTED - SLACK <= epoch <= now, (epoch, IMPORTED, now)
    assert sway and joint_states, (len(sway), len(joint_states))
    lowest = IMPORTED - SLACK + summary.start_time - SLACK
    highest = now + end_of_window + SLACK
    for kind, messages in (("sway", sway), ("joint_states", joint_states)):
        stamps = [seconds(m.header.stamp) for m in messages]
        assert lowest <= min(stamps) and max(stamps) <= highest, \
            (kind, min(stamps), max(stamps), lowest, highest)
        # and on the summary's epoch: within the move, up to its window's end
        assert max(stamps) <= seconds(summary.header.stamp) + SLACK, kind
        assert min(stamps) >= epoch + summary.start_time - SLACK, kind
