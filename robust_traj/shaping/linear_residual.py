"""The linearised residual of shaped bang-bang moves, in closed form, for many plants and
many base durations at once: the model a duration search scans before it re-simulates.

Each plant is linearised at rest (A, B, C: ``verified.range_bound.linear_systems``).  The
sway does not depend on the actuated coordinate's position and speed, nor do the other
states, so they are dropped; the rest (the swing and the lag) is diagonalised,
A_S = V diag(lambda) V^-1, b = V^-1 B_S, c = C_S V.  The bang-bang base of duration Tb
(h = Tb / 2, amplitude a = 4 D / Tb^2) leaves the modal state

    z_j(Tb) = b_j int_0^Tb e^(lambda_j (Tb - s)) u(s) ds = b_j a (e^(lambda_j h) - 1)^2 / lambda_j

and the impulses (A_i, t_i) (last at t_n) shift and scale copies of it, so at the end of
the shaped move, tf = Tb + t_n,

    z_j(tf) = z_j(Tb) sum_i A_i e^(lambda_j (t_n - t_i)),

and after it the sway is s(tf + s) = Re sum_j c_j e^(lambda_j s) z_j(tf).  Its peak over
the residual window, sampled every ``dt``, is the predicted residual.
"""
from __future__ import annotations

import numpy as np

from ..errors import InputError


class LinearResidual:
    """Predicted residual peaks of shaped bang-bang moves of ``distance`` on the plants
    ``systems`` ((A, B, C) per plant) over ``window`` s after the move."""

    def __init__(self, systems, drop, distance: float, window: float, dt: float = 2e-3):
        self.distance = float(distance)
        self.s = np.linspace(0.0, window, int(round(window / dt)) + 1)
        self.modes = []  # per plant: (lambda, b_j c_j, e^(lambda s))
        for A, B, C in systems:
            keep = np.setdiff1d(np.arange(len(B)), drop)
            scale = max(1.0, float(np.max(np.abs(A))))
            if np.max(np.abs(A[np.ix_(keep, drop)])) > 1e-12 * scale or \
                    np.max(np.abs(C[drop])) > 0:
                raise InputError("plant", "the sway or the swing depends on the dropped "
                                          "states: no closed form without them")
            lam, V = np.linalg.eig(A[np.ix_(keep, keep)])
            if np.min(np.abs(lam)) < 1e-9 * scale:
                raise InputError("plant", "a rigid mode is left after dropping the states")
            b = np.linalg.solve(V, B[keep])
            c = C[keep] @ V
            self.modes.append((lam, b * c, np.exp(np.outer(lam, self.s))))

    def peaks(self, amplitudes, times, base, chunk: int = 400) -> np.ndarray:
        """(len(base), plants): the residual peak of the bang-bang of each duration in
        ``base`` shaped by (``amplitudes``, ``times``), on each plant."""
        A, T = np.asarray(amplitudes, float), np.asarray(times, float)
        Tb = np.atleast_1d(np.asarray(base, float))
        a = 4.0 * self.distance / Tb**2
        out = np.empty((len(Tb), len(self.modes)))
        for k, (lam, bc, E) in enumerate(self.modes):
            F = np.sum(A[:, None] * np.exp(np.outer(T[-1] - T, lam)), axis=0)
            for i in range(0, len(Tb), chunk):
                sl = slice(i, i + chunk)
                Z = a[sl, None] * (np.exp(np.outer(Tb[sl] / 2, lam)) - 1) ** 2 / lam
                out[sl, k] = np.max(np.abs(((Z * (bc * F)) @ E).real), axis=1)
        return out
