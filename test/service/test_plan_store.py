"""The planner's plan store (robust_traj.service.plan_store): plans by id and the newest of
a plant, bounded by total points and by count, the oldest dropped first."""
import pytest

from robust_traj.service.plan_store import PlanStore


def test_lookup_by_id_and_newest_of_a_plant():
    """By id any plan held; with no id the newest of a plant, or of any plant."""
    s = PlanStore(max_points=1000, max_size=10)
    s.add("a", "crane", 10, "A")
    s.add("b", "beam", 10, "B")
    s.add("c", "crane", 10, "C")
    assert s.get("a") == "A" and s.get("b") == "B"
    assert s.get(plant="crane") == "C" and s.get(plant="beam") == "B"
    assert s.get() == "C"
    assert s.get("x") is None and s.get(plant="joint") is None


def test_bounded_by_count_oldest_first():
    """Beyond max_size plans the oldest go first."""
    s = PlanStore(max_points=10**6, max_size=3)
    for k in range(5):
        s.add(str(k), "crane", 100, k)
    assert s.ids() == ["2", "3", "4"] and s.points == 300
    assert "the planner keeps the last 3 plans / 1000000 points: 3 held (300 points), " \
           "newest 4" == s.describe()


def test_bounded_by_points_oldest_first():
    """Beyond max_points in all the oldest go first; one plan larger than the bound is
    kept alone (the newest plan is always held)."""
    s = PlanStore(max_points=1000, max_size=100)
    for k in range(4):
        s.add(str(k), "crane", 400, k)
    assert s.ids() == ["2", "3"] and s.points == 800
    s.add("big", "beam", 5000, "big")
    assert s.ids() == ["big"] and s.points == 5000
    s.add("small", "beam", 10, "small")
    assert s.ids() == ["small"] and s.points == 10


def test_bad_bounds_are_refused():
    """A store that could hold nothing is refused."""
    with pytest.raises(ValueError, match="at least 1 plan"):
        PlanStore(max_points=0)


def test_replace_keeps_the_place():
    """``replace`` swaps what a plan id holds without making it the newest; an id no
    longer held is not brought back."""
    s = PlanStore(max_points=1000, max_size=2)
    s.add("a", "crane", 10, "A")
    s.add("b", "crane", 10, "B")
    assert s.replace("a", b"A")
    assert s.ids() == ["a", "b"] and s.get("a") == b"A" and s.get(plant="crane") == "B"
    s.add("c", "crane", 10, "C")
    assert not s.replace("a", "again") and s.ids() == ["b", "c"]
