"""The hoist's comparison (`compare hoist`): the shapers' mode and its time-varying form,
the sanity of a ZVD at a constant length, every row re-simulated through solve_ivp, the
robust plan against the shapers with L2 -+20 %, the command's flags and files."""
import json
import math

import numpy as np
import pytest

from robust_traj.apps.cli import main
from robust_traj.measures.sway import sway_figures
from robust_traj.models.modes import linearised_modes
from robust_traj.shaping.profiles import ShapedProfile
from robust_traj.shaping.shapers import zvd
from robust_traj.simulation.simulate import simulate, simulate_batch, simulate_compiled
from robust_traj.studies.hoist_study import (STRATEGIES, WINDOW, HoistComparison, PlanMove,
                                             TwoDriveMove, double_pendulum_period)


@pytest.fixture(scope="module")
def hoist():
    return HoistComparison()


@pytest.mark.parametrize("length", [0.47, 0.635, 0.8])
def test_the_period_is_the_linearised_first_mode(hoist, length):
    """double_pendulum_period at L1 = l is 2 pi / the model's first linearised mode at
    rest at l, to 1e-12 relative (1.726 s at 0.47 m, 2.051 s at 0.8 m); its derivatives
    in L1 match central differences (h = 1e-5 m) to 1e-8 and 1e-5 s/m^k."""
    p = hoist.setup.params
    T, dT, ddT = double_pendulum_period(length, p["L2"], p["m1"], p["m2"], p["g"])
    w = linearised_modes(hoist.plant, hoist.P[0], position=(0.0, length))[0][0]
    assert T == pytest.approx(2 * math.pi / w, rel=1e-12)
    h = 1e-5
    Tp, Tm = (double_pendulum_period(length + s * h, p["L2"], p["m1"], p["m2"], p["g"])[0]
              for s in (1, -1))
    assert dT == pytest.approx((Tp - Tm) / (2 * h), abs=1e-8)
    assert ddT == pytest.approx((Tp - 2 * T + Tm) / h**2, abs=1e-5)


def _residual(plant, p, move, start):
    sim = simulate_compiled(plant, p, move, move.duration, t_end=move.duration + WINDOW,
                            x0=plant.rest_state(start, p), breakpoints=move.breakpoints)
    s = plant.sway_numeric(sim.x.T, "physical", p)
    return sway_figures(sim.t, s, move.duration, WINDOW)


def test_a_zvd_at_a_constant_length_leaves_almost_no_residual(hoist):
    """Travel 0.3 m in 3 s at a constant 0.47 m of cable: the poly5 alone leaves 9.75 mm
    of residual sway; shaped by the ZVD of the closed-form first mode 0.060 mm (the
    second mode, 9.0 rad/s, and the nonlinearity), below 1 % of it.  Hoisting alone from
    rest (0.8 -> 0.47 m in 2.5 s) sways nothing."""
    plant, p = hoist.plant, hoist.P[0]
    T = double_pendulum_period(0.47, *(hoist.setup.params[k] for k in ("L2", "m1", "m2",
                                                                          "g")))[0]
    still = ShapedProfile("poly5", 0.0, 3.0)
    plain = _residual(plant, p, TwoDriveMove(ShapedProfile("poly5", 0.3, 3.0), still),
                      (0.0, 0.47)).residual_peak
    A, times = zvd(2 * math.pi / T)
    shaped = _residual(plant, p, TwoDriveMove(ShapedProfile("poly5", 0.3, 3.0, A, times),
                                              still), (0.0, 0.47)).residual_peak
    assert plain == pytest.approx(9.75e-3, rel=0.01)
    assert shaped < 1e-4 and shaped < 0.01 * plain
    lift = TwoDriveMove(ShapedProfile("poly5", 0.0, 2.5), ShapedProfile("poly5", -0.33, 2.5))
    fig = _residual(plant, p, lift, (0.0, 0.8))
    assert fig.transient_peak == 0.0 and fig.residual_peak == 0.0


@pytest.fixture(scope="module")
def compared(planner):
    return HoistComparison(planner=planner).run()


@pytest.mark.slow
def test_every_row_matches_solve_ivp(compared):
    """Each row's residual and transient peaks (the compiled DOP853 path) are what
    solve_ivp (DOP853, rtol 1e-10) gives: the nominal plant through ``simulate`` (the
    scalar right-hand side), the perturbed ones through ``simulate_batch`` (the
    vectorised one), to 1e-6 relative or 1e-9 m (the robust plans' nominal residual is
    5e-11 m, integration noise)."""
    cmp = compared
    plant = cmp.plant
    rows = {r["strategy"]: r for r in cmp.rows()}
    assert list(rows) == list(STRATEGIES)
    x0 = plant.rest_state(cmp.setup.start, cmp.P[0])
    close = lambda a, b: abs(a - b) <= max(1e-6 * abs(b), 1e-9)
    for st in cmp.strategies:
        move, row = st.move, rows[st.key]
        bps = () if isinstance(move, PlanMove) else move.breakpoints
        sim = simulate(plant, cmp.P[0], move, move.duration, t_end=move.duration + WINDOW,
                       x0=x0, breakpoints=bps)
        fig = sway_figures(sim.t, plant.sway_numeric(sim.x.T, "physical", cmp.P[0]),
                           move.duration, WINDOW)
        assert close(fig.residual_peak, row["residual_peak_mm"] * 1e-3), st.key
        assert close(fig.transient_peak, row["transient_peak_mm"] * 1e-3), st.key

        def outputs(X):
            return plant.sway_numeric(X.transpose(1, 0, 2), "physical",
                                      cmp.P[1:].T[:, :, None])[:, None, :]
        t, Y = simulate_batch(plant, cmp.P[1:], move, move.duration,
                              t_end=move.duration + WINDOW, x0=x0, breakpoints=bps,
                              outputs=outputs)
        for (label, _), s in zip(cmp.sets[1:], Y[:, 0]):
            res = sway_figures(t, s, move.duration, WINDOW).residual_peak
            assert close(res, row["residual_peak_perturbed_mm"][label] * 1e-3), (st.key, label)


@pytest.mark.slow
def test_the_robust_plan_against_the_shapers(compared):
    """Under 0.5 / 0.3 m/s^2 every move keeps its bounds.  The robust plan in (b)'s
    3.18 s leaves below 1e-6 mm nominally and 0.76 / 0.65 mm at L2 x0.8 / x1.2, below
    every shaper strategy's there: (a) hoisting first, 5.49 s, 1.38 / 2.95 mm; (b) the
    mean-length ZVD 13.9 / 12.9 mm; (c) the instantaneous-length ZVD, 3.10 s, 14.9 /
    21.9 mm, worse than (b) nominally too (17.8 against 13.0 mm).  Its worst over every
    perturbation (1.61 mm, dL -0.094 m) is below each shaper's worst.  The shortest
    robust plan (2.732 s, at the bounds) is not below (a) at L2 x0.8 (2.27 mm against
    1.38 mm)."""
    rows = {r["strategy"]: r for r in compared.rows()}
    for r in rows.values():
        assert r["v_cart_max"] <= 0.5 * (1 + 1e-6) and r["v_hoist_max"] <= 0.3 * (1 + 1e-6)
    robust = rows["robust"]
    assert robust["total_time_s"] == pytest.approx(rows["b"]["total_time_s"])
    assert robust["residual_peak_mm"] < 1e-6
    for key in ("a", "b", "c"):
        for lab in ("L2 x0.8", "L2 x1.2"):
            assert (robust["residual_peak_perturbed_mm"][lab]
                    < rows[key]["residual_peak_perturbed_mm"][lab]), (key, lab)
        assert robust["worst_residual_mm"] < rows[key]["worst_residual_mm"]
    assert robust["residual_peak_perturbed_mm"]["L2 x1.2"] == pytest.approx(0.652, abs=0.01)
    assert rows["a"]["total_time_s"] == pytest.approx(5.49)
    assert rows["c"]["residual_peak_mm"] > rows["b"]["residual_peak_mm"]
    shortest = rows["robust-shortest"]
    assert shortest["total_time_s"] < robust["total_time_s"]
    assert shortest["residual_peak_perturbed_mm"]["L2 x0.8"] > \
        rows["a"]["residual_peak_perturbed_mm"]["L2 x0.8"]


@pytest.mark.parametrize("argv, flag", [
    (["compare", "hoist", "--points", "3"], "--points"),
    (["compare", "hoist", "--shortest", "0.5"], "--shortest"),
    (["compare", "hoist", "--range", "L2=0.2"], "--range"),
    (["compare", "hoist", "--u-max", "1", "2", "3"], "--u-max"),
    (["compare", "crane", "--u-max", "0.5"], "--u-max"),
])
def test_flags_that_do_not_apply_are_refused(capsys, argv, flag):
    """compare hoist refuses the other cases' flags, and the other cases --u-max, by
    name with exit 2, before any work."""
    assert main(argv + ["--json"]) == 2
    out = json.loads(capsys.readouterr().out)
    assert out["field"] == flag and out["status"] == "INVALID_REQUEST"


@pytest.mark.slow
def test_the_command_writes_the_table_rows_and_figure(tmp_path, capsys):
    """compare hoist --out DIR --json writes hoist_comparison.md (both tables),
    hoist_comparison.json (the five rows printed) and a PNG; --u-max 0.4 changes the
    bounds every row keeps."""
    assert main(["compare", "hoist", "--u-max", "0.4", "0.25", "--out", str(tmp_path),
                 "--json"]) == 0
    printed = json.loads(capsys.readouterr().out)
    written = json.loads((tmp_path / "hoist_comparison.json").read_text())
    assert printed == written and [r["strategy"] for r in written["rows"]] == list(STRATEGIES)
    for r in written["rows"]:
        assert r["u_max"] == [0.4, 0.25] and r["v_cart_max"] <= 0.4 * (1 + 1e-6)
        assert np.isfinite(r["worst_residual_mm"])
    text = (tmp_path / "hoist_comparison.md").read_text()
    assert "| strategy | total time [s]" in text and "dL +0.094 m" in text
    assert (tmp_path / "hoist_comparison.png").read_bytes()[:8] == b"\x89PNG\r\n\x1a\n"
