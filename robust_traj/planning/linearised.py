"""The augmented system (state and sensitivities) linearised at rest at given parameter
values, in scaled coordinates: its reachable subspace (the span of the resolvent
(sI - A)^-1 B sampled around every eigenvalue, rank by SVD with ``RANK_TOL``) and the
minimum-peak input of a linearised rest-to-rest move (the bound estimate)."""
from __future__ import annotations

import math
import threading
from dataclasses import dataclass

import casadi as ca
import numpy as np

from ..models.base import Plant
from .sensitivities import Augmented, augment


# ------------------------------------------------------------------ linearised ends
# Which robust end conditions a request can have, decided on the augmented system
# linearised at rest at the request's parameter values (module ``robust_end_conditions``).
RANK_TOL = 1e-8     # relative singular value below which a direction is not reachable
TARGET_TOL = 1e-6   # relative distance of the wanted end point from the reachable subspace
RESPONSES_KEPT = 4  # end responses (``Linearised._end_response``) kept per linearisation
_AUGMENTED: dict = {}
_AUGMENTED_LOCK = threading.Lock()


def _augmented(plant: Plant, robust: tuple):
    """(Augmented, CasADi function of its Jacobians in x_r and v), built once per plant
    structure and parameter set (a plant of the same ``structure`` has the same
    expressions)."""
    key = (plant.structure, tuple(robust))
    with _AUGMENTED_LOCK:
        out = _AUGMENTED.get(key)
        if out is None:
            aug = augment(plant, robust)
            fun = ca.Function("linearised", [aug.x, plant.v, plant.p],
                              [ca.jacobian(aug.f, aug.x), ca.jacobian(aug.f, plant.v)])
            out = _AUGMENTED[key] = (aug, fun)
    return out


def _frequency_samples(A: np.ndarray, B: np.ndarray, n: int) -> np.ndarray:
    """Columns (sI - A)^-1 B (real and imaginary parts, each sample normalised) at shifts
    s around every eigenvalue of the plant block A[:n, :n] (A is block triangular: its
    eigenvalues are the plant's, repeated), at 5 %, 20 % and 50 % of the eigenvalue's
    modulus in four directions.  Their span is the reachable subspace of (A, B): the
    resolvent is sum_k A^k B / s^(k+1), and sampling it near each eigenvalue weighs every
    mode alike (powers of A, the Krylov vectors, would drown the slow modes in the fast
    ones)."""
    m = A.shape[0]
    lam = np.linalg.eigvals(A[:n, :n])
    mod = np.abs(lam)
    big = max(1.0, float(mod.max()))
    nonzero = mod[mod > 1e-9 * big]
    floor = 0.1 * float(nonzero.min()) if nonzero.size else 1.0
    centres = []
    for value in lam[lam.imag >= -1e-12 * big]:
        if all(abs(value - c) > 1e-9 * big for c in centres):
            centres.append(value)
    phases = max(4, int(np.ceil(m / (3 * len(centres)))))
    eye = np.eye(m)
    cols = []
    inputs = B.T if B.ndim == 2 else (B,)  # one column per input
    for centre in centres:
        rho = max(abs(centre), floor)
        for d in (0.05, 0.2, 0.5):
            for k in range(phases):
                s = centre + d * rho * np.exp(1j * np.pi * (2 * k + 1) / phases)
                for b in inputs:
                    g = np.linalg.solve(s * eye - A, b)
                    g = g / max(np.linalg.norm(g), 1e-300)
                    cols += [g.real, g.imag]
    return np.array(cols).T


@dataclass
class Linearised:
    """The augmented system ``x_r' = f_r(x_r, v)`` linearised at rest (``S = 0``, ``v =
    0``) in scaled coordinates ``z = T x_r``: each sensitivity block relative, ``mu S``,
    then every coordinate divided by the norm of its row of frequency samples (so units
    do not weigh in the rank).  ``basis``: orthonormal columns spanning the reachable
    subspace (singular values of the normalised samples above ``RANK_TOL`` of the
    largest)."""

    aug: Augmented
    A: np.ndarray
    B: np.ndarray
    T: np.ndarray
    basis: np.ndarray
    singular_values: np.ndarray

    @property
    def rank(self) -> int:
        return self.basis.shape[1]

    def target(self, distance_state: np.ndarray, tf: float | None = None,
               initial: np.ndarray | None = None) -> np.ndarray:
        """``z`` of the end point wanted: the plant state moved by ``distance_state``
        (goal rest state minus start rest state), every sensitivity zero; from a moving
        start ``initial`` (the augmented state minus the rest state at the start, true
        units) what the input must add to its free response, ``z_1 - e^(A tf) z_0``."""
        out = np.zeros(self.aug.n)
        out[:len(distance_state)] = distance_state
        z = out * self.T
        if initial is not None:
            from scipy.linalg import expm

            z = z - expm(self.A * float(tf)) @ (np.asarray(initial, float) * self.T)
        return z

    def _reachable_scaled(self) -> np.ndarray:
        n = self.aug.plant.n_states
        U = self.basis
        sx, Vt = np.linalg.svd(U[:n], full_matrices=True)[1:]
        rx = int(np.sum(sx > RANK_TOL * max(sx[0], 1e-300))) if sx.size else 0
        return U[n:] @ Vt[rx:].T  # orthonormal: U is, and its plant rows vanish there

    def reachable_sensitivities(self) -> np.ndarray:
        """Columns spanning R_S (true units of the stacked S): the end sensitivities the
        input can still move, to first order, once the plant's end state is fixed."""
        return self._reachable_scaled() / self.T[self.aug.plant.n_states:, None]

    def end_rows(self):
        """(K, W) on the stacked sensitivities ``S`` of ``aug.robust`` (true units).

        With the plant's end state fixed, the reachable end sensitivities form a subspace
        R_S; ``K S(tf) = 0`` (rows spanning R_S, in the scaled coordinates) are the
        independent end conditions.  The others are implied to first order (a conserved
        combination such as the joint's ``J1 S_q1 + J2 S_q2``, a parameter whose
        frequency errors another one's conditions already correct, the part of a lag's
        sensitivity the rest-to-rest conditions fix): those directions of S(tf) are left
        free, and their costates vanish, ``W lambda_S(tf) = 0`` (W spanning the null
        space of K)."""
        n = self.aug.plant.n_states
        k = self.aug.n - n
        if k == 0:
            return np.zeros((0, 0)), np.zeros((0, 0))
        RS = self._reachable_scaled()
        q = RS.shape[1]
        full = np.linalg.svd(RS, full_matrices=True)[0] if q else np.eye(k)
        TS = self.T[n:]
        K = RS.T * TS[None, :]
        W = full[:, q:].T / TS[None, :]
        K = K / np.linalg.norm(K, axis=1, keepdims=True).clip(1e-300)
        W = W / np.linalg.norm(W, axis=1, keepdims=True).clip(1e-300)
        return K, W

    def unreachable(self, distance_state: np.ndarray):
        """None if the end point (rest at the goal, S = 0) is reachable, else (w, value):
        the combination w of the end sensitivities (true units, largest |w_i| = 1) that
        every rest-to-rest move of this distance ends with at ``value`` != 0."""
        t = self.target(distance_state)
        e = t - self.basis @ (self.basis.T @ t)
        if np.linalg.norm(e) <= TARGET_TOL * max(np.linalg.norm(t), 1e-300):
            return None
        n = self.aug.plant.n_states
        # e is orthogonal to every reachable z: e_S . z_S = -e_x . t_x when z_x = t_x
        w = e[n:] * self.T[n:]
        scale = float(np.max(np.abs(w)))
        return w / scale, float(-(e[:n] @ t[:n]) / scale)

    def _end_response(self, tf: float, pieces: int) -> np.ndarray:
        """M (rank x pieces): the reachable end coordinates ``U^T z(tf)`` reached by a
        unit constant input on each of ``pieces`` equal pieces of [0, tf] (exact
        discretisation: z(tf) = sum_k e^(A (tf - t_(k+1))) Gamma v_k with
        Gamma = int_0^h e^(A s) B ds); up to ``RESPONSES_KEPT`` are kept (a request asks
        for the bound estimate and the least-energy peak at the same duration; tens of kB
        each, and the planner keeps the linearised systems of 512 requests)."""
        key = (float(tf), int(pieces))
        cache = self.__dict__.setdefault("_responses", {})
        out = cache.get(key)
        if out is None:
            m = self.aug.n
            step, gamma = self._piece_step(tf / pieces)
            cols = np.empty((m, pieces))
            col = gamma
            for k in range(pieces - 1, -1, -1):
                cols[:, k] = col
                col = step @ col
            out = self.basis.T @ cols
            if len(cache) >= RESPONSES_KEPT:
                cache.clear()
            cache[key] = out
        return out

    def min_energy_peak(self, distance_state: np.ndarray, tf: float, pieces: int = 400,
                        initial=None):
        """max |v| of the input of least energy int v^2 dt that takes the linearised
        plant from rest to rest (``distance_state`` apart) in ``tf`` with every reachable
        end condition met: the minimum-norm solution of M w = b on ``pieces`` constant
        pieces (``_end_response``).  The unbounded beta = 0 plan of the nonlinear model
        has about this peak (within 0.4-7 % on the crane, beam and joint scenarios).
        ``initial``: a moving start (``target``)."""
        b = self.basis.T @ self.target(distance_state, tf, initial)
        if not np.any(b):
            return 0.0
        w = np.linalg.lstsq(self._end_response(tf, pieces), b, rcond=None)[0]
        return float(np.max(np.abs(w)))

    def min_peak(self, distance_state: np.ndarray, tf: float, pieces: int = 400,
                 initial=None):
        """(lower, upper) bounds on the smallest ``max |v|`` of an input that takes the
        linearised plant from rest to rest (``distance_state`` apart) in ``tf`` with every
        reachable end condition met (the robust ones included).

        upper: a linear programme over ``pieces`` constant pieces of v (exact
        discretisation), min t subject to |v_k| <= t and the end conditions.  lower: its
        dual multipliers y give, for every input, y.b = int (y.g(t)) v dt <= max|v|
        int |y.g(t)| dt, with g(t) the end conditions' response to v at t, integrated on
        a grid fine enough for the fastest mode: max|v| >= y.b / int |y.g|.
        ``initial``: a moving start (``target``), b its input's share of the end point."""
        from scipy.linalg import expm
        from scipy.optimize import linprog

        m = self.aug.n
        wanted = self.target(distance_state, tf, initial)
        b = self.basis.T @ wanted
        if not np.any(b):
            return 0.0, 0.0
        M = self._end_response(tf, pieces)
        scale = np.linalg.norm(M, axis=1).clip(1e-300)
        M, bs = M / scale[:, None], b / scale
        # max s subject to M w = s b, |w_k| <= 1 (v = w / s): the same optimum, 1 / s, with
        # simple bounds instead of 2 pieces inequality rows (about 3 times faster); the
        # multipliers of its equality rows are those below up to a factor, which the
        # bound divides out
        res = linprog(np.r_[np.zeros(pieces), -1.0], A_eq=np.hstack([M, -bs[:, None]]),
                      b_eq=np.zeros(len(bs)), bounds=[(-1.0, 1.0)] * pieces + [(0, None)],
                      method="highs")
        if res.status != 0 or not res.x[-1] > 0:
            return math.nan, math.nan
        upper = 1.0 / float(res.x[-1])
        y = self.basis @ (res.eqlin.marginals / scale)  # multipliers of z(tf), in z
        fastest = float(np.max(np.abs(np.linalg.eigvals(self.A[:self.aug.plant.n_states,
                                                               :self.aug.plant.n_states]))))
        fine = int(min(200000, max(16 * pieces, np.ceil(40 * fastest * tf / (2 * np.pi)))))
        hf = tf / fine
        # g at t_j = tf - j hf is y . e^(A j hf) B: blocks of 64 from the columns
        # e^(A i hf) B, i < 64, and y carried across blocks by e^(A^T 64 hf)
        cols = np.empty((m, 64))
        cols[:, 0] = self.B
        one = expm(self.A * hf)
        for i in range(1, 64):
            cols[:, i] = one @ cols[:, i - 1]
        jump = np.linalg.matrix_power(one, 64).T
        g = np.empty(((fine + 64) // 64) * 64)
        p = y.copy()
        for j in range(0, len(g), 64):
            g[j:j + 64] = p @ cols
            p = jump @ p
        g = g[:fine + 1]
        integral = float(np.sum(np.abs(g[1:]) + np.abs(g[:-1])) * hf / 2)
        lower = abs(float(y @ wanted)) / integral if integral > 0 \
            else math.nan
        return min(lower, upper), upper


    def min_peak_within_speed(self, distance_state: np.ndarray, tf: float, speed_max: float,
                              pieces: int = 200) -> float:
        """The smallest ``max |v|`` of a piecewise-constant input (``pieces`` pieces) that
        takes the linearised plant from rest to rest in ``tf`` with every reachable end
        condition met and the actuated speed within ``speed_max`` at every piece's end; inf
        when no such input exists.  A linear programme (``min_peak``'s, with the speed
        rows x'(t_j) = sum_(k<j) r_(j-1-k) v_k, r_i the speed a unit piece leaves i
        pieces later): an estimate, exact only as the pieces grow finer (the speed is
        sampled, the input restricted), not a certified bound.  200 pieces: 30-40 ms
        for the robust crane (400: 0.12-0.22 s), the crane's bound needed at 0.15 m/s
        in 3 s 5 % above 400 pieces' (bench/README.md)."""
        from scipy.linalg import toeplitz
        from scipy.optimize import linprog

        b = self.basis.T @ self.target(distance_state)
        if not np.any(b):
            return 0.0
        M = self._end_response(tf, pieces)
        scale = np.linalg.norm(M, axis=1).clip(1e-300)
        M, bs = M / scale[:, None], b / scale
        vi = self.aug.plant.velocity_index
        r = self._speed_response(tf, pieces) / self.T[vi]
        S = toeplitz(r, np.zeros(pieces))
        rows = np.vstack([np.hstack([S, -speed_max * np.ones((pieces, 1))]),
                          np.hstack([-S, -speed_max * np.ones((pieces, 1))])])
        # max s subject to M w = s b, |S w| <= speed_max s, |w_k| <= 1 (v = w / s)
        res = linprog(np.r_[np.zeros(pieces), -1.0], A_ub=rows, b_ub=np.zeros(2 * pieces),
                      A_eq=np.hstack([M, -bs[:, None]]), b_eq=np.zeros(len(bs)),
                      bounds=[(-1.0, 1.0)] * pieces + [(0, None)], method="highs")
        if res.status != 0 or not res.x[-1] > 1e-12:
            return math.inf
        return 1.0 / float(res.x[-1])

    def _piece_step(self, h: float):
        """(e^(A h), int_0^h e^(A s) B ds): the exact step of a constant input over h."""
        from scipy.linalg import expm

        m = self.aug.n
        aug_mat = np.zeros((m + 1, m + 1))
        aug_mat[:m, :m], aug_mat[:m, m] = self.A * h, self.B * h
        E = expm(aug_mat)
        return E[:m, :m], E[:m, m]

    def _speed_response(self, tf: float, pieces: int) -> np.ndarray:
        """z_vi (scaled) at the ends of the pieces after a unit input on the first."""
        step, col = self._piece_step(tf / pieces)
        vi = self.aug.plant.velocity_index
        out = np.empty(pieces)
        for i in range(pieces):
            out[i] = col[vi]
            col = step @ col
        return out


def linearise(aug_or_plant, pvals, position=0.0, robust=()) -> Linearised:
    """The augmented system of ``aug_or_plant`` (an Augmented, or a Plant with ``robust``)
    linearised at rest at ``position`` (a number, or one per actuated coordinate) with
    parameter values ``pvals``.  ``B`` has one column per input; the bound estimates
    (``min_peak``, ``min_energy_peak``, ``min_peak_within_speed``) are of single-input
    plants."""
    if isinstance(aug_or_plant, Augmented):
        aug, fun = _augmented(aug_or_plant.plant, aug_or_plant.robust)
    else:
        aug, fun = _augmented(aug_or_plant, tuple(robust))
    plant = aug.plant
    n, m = plant.n_states, aug.n
    pvals = np.asarray(pvals, float)
    x0 = np.zeros(m)
    x0[:n] = plant.rest_state(position, pvals)
    n_inputs = int(getattr(plant, "n_inputs", 1))
    Aj, Bj = fun(x0, np.zeros(n_inputs) if n_inputs > 1 else 0.0, pvals)
    # B: (m,) for one input, (m, n_inputs) for several
    A, B = np.array(Aj), (np.array(Bj).ravel() if n_inputs == 1 else np.array(Bj))
    D = relative_scale(aug, pvals)
    A, B = A * D[:, None] / D[None, :], B * (D if B.ndim == 1 else D[:, None])
    return from_samples(aug, _frequency_samples(A, B, n), A, B, D)


def relative_scale(aug: Augmented, pvals) -> np.ndarray:
    """D: 1 on the plant's states, |mu| on each sensitivity block (1 for mu = 0), so
    that D x_r holds the relative sensitivities mu S."""
    plant = aug.plant
    D = np.ones(aug.n)
    offset = plant.n_states
    for name in aug.robust:
        k = len(aug.rows[name])
        D[offset:offset + k] = abs(pvals[plant.parameter_names.index(name)]) or 1.0
        offset += k
    return D


def from_samples(aug: Augmented, G: np.ndarray, A, B, D) -> Linearised:
    """The ``Linearised`` whose reachable subspace the columns of ``G`` span (in the
    relative coordinates D x_r; ``A``, ``B`` there too): every coordinate divided by the
    norm of its row of ``G``, the columns normalised, the rank by SVD with ``RANK_TOL``."""
    rows = np.linalg.norm(G, axis=1)
    rows = np.where(rows > 1e-12 * rows.max(), rows, 1.0)
    G = G / rows[:, None]
    G = G / np.linalg.norm(G, axis=0, keepdims=True).clip(1e-300)
    U, s, _ = np.linalg.svd(G, full_matrices=False)
    s = s / s[0]
    r = int(np.sum(s > RANK_TOL))
    B = B / (rows if B.ndim == 1 else rows[:, None])
    return Linearised(aug, A * rows[None, :] / rows[:, None], B, D / rows, U[:, :r], s)
