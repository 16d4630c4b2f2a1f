"""A re-plan checked without the planner's own machinery: the spliced move (the running
plan's reference up to the switch time t_s, then the re-plan's) re-simulated with
scipy's ``solve_ivp`` (DOP853) on the model's hand-written numeric right-hand side
``Plant.rhs_numeric``, piece by piece (the reference may step at t_s), with several
parameter vectors stacked in one solve so that they take the same steps (their
integration error then cancels in finite differences)."""
import numpy as np
from scipy.integrate import solve_ivp

RTOL, ATOL = 1e-11, 1e-13


def simulate_spliced(plant, pvals_list, first, t_s, second, window, samples=2000,
                     rtol=RTOL):
    """(t, X (len(pvals_list), len(t), n)) of the spliced move and ``window`` s at rest
    after it, for each parameter vector, from rest at ``first.start`` (``rtol`` 1e-11 for
    finite differences; 1e-9 is plenty for a residual of 1e-5 m and 3 times faster)."""
    n = plant.n_states
    P = [np.asarray(p, float) for p in pvals_list]
    x0 = np.concatenate([plant.rest_state(first.start, p) for p in P])
    pieces = ((0.0, t_s, lambda t: float(first.v_poly(t))),
              (t_s, t_s + second.duration, lambda t: float(second.v_poly(t - t_s))),
              (t_s + second.duration, t_s + second.duration + window, lambda t: 0.0))
    ts, xs = [], []
    for a, b, v in pieces:
        if b <= a:
            continue
        def rhs(t, y, v=v):
            vt = v(t)
            return np.concatenate([plant.rhs_numeric(y[k * n:(k + 1) * n], vt, p)
                                   for k, p in enumerate(P)])
        grid = np.linspace(a, b, max(3, int(samples * (b - a) / 5.0)))
        sol = solve_ivp(rhs, (a, b), x0, method="DOP853", rtol=rtol, atol=ATOL,
                        t_eval=grid)
        assert sol.success, sol.message
        ts.append(sol.t)
        xs.append(sol.y)
        x0 = sol.y[:, -1]
    t = np.concatenate(ts)
    X = np.concatenate(xs, axis=1).T.reshape(len(t), len(P), n).transpose(1, 0, 2)
    return t, X


def residual(plant, t, x, pvals, t_end, sway=None):
    """max |sway| over t >= t_end."""
    sway = sway or plant.cost_sway
    keep = t >= t_end - 1e-12
    return float(np.max(np.abs(plant.sway_numeric(x[keep].T, sway, pvals))))
