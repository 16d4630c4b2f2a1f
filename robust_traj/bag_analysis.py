"""Per-move sway figures from a recorded run: a ROS 2 bag (rosbag2 format, mcap or sqlite3)
read with the ``rosbags`` library.  ROS-free: no rclpy here.

What is read (topics found by their type; ``topics`` restricts the search to given names):

- ``robust_traj_interfaces/msg/Sway`` (needed, one topic): the sway samples ``s(t_k)``,
  ``t_k`` the header stamp (the log time when a publisher leaves stamps at zero), and the
  actuated coordinate ``x(t_k)``;
- ``robust_traj_interfaces/msg/MoveSummary`` (optional): the plant's own report of a move;
  its stamp is the end of the residual window, so the move starts at
  ``stamp - duration - residual_window`` on the sway's clock;
- ``robust_traj_interfaces/msg/Plan`` (optional): the planner's plan, its duration, residual
  window and predictions.  Other topics are ignored (``sensor_msgs/msg/JointState`` too:
  the Sway message carries the actuated coordinate at the same instants).

Moves.  With MoveSummary messages, one move per summary of an executed move (status
"done"; refusals are counted, not moves) that started in the recording, at or after the
first sway sample (``[t0, t0 + T]``, residual window ``W`` from the summary): the latched
summary topic hands a new bag the last summary of a move made before it started, and that
move is not in the bag (counted as ``earlier_summaries``).  Without them, moves are found from the motion of the actuated
coordinate: a move starts at the last sample at rest before ``|x - x_rest| > motion_tol``
and its motion ends at the last sample that moved by more than ``motion_tol`` before the
coordinate stays within ``motion_tol`` for ``hold`` seconds; segments shorter than
``MIN_MOVE`` are jumps (a reset), not moves.  Each such motion is matched to the most
recent earlier Plan (by log time) not matched yet whose start and goal agree with it
(within ``max(10 motion_tol, 1 % of the stroke)``) and whose duration is consistent, or,
when no earlier one fits, to the first such Plan logged up to ``PLAN_LAG`` after the
motion started (the planner publishes a Plan just after its response, so a trajectory
executed at once can start moving before its Plan is recorded); a
matched move ends at ``t0 + T_plan``, an unmatched one where the motion ended.  The
residual window is ``window`` if given, else the summary's or plan's, else 3 s, cut at the
next move's start.

Figures per move, over the samples of the chosen sway measure (``sway``, default the
summary's/plan's measure, else the first in the Sway message):

- transient peak ``max |s_k|`` and RMS ``sqrt((1/N) sum s_k^2)`` over the ``N`` samples with
  ``t0 <= t_k <= t0 + T`` (the plant node's own convention, ``move_monitor``);
- residual peak ``max |s_k|`` over ``t0 + T <= t_k <= t0 + T + W``;
- settling time ``t_settle - (t0 + T)``, where ``t_settle`` is the first sample after the
  last residual-window sample with ``|s_k| > settle`` (0 when none exceeds; ``None`` when
  the last sample of the window still exceeds: not settled within the window);
- with a Plan: its predictions (on the planning model) and the differences
  measured - predicted.

Streaming: messages are iterated one at a time (rosbags reads one mcap chunk or one
sqlite row batch at a time); each move keeps running sums and peaks, the plot a min/max
envelope of at most ``2 * PLOT_BUCKETS`` points.  Metadata (plans, summaries) is read in a
first pass over those topics only; a second pass over the sway samples is made only when
moves must be found from the motion.  Bad (undeserialisable) messages are counted, the
first few reported, and skipped.
"""
from __future__ import annotations

import math
import os
import sys
from dataclasses import dataclass, field
from functools import lru_cache
from pathlib import Path

from .errors import InputError, require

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
EDGE_NS = 1000          # a sample within 1 us of a boundary counts on both sides of it
DEFAULT_WINDOW = 3.0    # s, residual window when neither a summary nor a plan gives one
MIN_MOVE = 0.05         # s, shorter motion segments are jumps (a reset), not moves
PLAN_LAG = 1.0          # s, a Plan logged this long after its motion started still matches
PLOT_BUCKETS = 2000
MAX_REPORTED_BAD = 10


class BagError(InputError):
    """A bag that cannot be analysed; the message says why (exit code 2)."""

    def __init__(self, path, message: str):
        super().__init__(str(path), message)


# ----------------------------------------------------------------- message types
def interface_msg_dir() -> Path | None:
    """The robust_traj_interfaces ``msg/`` folder: the source tree's, else an installed
    one (``share/robust_traj_interfaces/msg`` under AMENT_PREFIX_PATH or this Python's
    prefix)."""
    here = Path(__file__).resolve().parents[1] / "robust_traj_interfaces" / "msg"
    prefixes = [p for p in os.environ.get("AMENT_PREFIX_PATH", "").split(os.pathsep) if p]
    for d in [here] + [Path(p) / "share" / "robust_traj_interfaces" / "msg"
                       for p in prefixes + [sys.prefix]]:
        if (d / "Sway.msg").is_file():
            return d
    return None


@lru_cache(maxsize=1)
def interface_types() -> dict:
    """The robust_traj_interfaces message types parsed from their .msg files
    (``rosbags`` type dictionaries), empty when the files are not found."""
    from rosbags.typesys import get_types_from_msg
    d = interface_msg_dir()
    types = {}
    if d is not None:
        for f in sorted(d.glob("*.msg")):
            types.update(get_types_from_msg(f.read_text(), f"robust_traj_interfaces/msg/{f.stem}"))
    return types


def make_typestore():
    """A rosbags typestore of ROS 2 Jazzy's standard types plus robust_traj_interfaces."""
    from rosbags.typesys import Stores, get_typestore
    store = get_typestore(Stores.ROS2_JAZZY)
    store.register(interface_types())
    return store


def _why(exc: BaseException) -> str:
    text = str(exc).strip() or type(exc).__name__
    return text.splitlines()[0][:300]


# ----------------------------------------------------------------- reading
def open_bag(path):
    """An open ``rosbags.rosbag2.Reader``; BagError when ``path`` is not a readable bag."""
    from rosbags.rosbag2 import Reader
    p = Path(path)
    if not p.exists():
        raise BagError(p, "no such file or directory")
    if p.is_dir() and not (p / "metadata.yaml").is_file():
        raise BagError(p, "not a ROS 2 bag: a directory without metadata.yaml")
    if p.is_file() and p.suffix not in (".mcap", ".db3"):
        raise BagError(p, "not a ROS 2 bag: expected a bag directory (with metadata.yaml) "
                          "or a .mcap / .db3 file")
    try:
        reader = Reader(p)
        reader.open()
    except Exception as exc:  # noqa: BLE001 - any failure here is a bad bag, never a traceback
        raise BagError(p, f"cannot read the bag (truncated, corrupt or not a bag): "
                          f"{_why(exc)}") from None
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
                             f"{c.msgtype}: {_why(exc)}") from None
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


class _Stream:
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
                                          f"{_why(exc)}") from None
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
                                                  "error": _why(exc)})
                continue
            yield topic, log_ns, msg


def _stamp_ns(msg) -> int:
    s = msg.header.stamp
    return int(s.sec) * 1_000_000_000 + int(s.nanosec)


# ----------------------------------------------------------------- metadata
@dataclass
class PlanInfo:
    plan_id: str
    log_ns: int
    duration: float
    start: float
    goal: float
    window: float
    sway_name: str
    sway_unit: str
    predicted_peak: float
    predicted_rms: float
    predicted_residual: float
    predicted_worst: float
    early: list = field(default_factory=list)  # (t, position) until 5 % of the stroke


@dataclass
class SummaryInfo:
    plan_id: str
    start_ns: int
    duration: float
    window: float
    sway_name: str
    sway_unit: str
    transient_peak: float
    transient_rms: float
    residual_peak: float


def _plan_info(msg, log_ns) -> PlanInfo:
    pts = msg.trajectory.points
    r = msg.resolved
    duration = float(r.duration)
    if pts:
        last = pts[-1].time_from_start
        duration = last.sec + 1e-9 * last.nanosec
    start, goal = float(r.start_position), float(r.goal_position)
    if pts and len(pts[0].positions) == 1 and len(pts[-1].positions) == 1:
        start, goal = float(pts[0].positions[0]), float(pts[-1].positions[0])
    early = []
    for p in pts[:2000]:
        if len(p.positions) != 1:
            break
        early.append((p.time_from_start.sec + 1e-9 * p.time_from_start.nanosec,
                      float(p.positions[0])))
        if abs(early[-1][1] - start) >= 0.05 * abs(goal - start):
            break
    return PlanInfo(msg.plan_id, log_ns, duration, start, goal, float(msg.residual_window),
                    msg.sway_name, msg.sway_unit, float(msg.predicted_peak_sway),
                    float(getattr(msg, "predicted_rms_sway", math.nan)),
                    float(msg.predicted_residual_sway),
                    float(getattr(msg, "predicted_worst_residual_sway", math.nan)), early)


def _summary_info(msg) -> SummaryInfo | None:
    """The summary of an executed move, None for a refusal (or a failed move)."""
    if getattr(msg, "status", "") not in ("", "done"):  # "" : summaries before status
        return None
    duration, window = float(msg.duration), float(msg.residual_window)
    start_ns = _stamp_ns(msg) - int(round((duration + window) * 1e9))
    return SummaryInfo(msg.plan_id, start_ns, duration, window, msg.sway_name,
                       getattr(msg, "sway_unit", ""), float(msg.transient_peak_sway),
                       float(msg.transient_rms_sway), float(msg.residual_peak_sway))


# ----------------------------------------------------------------- streaming pieces
class MotionDetector:
    """Motion segments of the actuated coordinate, fed ``add(t_ns, x, log_ns)`` in time
    order (the rules are in the module docstring).  A step of more than ``jump`` from
    rest between two samples is a jump (a reset), not the start of a move."""

    def __init__(self, tol: float, hold: float, jump: float | None = None):
        self.tol, self.hold_ns = float(tol), int(hold * 1e9)
        self.jump = 1000.0 * self.tol if jump is None else float(jump)
        self.segments = []  # (start_ns, end_ns, x0, x1, start_log_ns, detect_ns, detect_x)
        self.jumps = []  # times of the samples that jumped
        self.anchor = None
        self.moving = False

    def add(self, t, x, log_ns):
        if self.anchor is None:
            self.anchor, self.last_t, self.last_x, self.last_log = x, t, x, log_ns
            return
        if not self.moving:
            if abs(x - self.anchor) > self.tol and abs(x - self.last_x) > self.jump:
                self.anchor = x  # a jump: at rest somewhere else
                self.jumps.append(t)
            elif abs(x - self.anchor) > self.tol:
                self.moving = True
                self.start, self.start_log, self.x0 = self.last_t, self.last_log, self.anchor
                self.detect = (t, x)
                self.b, self.tb = x, t
                return
            self.last_t, self.last_x, self.last_log = t, x, log_ns
        elif abs(x - self.b) > self.tol:
            self.b, self.tb = x, t
        elif t - self.tb >= self.hold_ns:
            self._close()
            self.anchor, self.last_t, self.last_x, self.last_log = self.b, t, x, log_ns

    def _close(self):
        self.moving = False
        if (self.tb - self.start) * 1e-9 >= MIN_MOVE:
            self.segments.append((self.start, self.tb, self.x0, self.b, self.start_log,
                                  *self.detect))

    def finish(self):
        if self.moving:
            self._close()
        return self.segments


def _refined_start(seg, plan) -> int:
    """The start of a motion matched to ``plan``: the detection sample's time minus the
    plan time at which the plan's position first departs from its start by as much as the
    detection sample did (linear interpolation), when the plan's early points give it;
    else the last sample at rest."""
    start, _, x0, _, _, t_d, x_d = seg
    d = abs(x_d - x0)
    pts = plan.early
    for k in range(1, len(pts)):
        d0, d1 = abs(pts[k - 1][1] - pts[0][1]), abs(pts[k][1] - pts[0][1])
        if d1 >= d > d0 or (d1 >= d and k == 1):
            f = (d - d0) / (d1 - d0) if d1 > d0 else 1.0
            tau = pts[k - 1][0] + f * (pts[k][0] - pts[k - 1][0])
            return t_d - int(round(tau * 1e9))
    return start


class MoveStats:
    """Running figures of one move (definitions in the module docstring)."""

    def __init__(self, start_ns: int, end_ns: int, window_end_ns: int, threshold: float):
        self.start, self.end, self.wend = start_ns, end_ns, window_end_ns
        self.threshold = threshold
        self.peak = 0.0
        self.sum2 = 0.0
        self.n = 0
        self.rpeak = 0.0
        self.nres = 0
        self.settled = end_ns  # first sample after the last exceedance
        self.last_t = None
        self.first_t = None
        self.max_gap = 0

    def add(self, t: int, s: float):
        a = abs(s)
        if t < self.start - EDGE_NS or t > self.wend + EDGE_NS:
            return
        if self.last_t is not None:
            self.max_gap = max(self.max_gap, t - self.last_t)
        else:
            self.first_t = t
        self.last_t = t
        if t <= self.end + EDGE_NS:
            if a > self.peak:
                self.peak = a
            self.sum2 += a * a
            self.n += 1
        if t >= self.end - EDGE_NS:
            if a > self.rpeak:
                self.rpeak = a
            self.nres += 1
            if a > self.threshold:
                self.settled = None
            elif self.settled is None:
                self.settled = t


class Envelope:
    """Min/max of a signal in time buckets whose width doubles when there are more than
    ``PLOT_BUCKETS`` of them: bounded memory for any length."""

    def __init__(self, width_ns: int = 1_000_000):
        self.width = width_ns
        self.t0 = None
        self.buckets = {}  # index -> [min, max, min_x, max_x]

    def add(self, t, s, x):
        if self.t0 is None:
            self.t0 = t
        k = (t - self.t0) // self.width
        b = self.buckets.get(k)
        if b is None:
            self.buckets[k] = [s, s, x, x]
            if len(self.buckets) > PLOT_BUCKETS:
                self._coarsen()
        else:
            b[0], b[1] = min(b[0], s), max(b[1], s)
            b[2], b[3] = min(b[2], x), max(b[3], x)

    def _coarsen(self):
        merged = {}
        for k, b in self.buckets.items():
            m = merged.get(k // 2)
            if m is None:
                merged[k // 2] = list(b)
            else:
                m[0], m[1] = min(m[0], b[0]), max(m[1], b[1])
                m[2], m[3] = min(m[2], b[2]), max(m[3], b[3])
        self.buckets = merged
        self.width *= 2


# ----------------------------------------------------------------- the analysis
def _scale(unit: str):
    """(factor, suffix) of the reported figures: m -> mm, rad -> mrad."""
    return {"m": (1e3, "mm"), "rad": (1e3, "mrad")}.get(unit, (1.0, unit or "unit"))


def _match_plan(seg, plans, used, tol):
    start, end, x0, x1, log_ns = seg[:5]
    stroke = abs(x1 - x0)
    ptol = max(10 * tol, 0.01 * stroke)
    observed = (end - start) * 1e-9
    before, after = None, None
    for p in plans:
        if p.plan_id in used or p.log_ns > log_ns + int(PLAN_LAG * 1e9):
            continue
        if abs(p.start - x0) > ptol or abs(p.goal - x1) > ptol:
            continue
        if not (0.5 * p.duration <= observed <= p.duration + 0.05):
            continue
        if p.log_ns <= log_ns:
            if before is None or p.log_ns > before.log_ns:
                before = p
        elif after is None or p.log_ns < after.log_ns:
            after = p
    return before if before is not None else after


def analyze_bag(path, topics=None, sway=None, settle=None, window=None,
                motion_tol: float = 1e-5, hold: float = 0.5, plot=None) -> dict:
    """The per-move figures of the bag at ``path`` as a dict (``moves`` a list, one dict
    per move; see the module docstring).  ``plot``: a PNG path for sway against time with
    the moves marked.  BagError (an InputError) for a bag that cannot be analysed."""
    require("rosbags", "analyze-bag")
    if plot:
        require("matplotlib", "analyze-bag --plot")
    path = Path(path)
    for name, value in (("--settle", settle), ("--window", window),
                        ("--motion-tol", motion_tol), ("--hold", hold)):
        if value is not None and not (isinstance(value, (int, float)) and math.isfinite(value)
                                      and value > 0):
            raise InputError(name, f"must be a number > 0, got {value!r}")
    reader = open_bag(path)
    try:
        return _analyze(path, reader, topics, sway, settle, window, motion_tol, hold, plot)
    finally:
        try:
            reader.close()
        except Exception:  # noqa: BLE001
            pass


def _analyze(path, reader, topics, sway, settle, window, motion_tol, hold, plot):
    sel = select_topics(path, reader, topics)
    stream = _Stream(path, reader)
    plans, summaries, seen, refusals = [], [], set(), 0
    if sel["plan"] is not None or sel["summary"] is not None:
        for topic, log_ns, msg in stream.iterate([sel["plan"], sel["summary"]]):
            if topic.msgtype == PLAN:
                if msg.plan_id not in seen:
                    seen.add(msg.plan_id)
                    plans.append(_plan_info(msg, log_ns))
            else:
                info = _summary_info(msg)
                if info is None:
                    refusals += 1
                else:
                    summaries.append(info)
    plan_by_id = {p.plan_id: p for p in plans}
    if sway is None:
        sway = next((s.sway_name for s in summaries if s.sway_name),
                    next((p.sway_name for p in plans if p.sway_name), None))

    # time base, measure index: from the first good sway message
    first = next(stream.iterate([sel["sway"]]), None)
    if first is None:
        raise BagError(path, f"no readable message on {sel['sway'].name}")
    m0 = first[2]
    names = list(m0.names)
    if sway is None:
        if not names:
            raise BagError(path, f"{sel['sway'].name}: the Sway messages name no measure")
        sway = names[0]
    if sway not in names:
        raise BagError(path, f"{sel['sway'].name}: no sway measure {sway!r} "
                             f"(the messages have {', '.join(names) or 'none'})")
    units = list(getattr(m0, "units", []) or [])
    unit = units[names.index(sway)] if len(units) == len(names) else ""
    use_log = _stamp_ns(m0) == 0
    # moves made before the recording started (the latched topic's last summary)
    first_ns = first[1] if use_log else _stamp_ns(m0)
    earlier = [sm for sm in summaries if sm.start_ns < first_ns - EDGE_NS]
    summaries = [sm for sm in summaries if sm.start_ns >= first_ns - EDGE_NS]
    if settle is None:
        settle = 1e-3  # 1 mm for metres, 1 mrad for radians

    def samples():
        idx_cache = {}
        for _, log_ns, m in stream.iterate([sel["sway"]]):
            key = tuple(m.names)
            i = idx_cache.get(key)
            if i is None:
                i = idx_cache[key] = key.index(sway) if sway in key else -1
            if i < 0 or i >= len(m.values):
                continue
            yield (log_ns if use_log else _stamp_ns(m)), float(m.values[i]), \
                float(m.actuated_position), log_ns

    # the moves
    moves = []  # dicts with start_ns, end_ns, wend_ns, plan, summary, source
    if summaries:
        for s in sorted(summaries, key=lambda s: s.start_ns):
            w = window if window is not None else s.window
            moves.append(dict(start=s.start_ns, end=s.start_ns + int(round(s.duration * 1e9)),
                              w=w, plan=plan_by_id.get(s.plan_id), summary=s,
                              source="move_summary"))
    det = None
    if not summaries:
        det = MotionDetector(motion_tol, hold)
        for t, _, x, log_ns in samples():
            det.add(t, x, log_ns)
        used = set()
        for seg in det.finish():
            p = _match_plan(seg, plans, used, motion_tol)
            start = seg[0]
            if p is not None:
                used.add(p.plan_id)
                start = _refined_start(seg, p)
                end = start + int(round(p.duration * 1e9))
            else:
                end = seg[1]
            w = window if window is not None else (p.window if p is not None and p.window > 0
                                                   else DEFAULT_WINDOW)
            moves.append(dict(start=start, end=end, w=w, plan=p, summary=None, rest=seg[0],
                              source="plan+motion" if p is not None else "motion"))
    for k, mv in enumerate(moves):
        wend = mv["end"] + int(round(mv["w"] * 1e9))
        if det is not None:  # cut at the next motion (its last rest sample) or a jump
            if k + 1 < len(moves):
                wend = min(wend, moves[k + 1]["rest"])
            wend = min([wend] + [j - EDGE_NS - 1 for j in det.jumps if j > mv["end"]])
        mv["wend"] = wend
        mv["stats"] = MoveStats(mv["start"], mv["end"], wend, settle)

    # the figures: one pass over the samples
    env = Envelope() if plot else None
    n_samples = 0
    t_first = t_last = None
    order = sorted(range(len(moves)), key=lambda k: moves[k]["start"])
    lo = 0
    for t, s, x, _ in samples():
        n_samples += 1
        if t_first is None:
            t_first = t
        t_last = t
        if env is not None:
            env.add(t, s, x)
        while lo < len(order) and moves[order[lo]]["wend"] + EDGE_NS < t:
            lo += 1
        k = lo
        while k < len(order) and moves[order[k]]["start"] - EDGE_NS <= t:
            moves[order[k]]["stats"].add(t, s)
            k += 1
    if n_samples == 0:
        raise BagError(path, f"no readable message on {sel['sway'].name}")

    t_first = min([t_first] + [mv["start"] for mv in moves])
    factor, suffix = _scale(unit)
    out_moves = []
    for k, mv in enumerate(moves):
        st, p, sm = mv["stats"], mv["plan"], mv["summary"]
        rel = lambda ns: (ns - t_first) * 1e-9  # noqa: E731
        d = {"index": k + 1, "source": mv["source"],
             "plan_id": (sm.plan_id if sm else (p.plan_id if p else "")),
             "start_s": rel(mv["start"]), "end_s": rel(mv["end"]),
             "duration_s": (mv["end"] - mv["start"]) * 1e-9,
             "residual_window_s": (mv["wend"] - mv["end"]) * 1e-9,
             f"transient_peak_{suffix}": st.peak * factor if st.n else None,
             f"transient_rms_{suffix}": math.sqrt(st.sum2 / st.n) * factor if st.n else None,
             f"residual_peak_{suffix}": st.rpeak * factor if st.nres else None,
             "settling_time_s": ((st.settled - mv["end"]) * 1e-9
                                 if st.nres and st.settled is not None else None),
             "settle_threshold": settle,
             "samples_transient": st.n, "samples_residual": st.nres,
             "max_gap_s": st.max_gap * 1e-9,
             "covered_residual_s": (max(0, st.last_t - mv["end"]) * 1e-9
                                    if st.last_t is not None else 0.0)}
        if sm is not None:
            d["plant_reported"] = {f"transient_peak_{suffix}": sm.transient_peak * factor,
                                   f"transient_rms_{suffix}": sm.transient_rms * factor,
                                   f"residual_peak_{suffix}": sm.residual_peak * factor,
                                   "sway_measure": sm.sway_name}
        if p is not None:
            if p.sway_name and p.sway_name != sway:
                d["prediction_note"] = (f"the plan predicts {p.sway_name!r} sway, the "
                                        f"analysis is of {sway!r}")
            else:
                pred = {f"predicted_transient_peak_{suffix}": p.predicted_peak * factor,
                        f"predicted_transient_rms_{suffix}": p.predicted_rms * factor,
                        f"predicted_residual_peak_{suffix}": p.predicted_residual * factor,
                        f"predicted_worst_residual_peak_{suffix}": p.predicted_worst * factor}
                d.update(pred)
                if st.nres:
                    d[f"residual_minus_predicted_{suffix}"] = \
                        (st.rpeak - p.predicted_residual) * factor
                if st.n:
                    d[f"transient_peak_minus_predicted_{suffix}"] = \
                        (st.peak - p.predicted_peak) * factor
                d["planned_duration_s"] = p.duration
        out_moves.append(d)
    result = {"bag": str(path), "sway_topic": sel["sway"].name, "sway_measure": sway,
              "sway_unit": unit, "unit": suffix, "factor": factor,
              "plan_topic": sel["plan"].name if sel["plan"] else None,
              "summary_topic": sel["summary"].name if sel["summary"] else None,
              "time_origin_ns": t_first, "samples": n_samples,
              "span_s": (t_last - t_first) * 1e-9,
              "plans": len(plans), "summaries": len(summaries),
              "earlier_summaries": len(earlier), "refused_summaries": refusals,
              "skipped_messages": sum(stream.bad.values()), "skipped_by_topic": stream.bad,
              "skipped_examples": stream.bad_examples, "moves": out_moves}
    if plot:
        plot_sway(plot, env, result, t_first)
        result["plot"] = str(plot)
    return result


def plot_sway(path, env: Envelope, result: dict, t_first: int):
    """Sway (min/max envelope) and actuated coordinate against time, moves shaded."""
    matplotlib = require("matplotlib", "analyze-bag --plot")
    matplotlib.use("Agg")
    import matplotlib.pyplot as plt

    keys = sorted(env.buckets)
    t, s, x = [], [], []
    f = result["factor"]
    for k in keys:
        b = env.buckets[k]
        tk = (env.t0 - t_first + k * env.width + env.width / 2) * 1e-9
        t += [tk, tk]
        s += [b[0] * f, b[1] * f]
        x += [b[2], b[3]]
    fig, (ax, ax2) = plt.subplots(2, 1, figsize=(10, 6), sharex=True,
                                  gridspec_kw={"height_ratios": [3, 1]})
    ax.plot(t, s, lw=0.8, color="tab:blue", label=f"{result['sway_measure']} sway")
    thr = result["moves"][0]["settle_threshold"] * f if result["moves"] else None
    if thr:
        for sign in (1, -1):
            ax.axhline(sign * thr, color="0.4", lw=0.6, ls="--")
    for m in result["moves"]:
        ax.axvspan(m["start_s"], m["end_s"], color="tab:green", alpha=0.15, lw=0)
        ax.axvspan(m["end_s"], m["end_s"] + m["residual_window_s"], color="tab:orange",
                   alpha=0.12, lw=0)
        res = m.get(f"residual_peak_{result['unit']}")
        label = f"move {m['index']}" + (f"\nresidual {res:.3g}" if res is not None else "")
        ax.text(m["start_s"], 0.98, label, transform=ax.get_xaxis_transform(),
                va="top", fontsize=8)
        ax2.axvspan(m["start_s"], m["end_s"], color="tab:green", alpha=0.15, lw=0)
    ax.set_ylabel(f"sway ({result['unit']})")
    ax.set_title(f"{Path(result['bag']).name}: {result['sway_topic']}, {len(result['moves'])} "
                 f"move(s); green: move, orange: residual window, dashed: settle threshold",
                 fontsize=9)
    ax.grid(alpha=0.3)
    ax2.plot(t, x, lw=0.8, color="k")
    ax2.set_ylabel("actuated")
    ax2.set_xlabel("time since the first sway sample (s)")
    ax2.grid(alpha=0.3)
    fig.tight_layout()
    fig.savefig(path, dpi=110)
    plt.close(fig)


def format_report(result: dict) -> str:
    """The text report of ``robust-traj analyze-bag``."""
    u = result["unit"]
    lines = [f"{result['bag']}: {len(result['moves'])} move(s); {result['sway_measure']} sway "
             f"on {result['sway_topic']} ({result['samples']} samples over "
             f"{result['span_s']:.3f} s), figures in {u}"]
    if result["skipped_messages"]:
        lines.append(f"skipped {result['skipped_messages']} bad message(s): "
                     + "; ".join(f"{e['topic']} at log time {e['log_time_ns']}: {e['error']}"
                                 for e in result["skipped_examples"][:3]))
    fmt = lambda v, spec: ("-" if v is None else format(v, spec))  # noqa: E731
    head = (f"{'move':>4} {'plan':<24} {'start_s':>9} {'end_s':>9} {'peak':>9} {'rms':>9} "
            f"{'residual':>9} {'settle_s':>8} {'predicted':>9} {'diff':>9}")
    lines.append(head)
    for m in result["moves"]:
        lines.append(
            f"{m['index']:>4} {(m['plan_id'] or '(' + m['source'] + ')')[:24]:<24} "
            f"{m['start_s']:9.3f} {m['end_s']:9.3f} {fmt(m[f'transient_peak_{u}'], '9.3f')} "
            f"{fmt(m[f'transient_rms_{u}'], '9.3f')} {fmt(m[f'residual_peak_{u}'], '9.4f')} "
            f"{fmt(m['settling_time_s'], '8.3f')} "
            f"{fmt(m.get(f'predicted_residual_peak_{u}'), '9.4f')} "
            f"{fmt(m.get(f'residual_minus_predicted_{u}'), '9.4f')}")
    lines.append(f"(peak, rms: during the move; residual: peak over the residual window; "
                 f"settle_s: after the move's end until |sway| <= "
                 f"{result['moves'][0]['settle_threshold'] if result['moves'] else '-'} "
                 f"{result['sway_unit']}; predicted: the plan's residual)")
    return "\n".join(lines)
