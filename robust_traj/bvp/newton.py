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

from ..native.codegen import LOAD_LOCK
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
        # the controller walks the loaded libraries (dl_iterate_phdr, dlsym in its
        # callback); a dlopen of ours in another thread meanwhile deadlocks the loader
        # (seen: a planner's prebuild thread and a request loading a compiled library),
        # so it is built once, under the lock that serialises our library loads
        with LOAD_LOCK:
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
    run = _Iteration(evaluate, residual, linear, Y, bc, max_iter, deadline, factors, reuse,
                     loose)
    if factors is not None:
        done = run.first_step_with_factors()
        if done is not None:
            return done
    while True:
        done = run.simplified_steps()
        if done is None:
            done = run.out_of_work()
        if done is None:
            done = run.full_step()
        if done is not None:
            return done


class _Iteration:
    """One run of ``newton``: the iterate ``Y``, its per-component ``scale``, the steps
    taken (``its``; ``full`` of them full), the factors ``fac`` and the ``pending``
    simplified step (dbar, its norm) to try with them."""

    def __init__(self, evaluate, residual, linear, Y, bc, max_iter, deadline, factors,
                 reuse, loose):
        self.evaluate, self.residual, self.linear, self.bc = evaluate, residual, linear, bc
        self.max_iter, self.deadline, self.reuse, self.loose = max_iter, deadline, reuse, \
            loose
        self.shape = Y.shape
        self.Y = Y.copy()
        self.its = self.full = 0
        self.fac = factors
        self.scale = 1.0 + np.max(np.abs(self.Y), axis=0)
        self.pending = None

    def _solve(self, R):
        """-M^{-1} R with the current factors, shaped as Y."""
        return -self.fac.solve(R).reshape(self.shape)

    def _failed(self, message, fac) -> NewtonResult:
        return NewtonResult(False, self.Y, self.its, message, fac, self.full)

    def first_step_with_factors(self) -> NewtonResult | None:
        """The first step with factors passed in: converged when below 1e-10, else the
        pending simplified step."""
        R = self.residual(self.Y)
        if np.all(np.isfinite(R)):
            d = self._solve(R)
            nd = _norm(d, self.scale)
            if math.isfinite(nd):
                if _scaled_max(d, self.scale) < 1e-10:
                    return NewtonResult(True, self.Y + d, 1, "converged", self.fac, 0)
                self.pending = (d, nd)
        return None

    def simplified_steps(self) -> NewtonResult | None:
        """Simplified steps with the same factors while each contracts by THETA_KEEP (at
        most MAX_SIMPLIFIED); converged when the error left, rho / (1 - rho) |d|, is
        below 1e-12 (or ``loose``)."""
        simplified, scale = 0, self.scale
        while self.pending is not None and simplified < MAX_SIMPLIFIED \
                and self.its < self.max_iter:
            if time.perf_counter() > self.deadline:
                return self._failed("time limit reached", self.fac)
            d, nd = self.pending
            Yc = self.Y + d
            Rc = self.residual(Yc)
            self.pending = None
            if not np.all(np.isfinite(Rc)):
                break
            dc = self._solve(Rc)
            nc = _norm(dc, scale)
            if not (math.isfinite(nc) and nc <= THETA_KEEP * nd):
                break  # too slow a contraction: a fresh Jacobian at Y
            self.Y, self.its, simplified = Yc, self.its + 1, simplified + 1
            # the error after a step of a linearly converging iteration, rate rho:
            # about rho / (1 - rho) times the step
            rho = nc / nd
            left = _scaled_max(dc, scale) * rho / (1 - rho)
            if left < max(1e-12, self.loose):
                return NewtonResult(True, self.Y + dc, self.its, "converged", self.fac,
                                    self.full, loose=left >= 1e-12)
            self.pending = (dc, nc)
        return None

    def out_of_work(self) -> NewtonResult | None:
        """The failure once ``max_iter`` steps are taken or the deadline has passed."""
        if self.its >= self.max_iter:
            return self._failed(f"no convergence in {self.max_iter} Newton iterations",
                                self.fac)
        if time.perf_counter() > self.deadline:
            return self._failed("time limit reached", self.fac)
        return None

    def full_step(self) -> NewtonResult | None:
        """A full step at a fresh Jacobian, damped by the monotonicity test; its factors
        kept for simplified steps when it contracts by THETA_REUSE."""
        self.pending = None
        self.full += 1
        self.its += 1
        R, Jb = self.evaluate(self.Y)
        if not np.all(np.isfinite(R)):
            return self._failed("non-finite residual (the iterate diverged)", None)
        self.fac = self.linear.factor(Jb, self.bc)
        if self.fac is None:
            return self._failed("singular Newton matrix: the end conditions are redundant "
                                "or cannot be met", None)
        self.scale = scale = 1.0 + np.max(np.abs(self.Y), axis=0)
        dY = self._solve(R)
        norm = _norm(dY, scale)
        if not math.isfinite(norm):
            return self._failed("non-finite Newton step", self.fac)
        if _scaled_max(dY, scale) < 1e-8:
            # already converged (e.g. a warm start from this very solution, or an
            # ill-conditioned system at its round-off floor): a full step this small
            # leaves an error ~1e-16, and the monotonicity test below would only
            # compare round-off with round-off
            return NewtonResult(True, self.Y + dY, self.its, "converged", self.fac,
                                self.full)
        alpha, Yn, dbar, nbar = self._damped(dY, norm)
        if alpha is None:
            return self._failed("Newton's method stalled (no descent along the step)",
                                self.fac)
        self.Y = Yn
        if alpha == 1.0:
            # quadratic convergence: a simplified step this small leaves an error ~1e-16
            if _scaled_max(dbar, scale) < 1e-8:
                return NewtonResult(True, self.Y + dbar, self.its, "converged", self.fac,
                                    self.full)
            if self.reuse and nbar < THETA_REUSE * norm:
                self.pending = (dbar, nbar)
        return None

    def _damped(self, dY, norm):
        """(alpha, Y + alpha dY, dbar, ||dbar||): the largest alpha = 1, 1/2, ... whose
        simplified step dbar = -M^{-1} R(Y + alpha dY) has ||dbar|| <= (1 - alpha/4) ||dY||;
        alpha None below 1e-4."""
        alpha = 1.0
        while True:
            Yn = self.Y + alpha * dY
            dbar = self._solve(self.residual(Yn))
            nbar = _norm(dbar, self.scale)
            if math.isfinite(nbar) and nbar <= (1 - alpha / 4) * norm:
                return alpha, Yn, dbar, nbar
            alpha /= 2
            if alpha < 1e-4:
                return None, Yn, dbar, nbar
