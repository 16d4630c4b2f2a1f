"""``bag_recorder``: records topics to a ROS 2 bag (rosbag2 format version 9, cdr, mcap or
sqlite3) with the ``rosbags`` library, for installs without rosbag2 (the PyPI wheels).

Like ``ros2 bag record TOPIC ...``: each topic is subscribed once a publisher of it is
discovered, raw (``raw=True``: the serialized bytes are written as received, never
deserialised), with the publishers' QoS: best effort when any publisher is best effort,
transient local when every publisher is (so latched plans and summaries published before
the recorder started are recorded too).  Best-effort (sensor-data) subscriptions keep a
deep history (``depth``, default 20000 samples) so that bursts from a plant running as
fast as it can wait in the reader's queue instead of being dropped while this Python
process writes.  The bag's metadata holds each topic's message definition and type hash
(``RIHS01``), robust_traj_interfaces' read from its .msg files, so other tools
(``ros2 bag``, ``rosbags``, Foxglove) read the custom types.  The log time of a message is
its receive time (as ``ros2 bag record``).

Stop with SIGINT (or SIGTERM): the recorder stops discovering, takes what is still queued
(until nothing arrives for ``drain_time`` s, at most ``DRAIN_LIMIT`` = 4 s: a publisher
that goes on publishing never lets the queue go quiet, and what arrives after the signal
is not wanted anyway), closes the bag (the mcap summary/footer or the sqlite3 metadata)
and exits 0, within ``STOP_LIMIT`` = 5 s of the signal (the close takes tens of
milliseconds).  The drain's bound leaves a loaded recorder time to take the backlog it
received before the signal: at 2 s a recorder behind a 10x plant on a loaded machine
lost the last move's sway samples.  While the bag is open its directory holds ``.recording``
with the recorder's process id (``bags.reader.RECORDING_MARKER``), removed once the bag is
closed: ``robust-traj analyze-bag`` on a bag still being written or closed says so.

Parameters: ``output`` (bag directory, must not exist; default ``rosbag2_<date>``),
``storage`` (``mcap`` or ``sqlite3``), ``topics`` (default plans, sway, joint_states,
move_summary, relative to the node's namespace), ``depth``, ``drain_time``.
"""
from __future__ import annotations

import importlib
import os
import threading
import time
from pathlib import Path

from rclpy.executors import SingleThreadedExecutor
from rclpy.node import Node
from rclpy.qos import (DurabilityPolicy, HistoryPolicy, QoSProfile, ReliabilityPolicy)

from ..bags.reader import RECORDING_MARKER
from ..errors import InputError
from .parameters import Param, declare_all
from .spin import run_node

DEFAULT_TOPICS = ["plans", "sway", "joint_states", "move_summary"]
PARAMETERS = (
    Param("output", "", "bag directory, must not exist ('': rosbag2_<date>)"),
    Param("storage", "mcap", "storage plugin", choices=("mcap", "sqlite3")),
    Param("topics", DEFAULT_TOPICS, "topics to record, relative to the node's namespace"),
    Param("depth", 20000, "history of best-effort subscriptions (samples)", low=1),
    Param("drain_time", 0.3, "at stop, take what is still queued until nothing arrived "
          "for this long (at most 2 s)", "s", low=0.0, low_open=True),
)
DRAIN_LIMIT = 4.0  # s: the longest drain after the stop signal
STOP_LIMIT = 5.0  # s from the stop signal to the exit (the drain, the close, the cleanup)
INFINITE = (2147483647, 4294967295)  # rosbag2's "infinite" duration


def _qos_time(d):
    ns = int(getattr(d, "nanoseconds", 0))
    if ns <= 0:
        return (0, 0)
    if ns >= 2**62:
        return INFINITE
    return divmod(ns, 1_000_000_000)


def rosbags_qos(profile):
    """A rosbags ``Qos`` of an rclpy QoSProfile (the bag's offered_qos_profiles)."""
    from rosbags.interfaces import (Qos, QosDurability, QosHistory, QosLiveliness,
                                    QosReliability, QosTime)
    return Qos(QosHistory[profile.history.name], int(profile.depth),
               QosReliability[profile.reliability.name],
               QosDurability[profile.durability.name],
               QosTime(*_qos_time(profile.deadline)), QosTime(*_qos_time(profile.lifespan)),
               QosLiveliness[profile.liveliness.name],
               QosTime(*_qos_time(profile.liveliness_lease_duration)),
               bool(profile.avoid_ros_namespace_conventions))


def message_class(msgtype: str):
    """``pkg/msg/Name`` -> the generated Python class."""
    pkg, kind, name = msgtype.split("/")
    return getattr(importlib.import_module(f"{pkg}.{kind}"), name)


class RecorderNode(Node):
    def __init__(self, **kwargs):
        super().__init__("bag_recorder", **kwargs)
        p = declare_all(self, PARAMETERS)
        from rosbags.rosbag2 import StoragePlugin, Writer

        from ..bags.typestore import make_typestore
        plugins = {"mcap": StoragePlugin.MCAP, "sqlite3": StoragePlugin.SQLITE3}
        out = p["output"] or time.strftime("rosbag2_%Y_%m_%d-%H_%M_%S")
        self.path = Path(out)
        if self.path.exists():
            raise InputError("output", f"{self.path} exists already (a bag is never "
                                       f"overwritten)")
        self.depth = p["depth"]
        self.drain_time = p["drain_time"]
        self.typestore = make_typestore()
        self.writer = Writer(self.path, version=9, storage_plugin=plugins[p["storage"]])
        self.writer.open()
        self.marker = self.path / RECORDING_MARKER
        self.marker.write_text(f"{os.getpid()}\n")
        self.lock = threading.Lock()
        self.pending = {self.resolve_topic_name(t): None for t in p["topics"] if t}
        self.counts = {}
        self.received = 0
        self.subscriptions_ = []
        self.closed = False
        self.timer = self.create_timer(0.1, self.discover)
        self.get_logger().info(f"recording {', '.join(self.pending)} to {self.path} "
                               f"({p['storage']}, rosbag2 version 9)")
        self.discover()

    def discover(self):
        """Subscribe to every wanted topic that now has a publisher."""
        waiting = [t for t, c in self.pending.items() if c is None]
        if not waiting:
            self.timer.cancel()
            return
        types = dict(self.get_topic_names_and_types())
        for topic in waiting:
            if topic not in types:
                continue
            infos = self.get_publishers_info_by_topic(topic)
            if not infos:
                continue
            msgtype = types[topic][0]
            if msgtype not in self.typestore.fielddefs:
                self.get_logger().error(f"{topic}: type {msgtype} has no definition here; "
                                        f"not recorded")
                self.pending[topic] = False
                continue
            qos = [i.qos_profile for i in infos]
            best_effort = any(q.reliability == ReliabilityPolicy.BEST_EFFORT for q in qos)
            latched = all(q.durability == DurabilityPolicy.TRANSIENT_LOCAL for q in qos)
            profile = QoSProfile(
                history=HistoryPolicy.KEEP_LAST,
                depth=self.depth if best_effort else max(100, max(q.depth for q in qos)),
                reliability=(ReliabilityPolicy.BEST_EFFORT if best_effort
                             else ReliabilityPolicy.RELIABLE),
                durability=(DurabilityPolicy.TRANSIENT_LOCAL if latched
                            else DurabilityPolicy.VOLATILE))
            with self.lock:
                conn = self.writer.add_connection(
                    topic, msgtype, typestore=self.typestore, serialization_format="cdr",
                    offered_qos_profiles=[rosbags_qos(q) for q in qos[:1]])
            self.pending[topic] = conn
            self.counts[topic] = 0
            sub = self.create_subscription(message_class(msgtype), topic,
                                           lambda raw, c=conn, t=topic: self.on_message(c, t,
                                                                                        raw),
                                           profile, raw=True)
            self.subscriptions_.append(sub)
            self.get_logger().info(f"subscribed to {topic} [{msgtype}] "
                                   f"({profile.reliability.name.lower()}, "
                                   f"{profile.durability.name.lower()}, depth {profile.depth})")

    def on_message(self, conn, topic, raw: bytes):
        now = time.time_ns()
        with self.lock:
            if self.closed:
                return
            self.writer.write(conn, now, raw)
        self.counts[topic] += 1
        self.received += 1

    def close(self):
        with self.lock:
            if self.closed:
                return
            self.closed = True
            try:
                self.writer.close()
            finally:
                self.marker.unlink(missing_ok=True)
        total = sum(self.counts.values())
        self.get_logger().info(f"closed {self.path}: {total} messages ("
                               + ", ".join(f"{t}: {n}" for t, n in self.counts.items()) + ")")


def _drain(node, executor):
    """After the stop signal: no more discovery; take what is still queued until nothing
    arrives for ``drain_time`` s (at most DRAIN_LIMIT s)."""
    node.timer.cancel()
    end = time.monotonic() + DRAIN_LIMIT
    last, quiet_since = node.received, time.monotonic()
    while time.monotonic() < end and time.monotonic() - quiet_since < node.drain_time:
        executor.spin_once(timeout_sec=0.02)
        if node.received != last:
            last, quiet_since = node.received, time.monotonic()


def main(args=None):
    # run_node's shutdown path (spin.py): a stop signal ends the spin, then the queues are
    # drained and the bag closed before the node is destroyed and the context shut down
    return run_node(RecorderNode, args, name="bag_recorder",
                    executor=lambda node: SingleThreadedExecutor(), drain=_drain,
                    stop=lambda node: node.close())


if __name__ == "__main__":
    raise SystemExit(main())
