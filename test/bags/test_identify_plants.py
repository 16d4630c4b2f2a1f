"""identify on the beam, the elastic joint and the hoist: bags recorded offline from the
real PlantSimulator on plants whose parameter is set (``identify_support.record_plant``),
the estimate within 1 % and within 3 sigma of the truth; their damping (Rayleigh c_M, c_K;
the joint's c; the hoist's c1, c2) from damped plants; the joint's hardening spring
(the Duffing shift of its frequency, against a simulated free vibration); the hoist's
windows at a cable length of their own (``--position``) and the refusals."""
import math

import numpy as np
import pytest
import yaml
from identify_support import record_plant

from robust_traj.apps import cli
from robust_traj.apps.identify_command import format_identify
from robust_traj.bags.identify import identify_bag
from robust_traj.bags.sinusoids import fit_damped_sinusoids
from robust_traj.errors import InputError
from robust_traj.models import Joint
from robust_traj.models.scenarios import SCENARIO_DIR, load_scenario
from robust_traj.simulation.simulate import simulate


def scenario_file(tmp_path, name, **changes) -> str:
    """The built-in scenario ``name`` with ``changes`` (dicts merged one level down)."""
    data = yaml.safe_load((SCENARIO_DIR / f"{name}.yaml").read_text())
    for k, v in changes.items():
        data[k] = {**data[k], **v} if isinstance(v, dict) and isinstance(data.get(k),
                                                                         dict) else v
    data["name"] = f"{name}_test"
    path = tmp_path / f"{name}_test.yaml"
    path.write_text(yaml.safe_dump(data))
    return str(path)


@pytest.mark.parametrize("scenario,parameter,factor", [
    ("joint", "k", 1.3), ("joint", "k", 0.8), ("beam", "m_p", 1.5), ("beam", "L", 0.95),
    ("beam", "E", 1.1), ("hoist", "L2", 1.2), ("hoist", "L2", 0.8)])
def test_parameter_of_plants_whose_parameter_is_set(tmp_path, scenario, parameter, factor):
    """A nominal plan of the scenario executed on its plant with ``parameter`` x factor:
    within 1 % of the truth and within 3 sigma (measured: k 1.300003 +- 5.2e-5; m_p
    0.0150000 +- 1.5e-6 kg; L 0.869250 +- 6.5e-6 m; L2 0.469213 +- 2.7e-5 m; every
    window used, all the model's modes fitted)."""
    bag = record_plant(tmp_path / "bag", scenario, {parameter: factor})
    r = identify_bag(bag, scenario, parameter)
    true = load_scenario(scenario).parameters[parameter] * factor
    print(f"{scenario} {parameter} x {factor}: true {true:.6g}, estimate "
          f"{r['estimate']:.6g} +- {r['sigma']:.2g}")
    assert r["estimate"] == pytest.approx(true, rel=0.01)
    assert abs(r["estimate"] - true) < 3 * r["sigma"]
    assert r["windows_used"] == 1 and r["modes_fitted"] == {"joint": 1}.get(scenario, 2)
    assert r["range"]["relative_about_nominal"] >= abs(factor - 1)


def test_joint_frequency_shift_is_duffings():
    """The joint's free vibration from a deflection of A = 0.05, 0.1 and 0.2 rad (u = 0):
    the fitted frequency over the linearised sqrt(k / J) is 1 + 3/8 A^2 (``Joint.
    frequency_shift``) to 2 % of the shift at 0.05 and 0.1 rad, 5 % at 0.2 (the next
    order, A^4); on a bag of k x 1.3 the shift (1e-3, measured) is what brings the
    estimate within 3 sigma (1.30279 without it, 54 sigma off)."""
    j = Joint(lag=False)
    p = j.parameter_vector()
    w0 = math.sqrt(2.0)  # k = 1, J = 1/2
    for A, tol in ((0.05, 0.02), (0.1, 0.02), (0.2, 0.05)):
        sim = simulate(j, p, lambda t: 0.0, 0.0, t_end=20.0,
                       x0=np.array([-A / 2, A / 2, 0.0, 0.0]), dt=0.01)
        d = sim.x[:, 1] - sim.x[:, 0]
        fit = fit_damped_sinusoids(sim.t, d, 1, offset=False)
        # a Duffing oscillator's fundamental has amplitude A (1 - A^2/32 ...)
        shift = j.frequency_shift("deflection", fit.modes[0].amplitude, p)
        assert fit.modes[0].omega / w0 - 1 == pytest.approx(shift, rel=tol), A
        assert shift == pytest.approx(0.375 * A**2, rel=0.01)


@pytest.mark.parametrize("scenario,parameter,options,damping", [
    ("joint", "k", {"lag": False, "damping": True}, {"c": 0.0283}),
    ("beam", "m_p", {"elements": 1, "damping": True}, {"c_M": 0.2857, "c_K": 0.001075}),
    pytest.param("hoist", "L2", {"damping": True}, {"c1": 0.03, "c2": 0.01},
                 marks=pytest.mark.slow)])
def test_damping_of_damped_plants(tmp_path, scenario, parameter, options, damping):
    """The damped plant (the joint's zeta 2 %; the beam's 2 % and 5 %; the hoist's c1 =
    0.03, c2 = 0.01) with ``parameter`` x 1.3 and a damped scenario model: the damping
    values within 3 sigma and 1 % of the truth (measured: c 0.028242 +- 3.2e-5; c_M
    0.285700 +- 3.8e-4, c_K 1.07500e-3 +- 4.7e-7; c1 0.029995 +- 4.7e-5, c2 0.0100002 +-
    9.7e-6), the ``--set`` naming them, the parameter within 1 % and 3 sigma."""
    path = scenario_file(tmp_path, scenario, model_options=options)
    bag = record_plant(tmp_path / "bag", path, {parameter: 1.3}, values=damping,
                       model_options=options)
    r = identify_bag(bag, path, parameter)
    d = r["damping_parameters"]
    print(f"{scenario}: {d['values']} +- {d['sigma']}; {parameter} {r['estimate']:.6g} +- "
          f"{r['sigma']:.2g}")
    assert set(d["values"]) == set(damping) and d["mismatch"] < 1e-6
    for name, true in damping.items():
        assert abs(d["values"][name] - true) < 3 * d["sigma"][name], (name, d)
        assert d["values"][name] == pytest.approx(true, rel=0.01)
        assert f"--set {name}=" in d["set"]
    true = load_scenario(scenario).parameters[parameter] * 1.3
    assert r["estimate"] == pytest.approx(true, rel=0.01)
    assert abs(r["estimate"] - true) < 3 * r["sigma"]
    assert d["set"] in format_identify(r)


@pytest.fixture(scope="module")
def hoist_at_07(tmp_path_factory):
    """The hoist scenario's move ending at 0.7 m of cable (not the 0.47 m of its home),
    executed on a hoist with L2 x 1.2."""
    tmp = tmp_path_factory.mktemp("hoist07")
    path = scenario_file(tmp, "hoist", move={"goal": [0.3, 0.7]})
    return path, record_plant(tmp / "bag", path, {"L2": 1.2})


def test_hoist_windows_at_their_cable_length(hoist_at_07, capsys):
    """The modes are linearised at the scenario's goal (0.7 m): L2 within 1 % and 3 sigma
    (measured 0.469205 +- 2.6e-5); ``--position 0.3 0.7`` the same; at the wrong length
    (0.47 m) the estimate is far off (0.699); the text report names the position."""
    path, bag = hoist_at_07
    r = identify_bag(bag, path, "L2")
    assert r["position"] == [0.3, 0.7]
    assert r["estimate"] == pytest.approx(0.391 * 1.2, rel=0.01)
    assert abs(r["estimate"] - 0.391 * 1.2) < 3 * r["sigma"]
    assert identify_bag(bag, path, "L2", position=(0.3, 0.7))["estimate"] == r["estimate"]
    wrong = identify_bag(bag, path, "L2", position=(0.3, 0.47))
    assert abs(wrong["estimate"] / (0.391 * 1.2) - 1) > 0.2
    assert cli.main(["identify", str(bag), "--scenario", path, "--parameter", "L2",
                     "--position", "0.3", "0.7"]) == 0
    assert "modes linearised at rest at [0.3, 0.7]" in capsys.readouterr().out


def test_position_refusals(hoist_at_07, tmp_path, capsys):
    """``--position`` of the wrong length, or given to a plant whose modes do not depend on
    it (the beam): refused by name, exit 2."""
    path, bag = hoist_at_07
    with pytest.raises(InputError, match="--position: one number per joint"):
        identify_bag(bag, path, "L2", position=(0.7,))
    beam_bag = record_plant(tmp_path / "beam", "beam", {"m_p": 1.5})
    assert cli.main(["identify", str(beam_bag), "--scenario", "beam", "--parameter", "m_p",
                     "--position", "0.4"]) == 2
    assert "modes do not depend on its position" in capsys.readouterr().err
