"""Linearised vibration modes of a plant at rest: what shapers are designed for.

The right-hand side is linearised at rest (x = rest state, v = 0): A = df/dx.  Its
eigenvalues are the rigid-body pair of the actuated coordinate (0, 0), the lag's real
pole (-1/tau) and one complex pair per vibration mode, lambda = -zeta omega +- j omega
sqrt(1 - zeta^2); hence omega = |lambda| and zeta = -Re(lambda) / |lambda| for every
eigenvalue with Im(lambda) > 0.
"""
from __future__ import annotations

import numpy as np

from .base import Plant


def linearised_modes(plant: Plant, pvals=None, position=None):
    """(omega rad/s, zeta) of every vibration mode, ascending in omega, at rest at
    ``position`` (None: ``plant.home``)."""
    pvals = plant.parameter_vector() if pvals is None else np.asarray(pvals, float)
    position = plant.home if position is None else position
    A = np.array(plant.rest_jacobian()(plant.rest_state(position, pvals), 0.0, pvals))
    lam = np.linalg.eigvals(A)
    scale = max(1.0, float(np.max(np.abs(lam))))
    osc = lam[lam.imag > 1e-9 * scale]
    omega = np.abs(osc)
    zeta = np.clip(-osc.real / omega, 0.0, None)
    zeta[zeta < 1e-12] = 0.0
    order = np.argsort(omega)
    return [(float(w), float(z)) for w, z in zip(omega[order], zeta[order])]


def damping_for_ratios(plant: Plant, pvals, zetas, position=None) -> dict:
    """The values of the plant's damping parameters (``plant.damping_parameters``, e.g.
    the damped crane's c1, c2) whose linearised modes have the damping ratios ``zetas``
    (the lowest ``len(zetas)`` modes), the other parameters at ``pvals``: least squares on
    ``zeta_k(c) - zetas_k`` with c >= 0 (``scipy.optimize.least_squares``), from the
    first-order solution (zeta is linear in c for small c).  Returns ``{"values": {name:
    c}, "zeta": the model's ratios there, "mismatch": max |zeta_k(c) - zetas_k|}``; a
    ratio no c >= 0 gives (the modes' shapes couple them) leaves a mismatch."""
    from scipy.optimize import least_squares

    names = tuple(getattr(plant, "damping_parameters", ()))
    if not names:
        raise ValueError(f"the {plant.name} model {plant.structure} has no damping "
                         f"parameters (build it with damping=True)")
    target = np.asarray(zetas, float)
    idx = [plant.parameter_names.index(n) for n in names]
    base = np.asarray(pvals, float).copy()

    def ratios(c):
        pv = base.copy()
        pv[idx] = c
        return np.array([z for _, z in linearised_modes(plant, pv, position)[:len(target)]])

    # first order: the ratios' slopes at a small damping
    base[idx] = 0.0
    h = np.array([_small_damping(plant, base, position, i) for i in idx])
    J = np.column_stack([(ratios(np.where(np.arange(len(idx)) == j, h[j], 0.0)) -
                          ratios(np.zeros(len(idx)))) / h[j] for j in range(len(idx))])
    c0 = np.clip(np.linalg.lstsq(J, target, rcond=None)[0], 0.0, None)
    scale = np.maximum(np.abs(c0), h)
    res = least_squares(lambda c: ratios(c) - target, c0, bounds=(0.0, np.inf),
                        x_scale=scale, xtol=1e-14, ftol=1e-14, gtol=1e-14)
    c = np.clip(res.x, 0.0, None)
    z = ratios(c)
    return {"values": {n: float(v) for n, v in zip(names, c)},
            "zeta": [float(v) for v in z], "mismatch": float(np.max(np.abs(z - target)))}


def _small_damping(plant: Plant, pvals, position, index) -> float:
    """A value of the damping parameter ``index`` (the others undamped) that gives every
    mode a ratio below 1e-3, all modes still oscillating: 1e6 divided by 10 until so."""
    pv = np.asarray(pvals, float).copy()
    n = len(linearised_modes(plant, pv, position))
    c = 1e6
    while c > 1e-12:
        pv[index] = c
        modes = linearised_modes(plant, pv, position)
        if len(modes) == n and max(z for _, z in modes) < 1e-3:
            return c
        c /= 10.0
    return c
