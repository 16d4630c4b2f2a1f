"""Meshes on the normalised interval [0, 1]: the initial graded mesh, refinement by the
error estimate, and the transfer of a solution to a new mesh.

* ``graded_mesh``: uniform in the middle, geometric towards both ends, where a lag of
  time scale tau puts boundary layers: steps h_first tau / tf, growing by ``growth``.
* ``refine``: an interval with error e > tol is split into k equal parts,
  k = ceil((e / (target tol))^(1/p)) between 2 and ``max_split`` (err ~ h^p; the target
  tol/3 leaves a margin so that one refinement usually suffices).
* ``observed_order``: p per interval from the last refinement, e = e_parent / k^p, within
  [1, default] (near a kink, e.g. a saturated control, the error decays more slowly).
* ``interpolate``: the Hermite interpolant of the solution (``hermite.hermite_at``) at
  the nodes of a refined mesh.
"""
from __future__ import annotations

import math

import numpy as np

from .hermite import hermite_at


def refine(s, err, tol, order=3.0, target=1 / 3, max_split=32, h_min=0.0):
    """Split every interval whose error exceeds tol into k equal parts, k from the
    residual's decay err ~ h^p aimed at ``target * tol`` (a margin, so that one
    refinement usually suffices): k = ceil((err / (target tol))^(1/p)), between 2 and
    ``max_split``.  ``order`` is p, per interval or for all (3 for the cubic
    interpolant's residual where the solution is smooth).  No part is made shorter than
    ``h_min`` (k at most h / h_min).

    Returns (s_new, parent, k): for every new interval the index of the old interval it
    came from and that interval's number of parts."""
    h = np.diff(s)
    k = np.where(err > tol, np.clip(np.ceil((err / (target * tol)) ** (1.0 / order)), 2,
                                    max_split), 1)
    if h_min > 0:
        k = np.minimum(k, np.maximum(np.floor(h / h_min), 1))
    k = k.astype(int)
    parent = np.repeat(np.arange(len(k)), k)
    first = np.cumsum(k) - k                       # index of each parent's first child
    j = np.arange(len(parent)) - first[parent] + 1  # child number 1..k within its parent
    ends = s[parent] + h[parent] * j / k[parent]
    ends[np.cumsum(k) - 1] = s[1:]                  # the old nodes exactly
    return np.concatenate([s[:1], ends]), parent, k[parent]


def observed_order(err, parent_err, split, default=3.0):
    """Per-interval decay order p from the last refinement, err = parent_err / split^p,
    within [1, default]; ``default`` where the interval was not split.  Near a kink
    (e.g. a saturated control) the residual decays more slowly than h^3, and the
    next refinement then splits more."""
    with np.errstate(divide="ignore", invalid="ignore"):
        p = np.log(parent_err / np.maximum(err, 1e-300)) / np.log(split)
    return np.where(split > 1, np.clip(np.nan_to_num(p, nan=default), 1.0, default),
                    default)


def interpolate(s, Y, F, G, s_new, parent):
    """The solution on the refined mesh ``s_new`` (from ``refine``: new interval i lies in
    old interval parent[i]): Y at the old nodes, the Hermite interpolant (C^1 cubic through
    (y, F), or C^2 quintic through (y, F, G) when G = y'' is given) at the new ones."""
    theta = (s_new[1:] - s[parent]) / (s[parent + 1] - s[parent])
    out = np.empty((len(s_new), Y.shape[1]))
    out[0] = Y[0]
    out[1:] = hermite_at(s, Y, F, G, parent, theta)
    old = theta == 1.0  # an old node: its value exactly
    out[1:][old] = Y[parent[old] + 1]
    return out


def graded_mesh(tf: float, layer: float, n_mid: int = 150, h_first: float = 0.25,
                growth: float = 1.25) -> np.ndarray:
    """Normalised mesh on [0, 1]: ``n_mid`` uniform intervals, refined geometrically
    towards both ends where a boundary layer of time scale ``layer`` (seconds) sits,
    starting at ``h_first * layer`` and growing by ``growth``."""
    h_mid = 1.0 / n_mid
    steps = []
    if layer > 0:
        h = h_first * layer / tf
        while h < h_mid:
            steps.append(h)
            h *= growth
    edge = np.cumsum([0.0] + steps)
    if edge[-1] > 0.25:
        edge = edge[edge <= 0.25]
    a, b = edge[-1], 1.0 - edge[-1]
    n = max(2, int(math.ceil((b - a) / h_mid)))
    mid = np.linspace(a, b, n + 1)
    return np.concatenate([edge[:-1], mid, 1.0 - edge[:-1][::-1]])
