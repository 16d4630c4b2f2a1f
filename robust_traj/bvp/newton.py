"""Damped Newton for the collocation equations, and the linear solvers of its steps.

The unknowns are the node values Y (N + 1 nodes, m components); R(Y) stacks the left
boundary conditions A_l y_0 - b_l, the interval residuals r_k(y_k, y_{k+1}) and the right
conditions A_r y_N - b_r, and M = R'(Y) is almost block diagonal (``abd``).  Norms are
scaled per component by 1 + max_k |Y_kj| at the start of each full step.

* Full step (Deuflhard's natural monotonicity test): dY = -M^{-1} R(Y), damped to
  alpha dY (alpha = 1, 1/2, ... down to 1e-4) until the simplified step
  dbar = -M^{-1} R(Y + alpha dY), with the same M, satisfies
  ||dbar|| <= (1 - alpha/4) ||dY||.
* Jacobian reuse (simplified Newton): when a full step with alpha = 1 contracted by
  Theta = ||dbar|| / ||dY|| < THETA_REUSE, the iteration continues with the same factors,
  Y <- Y + dbar, dbar <- -M^{-1} R(Y), as long as every such step contracts,
  ||dbar_new|| <= THETA_KEEP ||dbar|| (at most MAX_SIMPLIFIED steps per factorisation); a
  step that does not is discarded and the next one evaluates M afresh at the last
  accepted Y.  Factors from an earlier solve on the same mesh (``factors``, e.g. a warm
  start from that solve) start the iteration in this mode.  Each step, full or
  simplified, counts as one iteration against ``max_iter``.
* Convergence (scaled maximum norm): a full step below 1e-8 is added and ends the
  iteration, and so does the simplified step below 1e-8 after a full step with alpha = 1
  (quadratic convergence leaves an error of ~1e-16 after them); a simplified step d of a
  run contracting at rate rho when rho / (1 - rho) |d| < 1e-12 (the error left after a
  linearly converging step), and the first step with factors passed in when below 1e-10.
  With ``loose`` > 1e-12 a simplified step ends the iteration once that error is below
  ``loose`` (``NewtonResult.loose``): on a mesh that will be refined, an algebraic error
  far below its discretization error is not worth more steps (the caller resumes the
  iteration, with the factors, if the mesh turns out fine enough).
  A system whose round-off floor is above these (an ill-conditioned one) ends by the
  full step: its simplified steps stop contracting.

Linear solvers (``LINEAR_SOLVERS``): "block", alternate column/row elimination of the
almost-block-diagonal matrix (``abd``, compiled C), the default when a C compiler is
available, and "banded", LAPACK's banded LU (dgbtrf/dgbtrs) of the whole band, with lower
and upper bandwidths m - 1 + n_l and 2m - 1 - n_l.
"""
from __future__ import annotations

import contextlib
import math
import time
from dataclasses import dataclass

import numpy as np
from scipy.linalg import lapack

from . import abd

try:  # optional: without it BLAS keeps its own thread count
    from threadpoolctl import ThreadpoolController
except ImportError:  # pragma: no cover
    ThreadpoolController = None
_blas_controller = None

LINEAR_SOLVERS = ("block", "banded")
DEFAULT_LINEAR_SOLVER = "block"
THETA_REUSE = 0.01    # contraction of a full step below which its factors are kept
THETA_KEEP = 0.25     # contraction every simplified step must reach
MAX_SIMPLIFIED = 12   # simplified steps per factorisation


def single_threaded_blas():
    """Context manager: BLAS/LAPACK limited to one thread (a no-op without
    threadpoolctl).  The banded LU and the small vector operations here are too small
    to gain from threads; on a busy machine OpenBLAS's threads waiting for a core made
    the factorisation two to three times slower."""
    global _blas_controller
    if ThreadpoolController is None:
        return contextlib.nullcontext()
    if _blas_controller is None:
        _blas_controller = ThreadpoolController()
    return _blas_controller.limit(limits=1, user_api="blas")


class BandedFactors:
    def __init__(self, lu, piv, kl, ku):
        self._lu, self._piv, self._kl, self._ku = lu, piv, kl, ku
        self.nbytes = lu.nbytes + piv.nbytes

    def solve(self, rhs):
        x, info = lapack.dgbtrs(self._lu, self._kl, self._ku, rhs, self._piv)
        return x


class BandedLU:
    """LAPACK's banded LU of the whole Newton matrix (rows: left conditions, intervals,
    right conditions), where A[i, j] sits at ab[kl + ku + i - j, j]."""

    name = "banded"

    def __init__(self, m: int):
        self.m = m
        self._layouts: dict = {}

    def _layout(self, N, nl):
        key = (N, nl)
        if key not in self._layouts:
            if len(self._layouts) > 16:
                self._layouts.clear()
            self._layouts[key] = self._make_layout(N, nl)
        return self._layouts[key]

    def _make_layout(self, N, nl):
        """Flat (column-major) positions of every Jacobian entry in the band storage;
        entries ordered as ``colloc`` returns them, (interval, column c, row r)."""
        m = self.m
        kl, ku = m - 1 + nl, 2 * m - 1 - nl
        n, rows = (N + 1) * m, 2 * kl + ku + 1
        c = np.arange(2 * m)[:, None]
        r = np.arange(m)[None, :]
        band_row = kl + ku + nl + r - c  # the same for every interval block
        col = np.arange(N)[:, None, None] * m + c[None]
        flat = (col * rows + band_row[None]).ravel()
        # boundary rows: dense over the first (left) or last (right) node's m columns
        kr = np.arange(m)[None, :]
        Rl = np.arange(nl)[:, None]
        bl = (kr * rows + (kl + ku + Rl - kr)).ravel()
        nr = m - nl
        Rr = nl + N * m + np.arange(nr)[:, None]
        Cr = N * m + kr
        br = (Cr * rows + (kl + ku + Rr - Cr)).ravel()
        return kl, ku, n, rows, flat, bl, br

    def factor(self, J, bc):
        (Al, _), (Ar, _) = bc
        kl, ku, n, rows, flat, bl, br = self._layout(J.shape[0], Al.shape[0])
        ab = np.zeros((rows, n), order="F")
        view = ab.T.reshape(-1)  # a view: ab is column-major
        view[flat] = J.ravel()
        view[bl] = Al.ravel()
        view[br] = Ar.ravel()
        lu, piv, info = lapack.dgbtrf(ab, kl, ku, overwrite_ab=True)
        if info != 0:
            return None
        return BandedFactors(lu, piv, kl, ku)


def linear_solver(kind: str, m: int):
    """(solver, note): the requested linear solver for systems with m components, or
    the banded LU with a note when the block kernel cannot be built."""
    if kind not in LINEAR_SOLVERS:
        raise ValueError(f"linear_solver must be one of {LINEAR_SOLVERS}, got {kind!r}")
    if kind == "block":
        try:
            return abd.BlockLU(m), ""
        except RuntimeError as exc:
            return BandedLU(m), f"{exc}; using the banded LU"
    return BandedLU(m), ""


@dataclass
class NewtonResult:
    ok: bool
    Y: np.ndarray
    iterations: int
    message: str
    factors: object = None   # the last factorisation (for later simplified steps)
    jacobians: int = 0       # full steps (Jacobian evaluations and factorisations)
    loose: bool = False      # ended by the ``loose`` test, not converged to round-off


def _scaled_max(d, scale):
    return float(np.max(np.abs(d) / scale))


def _norm(d, scale):
    """The scaled 2-norm (inf or nan for a diverged step: the callers test it)."""
    with np.errstate(over="ignore", invalid="ignore"):
        return float(np.linalg.norm(d / scale))


def newton(evaluate, residual, linear, Y, bc, max_iter=30, deadline=math.inf,
           factors=None, reuse=True, loose=0.0) -> NewtonResult:
    """Solve R(Y) = 0 from Y.  ``evaluate(Y)`` returns (R, J blocks), ``residual(Y)``
    R alone (R flat, in row order), ``linear`` a solver from ``linear_solver``.
    ``factors``: a factorisation to try simplified steps with first; ``reuse``: keep the
    factors of strongly contracting full steps; ``loose``: the error at which a
    simplified step may end the iteration early (see the module docstring)."""
    clock = time.perf_counter
    shape = Y.shape
    Y = Y.copy()
    its = full = 0
    fac = factors
    scale = 1.0 + np.max(np.abs(Y), axis=0)
    pending = None  # (dbar, its norm): the next simplified step with ``fac``
    if fac is not None:
        R = residual(Y)
        if np.all(np.isfinite(R)):
            d = -fac.solve(R).reshape(shape)
            nd = _norm(d, scale)
            if math.isfinite(nd):
                if _scaled_max(d, scale) < 1e-10:
                    return NewtonResult(True, Y + d, 1, "converged", fac, 0)
                pending = (d, nd)
    while True:
        simplified = 0
        while pending is not None and simplified < MAX_SIMPLIFIED and its < max_iter:
            if clock() > deadline:
                return NewtonResult(False, Y, its, "time limit reached", fac, full)
            d, nd = pending
            Yc = Y + d
            Rc = residual(Yc)
            pending = None
            if not np.all(np.isfinite(Rc)):
                break
            dc = -fac.solve(Rc).reshape(shape)
            nc = _norm(dc, scale)
            if not (math.isfinite(nc) and nc <= THETA_KEEP * nd):
                break  # too slow a contraction: a fresh Jacobian at Y
            Y, its, simplified = Yc, its + 1, simplified + 1
            # the error after a step of a linearly converging iteration, rate rho:
            # about rho / (1 - rho) times the step
            rho = nc / nd
            left = _scaled_max(dc, scale) * rho / (1 - rho)
            if left < max(1e-12, loose):
                return NewtonResult(True, Y + dc, its, "converged", fac, full,
                                    loose=left >= 1e-12)
            pending = (dc, nc)
        if its >= max_iter:
            return NewtonResult(False, Y, its, f"no convergence in {max_iter} Newton "
                                "iterations", fac, full)
        if clock() > deadline:
            return NewtonResult(False, Y, its, "time limit reached", fac, full)
        # a full step
        pending = None
        full += 1
        its += 1
        R, Jb = evaluate(Y)
        if not np.all(np.isfinite(R)):
            return NewtonResult(False, Y, its, "non-finite residual (the iterate diverged)",
                                None, full)
        fac = linear.factor(Jb, bc)
        if fac is None:
            return NewtonResult(False, Y, its, "singular Newton matrix: the end conditions "
                                "are redundant or cannot be met", None, full)
        scale = 1.0 + np.max(np.abs(Y), axis=0)
        dY = -fac.solve(R).reshape(shape)
        norm = _norm(dY, scale)
        if not math.isfinite(norm):
            return NewtonResult(False, Y, its, "non-finite Newton step", fac, full)
        if _scaled_max(dY, scale) < 1e-8:
            # already converged (e.g. a warm start from this very solution, or an
            # ill-conditioned system at its round-off floor): a full step this small
            # leaves an error ~1e-16, and the monotonicity test below would only
            # compare round-off with round-off
            return NewtonResult(True, Y + dY, its, "converged", fac, full)
        alpha = 1.0
        while True:
            Yn = Y + alpha * dY
            dbar = -fac.solve(residual(Yn)).reshape(shape)
            nbar = _norm(dbar, scale)
            if math.isfinite(nbar) and nbar <= (1 - alpha / 4) * norm:
                break
            alpha /= 2
            if alpha < 1e-4:
                return NewtonResult(False, Y, its, "Newton's method stalled (no descent "
                                    "along the step)", fac, full)
        Y = Yn
        if alpha == 1.0:
            # quadratic convergence: a simplified step this small leaves an error ~1e-16
            if _scaled_max(dbar, scale) < 1e-8:
                return NewtonResult(True, Y + dbar, its, "converged", fac, full)
            if reuse and nbar < THETA_REUSE * norm:
                pending = (dbar, nbar)
