"""Run a reference profile through a plant model with an accurate integrator.

The planned reference is smooth inside (0, tf) and may jump at both ends, so the
integration is split at the profile's breakpoints (``solve_ivp`` never steps across a
discontinuity); after the move the reference is zero.  Tolerances are arguments
(default rtol 1e-10, atol 1e-12, DOP853).  The simulated plant may differ from the
planning model (other parameters, more beam elements).

A plant of several inputs (``plant.n_inputs`` > 1, the hoist) takes a vector reference:
``reference(t)`` returns one value per input (a vector PPoly: shape (..., n_inputs)), and
``Simulation.v`` has shape (T, n_inputs); one input keeps plain floats.
"""
from __future__ import annotations

from dataclasses import dataclass

import casadi as ca
import numpy as np
from scipy.integrate import solve_ivp

from ..models.base import Plant
from ..planning.sensitivities import augment


@dataclass
class Simulation:
    t: np.ndarray
    x: np.ndarray  # (len(t), n_states)
    v: np.ndarray  # (len(t),), or (len(t), n_inputs) for a plant of several inputs

    def window(self, t0, t1):
        keep = (self.t >= t0 - 1e-12) & (self.t <= t1 + 1e-12)
        return self.t[keep], self.x[keep]


def _vector(value) -> np.ndarray:
    return np.asarray(value, float)


def _cast(plant: Plant):
    """How a reference value reaches the right-hand side: a float for one input, an array
    of the plant's inputs for several."""
    return float if plant.n_inputs == 1 else _vector


def _zero(plant: Plant):
    """The reference after the move."""
    return 0.0 if plant.n_inputs == 1 else np.zeros(plant.n_inputs)


def _integrate(rhs, reference, breakpoints, x0, t_out, rtol, atol, method, reduce=None,
               cast=float):
    x = np.asarray(x0, float)
    out_t, out_x = [], []
    edges = sorted(set(breakpoints))
    for a, b in zip(edges[:-1], edges[1:]):
        inside = (t_out >= a) & (t_out <= b) if not out_t else (t_out > a) & (t_out <= b)
        # the reference on (a, b) without its values at the jumps: evaluated strictly inside
        def f(t, xx, a=a, b=b):
            tt = min(max(t, a + 1e-13 * max(1.0, abs(a))), b - 1e-13 * max(1.0, abs(b)))
            return rhs(xx, cast(reference(tt)))
        sol = solve_ivp(f, (a, b), x, method=method, rtol=rtol, atol=atol, dense_output=True)
        if not sol.success:
            raise RuntimeError(f"integration failed on [{a}, {b}]: {sol.message}")
        ts = t_out[inside]
        out_t.append(ts)
        block = sol.sol(ts).T if len(ts) else np.zeros((0, len(x)))
        out_x.append(reduce(block) if reduce is not None else block)
        x = sol.y[:, -1]
    return np.concatenate(out_t), np.concatenate(out_x, axis=0), x


def simulate(plant: Plant, pvals, reference, duration, t_end=None, x0=None, dt=1e-3,
             breakpoints=(), rtol=1e-10, atol=1e-12, method="DOP853") -> Simulation:
    """Simulate ``x' = f(x, v(t), p)`` from ``x0`` (rest at ``plant.home`` by default) to
    ``t_end``, with v = ``reference(t)`` on [0, duration] and 0 after; output every
    ``dt``."""
    pvals = np.asarray(pvals, float)
    t_end = duration if t_end is None else t_end
    x0 = plant.rest_state(plant.home, pvals) if x0 is None else np.asarray(x0, float)
    n = max(1, int(round(t_end / dt)))
    t_out = np.linspace(0.0, t_end, n + 1)
    t_out = np.union1d(t_out, [duration])
    bps = [0.0, duration, t_end] + [b for b in breakpoints if 0 < b < duration]
    bps = [b for b in bps if b <= t_end]
    zero = _zero(plant)
    ref = lambda t: reference(t) if t <= duration else zero
    rhs = lambda x, v: plant.rhs_numeric(x, v, pvals)
    t, x, _ = _integrate(rhs, ref, bps, x0, t_out, rtol, atol, method, cast=_cast(plant))
    v = np.array([ref(tt) if 0 < tt < duration else zero for tt in t])
    return Simulation(t, x, v)


def simulate_sensitivities(plant: Plant, robust, pvals, reference, duration, x0=None,
                           dt=1e-3, rtol=1e-10, atol=1e-12):
    """Integrate the state with its sensitivities (full sensitivity equation) under the
    reference; returns (t, {name: S (len(t), n_states)})."""
    aug = augment(plant, robust)
    fun = ca.Function("fr", [aug.x, plant.v, plant.p], [aug.f])
    pvals = np.asarray(pvals, float)
    xr0 = np.zeros(aug.n)
    xr0[:plant.n_states] = plant.rest_state(plant.home, pvals) if x0 is None else x0
    n = max(1, int(round(duration / dt)))
    t_out = np.linspace(0.0, duration, n + 1)
    rhs = lambda x, v: np.asarray(fun(x, v, pvals)).ravel()
    t, xr, _ = _integrate(rhs, reference, [0.0, duration], xr0, t_out, rtol, atol, "DOP853",
                          cast=_cast(plant))
    return t, {name: aug.full_sensitivity(xr, name) for name in aug.robust}


def simulate_batch(plant: Plant, P, reference, duration, t_end=None, x0=None, dt=1e-3,
                   breakpoints=(), rtol=1e-10, atol=1e-12, method="DOP853", outputs=None):
    """Simulate one reference through ``len(P)`` copies of the plant at once, one per row
    of parameter values ``P`` (N, n_params): the stacked system ``X' = f(X, v(t), P)``
    (``plant.batch_rhs``) is integrated like ``simulate`` (split at the breakpoints,
    v = 0 after ``duration``); the error control sees every copy.

    ``outputs(X)``, if given, maps states X (N, n_states, T) to an array (N, k, T) of
    what is kept (e.g. the sway), so that big batches do not store every state.
    Returns (t, Y) with Y of shape (N, n_states or k, len(t)).
    """
    P = np.atleast_2d(np.asarray(P, float))
    N, n = P.shape[0], plant.n_states
    t_end = duration if t_end is None else t_end
    f = plant.batch_rhs(P.T)
    if x0 is None:
        X0 = np.stack([plant.rest_state(plant.home, p) for p in P], axis=1)
    else:
        X0 = np.tile(np.asarray(x0, float)[:, None], (1, N))
    m = max(1, int(round(t_end / dt)))
    t_out = np.union1d(np.linspace(0.0, t_end, m + 1), [duration])
    bps = [0.0, duration, t_end] + [b for b in breakpoints if 0 < b < duration]
    bps = [b for b in bps if b <= t_end]
    zero = _zero(plant)
    ref = lambda t: reference(t) if t <= duration else zero

    def rhs(y, v):
        return f(y.reshape(N, n).T, v).T.ravel()

    def reduce(block):  # (T, N*n) -> (T, N, k)
        X = block.reshape(len(block), N, n).transpose(1, 2, 0)
        Y = X if outputs is None else np.asarray(outputs(X))
        return Y.transpose(2, 0, 1)

    t, y, _ = _integrate(rhs, ref, bps, X0.T.ravel(), t_out, rtol, atol, method, reduce,
                         cast=_cast(plant))
    return t, y.transpose(1, 2, 0)


def simulate_compiled(plant: Plant, pvals, reference, duration, t_end=None, x0=None,
                      dt=1e-3, breakpoints=()) -> Simulation:
    """``simulate`` through compiled code (``compiled``: fixed DOP853 steps on the output
    grid joined with ``breakpoints``, a step's ``h * rho`` at most 0.25): the same output
    times; ``reference`` vectorised (an array of times in, values out: shape (T,), or
    (T, n_inputs) for a plant of several inputs)."""
    from .compiled import chunk_function, integrate, output_grid, spectral_radius
    pvals = np.asarray(pvals, float)
    t_end = duration if t_end is None else t_end
    x0 = plant.rest_state(plant.home, pvals) if x0 is None else np.asarray(x0, float)
    grid, keep = output_grid(duration, t_end, dt, breakpoints)
    x = integrate(chunk_function(plant), x0, pvals, reference, duration, grid,
                  spectral_radius(plant, pvals))[keep]
    t = grid[keep]
    inside = (t > 0) & (t < duration)
    v = np.zeros(len(t)) if plant.n_inputs == 1 else np.zeros((len(t), plant.n_inputs))
    if np.any(inside):
        v[inside] = np.asarray(reference(t[inside]), float)
    return Simulation(t, x, v)


def simulate_sensitivities_compiled(plant: Plant, robust, pvals, reference, duration,
                                    x0=None, dt=1e-3, breakpoints=()):
    """``simulate_sensitivities`` through compiled code (as ``simulate_compiled``)."""
    from .compiled import chunk_function, integrate, output_grid, spectral_radius
    aug = augment(plant, robust)
    pvals = np.asarray(pvals, float)
    xr0 = np.zeros(aug.n)
    xr0[:plant.n_states] = plant.rest_state(plant.home, pvals) if x0 is None else x0
    grid, keep = output_grid(duration, duration, dt, breakpoints)
    xr = integrate(chunk_function(plant, aug.robust), xr0, pvals, reference, duration,
                   grid, spectral_radius(plant, pvals))[keep]
    return grid[keep], {name: aug.full_sensitivity(xr, name) for name in aug.robust}
