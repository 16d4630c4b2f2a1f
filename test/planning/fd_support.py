"""S(tf) = 0 measured without the code that derives the sensitivity equation.

A robust plan's reference v(t) is re-simulated through the plant alone
(``simulate_compiled``: compiled DOP853 steps of the model's own right-hand side f, no
``augment()``, no sensitivities) with each robust parameter at mu (1 + h) and
mu (1 - h), and the central difference is taken:

    D(t) = (x(t; mu (1 + h)) - x(t; mu (1 - h))) / (2 h mu).

Both copies take the same fixed steps, so the integrator's error cancels in the
difference (the end ratios below agree to four digits with those of two copies
stacked in one adaptive solve_ivp at rtol 1e-11, which is 50 times slower on the crane,
whose 2 ms lag makes it stiff).  With h = 1e-4 the truncation error is O(h^2).

``end_ratios`` gives max_i |D_i(tf)| / max_t |D_i(t)| over the state components the
parameter moves at all: what a plan robust to mu must make small (measured 5.4e-8 crane
L1, 3.2e-7 beam m_p, 1.2e-8 joint k on the scenarios' plans; a planner whose sensitivity
equation lacks f_x S leaves 1e-3 and more)."""
import numpy as np

from robust_traj.simulation.simulate import simulate_compiled

H = 1e-4      # relative parameter step


def fd_sensitivities(plant, plan, names=None, h=H, dt=1e-3):
    """(t, {name: D (len(t), n_states)}) over the move, for each name (default: the
    plan's robust parameters)."""
    names = tuple(names or plan.robust)
    pvals = plant.parameter_vector(plan.parameters)
    x0 = plant.rest_state(plan.start, pvals)
    out, t = {}, None
    for name in names:
        j = plant.parameter_names.index(name)
        runs = []
        for sign in (1, -1):
            p = pvals.copy()
            p[j] *= 1 + sign * h
            runs.append(simulate_compiled(plant, p, plan.v_poly, plan.duration, x0=x0,
                                          dt=dt, breakpoints=plan.v_poly.x))
        t = runs[0].t
        out[name] = (runs[0].x - runs[1].x) / (2 * h * pvals[j])
    return t, out


def end_ratios(plant, plan, names=None, **kw) -> dict:
    """{name: max_i |D_i(tf)| / max_t |D_i(t)|} over the components i that the parameter
    moves (max_t |D_i| above 1e-8 of the largest); also asserts that the difference is
    not vacuous: the relative sensitivity mu D (the state's change per relative change
    of mu, in the state's units) is of order one somewhere during the move, whatever
    mu's unit (the beam's E in Pa gives D of order 1e-10)."""
    t, D = fd_sensitivities(plant, plan, names, **kw)
    assert abs(t[-1] - plan.duration) < 1e-12
    pvals = plant.parameter_vector(plan.parameters)
    out = {}
    for name, d in D.items():
        peak = np.max(np.abs(d), axis=0)
        moved = peak > 1e-8 * peak.max()
        mu = abs(pvals[plant.parameter_names.index(name)])
        assert mu * peak.max() > 1e-3, (name, mu * peak.max())
        out[name] = float(np.max(np.abs(d[-1, moved]) / peak[moved]))
    return out
