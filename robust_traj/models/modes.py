"""Linearised vibration modes of a plant at rest: what shapers are designed for.

The right-hand side is linearised at rest (x = rest state, v = 0): A = df/dx.  Its
eigenvalues are the rigid-body pair of the actuated coordinate (0, 0), the lag's real
pole (-1/tau) and one complex pair per vibration mode, lambda = -zeta omega +- j omega
sqrt(1 - zeta^2); hence omega = |lambda| and zeta = -Re(lambda) / |lambda| for every
eigenvalue with Im(lambda) > 0.
"""
from __future__ import annotations

import casadi as ca
import numpy as np

from .base import Plant


def linearised_modes(plant: Plant, pvals=None, position=None):
    """(omega rad/s, zeta) of every vibration mode, ascending in omega, at rest at
    ``position`` (None: ``plant.home``)."""
    pvals = plant.parameter_vector() if pvals is None else np.asarray(pvals, float)
    position = plant.home if position is None else position
    key = "_jac_fun"
    jac = getattr(plant, key, None)
    if jac is None:
        jac = ca.Function(f"{plant.name}_A", [plant.x, plant.v, plant.p],
                          [ca.jacobian(plant.f, plant.x)])
        setattr(plant, key, jac)
    A = np.array(jac(plant.rest_state(position, pvals), 0.0, pvals))
    lam = np.linalg.eigvals(A)
    scale = max(1.0, float(np.max(np.abs(lam))))
    osc = lam[lam.imag > 1e-9 * scale]
    omega = np.abs(osc)
    zeta = np.clip(-osc.real / omega, 0.0, None)
    zeta[zeta < 1e-12] = 0.0
    order = np.argsort(omega)
    return [(float(w), float(z)) for w, z in zip(omega[order], zeta[order])]
