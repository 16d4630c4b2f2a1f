"""Finding the moves of a recorded run: the plans and summaries it holds, and the motion
of the actuated coordinate when it holds no summaries (the rules are in
``bags.analysis``'s docstring)."""
from __future__ import annotations

import math
from dataclasses import dataclass, field

from .reader import stamp_ns

DEFAULT_WINDOW = 3.0    # s, residual window when neither a summary nor a plan gives one
MIN_MOVE = 0.05         # s, shorter motion segments are jumps (a reset), not moves
PLAN_LAG = 1.0          # s, a Plan logged this long after its motion started still matches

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


def plan_info(msg, log_ns) -> PlanInfo:
    pts = msg.trajectory.points
    r = msg.resolved
    duration = float(r.duration)
    if pts:
        last = pts[-1].time_from_start
        duration = last.sec + 1e-9 * last.nanosec
    # the first joint's move: the actuated coordinate the Sway messages carry (the
    # cart's, for a trajectory of several joints, the hoist's)
    starts = list(getattr(r, "start_positions", []))
    goals = list(getattr(r, "goal_positions", []))
    start, goal = (float(starts[0]), float(goals[0])) if starts and goals else \
        (float(r.start_position), float(r.goal_position))
    joints = len(pts[0].positions) if pts else 0
    if pts and joints >= 1 and len(pts[-1].positions) == joints:
        start, goal = float(pts[0].positions[0]), float(pts[-1].positions[0])
    early = []
    for p in pts[:2000]:
        if len(p.positions) != joints or not joints:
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


def summary_info(msg) -> SummaryInfo | None:
    """The summary of an executed move, None for a refusal (or a failed move)."""
    if getattr(msg, "status", "") not in ("", "done"):  # "" : summaries before status
        return None
    duration, window = float(msg.duration), float(msg.residual_window)
    start_ns = stamp_ns(msg) - int(round((duration + window) * 1e9))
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


def refined_start(seg, plan) -> int:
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


def match_plan(seg, plans, used, tol):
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
