"""What the planning service refuses before solving (robust_traj.service.limits): too many
trajectory points, and range plans it could not verify or whose range leaves the model."""
from __future__ import annotations

import pytest

from robust_traj.errors import InputError
from robust_traj.models.scenarios import builtin_names, load_scenario
from robust_traj.service.limits import (MAX_POINTS, MODE_SHIFT_MAX, RANGE_TOLERANCE_FLOOR,
                                        points_of)
from robust_traj.service.request import MotionRequest, resolve_request

SCENARIOS = {n: load_scenario(n) for n in builtin_names()}


def _resolve(**fields):
    return resolve_request(MotionRequest(**fields), SCENARIOS)


def test_points_of_counts_what_sampling_makes():
    """``points_of`` is the count ``planning.result.sample_times`` gives."""
    from robust_traj.planning.result import sample_times
    for duration, dt in ((3.0, 1e-4), (2.5, 0.01), (1.0, 0.3), (0.7, 0.35)):
        assert points_of(duration, dt) == len(sample_times(duration, dt))


def test_more_points_than_max_points_is_refused_naming_both():
    """A 3 s crane move every 0.1 ms is 30001 points: refused above the default
    max_points, with the count and the limit; accepted under a raised limit and at the
    limit itself."""
    with pytest.raises(InputError) as err:
        _resolve(plant="crane", duration=3.0, sample_period=1e-4)
    assert err.value.field == "sample_period"
    assert f"0.0001 s gives 30001 points, above max_points {MAX_POINTS}" in str(err.value)
    r = resolve_request(MotionRequest(plant="crane", duration=3.0, sample_period=1e-4),
                        SCENARIOS, max_points=30001)
    assert points_of(r.duration, r.sample_period) == 30001
    with pytest.raises(InputError, match="above max_points 30000"):
        resolve_request(MotionRequest(plant="crane", duration=3.0, sample_period=1e-4),
                        SCENARIOS, max_points=30000)


def test_a_million_points_is_refused_at_once():
    """The 1e6-point request that used to be planned for 127 s is refused."""
    with pytest.raises(InputError, match="gives 1000001 points, above max_points"):
        _resolve(plant="crane", duration=100.0, sample_period=1e-4)


def test_a_shortest_request_is_not_counted_before_its_duration_is_found():
    """With ``shortest`` the duration is searched: the request is not refused for the
    placeholder duration (the service checks the duration found)."""
    r = resolve_request(MotionRequest(plant="crane", shortest=True, max_input=2.0,
                                      sample_period=1e-3), SCENARIOS, max_points=10)
    assert r.shortest


README_RANGES = [("crane", "L1", 0.2, 1e-3), ("beam", "m_p", 0.5, 2e-3),
                 ("beam", "m_p", 0.5, 1e-3)]


@pytest.mark.parametrize("plant, name, width, tol", README_RANGES)
def test_the_readme_range_plans_are_accepted(plant, name, width, tol):
    """The range plans of README "Robust over a range" pass the checks."""
    r = _resolve(plant=plant, range_parameters=[name], range_half_widths=[width],
                 residual_tolerance=tol)
    assert r.ranges == {name: width}


def test_a_tolerance_below_what_can_be_verified_is_refused():
    """L1 +-20 % within 1e-12 m: below RANGE_TOLERANCE_FLOOR of the 0.3 m move, refused
    with the floor stated."""
    with pytest.raises(InputError) as err:
        _resolve(plant="crane", range_parameters=["L1"], range_half_widths=[0.2],
                 residual_tolerance=1e-12)
    assert err.value.field == "residual_tolerance"
    assert f"below {RANGE_TOLERANCE_FLOOR:g} of the 0.3 move (3e-07 m)" in str(err.value)


@pytest.mark.parametrize("plant, name, width, words", [
    ("crane", "L1", 0.99, "mode 2's linearised frequency is 7.29 times nominal"),
    ("beam", "E", 0.9, "mode 1's linearised frequency is 0.316 times nominal")])
def test_a_range_that_moves_a_mode_too_far_is_refused(plant, name, width, words):
    """L1 +-99 % (the crane's second mode 7.3 times nominal at L1 x 0.01; it ran for
    304 s) and E +-90 % are refused, naming the corner, the mode and the limit."""
    with pytest.raises(InputError) as err:
        _resolve(plant=plant, range_parameters=[name], range_half_widths=[width],
                 residual_tolerance=1e-3)
    assert err.value.field == "range_half_widths"
    assert words in str(err.value) and f"1 +- {MODE_SHIFT_MAX:g}" in str(err.value)


def test_a_range_plan_whose_bound_forbids_the_move_is_refused():
    """With max_input below 4 D / T^2 (0.3 m in 3 s: 0.1333 m/s^2) no move exists at all:
    refused before the ensemble solve, naming the least bound; at 0.5 m/s^2 accepted."""
    fields = dict(plant="crane", range_parameters=["L1"], range_half_widths=[0.2],
                  residual_tolerance=1e-3)
    with pytest.raises(InputError) as err:
        _resolve(max_input=0.1, **fields)
    assert err.value.field == "max_input"
    assert "cannot move 0.3 m in 3 s at all" in str(err.value)
    assert "4 D / T^2 = 0.1333 m/s^2" in str(err.value)
    assert _resolve(max_input=0.5, **fields).u_max == 0.5


def test_a_shortest_move_is_counted_at_the_duration_found(planner):
    """``shortest``: the searched duration every sample_period is checked against
    max_points once found: refused with that duration named, no samples."""
    from robust_traj.service.motion import plan_motion
    req = MotionRequest(plant="crane", shortest=True, max_input=2.0, sample_period=1e-2)
    out = plan_motion(planner, req, SCENARIOS, max_points=50)
    assert not out.success and out.samples is None
    assert out.message.startswith("bad request: sample_period: 0.01 s gives "), out.message
    assert "points, above max_points 50 (the shortest move found, " in out.message
    ok = plan_motion(planner, req, SCENARIOS, max_points=1000)
    assert ok.success, ok.message
    assert len(ok.samples.t) <= 1000 and "shortest" in ok.message
