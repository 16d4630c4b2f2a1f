"""Reading a ROS 2 bag (rosbag2, mcap or sqlite3) with ``rosbags``: opening it, choosing
the topics the analysis uses (by type), and streaming deserialised messages, the bad ones
counted and skipped.  Any failure is a ``BagError`` with one line saying why."""
from __future__ import annotations

import os
from dataclasses import dataclass
from pathlib import Path

from ..errors import InputError
from .typestore import make_typestore

SWAY = "robust_traj_interfaces/msg/Sway"
PLAN = "robust_traj_interfaces/msg/Plan"
SUMMARY = "robust_traj_interfaces/msg/MoveSummary"
JOINT_STATE = "sensor_msgs/msg/JointState"
USED_TYPES = (SWAY, PLAN, SUMMARY)
REQUIRED_FIELDS = {SWAY: ("header", "names", "values", "actuated_position"),
                   PLAN: ("header", "plan_id", "resolved", "trajectory", "residual_window",
                          "sway_name", "predicted_peak_sway", "predicted_residual_sway"),
                   SUMMARY: ("header", "plan_id", "duration", "residual_window", "sway_name",
                             "transient_peak_sway", "transient_rms_sway",
                             "residual_peak_sway")}
MAX_REPORTED_BAD = 10
RECORDING_MARKER = ".recording"  # bag_recorder's process id, in a bag it has open

class BagError(InputError):
    """A bag that cannot be analysed; the message says why (exit code 2)."""

    def __init__(self, path, message: str):
        super().__init__(str(path), message)


def why(exc: BaseException) -> str:
    text = str(exc).strip() or type(exc).__name__
    return text.splitlines()[0][:300]


def _alive(pid: int) -> bool:
    try:
        os.kill(pid, 0)
    except ProcessLookupError:
        return False
    except PermissionError:  # another user's process
        return True
    return True


def unfinished(p: Path) -> str:
    """Why the directory ``p`` without metadata.yaml is not (yet) a bag: open in a
    recorder that still runs (``RECORDING_MARKER``), left open by one that ended, storage
    files without metadata, or nothing of a bag."""
    marker = p / RECORDING_MARKER
    try:
        pid = int(marker.read_text().split()[0])
    except (OSError, ValueError, IndexError):
        pid = None
    if pid is not None and _alive(pid):
        return (f"the bag is still being recorded or closed (its recorder, process {pid}, "
                f"still runs; it writes metadata.yaml when it closes the bag): wait for the "
                f"recorder to exit, then try again")
    if pid is not None:
        return (f"not a closed ROS 2 bag: its recorder (process {pid}) ended without "
                f"closing it (no metadata.yaml)")
    if any(p.glob("*.mcap")) or any(p.glob("*.db3")):
        return ("not a closed ROS 2 bag: storage files but no metadata.yaml (a bag still "
                "being written, or one whose recorder was killed: wait for the recorder to "
                "exit)")
    return "not a ROS 2 bag: a directory without metadata.yaml"


def open_bag(path):
    """An open ``rosbags.rosbag2.Reader``; BagError when ``path`` is not a readable bag."""
    from rosbags.rosbag2 import Reader
    p = Path(path)
    if not p.exists():
        raise BagError(p, "no such file or directory")
    if p.is_dir() and not (p / "metadata.yaml").is_file():
        raise BagError(p, unfinished(p))
    if p.is_file() and p.suffix not in (".mcap", ".db3"):
        raise BagError(p, "not a ROS 2 bag: expected a bag directory (with metadata.yaml) "
                          "or a .mcap / .db3 file")
    try:
        reader = Reader(p)
        reader.open()
    except Exception as exc:  # noqa: BLE001 - any failure here is a bad bag, never a traceback
        raise BagError(p, f"cannot read the bag (truncated, corrupt or not a bag): "
                          f"{why(exc)}") from None
    return reader


@dataclass
class _Topic:
    name: str
    msgtype: str
    connections: list
    store: object
    count: int


def _normalise(topic: str) -> str:
    return topic if topic.startswith("/") else "/" + topic


def _resolve_store(path, conns, base):
    """The typestore that deserialises ``conns`` (one topic, one type): the base store
    when it knows the type with the same hash, else one built from the bag's own
    message definition; BagError when neither knows it."""
    from rosbags.interfaces import MessageDefinitionFormat
    from rosbags.typesys import Stores, get_typestore, get_types_from_idl, get_types_from_msg
    c = conns[0]
    if c.msgtype in base.fielddefs:
        try:
            same = not c.digest or base.hash_rihs01(c.msgtype) == c.digest
        except Exception:  # noqa: BLE001
            same = False
        if same or c.msgdef.format == MessageDefinitionFormat.NONE:
            return base
    if c.msgdef.format == MessageDefinitionFormat.NONE or not c.msgdef.data:
        raise BagError(path, f"topic {c.topic}: message type {c.msgtype} is unknown and the "
                             f"bag holds no definition of it")
    try:
        if c.msgdef.format == MessageDefinitionFormat.MSG:
            types = get_types_from_msg(c.msgdef.data, c.msgtype)
        else:
            sep = "=" * 80 + "\n"
            types = {}
            for part in c.msgdef.data.split(sep):
                if part.strip():
                    types.update(get_types_from_idl(part.split("\n", 1)[1]
                                                    if part.startswith("IDL: ") else part))
        store = get_typestore(Stores.EMPTY)
        store.register(types)
        if c.msgtype not in store.fielddefs:
            raise ValueError(f"the definition does not define {c.msgtype}")
    except Exception as exc:  # noqa: BLE001
        raise BagError(path, f"topic {c.topic}: cannot use the bag's definition of "
                             f"{c.msgtype}: {why(exc)}") from None
    return store


def _check_fields(path, topic: _Topic, kind: str):
    fields = {name for name, _ in topic.store.fielddefs[topic.msgtype][1]}
    missing = [f for f in REQUIRED_FIELDS[kind] if f not in fields]
    if missing:
        raise BagError(path, f"topic {topic.name}: its {topic.msgtype} lacks the field(s) "
                             f"{', '.join(missing)}")


def select_topics(path, reader, topics=None) -> dict:
    """``{"sway": _Topic, "plan": _Topic | None, "summary": _Topic | None}``; BagError for
    an empty bag, a missing sway topic, a named topic not in the bag or of a type the
    analysis cannot use."""
    conns = list(reader.connections)
    listing = ", ".join(sorted({f"{c.topic} [{c.msgtype}]" for c in conns})) or "none"
    if not conns or reader.message_count == 0:
        raise BagError(path, f"the bag is empty (no messages; topics: {listing})")
    if topics:
        wanted = [_normalise(t) for t in topics]
        present = {c.topic for c in conns}
        missing = [t for t in wanted if t not in present]
        if missing:
            raise BagError(path, f"topic(s) {', '.join(missing)} not in the bag "
                                 f"(topics: {listing})")
        conns = [c for c in conns if c.topic in wanted]
        for c in conns:
            if c.msgtype not in USED_TYPES + (JOINT_STATE,):
                raise BagError(path, f"topic {c.topic} has type {c.msgtype}, which the "
                                     f"analysis cannot use (it reads {', '.join(USED_TYPES)})")
    base = make_typestore()
    out = {}
    for kind, msgtype in (("sway", SWAY), ("plan", PLAN), ("summary", SUMMARY)):
        by_topic = {}
        for c in conns:
            if c.msgtype == msgtype:
                by_topic.setdefault(c.topic, []).append(c)
        if len(by_topic) > 1:
            raise BagError(path, f"several {msgtype} topics ({', '.join(sorted(by_topic))}): "
                                 f"choose one with --topics")
        if not by_topic:
            out[kind] = None
            continue
        name, cs = next(iter(by_topic.items()))
        topic = _Topic(name, msgtype, cs, _resolve_store(path, cs, base),
                       sum(c.msgcount for c in cs))
        _check_fields(path, topic, msgtype)
        out[kind] = topic
    if out["sway"] is None:
        near = [c for c in conns if c.topic.rsplit("/", 1)[-1] == "sway"]
        if near:
            raise BagError(path, f"topic {near[0].topic} has type {near[0].msgtype}; the "
                                 f"analysis needs {SWAY}")
        raise BagError(path, f"no {SWAY} topic in the bag (topics: {listing})")
    if out["sway"].count == 0:
        raise BagError(path, f"no messages on {out['sway'].name}")
    return out


class Stream:
    """Deserialised messages of some topics in log-time order; undeserialisable ones are
    counted (``bad``), the first few described (``bad_examples``), and skipped."""

    def __init__(self, path, reader):
        self.path, self.reader = path, reader
        self.bad = {}
        self.bad_examples = []
        self._seen_bad = set()

    def iterate(self, topics):
        topics = [t for t in topics if t is not None]
        by_conn = {}
        for t in topics:
            for c in t.connections:
                by_conn[c.id] = t
        conns = [c for t in topics for c in t.connections]
        it = self.reader.messages(connections=conns)
        while True:
            try:
                conn, log_ns, raw = next(it)
            except StopIteration:
                return
            except Exception as exc:  # noqa: BLE001 - a broken file is a bad bag
                raise BagError(self.path, f"the bag is corrupt or truncated: "
                                          f"{why(exc)}") from None
            topic = by_conn[conn.id]
            try:
                msg = topic.store.deserialize_cdr(raw, topic.msgtype)
            except Exception as exc:  # noqa: BLE001
                key = (topic.name, log_ns)
                if key not in self._seen_bad:  # each bad message once, whichever pass
                    self._seen_bad.add(key)
                    self.bad[topic.name] = self.bad.get(topic.name, 0) + 1
                    if len(self.bad_examples) < MAX_REPORTED_BAD:
                        self.bad_examples.append({"topic": topic.name, "log_time_ns": log_ns,
                                                  "error": why(exc)})
                continue
            yield topic, log_ns, msg


def stamp_ns(msg) -> int:
    s = msg.header.stamp
    return int(s.sec) * 1_000_000_000 + int(s.nanosec)
