"""The shaped baselines on the damped crane (``Crane(damping=True)``): the shapers are
designed for the damped linearised modes (``models.modes.linearised_modes``: zeta from
the eigenvalues), and the damped ones leave less residual sway on the damped plant than
the undamped ones.  Residuals re-simulated through the nonlinear model (solve_ivp,
rtol 1e-10)."""
import numpy as np
import pytest

from robust_traj.models import Crane
from robust_traj.models.modes import linearised_modes
from robust_traj.shaping.shaped_plan import shaped_plan
from robust_traj.shaping.shapers import design
from robust_traj.simulation.simulate import simulate

DAMPED = {"c1": 0.035, "c2": 0.004}  # N m s/rad: zeta 0.0200 and 0.0702
WINDOW = 3.0


def residual(plant, pvals, ref, duration):
    sim = simulate(plant, pvals, ref, duration, t_end=duration + WINDOW, dt=1e-3,
                   breakpoints=ref.breakpoints)
    s = plant.sway_numeric(sim.x.T, "physical", pvals)
    return float(np.max(np.abs(s[sim.t >= duration - 1e-12])))


def test_shaped_plan_uses_the_damped_modes():
    """The damped crane's shaped plan is the damped ZVD of its two modes (zeta 0.0200 and
    0.0702): the impulse amplitudes and times of ``design('ZVD', damped modes)``."""
    c = Crane(damping=True)
    modes = linearised_modes(c, c.parameter_vector(DAMPED))
    assert [z for _, z in modes] == pytest.approx([0.0200, 0.0702], abs=5e-4)
    sp = shaped_plan(c, DAMPED, 0.0, 0.3, 3.0, ("ZVD", "poly5"))
    A, T = design("ZVD", modes, 0.001)
    assert np.allclose(sp.reference.A, A) and np.allclose(sp.reference.T, T)


@pytest.mark.parametrize("shaper,period,factor", [("ZV", 1e-3, 30), ("ZVD", 1e-3, 1.5),
                                                   ("ZVD", 1e-4, 20)])
def test_damped_shaper_leaves_less_on_the_damped_plant(shaper, period, factor):
    """0.3 m in 3 s on the crane with c1 = 0.035, c2 = 0.004: the shaper of the damped
    modes leaves less residual on the damped plant than that of the undamped modes, by
    ``factor`` at least.  Measured, impulse times on 1 ms: ZV 0.055 mm against 3.36 mm;
    ZVD 0.165 mm against 0.263 mm (ZVD is robust to the damping ratio, and with its 2.4 s
    delay the 0.57 s profile it shapes leaves a large residual of which the times'
    rounding to 1 ms leaves 6e-4); on 0.1 ms, ZVD 0.0074 mm against 0.269 mm."""
    c = Crane(damping=True)
    p = c.parameter_vector(DAMPED)
    damped = shaped_plan(c, DAMPED, 0.0, 0.3, 3.0, (shaper, "poly5"), impulse_period=period)
    undamped = shaped_plan(Crane(), {}, 0.0, 0.3, 3.0, (shaper, "poly5"),
                           impulse_period=period)
    r_d = residual(c, p, damped.reference, 3.0)
    r_u = residual(c, p, undamped.reference, 3.0)
    print(f"{shaper} on {period:g} s: damped {r_d * 1e3:.3g} mm, undamped {r_u * 1e3:.3g} mm")
    assert r_d * factor < r_u


def test_damped_beam_zv_leaves_less_on_the_damped_beam():
    """The beam (Rayleigh c_M = 0.2857 1/s, c_K = 1.075 ms: zeta 2 % and 5 %), 0.4 m in
    1 s, ZV on 1 ms: the damped modes' shaper leaves 0.20 mm of tip residual on the damped
    plant, the undamped modes' 7.9 mm (measured).  (ZVD, insensitive to zeta, leaves
    about 0.5 mm with either: the 14 Hz mode its short shaped profile excites.)"""
    from robust_traj.models import Beam
    damping = {"c_M": 0.2857, "c_K": 0.001075}
    b = Beam(damping=True)
    p = b.parameter_vector(damping)
    out = {}
    for name, plant, values in (("damped", b, damping), ("undamped", Beam(), {})):
        sp = shaped_plan(plant, values, 0.0, 0.4, 1.0, ("ZV", "poly5"), impulse_period=1e-3)
        sim = simulate(b, p, sp.reference, 1.0, t_end=3.0, dt=1e-3,
                       breakpoints=sp.reference.breakpoints)
        s = b.sway_numeric(sim.x.T, "tip", p)
        out[name] = float(np.max(np.abs(s[sim.t >= 1.0 - 1e-12])))
    print(out)
    assert out["damped"] * 20 < out["undamped"]
