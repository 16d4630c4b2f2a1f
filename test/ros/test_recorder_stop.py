"""The recorder's stop while a publisher goes on publishing: bounded by STOP_LIMIT (the
drain at most DRAIN_LIMIT), the bag closed and readable; analyze-bag on a bag still being
written or closed says so (and to wait for the recorder), on a directory left by a killed
recorder says that, and an empty bag's report is one plain line."""
from __future__ import annotations

import os
import signal
import subprocess
import sys
import time

import pytest

from robust_traj.apps import cli
from robust_traj.bags.reader import RECORDING_MARKER, BagError, open_bag, unfinished
from test_bags import write_bag

FLOOD = r'''
import time, rclpy
from rclpy.node import Node
from rclpy.qos import qos_profile_sensor_data
from sensor_msgs.msg import JointState
rclpy.init()
node = Node("flood")
pub = node.create_publisher(JointState, "joint_states", qos_profile_sensor_data)
msg = JointState(name=["y", "th1", "th2"], position=[0.0, 0.1, 0.2])
print("up", flush=True)
try:
    while True:
        pub.publish(msg)
        time.sleep(0.0005)
except KeyboardInterrupt:
    pass
'''


def test_an_empty_report_is_one_plain_line(tmp_path, capsys):
    """A bag with sway at rest and no move: the report says "no moves in this bag", no
    table header, no "until |sway| <= -"."""
    bag = write_bag(tmp_path / "bag", plan=False, summary=False, samples=900)
    assert cli.main(["analyze-bag", str(bag)]) == 0
    out = capsys.readouterr().out
    assert "no moves in this bag" in out, out
    assert "settle_s" not in out and "until |sway|" not in out, out


def test_a_directory_without_metadata_says_what_it_is(tmp_path):
    """Without metadata.yaml: a live recorder's marker -> still being recorded or closed,
    wait for the recorder; a dead one's -> ended without closing it; storage files only
    -> still written or killed; nothing -> not a bag."""
    live = tmp_path / "live"
    live.mkdir()
    (live / RECORDING_MARKER).write_text(f"{os.getpid()}\n")
    assert "still being recorded or closed" in unfinished(live)
    assert "wait for the recorder to exit" in unfinished(live)
    done = subprocess.run([sys.executable, "-c", "import os; print(os.getpid())"],
                          capture_output=True, text=True)
    dead = tmp_path / "dead"
    dead.mkdir()
    (dead / RECORDING_MARKER).write_text(done.stdout)
    assert f"process {done.stdout.strip()}) ended without closing it" in unfinished(dead)
    files = tmp_path / "files"
    files.mkdir()
    (files / "files_0.mcap").write_bytes(b"\x89MCAP0\r\n")
    assert "storage files but no metadata.yaml" in unfinished(files)
    empty = tmp_path / "empty"
    empty.mkdir()
    with pytest.raises(BagError, match="a directory without metadata.yaml"):
        open_bag(empty)


@pytest.mark.ros
def test_the_stop_is_bounded_while_a_publisher_floods(tmp_path, capsys):
    """A publisher at about 2 kHz (best effort) that never stops: after SIGINT, analyze-bag
    on the bag says it is still being recorded or closed; the recorder exits 0 within
    STOP_LIMIT s, the marker is gone and the bag reads back with its messages."""
    from ros_support import NodeProcess, pick_domain_id, ros_env
    from test_shutdown import forbidden_lines, read_bag

    from robust_traj.ros.recorder_node import STOP_LIMIT
    env = ros_env(pick_domain_id())
    flood = subprocess.Popen([sys.executable, "-c", FLOOD], env=env, stdout=subprocess.PIPE,
                             stderr=subprocess.STDOUT, text=True, start_new_session=True)
    bag = tmp_path / "bag"
    rec = NodeProcess("bag_recorder", ["-p", f"output:={bag}"], env, tmp_path / "rec.log")
    try:
        assert flood.stdout.readline().strip() == "up"
        end = time.monotonic() + 30
        while "subscribed to /joint_states" not in rec.output() and time.monotonic() < end:
            time.sleep(0.05)
        assert "subscribed to /joint_states" in rec.output(), rec.output()
        time.sleep(1.0)
        t0 = time.monotonic()
        rec.send_signal(signal.SIGINT)
        during = cli.main(["analyze-bag", str(bag)])  # while it drains (never quiet)
        code = rec.proc.wait(timeout=30)
        took = time.monotonic() - t0
    finally:
        rec.stop()
        os.killpg(flood.pid, signal.SIGINT)
        flood.wait(10)
    text = rec.log_path.read_text()
    err = capsys.readouterr().err
    assert during == 2, err
    assert "still being recorded or closed" in err, err
    assert "wait for the recorder to exit" in err, err
    assert code == 0 and not forbidden_lines(text), text
    assert took <= STOP_LIMIT, f"the stop took {took:.2f} s\n{text}"
    assert not (bag / RECORDING_MARKER).exists()
    assert read_bag(bag)["/joint_states"] > 0
