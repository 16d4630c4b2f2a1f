"""Robust augmentation: the state with its sensitivities S_j = dx/dmu_j appended.

Full sensitivity equation (docs/method.md, section 2; the papers' printed form drops f_x S):

    S_j' = f_x(x, v, p) S_j + f_mu_j(x, v, p),    S_j(0) = 0,  S_j(tf) = 0

Only the rows of S_j that are not identically zero are kept: the smallest set N with
{i : f_mu_j[i] != 0} in N and {i : f_x[i, k] != 0 for some k in N} in N (structural
sparsity of the CasADi expressions).  The
actuated chain (cart position, speed, lagged acceleration) never depends on the plant's
parameters, so its sensitivities are dropped.
"""
from __future__ import annotations

from dataclasses import dataclass

import casadi as ca
import numpy as np

from ..errors import InputError
from ..models.base import SYMBOLIC, Plant


@dataclass
class Augmented:
    """``x_r = [x; S_1[rows_1]; S_2[rows_2]; ...]`` and ``x_r' = f_r(x_r, v, p)``."""

    plant: Plant
    robust: tuple
    x: ca.SX
    f: ca.SX
    rows: dict  # parameter name -> list of state indices whose sensitivity is kept

    @property
    def n(self) -> int:
        return self.x.shape[0]

    def labels(self) -> list[str]:
        out = list(self.plant.state_names)
        for name in self.robust:
            out += [f"d{self.plant.state_names[i]}/d{name}" for i in self.rows[name]]
        return out

    def full_sensitivity(self, xr: np.ndarray, name: str) -> np.ndarray:
        """S for parameter ``name`` as a full (T, n) array from x_r samples (T, n_r)."""
        n = self.plant.n_states
        out = np.zeros((xr.shape[0], n))
        offset = n
        for other in self.robust:
            rows = self.rows[other]
            if other == name:
                out[:, rows] = xr[:, offset:offset + len(rows)]
                return out
            offset += len(rows)
        raise KeyError(name)


def nonzero_rows(fx_sparsity: ca.Sparsity, fmu_sparsity: ca.Sparsity, n: int) -> list[int]:
    """Structural closure of the rows reachable from the nonzero rows of f_mu."""
    dense_x = np.array(ca.DM(fx_sparsity, 1).full()) != 0
    kept = set(np.nonzero(np.array(ca.DM(fmu_sparsity, 1).full()).ravel() != 0)[0])
    changed = True
    while changed:
        new = {i for i in range(n) if any(dense_x[i, k] for k in kept)} - kept
        changed = bool(new)
        kept |= new
    return sorted(int(i) for i in kept)


def augment(plant: Plant, robust) -> Augmented:
    """Append the sensitivities with respect to the parameters named in ``robust``
    (under ``SYMBOLIC``: CasADi's graphs are not thread-safe)."""
    with SYMBOLIC:
        return _augment(plant, robust)


def _augment(plant: Plant, robust) -> Augmented:
    """``augment``'s body."""
    robust = tuple(robust)
    if len(set(robust)) != len(robust):
        raise InputError("robust", f"parameters named twice: {list(robust)}")
    n = plant.n_states
    fx = ca.jacobian(plant.f, plant.x)
    xs = [plant.x]
    fs = [plant.f]
    rows = {}
    for name in robust:
        j = plant.parameter_names.index(plant.parameter(name).name)
        fmu = ca.jacobian(plant.f, plant.p[j])
        kept = nonzero_rows(fx.sparsity(), fmu.sparsity(), n)
        if not kept:
            raise InputError("robust", f"the {plant.name} dynamics do not depend on {name}: "
                                       "there is nothing to make robust")
        S = ca.SX.sym(f"S_{name}", len(kept))
        S_full = ca.SX.zeros(n, 1)
        for r, i in enumerate(kept):
            S_full[i] = S[r]
        dS = ca.mtimes(fx, S_full) + fmu
        xs.append(S)
        fs.append(dS[kept])
        rows[name] = kept
    return Augmented(plant, robust, ca.vertcat(*xs), ca.vertcat(*fs), rows)


def conserved_combinations(aug: Augmented, pvals, samples: int = 8, seed: int = 2) -> dict:
    """Constant combinations c of each kept sensitivity block with c^T S = 0 identically.

    A torque-driven joint is the example: (J1 q1 + J2 q2)'' = u does not depend on k, so
    J1 S_q1 + J2 S_q2 and J1 S_w1 + J2 S_w2 vanish for every plan and S(tf) = 0 holds
    two conditions twice.  With A = f_x and b = f_mu restricted to the kept rows,
    S' = A S + b and S(0) = 0 keep S in the span of b, A b, A^2 b, ... (at every point of
    every trajectory); the left null space of those Krylov vectors, stacked over random
    states, holds the conserved combinations.  Returns {name: C (r x n_kept)}, computed at
    the runtime parameter values ``pvals``.
    """
    plant = aug.plant
    if not hasattr(aug, "_krylov_fun"):
        with SYMBOLIC:
            outs = []
            for name in aug.robust:
                j = plant.parameter_names.index(name)
                rows = aug.rows[name]
                outs.append(ca.jacobian(plant.f, plant.x)[rows, rows])
                outs.append(ca.jacobian(plant.f, plant.p[j])[rows])
            aug._krylov_fun = ca.Function("krylov", [plant.x, plant.v, plant.p], outs)
    rng = np.random.default_rng(seed)
    blocks = {name: [] for name in aug.robust}
    for _ in range(samples):
        x = rng.normal(scale=0.3, size=plant.n_states)
        vals = aug._krylov_fun(x, rng.normal(), pvals)
        for k, name in enumerate(aug.robust):
            A = np.array(vals[2 * k])
            b = np.array(vals[2 * k + 1]).ravel()
            vec = b
            for _ in range(A.shape[0]):
                blocks[name].append(vec / max(np.linalg.norm(vec), 1e-300))
                vec = A @ vec
    out = {}
    for name, vecs in blocks.items():
        K = np.array(vecs).T  # n_kept x (samples * n_kept)
        U, sv, _ = np.linalg.svd(K)
        rank = int(np.sum(sv > 1e-9 * sv[0]))
        out[name] = U[:, rank:].T.copy()
    return out
