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
move is not in the bag (counted as ``earlier_summaries``).  Without them, moves are found
from the motion of the actuated coordinate: a move starts at the last sample at rest before
``|x - x_rest| > motion_tol``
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
  ``t0 <= t_k <= t0 + T`` (``measures.sway``: the plant node's own measure);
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
from dataclasses import dataclass
from pathlib import Path

from ..errors import InputError, require
from ..measures.sway import EDGE, SwayAccumulator
from .moves import (DEFAULT_WINDOW, MotionDetector, match_plan, plan_info, refined_start,
                    summary_info)
from .reader import PLAN, BagError, Stream, open_bag, select_topics, stamp_ns
from .report import Envelope, plot_sway, scale

EDGE_NS = int(round(EDGE * 1e9))  # the measure's edge rule, in the bags' nanoseconds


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


def _read_metadata(stream, sel):
    """(plans, summaries of executed moves, refusals) from the plan and summary topics."""
    plans, summaries, seen, refusals = [], [], set(), 0
    if sel["plan"] is None and sel["summary"] is None:
        return plans, summaries, refusals
    for topic, log_ns, msg in stream.iterate([sel["plan"], sel["summary"]]):
        if topic.msgtype == PLAN:
            if msg.plan_id not in seen:
                seen.add(msg.plan_id)
                plans.append(plan_info(msg, log_ns))
        else:
            info = summary_info(msg)
            if info is None:
                refusals += 1
            else:
                summaries.append(info)
    return plans, summaries, refusals


def _measure(path, sel, m0, sway, summaries, plans):
    """The sway measure analysed and its unit (from the first good Sway message)."""
    if sway is None:
        sway = next((s.sway_name for s in summaries if s.sway_name),
                    next((p.sway_name for p in plans if p.sway_name), None))
    names = list(m0.names)
    if sway is None:
        if not names:
            raise BagError(path, f"{sel['sway'].name}: the Sway messages name no measure")
        sway = names[0]
    if sway not in names:
        raise BagError(path, f"{sel['sway'].name}: no sway measure {sway!r} "
                             f"(the messages have {', '.join(names) or 'none'})")
    units = list(getattr(m0, "units", []) or [])
    return sway, units[names.index(sway)] if len(units) == len(names) else ""


def _sample_stream(stream, sel, sway, use_log):
    """A function giving the (t_ns, sway, actuated position, log_ns) samples, one pass."""
    def samples():
        idx_cache = {}
        for _, log_ns, m in stream.iterate([sel["sway"]]):
            key = tuple(m.names)
            i = idx_cache.get(key)
            if i is None:
                i = idx_cache[key] = key.index(sway) if sway in key else -1
            if i < 0 or i >= len(m.values):
                continue
            yield (log_ns if use_log else stamp_ns(m)), float(m.values[i]), \
                float(m.actuated_position), log_ns
    return samples


def _moves_of_summaries(summaries, plan_by_id, window):
    return [dict(start=s.start_ns, end=s.start_ns + int(round(s.duration * 1e9)),
                 w=window if window is not None else s.window,
                 plan=plan_by_id.get(s.plan_id), summary=s, source="move_summary")
            for s in sorted(summaries, key=lambda s: s.start_ns)]


def _moves_of_motion(samples, plans, window, motion_tol, hold):
    """The moves found from the actuated coordinate's motion, matched to plans."""
    det = MotionDetector(motion_tol, hold)
    for t, _, x, log_ns in samples():
        det.add(t, x, log_ns)
    moves, used = [], set()
    for seg in det.finish():
        p = match_plan(seg, plans, used, motion_tol)
        start = seg[0]
        if p is not None:
            used.add(p.plan_id)
            start = refined_start(seg, p)
            end = start + int(round(p.duration * 1e9))
        else:
            end = seg[1]
        w = window if window is not None else (p.window if p is not None and p.window > 0
                                               else DEFAULT_WINDOW)
        moves.append(dict(start=start, end=end, w=w, plan=p, summary=None, rest=seg[0],
                          source="plan+motion" if p is not None else "motion"))
    return moves, det


def _accumulators(moves, det, settle, origin):
    """Each move's residual-window end (cut at the next motion or a jump when found from
    the motion) and its sway accumulator, on seconds from ``origin``."""
    for k, mv in enumerate(moves):
        wend = mv["end"] + int(round(mv["w"] * 1e9))
        if det is not None:  # cut at the next motion (its last rest sample) or a jump
            if k + 1 < len(moves):
                wend = min(wend, moves[k + 1]["rest"])
            wend = min([wend] + [j - EDGE_NS - 1 for j in det.jumps if j > mv["end"]])
        mv["wend"] = wend
        mv["acc"] = SwayAccumulator((mv["start"] - origin) * 1e-9,
                                    (mv["end"] - mv["start"]) * 1e-9,
                                    (wend - mv["end"]) * 1e-9, settle)


def _feed(samples, moves, env, origin):
    """One pass over the samples into the moves' accumulators (and the plot's envelope);
    returns (count, first time, last time) in ns."""
    n_samples, t_first, t_last = 0, None, None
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
        rel = (t - origin) * 1e-9
        while k < len(order) and moves[order[k]]["start"] - EDGE_NS <= t:
            moves[order[k]]["acc"].add(rel, s)
            k += 1
    return n_samples, t_first, t_last


def _move_report(k, mv, t_first, factor, suffix, sway, settle) -> dict:
    f, p, sm = mv["acc"].figures(), mv["plan"], mv["summary"]
    rel = lambda ns: (ns - t_first) * 1e-9  # noqa: E731
    n, nres = f.transient_samples, f.residual_samples
    d = {"index": k + 1, "source": mv["source"],
         "plan_id": (sm.plan_id if sm else (p.plan_id if p else "")),
         "start_s": rel(mv["start"]), "end_s": rel(mv["end"]),
         "duration_s": (mv["end"] - mv["start"]) * 1e-9,
         "residual_window_s": (mv["wend"] - mv["end"]) * 1e-9,
         f"transient_peak_{suffix}": f.transient_peak * factor if n else None,
         f"transient_rms_{suffix}": f.transient_rms * factor if n else None,
         f"residual_peak_{suffix}": f.residual_peak * factor if nres else None,
         "settling_time_s": f.settling_time if nres else None,
         "settle_threshold": settle,
         "samples_transient": n, "samples_residual": nres,
         "max_gap_s": f.max_gap,
         "covered_residual_s": (max(0.0, f.last_time - f.start - f.duration)
                                if f.last_time is not None else 0.0)}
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
            d.update({f"predicted_transient_peak_{suffix}": p.predicted_peak * factor,
                      f"predicted_transient_rms_{suffix}": p.predicted_rms * factor,
                      f"predicted_residual_peak_{suffix}": p.predicted_residual * factor,
                      f"predicted_worst_residual_peak_{suffix}": p.predicted_worst * factor})
            if nres:
                d[f"residual_minus_predicted_{suffix}"] = \
                    (f.residual_peak - p.predicted_residual) * factor
            if n:
                d[f"transient_peak_minus_predicted_{suffix}"] = \
                    (f.transient_peak - p.predicted_peak) * factor
            d["planned_duration_s"] = p.duration
    return d


@dataclass
class Recording:
    """An opened bag's sway stream and what says where its moves are
    (``open_recording``): the selected topics ``sel``, the ``stream``, the ``plans``, the
    ``summaries`` of moves made while it recorded and the ``earlier`` ones (a latched
    topic's last summary), the refused summaries' count, the sway measure and unit,
    whether times are the log's (``use_log``: the messages carry no stamps) and the
    first sway sample's time ``first_ns``."""

    sel: dict
    stream: Stream
    plans: list
    summaries: list
    earlier: list
    refusals: int
    sway: str
    unit: str
    use_log: bool
    first_ns: int

    def samples(self):
        """``_sample_stream``'s function of the sway samples (each call iterates them
        from the start)."""
        return _sample_stream(self.stream, self.sel, self.sway, self.use_log)


def open_recording(path, reader, topics, sway) -> Recording:
    """The ``Recording`` of an opened bag (``reader``; ``topics`` and ``sway`` as
    ``analyze_bag``'s); BagError without a readable sway message."""
    sel = select_topics(path, reader, topics)
    stream = Stream(path, reader)
    plans, summaries, refusals = _read_metadata(stream, sel)
    first = next(stream.iterate([sel["sway"]]), None)
    if first is None:
        raise BagError(path, f"no readable message on {sel['sway'].name}")
    m0 = first[2]
    sway, unit = _measure(path, sel, m0, sway, summaries, plans)
    use_log = stamp_ns(m0) == 0
    # moves made before the recording started (the latched topic's last summary)
    first_ns = first[1] if use_log else stamp_ns(m0)
    earlier = [sm for sm in summaries if sm.start_ns < first_ns - EDGE_NS]
    summaries = [sm for sm in summaries if sm.start_ns >= first_ns - EDGE_NS]
    return Recording(sel, stream, plans, summaries, earlier, refusals, sway, unit, use_log,
                     first_ns)


def _analyze(path, reader, topics, sway, settle, window, motion_tol, hold, plot):
    rec = open_recording(path, reader, topics, sway)
    sel, stream, plans, summaries = rec.sel, rec.stream, rec.plans, rec.summaries
    sway, unit, first_ns = rec.sway, rec.unit, rec.first_ns
    if settle is None:
        settle = 1e-3  # 1 mm for metres, 1 mrad for radians
    samples = rec.samples()
    det = None
    if summaries:
        moves = _moves_of_summaries(summaries, {p.plan_id: p for p in plans}, window)
    else:
        moves, det = _moves_of_motion(samples, plans, window, motion_tol, hold)
    _accumulators(moves, det, settle, first_ns)
    env = Envelope() if plot else None
    n_samples, t_first, t_last = _feed(samples, moves, env, first_ns)
    if n_samples == 0:
        raise BagError(path, f"no readable message on {sel['sway'].name}")
    t_first = min([t_first] + [mv["start"] for mv in moves])
    factor, suffix = scale(unit)
    result = {"bag": str(path), "sway_topic": sel["sway"].name, "sway_measure": sway,
              "sway_unit": unit, "unit": suffix, "factor": factor,
              "plan_topic": sel["plan"].name if sel["plan"] else None,
              "summary_topic": sel["summary"].name if sel["summary"] else None,
              "time_origin_ns": t_first, "samples": n_samples,
              "span_s": (t_last - t_first) * 1e-9,
              "plans": len(plans), "summaries": len(summaries),
              "earlier_summaries": len(rec.earlier), "refused_summaries": rec.refusals,
              "skipped_messages": sum(stream.bad.values()), "skipped_by_topic": stream.bad,
              "skipped_examples": stream.bad_examples,
              "moves": [_move_report(k, mv, t_first, factor, suffix, sway, settle)
                        for k, mv in enumerate(moves)]}
    if plot:
        plot_sway(plot, env, result, t_first)
        result["plot"] = str(plot)
    return result
