"""identify: the damped-sinusoid fit on synthetic signals of known modes, the cable length of
crane plants whose L1 is set (bags recorded offline from the real PlantSimulator), the
demo's plant (L1 + 20 %), the command as a process, and every refusal."""
import json
import math
import subprocess
import sys
from pathlib import Path

import numpy as np
import pytest
import yaml
from identify_support import record_crane

from robust_traj.apps import cli
from robust_traj.apps.identify_command import format_identify
from robust_traj.bags.identify import covering_range, identify_bag
from robust_traj.bags.sinusoids import fit_damped_sinusoids
from robust_traj.errors import InputError

ROOT = Path(__file__).resolve().parents[2]
BIN = Path(sys.executable).parent
NOMINAL_L1 = 0.47
# two modes near the crane's at L1 + 20 %, damped, as the residual of a 3 s window at 100 Hz
TRUTH = ((3.45, 0.01, 0.010, 0.3), (8.69, 0.02, 0.003, 1.0))  # omega, zeta, amplitude, phase


def synthetic(noise, seed, offset=1e-4, jitter=0.0):
    rng = np.random.default_rng(seed)
    t = np.arange(0.0, 3.0, 0.01) + jitter * rng.uniform(-1, 1, 300)
    y = offset + noise * rng.standard_normal(len(t))
    for w, z, a, ph in TRUTH:
        y += a * np.exp(-z * w * t) * np.cos(w * math.sqrt(1 - z * z) * t + ph)
    return t, y


def test_fit_recovers_known_modes_within_their_sigmas():
    """On 0.1 mm white noise over 10 mm and 3 mm modes (omega 3.45 and 8.69 rad/s, zeta
    0.01 and 0.02), irregular sampling (+-2 ms): every omega and zeta within 3 of its
    reported sigmas of the truth; over 60 noise draws the errors divided by their sigmas
    have an RMS near 1 (0.75 to 1.3: the sigmas are the scatter, neither hidden nor
    inflated), and the offset is found."""
    z = {"omega": [], "zeta": []}
    for seed in range(60):
        t, y = synthetic(1e-4, seed, jitter=0.002)
        fit = fit_damped_sinusoids(t, y, 2)
        assert fit is not None and fit.success
        for m, (w, zt, a, _) in zip(fit.modes, TRUTH):
            assert abs(m.omega - w) < 3 * m.omega_sigma + 1e-12
            assert abs(m.zeta - zt) < 3 * m.zeta_sigma + 1e-12
            assert m.amplitude == pytest.approx(a, rel=0.05)
            z["omega"].append((m.omega - w) / m.omega_sigma)
            z["zeta"].append((m.zeta - zt) / m.zeta_sigma)
        assert fit.offset == pytest.approx(1e-4, abs=5e-5)
    for key, v in z.items():
        assert 0.75 < math.sqrt(np.mean(np.square(v))) < 1.3, key


def test_fit_noise_free_is_exact():
    """Without noise the modes are recovered to 1e-9 relative (omega) and 1e-7 (zeta)."""
    t, y = synthetic(0.0, 0)
    fit = fit_damped_sinusoids(t, y, 2)
    for m, (w, zt, _, _) in zip(fit.modes, TRUTH):
        assert m.omega == pytest.approx(w, rel=1e-9)
        assert m.zeta == pytest.approx(zt, rel=1e-7)


def test_covering_range_by_hand():
    """0.564 +- 0.001 (3 sigma: 0.561 to 0.567) about 0.47: (0.567 - 0.47) / 0.47 =
    0.20638 -> 0.207; about the estimate 0.003 / 0.564 = 0.00532 -> 0.006."""
    r = covering_range(0.47, 0.564, 0.001)
    assert r["relative_about_nominal"] == 0.207
    assert r["relative_about_estimate"] == 0.006
    assert (r["low"], r["high"]) == pytest.approx((0.561, 0.567))


@pytest.mark.parametrize("factor", [0.9, 1.1, 1.2])
def test_cable_length_of_plants_whose_L1_is_set(tmp_path, factor):
    """A nominal plan executed on the crane with L1 = 0.47 x factor (PlantSimulator, the
    bag at 100 Hz): the estimate is within 1 % of the true L1 (measured: within 2e-5) and
    within 3 sigma; the range printed about the nominal holds the true L1; both modes are
    fitted in the one window, undamped (|zeta| < 1e-4)."""
    bag = record_crane(tmp_path / "bag", {"L1": factor})
    r = identify_bag(bag, "crane", "L1")
    true = NOMINAL_L1 * factor
    assert r["estimate"] == pytest.approx(true, rel=0.01)
    assert abs(r["estimate"] - true) < 3 * r["sigma"]
    assert r["range"]["relative_about_nominal"] >= abs(factor - 1)
    assert r["robust_range"] == f"L1={r['range']['relative_about_nominal']:g}"
    assert r["windows_used"] == 1 and r["modes_fitted"] == 2
    for d in r["damping"]:
        assert abs(d["zeta"]) < 1e-4
    print(f"L1 x {factor}: true {true:.6f}, estimate {r['estimate']:.6f} +- "
          f"{r['sigma']:.2g} m, {r['robust_range']}")


def demo_plant() -> dict:
    """The demo's plant: config/plant.yaml's parameters over the crane scenario's."""
    p = yaml.safe_load((ROOT / "config" / "plant.yaml").read_text())["plant"]["ros__parameters"]
    assert p["plant"] == "crane"
    return dict(zip(p["parameter_names"], p["parameter_values"]))


@pytest.fixture(scope="module")
def demo_bag(tmp_path_factory):
    """The demo's plant (L1 = 0.564, config/plant.yaml) executing a robust then a nominal
    plan, as the demo's run does (sqlite3 storage)."""
    values = demo_plant()
    assert values == {"L1": pytest.approx(0.564)}
    return record_crane(tmp_path_factory.mktemp("demo") / "bag",
                        {k: v / NOMINAL_L1 for k, v in values.items()},
                        moves=(("L1",), ()), storage="sqlite3")


def test_demo_plant_through_the_command(demo_bag):
    """``robust-traj identify BAG --scenario crane --parameter L1 --json`` as a process on
    the demo's plant: L1 within 1 % of 0.564 (measured 0.564004 +- 2e-5), both windows used
    (the robust move's 1.5 mm residual too), the range about the nominal covers +20 %, and
    the text report names the range."""
    out = subprocess.run([str(BIN / "robust-traj"), "identify", str(demo_bag), "--scenario",
                          "crane", "--parameter", "L1", "--json"], capture_output=True,
                         text=True, timeout=120)
    assert out.returncode == 0, out.stderr
    r = json.loads(out.stdout)
    assert r["estimate"] == pytest.approx(0.564, rel=0.01)
    assert abs(r["estimate"] - 0.564) < 3 * r["sigma"]
    assert r["windows_used"] == 2 and [w["plan_id"] for w in r["windows"]] == ["plan-1",
                                                                                 "plan-2"]
    assert r["range"]["relative_about_nominal"] >= 0.2
    for w in r["windows"]:
        assert len(w["modes"]) == 2 and set(w["modes"][0]) >= {
            "omega_rad_s", "omega_sigma_rad_s", "zeta", "zeta_sigma"}
    text = subprocess.run([str(BIN / "robust-traj"), "identify", str(demo_bag), "--scenario",
                           "crane", "--parameter", "L1"], capture_output=True, text=True,
                          timeout=120)
    assert text.returncode == 0 and f"--robust-range {r['robust_range']}" in text.stdout


def test_noisy_recording(tmp_path):
    """With 0.2 mm white noise on the sway (L1 + 20 %): within 1 % and within 3 sigma,
    sigma about 0.3 % (between 0.05 % and 1 %)."""
    bag = record_crane(tmp_path / "bag", {"L1": 1.2}, noise=2e-4, seed=3)
    r = identify_bag(bag, "crane", "L1")
    assert r["estimate"] == pytest.approx(0.564, rel=0.01)
    assert abs(r["estimate"] - 0.564) < 3 * r["sigma"]
    assert 5e-4 < r["relative_sigma"] < 1e-2


def test_moves_found_from_the_motion(tmp_path):
    """Without MoveSummary messages the window is found from the cart's motion: the same
    estimate within 1e-4."""
    bag = record_crane(tmp_path / "bag", {"L1": 1.2}, summary=False)
    r = identify_bag(bag, "crane", "L1")
    assert r["windows"][0]["source"] == "motion"
    assert r["estimate"] == pytest.approx(0.564, rel=1e-4)


def test_other_parameter_with_the_rest_set(tmp_path):
    """L2 identified on a plant with L2 x 0.9, L1 given by --set at the plant's value."""
    bag = record_crane(tmp_path / "bag", {"L1": 1.2, "L2": 0.9})
    r = identify_bag(bag, "crane", "L2", set_values={"L1": 0.564})
    assert r["estimate"] == pytest.approx(0.391 * 0.9, rel=0.01)


# ----------------------------------------------------------------- refusals
def test_refuses_a_residual_too_small_to_fit(tmp_path, capsys):
    """A robust plan on the nominal plant leaves micrometres: refused, exit 2, with the
    peak and what to record instead."""
    bag = record_crane(tmp_path / "bag", {}, moves=(("L1",),))
    assert cli.main(["identify", str(bag), "--scenario", "crane", "--parameter", "L1"]) == 2
    err = capsys.readouterr().err
    assert "the residual windows hold too little motion to fit" in err
    assert "mm peak" in err and "record a move of a nominal (unshaped) plan" in err
    assert "Traceback" not in err


def test_refuses_unknown_and_unidentifiable_parameters(demo_bag, capsys):
    """An unknown parameter lists the known ones; tau does not move the modes; the
    identified parameter cannot also be --set; --modes beyond the model's."""
    for argv, words in ((["--parameter", "L3"], "unknown parameter 'L3' of crane; known: L1"),
                        (["--parameter", "tau"], "does not change the model's mode"),
                        (["--parameter", "L1", "--set", "L1=0.5"], "do not --set it"),
                        (["--parameter", "L1", "--modes", "3"], "--modes: must be from 1 to 2"),
                        (["--parameter", "L1", "--min-peak", "-1"], "--min-peak: must be")):
        code = cli.main(["identify", str(demo_bag), "--scenario", "crane", *argv])
        err = capsys.readouterr().err
        assert code == 2 and words in err, (argv, err)
    with pytest.raises(InputError, match="unknown scenario|no scenario|not found"):
        identify_bag(demo_bag, "no_such_scenario", "L1")


def test_refuses_a_bag_without_residual_windows(tmp_path, capsys):
    """A bag of the plant at rest (no summary, no motion): no residual windows, exit 2;
    with --json the one-line status."""
    from identify_support import JS_T, SWAY_T, TS, _header
    from rosbags.rosbag2 import Writer
    bag = tmp_path / "rest"
    with Writer(bag, version=9) as w:
        c = w.add_connection("/sway", SWAY_T, typestore=TS)
        w.add_connection("/joint_states", JS_T, typestore=TS)
        for k in range(300):
            ns = 1_700_000_000 * 10**9 + k * 10**7
            msg = TS.types[SWAY_T](header=_header(ns), names=["physical"],
                                   values=np.array([0.0]), units=["m"], actuated_position=0.0)
            w.write(c, ns, TS.serialize_cdr(msg, SWAY_T))
    assert cli.main(["identify", str(bag), "--scenario", "crane", "--parameter", "L1",
                     "--json"]) == 2
    out, err = capsys.readouterr()
    assert "no residual windows" in err and json.loads(out)["status"] == "INVALID_REQUEST"


def damped_scenario(tmp_path) -> Path:
    """The crane scenario with the damping option (model_options: {damping: true})."""
    data = yaml.safe_load((ROOT / "config" / "scenarios" / "crane.yaml").read_text())
    data.update(name="crane_damped", model_options={"damping": True})
    path = tmp_path / "crane_damped.yaml"
    path.write_text(yaml.safe_dump(data))
    return path


@pytest.mark.parametrize("damping", [{"c1": 0.035, "c2": 0.004}, {"c1": 0.01, "c2": 0.0}])
def test_damping_of_a_damped_plant(tmp_path, damping):
    """A nominal plan executed on the damped crane (L1 + 20 %, c1 and c2 set; PlantSimulator,
    100 Hz): with the scenario's model damped, ``identify`` reports the c1, c2 whose
    linearised modes have the fitted ratios, each within 3 of its sigmas of the truth
    (measured: c1 0.0349993 +- 4.1e-5, c2 0.0040009 +- 4.9e-6; c1 0.0099995 +- 4.1e-5,
    c2 8e-7 +- 4.9e-6), and the ``--set`` that gives them, in the text report too; L1
    within 3 sigma of the truth (measured 0.564000 +- 3.1e-5: the damping's shift of the
    natural frequencies accounted for).  The undamped scenario's model reports no
    damping parameters (and, blind to that shift, L1 0.56382 +- 7.1e-4 on the first)."""
    bag = record_crane(tmp_path / "bag", {"L1": 1.2}, values=damping,
                       model_options={"damping": True})
    r = identify_bag(bag, str(damped_scenario(tmp_path)), "L1")
    d = r["damping_parameters"]
    assert set(d["values"]) == {"c1", "c2"}
    for name, true in damping.items():
        assert abs(d["values"][name] - true) < 3 * d["sigma"][name] + 1e-9, (name, d)
        assert f"--set {name}=" in d["set"]
    assert d["values"]["c1"] == pytest.approx(damping["c1"], rel=1e-3)
    assert d["mismatch"] < 1e-6
    true = NOMINAL_L1 * 1.2
    assert abs(r["estimate"] - true) < 3 * r["sigma"]
    print(f"{damping}: {d['values']} +- {d['sigma']}, L1 {r['estimate']:.6f} +- "
          f"{r['sigma']:.2g}; {d['set']}")
    text = format_identify(r)
    assert "damping of the model: c1 = " in text and d["set"] in text
    plain = identify_bag(bag, "crane", "L1")
    assert plain["damping_parameters"] is None
    print(f"undamped model: L1 {plain['estimate']:.6f} +- {plain['sigma']:.2g}")
