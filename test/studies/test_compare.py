"""The papers' comparisons: the crane's Table 2 shaper rows and its TPBVP rows against
them, the JSON schema of `compare`, the joint and beam tables, sweeps."""
import json

import numpy as np
import pytest

from robust_traj.apps.cli import main
from robust_traj.studies.compare import Comparison
from robust_traj.studies.paper_values import PAPER
from robust_traj.models import Beam, Crane, Joint
from robust_traj.models.scenarios import load_scenario

REQUIRED = {"profile", "metric", "v_max", "v_rms", "jerk_max", "jerk_rms", "transient_peak_mm",
            "transient_rms_mm", "residual_peak_mm", "residual_peak_perturbed_mm"}


@pytest.fixture(scope="module")
def crane(planner):
    return Comparison("crane", planner=planner, points=2).run()


def rows_by(cmp, metric):
    return {r["profile"]: r for r in cmp.rows() if r["metric"] == metric}


@pytest.mark.parametrize("label", ["NZV, harmonic", "NZV, poly5", "ZVD, harmonic",
                                   "ZVD, poly5"])
def test_crane_table2_shaper_rows_in_the_papers_measure(crane, label):
    """The shaper rows of Table 2 in the 'paper' sway measure.  Partly a calibration:
    that measure (L1 sin th1 + L2 sin th2, th2 relative, the planning model's L1 kept
    when the plant's is perturbed, residual window 3-6 s) was chosen because it is the
    reading that reproduces this table (docs/method.md, section 2); the shapers themselves
    come from the paper's stated parameters, with nothing fitted."""
    row = rows_by(crane, "paper")[label]
    peak, rms, _, perturbed = PAPER["crane"]["table_s"][label]
    assert row["transient_peak_mm"] == pytest.approx(peak, rel=0.02)
    assert row["transient_rms_mm"] == pytest.approx(rms, rel=0.02)
    assert row["residual_peak_perturbed_mm"] == pytest.approx(perturbed, rel=0.05)
    assert row["v_max"] == pytest.approx(PAPER["crane"]["table_a"][label][0], rel=0.01)


def test_crane_tpbvp_checks(crane):
    """beta=0: residual with L1 + 20 % no larger than the ZVD rows', transient peak below
    them; beta = 20, 50: transient peak below both ZVD rows and residual with L1 + 20 % at
    most half of the better NZV row's (the paper's measure)."""
    r = rows_by(crane, "paper")
    zvd = [r["ZVD, harmonic"], r["ZVD, poly5"]]
    nzv_best = min(r["NZV, harmonic"]["residual_peak_perturbed_mm"],
                   r["NZV, poly5"]["residual_peak_perturbed_mm"])
    b0 = r["TPBVP, beta=0"]
    assert b0["residual_peak_perturbed_mm"] <= min(z["residual_peak_perturbed_mm"] for z in zvd)
    assert b0["transient_peak_mm"] < min(z["transient_peak_mm"] for z in zvd)
    for label in ("TPBVP, beta=20", "TPBVP, beta=50"):
        assert r[label]["transient_peak_mm"] < min(z["transient_peak_mm"] for z in zvd)
        assert r[label]["residual_peak_perturbed_mm"] <= 0.5 * nzv_best
    for label in ("TPBVP, beta=0", "TPBVP, beta=20", "TPBVP, beta=50"):
        assert r[label]["residual_peak_mm"] < 1e-3  # nominal plant: re-simulated, ~0


def test_crane_rows_have_both_measures_labelled(crane):
    rows = crane.rows()
    assert len(rows) == 14
    assert {r["metric"] for r in rows} == {"paper", "physical"}
    phys, pap = rows_by(crane, "physical"), rows_by(crane, "paper")
    for label in pap:  # the physical sway of mass 2 is 1.6-1.75x the paper's measure
        assert 1.3 < phys[label]["transient_peak_mm"] / pap[label]["transient_peak_mm"] < 2.0
    md = crane.markdown()
    assert "| NZV, harmonic |" in md and "Transient peak" in md and "(12.798)" in md


def test_compare_json_schema(capsys):
    assert main(["compare", "joint", "--json", "--points", "3"]) == 0
    data = json.loads(capsys.readouterr().out)
    assert set(data) == {"rows"}
    rows = data["rows"]
    assert [r["profile"] for r in rows] == ["nominal", "nominal bounded", "robust",
                                            "robust bounded"]
    for r in rows:
        assert REQUIRED <= set(r)
        assert r["metric"] == "physical" and r["sway"] == "deflection"
        assert r["sway_unit"] == "rad" and r["transient_peak_mm"] is None
        assert r["residual_energy"] < 1e-12 < r["residual_energy_perturbed"]
    nom, rob = rows[0], rows[2]
    # robustness to k: a 30 % stiffer spring leaves far less (2016 paper: 3.4x)
    assert rob["residual_p2p_perturbed"] < nom["residual_p2p_perturbed"] / 3
    assert rows[1]["v_max"] == pytest.approx(2.5, abs=1e-6)


def test_compare_writes_tables_and_figures(tmp_path, capsys):
    assert main(["compare", "joint", "--out", str(tmp_path), "--points", "3"]) == 0
    names = {p.name for p in tmp_path.iterdir()}
    assert {"joint_tables.md", "joint_rows.json", "joint_residual_energy.png",
            "joint_profiles.png"} <= names
    assert "Residual energy" in (tmp_path / "joint_tables.md").read_text()


@pytest.mark.parametrize("argv,msg", [
    (["compare", "tower"], "invalid choice"),
    (["sweep", "crane", "--grid", "L9=0:1:3"], "L9"),
    (["sweep", "crane", "--grid", "L1=0.4:0.5:1"], "N must be"),
    (["sweep", "crane", "--profile", "ZV, cubic", "--monte-carlo", "3"], "unknown profile"),
    (["sweep", "crane"], "either"),
])
def test_bad_input_exits_2(argv, msg, capsys):
    try:
        code = main(argv)
    except SystemExit as exc:  # argparse
        code = exc.code
    assert code == 2
    assert msg in capsys.readouterr().err


def test_evaluation_model_and_batch_rhs():
    sc = load_scenario("beam")
    assert sc.plant().elements == 1 and sc.evaluation_plant().elements == 2
    rng = np.random.default_rng(0)
    for plant in (Crane(), Beam(2), Joint(), Joint(lag=True)):
        p = plant.parameter_vector()
        P = np.tile(p, (4, 1)) * rng.uniform(0.9, 1.1, size=(4, len(p)))
        X = rng.normal(scale=0.3, size=(plant.n_states, 4))
        got = plant.batch_rhs(P.T)(X, 0.7)
        want = np.stack([plant.rhs_numeric(X[:, k], 0.7, P[k]) for k in range(4)], axis=1)
        assert np.allclose(got, want, rtol=1e-12, atol=1e-9)


def test_sweep_grid_on_two_spawned_workers(tmp_path):
    from robust_traj.studies.sweeps import run_sweep, write_outputs
    res = run_sweep("crane", "NZV, harmonic", grid=["L1=0.376:0.564:3"], workers=2,
                    chunk=2, progress=False)
    assert res.samples[:, 0].tolist() == pytest.approx([0.376, 0.47, 0.564])
    r = res.values["residual_peak"]
    assert r[1] < 0.1 * min(r[0], r[2])  # the nominal L1 is the shaper's design point
    files = write_outputs(res, tmp_path)
    assert len(open(files[0]).read().splitlines()) == 4


def test_monte_carlo_is_seeded():
    from robust_traj.studies.sweeps import run_sweep
    a = run_sweep("joint", "nominal", montecarlo=4, seed=3, workers=1, progress=False, dt=0.01)
    b = run_sweep("joint", "nominal", montecarlo=4, seed=3, workers=1, progress=False, dt=0.01)
    assert np.array_equal(a.samples, b.samples) and a.names == ["J1", "J2", "k"]
    assert np.all(np.abs(a.samples / [1, 1, 1] - 1) <= 0.1)


@pytest.mark.slow
def test_beam_table(planner):
    """The default (consistent-forcing) beam comparison: the shaped rows' peak
    reference acceleration against Table 3 and the TPBVP rows' residual with m_p + 50 %
    at most half the NZV/harmonic row's (slow: 7-17 s; the crane's table runs by
    default). The shaped v_max depends only on the shapers' delays, i.e. on the model's
    frequencies, which rho = 3500 kg/m^3 was fitted to (calibration: see
    test_beam_frequencies_calibrated_by_rho_3500)."""
    cmp = Comparison("beam", planner=planner, points=2).run()
    r = {row["profile"]: row for row in cmp.rows()}
    assert len(r) == 7
    assert r["ZVD, poly5"]["v_max"] == pytest.approx(12.824, rel=0.01)
    assert r["NZV, harmonic"]["v_max"] == pytest.approx(3.422, rel=0.01)
    for label in ("TPBVP, beta=0", "TPBVP, beta=20", "TPBVP, beta=50"):
        assert r[label]["residual_peak_perturbed_mm"] < 0.5 * r["NZV, harmonic"][
            "residual_peak_perturbed_mm"]


def test_calibration_clamped_forcing_fitted_to_table4_transients(planner):
    """Calibration, not validation: the reduced ("clamped") forcing of case
    ``beam-paper`` was chosen because it reproduces the paper's Table 4 (a numerical
    probe found that the paper's 1.22x smaller transients come from it), on the density
    rho = 3500 fitted to the paper's frequencies; this checks that the fit still holds.
    With it, on one element, the transient sway matches Table 4: TPBVP rows within 1 %,
    shapers within 5 % (the physically consistent model gives 1.2x in every row); the
    TPBVP's actual peak accelerations match the paper's y'' max within 1 %."""
    from robust_traj.studies.paper_values import PAPER
    cmp = Comparison("beam-paper", planner=planner, points=2).run()
    rows = {row["profile"]: row for row in cmp.rows()}
    paper_s, paper_a = PAPER["beam"]["table_s"], PAPER["beam"]["table_a"]
    for label, row in rows.items():
        tol = 0.01 if label.startswith("TPBVP") else 0.05
        assert row["transient_peak_mm"] == pytest.approx(paper_s[label][0], rel=tol), label
        if label.startswith("TPBVP"):
            assert row["a_max"] == pytest.approx(paper_a[label][0], rel=0.01), label
    assert cmp.eval_plant.structure == ("beam", 1, True, "clamped")


def test_shaped_rms_over_tf_plus_tc_is_the_papers(crane):
    """The paper's RMS of the shaped references (Table 1) is the integral averaged over
    tf + Tc (a full-length convolution), not over tf: three of the four rows within 0.7 %
    or the printed rounding for v, and both poly5 rows for the jerk (NZV, harmonic is
    5.6 % off: unexplained).  The convention is inferred from these rows (the reading
    that fits them), so agreement here is a consistency check, not an independent
    validation."""
    from robust_traj.studies.paper_values import PAPER
    table = PAPER["crane"]["table_a"]
    rows = {r["profile"]: r for r in crane.rows() if r["metric"] == "paper"}
    for label in ("NZV, poly5", "ZVD, harmonic", "ZVD, poly5"):
        assert rows[label]["v_rms_conv"] == pytest.approx(table[label][1], rel=7e-3,
                                                          abs=7e-4), label
        assert rows[label]["v_rms"] > 1.05 * table[label][1]  # over tf: well above
    for label in ("NZV, poly5", "ZVD, poly5"):
        assert rows[label]["jerk_rms_conv"] == pytest.approx(table[label][3], rel=7e-3)
    assert rows["TPBVP, beta=0"]["v_rms_conv"] is None


@pytest.mark.slow
def test_calibration_smooth_time_0_28_fitted_to_crane_tpbvp_rows(planner):
    """Calibration, not validation: case crane-paper solves the TPBVP rows smooth with
    smooth_time = 0.28 s (jerk weight 0.28^2), a value fitted to these very rows of the
    paper's Tables 1-2 (the paper states no such weight; docs/reproduction.md); this
    checks that the fit still holds.  With it the rows reproduce v max, v RMS, jerk RMS,
    transient peak and RMS (paper measure) within 4 %, the residual with L1 + 20 % within
    6 % (it is 2-5 % low in every row)."""
    from robust_traj.studies.paper_values import PAPER
    cmp = Comparison("crane-paper", planner=planner, points=2).run()
    ta, ts = PAPER["crane"]["table_a"], PAPER["crane"]["table_s"]
    for r in cmp.rows():
        if r["metric"] != "paper" or not r["profile"].startswith("TPBVP"):
            continue
        a, s = ta[r["profile"]], ts[r["profile"]]
        for ours, paper in ((r["v_max"], a[0]), (r["v_rms"], a[1]), (r["jerk_rms"], a[3]),
                            (r["transient_peak_mm"], s[0]), (r["transient_rms_mm"], s[1])):
            assert ours == pytest.approx(paper, rel=0.04), (r["profile"], ours, paper)
        assert r["residual_peak_perturbed_mm"] == pytest.approx(s[3], rel=0.06)
