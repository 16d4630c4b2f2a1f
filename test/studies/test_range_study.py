"""compare CASE --range: the range plan beside the first-order robust plan, EI and ZVD,
every residual re-simulated by solve_ivp on a grid of the range (studies.range_study)."""
import json

import pytest

from robust_traj.apps.cli import main


@pytest.mark.slow
def test_compare_range_crane_tables_and_figure(tmp_path, capsys):
    tol = 1.5e-3  # between the range plan's reach and the first-order plan's 1.72 mm
    assert main(["compare", "crane", "--range", "L1=0.2", "--residual-tol", str(tol),
                 "--points", "9", "--out", str(tmp_path)]) == 0
    out = capsys.readouterr().out
    assert "| range plan |" in out and "| ZVD poly5 |" in out
    result = json.loads((tmp_path / "crane_range.json").read_text())
    rows = {r["profile"]: r for r in result["rows"]}
    assert set(rows) == {"range plan", "first-order robust (L1)", "EI poly5", "ZVD poly5"}
    assert rows["range plan"]["meets_tolerance"]
    assert rows["range plan"]["worst_residual"] >= 0.97 * tol  # active: least effort
    for other in ("first-order robust (L1)", "EI poly5", "ZVD poly5"):
        assert not rows[other]["meets_tolerance"]
        assert rows[other]["worst_residual"] > rows["range plan"]["worst_residual"]
    # cheaper than the first-order robust plan and than the shapers, here
    assert rows["range plan"]["effort"] < rows["first-order robust (L1)"]["effort"]
    assert len(rows["range plan"]["residuals"]) == 9
    png = tmp_path / "crane_range.png"
    assert png.stat().st_size > 10_000
    assert "tolerance 1.5 mm" in (tmp_path / "crane_range.md").read_text()


@pytest.mark.parametrize("argv, named", [
    (["joint", "--range", "k=0.2", "--residual-tol", "0.001"], "--range"),
    (["crane", "--range", "L1=0.2"], "--residual-tol"),
    (["crane", "--residual-tol", "0.001"], "--residual-tol"),
    (["crane", "--range", "L1", "--residual-tol", "0.001"], "--range"),
])
def test_compare_range_bad_input_exits_2(argv, named, capsys):
    assert main(["compare", *argv]) == 2
    assert capsys.readouterr().err.startswith(f"robust-traj: error: {named}")


@pytest.mark.slow
def test_sweep_range_plan_beyond_its_range(tmp_path, capsys):
    """sweep --range: the range plan (L1 +-10 %, 2 mm) through a grid of L1 on the
    evaluation plant: within the range at most the tolerance, well beyond it more."""
    assert main(["sweep", "crane", "--range", "L1=0.1", "--residual-tol", "0.002",
                 "--grid", "L1=0.329:0.517:3", "--workers",
                 "1", "--quiet", "--out", str(tmp_path)]) == 0
    out = capsys.readouterr().out
    assert "range plan (L1 +-10 %, 0.002 m)" in out and "'physical'" in out
    import numpy as np
    rows = np.loadtxt(tmp_path / "sweep_crane_grid.csv", delimiter=",", skiprows=1)
    L1, residual = rows[:, 0], rows[:, 3]
    inside = (L1 >= 0.423 - 1e-9) & (L1 <= 0.517 + 1e-9)
    assert np.all(residual[inside] <= 0.002 * 1.001)
    assert np.all(residual[~inside] > 0.002)


def test_sweep_range_bad_input_exits_2(capsys):
    assert main(["sweep", "crane", "--residual-tol", "0.001", "--grid",
                 "L1=0.4:0.5:3"]) == 2
    assert capsys.readouterr().err.startswith("robust-traj: error: --residual-tol")
