"""``compare crane --tradeoff``: the bands (frequency, L1 and g realisations), the
closed-form linearised residual against re-simulation, the JSON's shape on a small case,
the shortest-move search's checks, and the command's bad input (exit 2, flag named)."""
import json
import math

import numpy as np
import pytest

from robust_traj.apps.cli import main
from robust_traj.models.modes import linearised_modes
from robust_traj.models.scenarios import load_scenario
from robust_traj.shaping.linear_residual import LinearResidual
from robust_traj.shaping.profiles import ShapedProfile
from robust_traj.shaping.shapers import design
from robust_traj.studies.range_study import residuals_over
from robust_traj.studies.tradeoff_study import band_plants, tradeoff
from robust_traj.verified.range_bound import linear_systems


@pytest.fixture(scope="module")
def crane():
    sc = load_scenario("crane")
    return sc, sc.plant()


def test_bands_in_frequency_and_their_l1_and_g(crane):
    sc, plant = crane
    p0 = plant.parameter_vector(sc.parameters)
    info = band_plants(plant, sc, 0.2, 5)
    w0 = info["omega0"]
    assert w0 == pytest.approx(3.640, abs=1e-3)
    assert info["via"] == "L1" and info["omegas"][0] == pytest.approx(0.8 * w0)
    i = plant.parameter_names.index("L1")
    for w, f in zip(info["omegas"], info["factors"]):  # each L1 has the wanted omega1
        p = p0.copy()
        p[i] *= f
        assert linearised_modes(plant, p)[0][0] == pytest.approx(w, rel=1e-9)
    lo, hi = info["L1_range"]
    assert lo < 0.47 < hi
    assert info["centre"] * (1 - info["half_width"]) == pytest.approx(lo)
    assert info["centre"] * (1 + info["half_width"]) == pytest.approx(hi)
    # +50 %: out of L1's reach (omega1 -> 1.367 omega0 as L1 -> 0): realised by g
    info = band_plants(plant, sc, 0.5, 3)
    assert info["L1_range"][0] is None and info["L1_range"][1] > 1.5
    assert info["via"] == "g" and np.allclose(info["factors"], [0.25, 1.0, 2.25])
    g = plant.parameter_names.index("g")
    p = p0.copy()
    p[g] *= 2.25
    modes, modes0 = linearised_modes(plant, p), linearised_modes(plant, p0)
    assert np.allclose([m[0] for m in modes], [1.5 * m[0] for m in modes0], rtol=1e-9)


def test_linear_residual_against_resimulation(crane):
    """The closed form predicts the nonlinear re-simulated residual of an EI2-shaped
    bang-bang on L1 x 0.8, 1, 1.25 to 0.05 % (the unshaped one's to 1.5 %:
    ``test_shortest_shaped_moves_are_checked``)."""
    sc, plant = crane
    p0 = plant.parameter_vector(sc.parameters)
    modes = linearised_modes(plant, p0)
    fac = np.array([0.8, 1.0, 1.25])
    P = np.tile(p0, (3, 1))
    P[:, 0] *= fac
    lr = LinearResidual(linear_systems(plant, P, sc.start, "physical"),
                        [plant.position_index, plant.velocity_index], 0.3, 3.0, 5e-4)
    A, T = design("EI2", modes[:1], 1e-3)
    ref = ShapedProfile("bangbang", 0.3, round(1.55 + T[-1], 3), A, T, sample_period=1e-3)
    res, _ = residuals_over(plant, sc, ("L1",), fac[:, None], ref, ref.duration,
                            ref.breakpoints)
    pred = lr.peaks(A, T, [1.55])[0]
    assert np.all(res > 1e-4) and np.allclose(pred, res, rtol=5e-4)


def test_json_shape_without_strategies():
    """The rows' form, fast: no strategy searched, the bands and the limit only."""
    r = tradeoff(0.5, bands=(0.1, 0.5), strategies=(), points=3, unshaped=False)
    assert r["residual_limit"] == pytest.approx(0.05 * r["unshaped_residual"])
    assert r["unshaped_duration_s"] == pytest.approx(2 * math.sqrt(0.3 / 0.5), abs=1e-3)
    assert [row["band"] for row in r["rows"]] == [0.1, 0.5]
    for row in r["rows"]:
        assert set(row) >= {"band", "L1_range", "durations_s", "residual_limit",
                            "omega_range", "realised_by"}
        assert row["durations_s"] == {} and row["residual_limit"] == r["residual_limit"]
    assert r["rows"][0]["realised_by"] == "L1" and r["rows"][1]["realised_by"] == "g"
    assert r["rows"][1]["L1_range"][0] is None
    json.dumps(r["rows"][0]["L1_range"])


@pytest.mark.slow
def test_shortest_shaped_moves_are_checked():
    """ZV and EI2 over +-20 % (11 plants): each duration re-simulated within the limit,
    the move 1 ms shorter over it; EI2's base is a shortest bang-bang or longer."""
    r = tradeoff(0.5, bands=(0.2,), strategies=("zv", "ei2"), points=11)
    row = r["rows"][0]
    lim = row["residual_limit"]
    for key in ("zv", "ei2", "unshaped"):
        c = row["checks"][key]
        assert c["duration_s"] is not None
        assert c["worst"] <= lim < c["shorter_worst"]
        assert max(c["residuals"]) == c["worst"] and len(c["residuals"]) == 11
        assert c["base_s"] >= r["unshaped_duration_s"] - 1e-12
        assert c["duration_s"] == pytest.approx(c["base_s"] + c["delay_s"], abs=1e-9)
        assert c["predicted"] == pytest.approx(c["worst"], rel=1.5e-2)  # linear vs nonlinear
    assert row["durations_s"]["zv"] < row["unshaped_s"]


@pytest.mark.slow
def test_range_column():
    r = tradeoff(0.5, bands=(0.1,), strategies=("range",), points=11, unshaped=False)
    c = r["rows"][0]["checks"]["range"]
    assert c["duration_s"] is not None and c["worst"] <= r["residual_limit"] * 1.001


@pytest.mark.parametrize("argv,named", [
    (["compare", "crane", "--tradeoff"], "--u-max"),
    (["compare", "crane", "--tradeoff", "--u-max", "0.5", "0.3"], "--u-max"),
    (["compare", "crane", "--tradeoff", "--u-max", "-1"], "--u-max"),
    (["compare", "beam", "--tradeoff", "--u-max", "0.5"], "--tradeoff"),
    (["compare", "hoist", "--tradeoff"], "--tradeoff"),
    (["compare", "crane", "--tradeoff", "--u-max", "0.5", "--shortest", "0.5"], "--shortest"),
    (["compare", "crane", "--tradeoff", "--u-max", "0.5", "--points", "2"], "--points"),
    (["compare", "crane", "--u-max", "0.5"], "--u-max"),
])
def test_bad_input_exits_2(argv, named, capsys):
    assert main(argv) == 2
    assert named in capsys.readouterr().err
