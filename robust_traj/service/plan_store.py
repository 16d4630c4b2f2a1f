"""The planner's store of answered plans: plan_id -> the plan (whatever the caller keeps
for it, e.g. the Plan message), bounded by the total of their trajectory points and by
their count, the oldest dropped first.  Thread-safe; no ROS."""
from __future__ import annotations

import threading
from collections import OrderedDict

STORE_POINTS = 200000  # trajectory points kept in all (10 plans of max_points)
STORE_SIZE = 100       # plans kept at most


class PlanStore:
    """The last plans answered, at most ``max_size`` of them and ``max_points`` points in
    all (a single plan larger than ``max_points`` is kept alone until the next one)."""

    def __init__(self, max_points: int = STORE_POINTS, max_size: int = STORE_SIZE):
        if max_points < 1 or max_size < 1:
            raise ValueError(f"a plan store keeps at least 1 plan and 1 point, got "
                             f"max_points {max_points}, max_size {max_size}")
        self.max_points, self.max_size = int(max_points), int(max_size)
        self._plans = OrderedDict()  # plan_id -> (plant, points, plan), oldest first
        self._points = 0
        self._lock = threading.Lock()

    def add(self, plan_id: str, plant: str, points: int, plan) -> None:
        """Keep ``plan`` (of ``plant``, ``points`` trajectory points) as the newest; drop
        the oldest beyond the bounds."""
        with self._lock:
            old = self._plans.pop(plan_id, None)
            if old is not None:
                self._points -= old[1]
            self._plans[plan_id] = (plant, int(points), plan)
            self._points += int(points)
            while len(self._plans) > 1 and (len(self._plans) > self.max_size
                                            or self._points > self.max_points):
                _, (_, n, _) = self._plans.popitem(last=False)
                self._points -= n

    def replace(self, plan_id: str, plan) -> bool:
        """Hold ``plan`` for ``plan_id`` in its place (e.g. its serialised form once
        made); False when the store no longer has ``plan_id``."""
        with self._lock:
            entry = self._plans.get(plan_id)
            if entry is None:
                return False
            self._plans[plan_id] = (entry[0], entry[1], plan)
            return True

    def get(self, plan_id: str = "", plant: str = ""):
        """The plan ``plan_id``; with ``plan_id`` empty the newest of ``plant`` (of any
        plant when empty too).  None when the store has no such plan."""
        with self._lock:
            if plan_id:
                entry = self._plans.get(plan_id)
                return None if entry is None else entry[2]
            for p, _, plan in reversed(self._plans.values()):
                if not plant or p == plant:
                    return plan
            return None

    def __len__(self) -> int:
        with self._lock:
            return len(self._plans)

    @property
    def points(self) -> int:
        """Trajectory points held now."""
        with self._lock:
            return self._points

    def ids(self) -> list:
        """The plan ids held, oldest first."""
        with self._lock:
            return list(self._plans)

    def describe(self) -> str:
        """What the store keeps, for a "no plan" message."""
        with self._lock:
            held = (f"{len(self._plans)} held ({self._points} points), newest "
                    f"{next(reversed(self._plans))}" if self._plans else "none held")
        return (f"the planner keeps the last {self.max_size} plans / {self.max_points} "
                f"points: {held}")
