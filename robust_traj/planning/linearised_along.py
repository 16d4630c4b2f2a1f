"""The augmented system linearised along a move, for plants whose dynamics depend on
where their actuated coordinates are (``Plant.position_dependent``: the hoist, whose
pendulum's frequencies follow the cable's length).

At rest at the start (``linearised.linearise``) such a plant is a time-invariant
system that does not describe the move: the hoist's linearisation at rest is a pendulum
of constant length, on which the cable's input does not act on the sway at all, and
the encoder offset dL and the rigging L2 both only shift its two frequencies, so that
dL's end conditions would follow from L2's.  Along a move that changes the length they
do not: the direct (IPOPT) solve meets all eight of S_L2(tf) = S_dL(tf) = 0.

Here the augmented system is linearised along a reference move on ``PIECES`` equal
pieces, A_j and B_j at each piece's midpoint: every actuated coordinate on the
rest-to-rest poly5 from its start to its goal in tf (``Plant.guess_states``: the drives'
states follow it, the unactuated coordinates and the sensitivities at zero), the
reference v its acceleration.  That is not a trajectory of the plant (its pendulum
would swing), but it is where the dynamics change: the cable's length, rate and
acceleration at every instant, which is what decides the rank; the swing it leaves out
is what the linearisation neglects anyway.  The end responses of a unit input on
piece j,

    z(tf) = Phi(tf, t_(j+1)) Gamma_j,   Phi(tf, t_(j+1)) = E_(N-1) ... E_(j+1),
    E_j = e^(A_j h),   Gamma_j = int_0^h e^(A_j s) B_j ds,

span the reachable subspace (rank by SVD with ``RANK_TOL`` in the scaled coordinates of
``linearise``: each sensitivity block relative, rows normalised).  The result is a
``Linearised`` whose ``basis``, ``T`` and so ``end_rows`` and ``unreachable`` are those
of the time-varying system; its ``A`` and ``B`` are at the start, and its bound
estimates (``min_peak`` ...) are not used (a linearisation at rest does not bound the
move's input).
"""
from __future__ import annotations

import casadi as ca
import numpy as np
from scipy.linalg import expm

from ..models.base import SYMBOLIC
from .guesses import poly5
from .linearised import Linearised, _augmented, from_samples, relative_scale

PIECES = 200  # pieces of the move the time-varying linearisation is sampled on


def _jacobians(aug, plant):
    """The CasADi function of the augmented Jacobians in x_r and v (built once)."""
    fun = getattr(aug, "_along", None)
    if fun is None:
        with SYMBOLIC:
            fun = aug._along = ca.Function(
                "along_jac", [aug.x, plant.v, plant.p],
                [ca.jacobian(aug.f, aug.x), ca.jacobian(aug.f, plant.v)])
    return fun


def reference_move(plant, pvals, start, goal, tf, t):
    """(x(t), v(t)) at times ``t`` (T,) of the reference move: every actuated coordinate
    on the poly5 from ``start`` to ``goal`` in ``tf`` (``Plant.guess_states``), v its
    acceleration: (T, n_states) and (T, n_inputs)."""
    start, goal = np.atleast_1d(np.asarray(start, float)), np.atleast_1d(
        np.asarray(goal, float))
    D = goal - start
    p, dp, ddp = poly5(t / tf)
    pos, vel, acc = start + np.outer(p, D), np.outer(dp, D) / tf, np.outer(ddp, D) / tf**2
    if D.size == 1:
        pos, vel, acc = pos[:, 0], vel[:, 0], acc[:, 0]
    return plant.guess_states(pos, vel, acc, pvals), np.atleast_2d(acc.T).T


def linearise_along(plant, pvals, start, goal, tf, robust=()) -> Linearised:
    """``Linearised`` of the augmented system of ``plant`` robust to ``robust`` along the
    reference move ``start -> goal`` in ``tf`` (module docstring)."""
    aug, _ = _augmented(plant, tuple(robust))
    jac = _jacobians(aug, plant)
    pvals = np.asarray(pvals, float)
    n, m = plant.n_states, aug.n
    h = tf / PIECES
    mids = (np.arange(PIECES) + 0.5) * h
    X, V = reference_move(plant, pvals, start, goal, tf, mids)
    XR = np.zeros((PIECES, m))
    XR[:, :n] = X
    D = relative_scale(aug, pvals)
    k_in = int(getattr(plant, "n_inputs", 1))
    cols = []
    P = np.eye(m)
    A0 = B0 = None
    for j in range(PIECES - 1, -1, -1):
        Aj, Bj = (np.array(x) for x in jac(XR[j], V[j], pvals))
        Aj = Aj * D[:, None] / D[None, :]
        Bj = Bj.reshape(m, k_in) * D[:, None]
        big = np.zeros((m + k_in, m + k_in))
        big[:m, :m], big[:m, m:] = Aj * h, Bj * h
        E = expm(big)
        cols.append(P @ E[:m, m:])
        P = P @ E[:m, :m]
        A0, B0 = Aj, Bj
    return from_samples(aug, np.hstack(cols), A0, B0 if k_in > 1 else B0.ravel(), D)
