"""The collocation solver of two-point boundary value problems y' = F(y, P), s in [0, 1],
with linear boundary conditions A_l y(0) = b_l and A_r y(1) = b_r (n_l + n_r = m rows).

``CollocationSolver`` builds the scheme's functions once (``collocation``), compiles them
to C (``codegen``) and maps them over any mesh; then, from a mesh and a guess:

    repeat: solve R(Y) = 0 on the mesh by damped Newton (``newton``, its linear systems
            by the almost-block-diagonal LU of ``abd`` or the banded LU); on a refined
            mesh it starts with simplified steps with the factors of the interpolated
            Jacobian blocks (``collocation``, "approx"), and evaluates the exact
            Jacobian only if they stop contracting; from a rough guess on a coarse
            mesh (``coarse_start``) the first mesh's Newton stops at an algebraic
            error below tol (``newton``'s ``loose``), and goes on only if that mesh
            meets tol after all;
            e_i = error estimate of interval i (``collocation``), times ERROR_FACTOR;
            stop if max e_i <= tol; else split the intervals above tol (``mesh.refine``)
            and interpolate the solution onto the new mesh,

within ``max_refinements`` refinements, ``max_nodes`` nodes and a deadline; intervals
too short to be split into two of at least ``H_MIN`` count as resolved.  The rate scale
of the error estimate is 1 + max_t |F_j| per component (so that a stiff lag state in
quasi-equilibrium does not dominate).  For MIRK6 the estimate is multiplied by
``MIRK6_ERROR_FACTOR`` = 10, calibrated so that a given tol yields about the accuracy
Hermite-Simpson reaches at that tol.  A solve that succeeds keeps its last factorisation
(per thread and linear solver, up to KEEP_BYTES): a later solve starting on the same mesh,
e.g. a warm start from its result, begins with simplified Newton steps with it.
"""
from __future__ import annotations

import math
import threading
import time
from dataclasses import dataclass, field

import casadi as ca
import numpy as np

from ..native.codegen import compile_functions
from ..native.compiled_map import CompiledMap
from .collocation import DEFAULT_SCHEME, SCHEMES, build_functions
from .hermite import hermite_ppoly
from .mesh import interpolate, observed_order, refine
from .newton import (DEFAULT_LINEAR_SOLVER, LINEAR_SOLVERS, linear_solver, newton,
                     single_threaded_blas)

MIRK6_ERROR_FACTOR = 10.0  # see CollocationSolver.__init__
KEEP_BYTES = 32 << 20  # larger factors are not kept for later solves (memory)
# points per evaluation of a mapped function (``CollocationSolver._call``): larger point
# sets are evaluated in blocks of CHUNK, the rest padded to a power of two >= MIN_CHUNK
CHUNK, MIN_CHUNK = 256, 16
# Intervals shorter than H_MIN (normalised time) are left out of the error test and
# never split.  A bounded plan near the shortest duration its bound allows has large
# costates, and its smooth saturation (nu = 1e-9) turns corners within 1e-10 of the move
# (near the end's lag layer): refining towards them drove the estimate up, not down, and
# the mesh past 20000 nodes (bench/README.md, the shortest move).  An unresolved corner
# that short moves the states by about H_MIN times the rate: far below any tol.  No
# split makes parts shorter than H_MIN, and an interval shorter than 2 H_MIN counts as
# resolved at once: splitting it only left its parts out of the next test, at the cost
# of a mesh (a bounded crane took eight refinements, the last five of one to three
# intervals of 1.4e-8 each).
H_MIN = 1e-8


@dataclass
class BVPSolution:
    """What a solve produced; ``success`` False means ``Y`` must not be used as a plan.
    ``F`` = y' and (for the quintic interpolant) ``G`` = y'' = J F at the nodes."""

    success: bool
    message: str
    s: np.ndarray
    Y: np.ndarray
    F: np.ndarray | None = None
    max_error: float = math.inf
    newton_iterations: int = 0
    refinements: int = 0
    history: list = field(default_factory=list)
    G: np.ndarray | None = None
    jacobians: int = 0  # Newton iterations that evaluated and factored the Jacobian
    approximations: int = 0  # meshes whose Newton started with the interpolated blocks


class CollocationSolver:
    """Solver for y' = rhs(y, P) with ``m`` components; functions built (and compiled)
    once, then any mesh size, parameter vector and boundary values are runtime inputs.
    ``scheme``: "mirk6" (6th order, quintic interpolant) or "hermite-simpson" (4th
    order, cubic interpolant)."""

    def __init__(self, rhs: ca.Function, m: int, n_params: int, name: str, compile=True,
                 extra: dict | None = None, scheme: str = DEFAULT_SCHEME,
                 linear_solver: str = DEFAULT_LINEAR_SOLVER, jacobian_reuse: bool = True,
                 functions=None, approximate_start: bool = True):
        if scheme not in SCHEMES:
            raise ValueError(f"scheme must be one of {SCHEMES}, got {scheme!r}")
        if linear_solver not in LINEAR_SOLVERS:
            raise ValueError(f"linear_solver must be one of {LINEAR_SOLVERS}, got "
                             f"{linear_solver!r}")
        self.linear_solver = linear_solver
        self.jacobian_reuse = jacobian_reuse
        # a refined mesh's Newton starts from the interpolated Jacobian blocks (only
        # with Jacobian reuse, which the simplified steps are)
        self.approximate_start = approximate_start
        self.scheme = scheme
        self.quintic = scheme == "mirk6"
        # decay order of the interpolant's residual, err ~ h^order (for refinement)
        self.order = 5.0 if self.quintic else 3.0
        # The residual of the quintic interpolant (O(h^5)) bounds the solution's error
        # (O(h^6)) less conservatively than the cubic's (O(h^3) vs O(h^4)) on the meshes
        # each needs: at equal tol, MIRK6's effort and re-simulated |S(tf)| were about
        # ten times less accurate than Hermite-Simpson's (robust crane and beam; see
        # bench/README.md).  Its estimate is therefore scaled by ERROR_FACTOR, so that a
        # tol means about the same accuracy with either scheme.
        self.error_factor = MIRK6_ERROR_FACTOR if self.quintic else 1.0
        # the default initial mesh (``graded_mesh``): the 6th-order scheme needs far
        # fewer intervals, and refinement adds them where its error estimate asks
        self.initial_mesh = dict(n_mid=40, h_first=0.5, growth=1.4) if self.quintic else \
            dict(n_mid=150, h_first=0.25, growth=1.25)
        self.m = m
        if functions is not None:  # built earlier: (functions, kinds, J's sparsity, info)
            funcs, kinds, self.jac_sparsity, self.codegen = functions
        else:
            funcs, kinds, self.jac_sparsity = build_functions(rhs, m, n_params, name,
                                                              scheme, extra)
            funcs, self.codegen = compile_functions(
                funcs, f"{name}_{scheme.replace('-', '')}", enabled=compile)
        self._base = dict(zip(kinds, funcs))
        # evaluation threads of the compiled functions (``compiled_map``; None: its
        # THREADS, 1 unless ROBUST_TRAJ_THREADS says more)
        self.threads = None
        self._compiled_maps: dict = {}
        # inputs that are the same at every point (not mapped): P and the error scale
        self._first_shared = {"colloc": 7, "resid": 5, "error": 7, "approx": 3}
        self._local = threading.local()

    # ------------------------------------------------------------------ evaluation
    def _mapped(self, kind: str, n: int):
        """(function, buffer, eval) of ``kind`` mapped over n points; per thread (buffers
        hold pointers to the caller's arrays, so threads must not share them).  Only the
        sizes of ``_chunks`` are mapped: creating a map takes time linear in its size
        (about 60 ms for 1000 collocation intervals), which a new size per mesh
        refinement used to pay.  Used for interpreted functions, and for compiled ones
        only without the loop of ``compiled_map``."""
        maps = getattr(self._local, "maps", None)
        if maps is None:
            maps = self._local.maps = {}
        key = (kind, n)
        entry = maps.get(key)
        if entry is None:
            base = self._base[kind]
            # P (and the error scale) are the same for every point: not mapped
            first_shared = self._first_shared.get(kind, 1)
            shared = list(range(first_shared, base.n_in()))
            fun = base.map(f"{kind}_{n}", "serial", n, shared, [])
            entry = maps[key] = (fun, *fun.buffer())
        return entry

    @staticmethod
    def _chunks(n: int):
        """(first point, points, map size) covering n points: blocks of CHUNK points, the
        rest on the next power of two (at least MIN_CHUNK), padded."""
        out = []
        first = 0
        while n - first >= CHUNK:
            out.append((first, CHUNK, CHUNK))
            first += CHUNK
        rest = n - first
        if rest:
            out.append((first, rest, max(MIN_CHUNK, 1 << (rest - 1).bit_length())))
        return out

    def _compiled_map(self, kind):
        """The ``compiled_map.CompiledMap`` of a compiled function, or None (interpreted
        functions, or no loop compiled: CasADi's mapped functions then)."""
        if kind not in self._compiled_maps:
            entry, base = None, self._base[kind]
            library = (self.codegen or {}).get("library")
            if library and base.class_name() == "External":
                n_mapped = self._first_shared.get(kind, 1)
                try:
                    entry = CompiledMap(library, base.name(),
                                        [k >= n_mapped for k in range(base.n_in())])
                except (RuntimeError, OSError, AttributeError):
                    entry = None
            self._compiled_maps[kind] = entry
        return self._compiled_maps[kind]

    def _call(self, kind, n, args, out_shapes):
        """Evaluate with numpy arrays in place: CasADi's column-major m x n matrices are
        C-ordered (n, m) arrays here, each point's values contiguous, so that a block of
        points is a slice of rows.  The first ``_first_shared`` inputs (and every output)
        are per point; the rest are shared.  Compiled functions run in the C loop of
        ``compiled_map`` (on ``threads``); interpreted ones as CasADi maps."""
        args = [np.ascontiguousarray(a, dtype=float) for a in args]
        outs = [np.empty(shape) for shape in out_shapes]
        fast = self._compiled_map(kind)
        if fast is not None:
            fast(args, outs, n, self.threads)
            return outs
        n_mapped = self._first_shared.get(kind, 1)
        for first, size, width in self._chunks(n):
            _, buf, run = self._mapped(kind, width)
            if size == width:
                ins = [a[first:first + size] if k < n_mapped else a
                       for k, a in enumerate(args)]
                res = [o[first:first + size] for o in outs]
            else:  # padded with the last point
                ins = []
                for k, a in enumerate(args):
                    if k < n_mapped:
                        block = np.empty((width,) + a.shape[1:])
                        block[:size] = a[first:]
                        block[size:] = a[-1]
                        a = block
                    ins.append(a)
                res = [np.empty((width,) + o.shape[1:]) for o in outs]
            for k, a in enumerate(ins):
                buf.set_arg(k, memoryview(a))
            for k, o in enumerate(res):
                buf.set_res(k, memoryview(o))
            run()
            if size != width:
                for o, r in zip(outs, res):
                    o[first:] = r[:size]
        return outs

    def rhs_at(self, Y: np.ndarray, P: np.ndarray) -> np.ndarray:
        """F at every row of Y (shape (K, m))."""
        return self._call("rhs", Y.shape[0], [Y, P], [Y.shape])[0]

    def evaluate(self, kind: str, Y: np.ndarray, P: np.ndarray, width: int) -> np.ndarray:
        """An ``extra`` pointwise function at every row of Y: shape (K, width)."""
        return self._call(kind, Y.shape[0], [Y, P], [(Y.shape[0], width)])[0]

    def residuals(self, s, Y, P, F=None) -> np.ndarray:
        if F is None:
            F = self.rhs_at(Y, P)
        h = np.diff(s)
        return self._call("resid", len(h), [Y[:-1], Y[1:], F[:-1], F[1:], h, P],
                          [(len(h), self.m)])[0]

    def derivatives(self, Y, P):
        """(F, G) at every row of Y: y' = F and y'' = J F (G None for the cubic
        interpolant, which does not use it)."""
        if not self.quintic:
            return self.rhs_at(Y, P), None
        return self._call("rhs2", Y.shape[0], [Y, P], [Y.shape, Y.shape])

    def errors(self, s, Y, P, F=None, G=None) -> np.ndarray:
        """Error estimate of every interval (see the module docstring)."""
        if F is None or (self.quintic and G is None):
            F, G = self.derivatives(Y, P)
        if G is None:
            G = np.zeros_like(F)  # not used by the cubic interpolant's estimate
        scale = 1.0 + np.max(np.abs(F), axis=0)
        h = np.diff(s)
        return self.error_factor * self._call(
            "error", len(h), [Y[:-1], Y[1:], F[:-1], F[1:], G[:-1], G[1:], h, P, scale],
            [(len(h),)])[0]

    def interpolant(self, s, Y, F, G=None):
        """The solution's interpolant on the mesh s (PPoly): quintic Hermite (y, F, G)
        for MIRK6, cubic Hermite (y, F) for Hermite-Simpson."""
        return hermite_ppoly(s, Y, F, G if self.quintic else None)

    def colloc(self, s, Y, P):
        """Interval residuals (N, m) and Jacobian blocks (N, 2m, m): block i holds
        d r_i / d(y_i, y_{i+1}) transposed (column-major from CasADi).  F and its
        Jacobian are evaluated once per node and passed to both neighbouring intervals."""
        N, m = len(s) - 1, self.m
        nnz = self.jac_sparsity.nnz()
        F, J = self._call("node", N + 1, [Y, P], [(N + 1, m), (N + 1, nnz)])
        h = np.diff(s)
        return self._call("colloc", N, [Y[:-1], Y[1:], F[:-1], F[1:], J[:-1], J[1:], h, P],
                          [(N, m), (N, 2 * m, m)])

    def approximate_blocks(self, s, Y, P, with_rhs=False):
        """Jacobian blocks like ``colloc``'s with the stage Jacobians interpolated
        linearly between the nodes' (``collocation``, "approx"); with ``with_rhs`` also
        F at the nodes, evaluated with J: (blocks, F)."""
        N, m = len(s) - 1, self.m
        nnz = self.jac_sparsity.nnz()
        F, J = self._call("node", N + 1, [Y, P], [(N + 1, m), (N + 1, nnz)])
        blocks = self._call("approx", N, [J[:-1], J[1:], np.diff(s)], [(N, 2 * m, m)])[0]
        return (blocks, F) if with_rhs else blocks

    # ------------------------------------------------------------------ Newton
    def linear(self):
        """The linear solver of the Newton steps, by ``self.linear_solver`` ("block" or
        "banded"; "block" falls back to "banded" without a C compiler)."""
        solvers = self.__dict__.setdefault("_linear", {})
        kind = self.linear_solver
        if kind not in solvers:
            solvers[kind] = linear_solver(kind, self.m)
        return solvers[kind][0]

    @staticmethod
    def _bc_residual(Y, bc):
        (Al, bl), (Ar, br) = bc
        return Al @ Y[0] - bl, Ar @ Y[-1] - br

    def _full_residual(self, s, Y, P, bc, F=None):
        left, right = self._bc_residual(Y, bc)
        return np.concatenate([left, self.residuals(s, Y, P, F).ravel(), right])

    def newton(self, s, Y, P, bc, max_iter=30, deadline=math.inf, factors=None, F=None,
               loose=0.0):
        """Damped Newton on the mesh s from Y (``newton.newton``: a ``NewtonResult``);
        F: y' at Y's nodes when known (used by the first residual, when that is at Y)."""
        known = [F]

        def evaluate(Yk):
            r, Jb = self.colloc(s, Yk, P)
            left, right = self._bc_residual(Yk, bc)
            return np.concatenate([left, r.ravel(), right]), Jb

        def residual(Yk):
            Fk, known[0] = known[0], None
            if Fk is not None and not np.array_equal(Yk, Y):
                Fk = None
            return self._full_residual(s, Yk, P, bc, Fk)

        return newton(evaluate, residual, self.linear(), Y, bc, max_iter=max_iter,
                      deadline=deadline, factors=factors, reuse=self.jacobian_reuse,
                      loose=loose)

    def _kept_factors(self, s, bc):
        """The factors the last successful solve in this thread ended with, if it ended
        on exactly the mesh s with the same boundary-condition matrices (a warm start
        from it then begins with simplified Newton steps); else None."""
        entry = getattr(self._local, "kept", {}).get(self.linear_solver)
        if not self.jacobian_reuse or entry is None:
            return None
        s0, Al0, Ar0, fac = entry
        (Al, _), (Ar, _) = bc
        if s0.shape == s.shape and np.array_equal(s0, s) and np.array_equal(Al0, Al) \
                and np.array_equal(Ar0, Ar):
            return fac
        return None

    def _keep_factors(self, s, bc, fac):
        if not self.jacobian_reuse:
            return
        kept = self._local.__dict__.setdefault("kept", {})
        if fac is None or fac.nbytes > KEEP_BYTES:
            kept.pop(self.linear_solver, None)
            return
        (Al, _), (Ar, _) = bc
        kept[self.linear_solver] = (s.copy(), np.array(Al, float), np.array(Ar, float), fac)

    # ------------------------------------------------------------------ driver
    def solve(self, s, Y, P, bc, tol=1e-6, max_nodes=20000, max_iter=30,
              max_refinements=12, deadline=math.inf, coarse_start=False) -> BVPSolution:
        """``coarse_start``: (s, Y) is a rough guess on a coarse mesh, almost surely
        refined: see the module docstring."""
        with single_threaded_blas():
            return self._solve_meshes(s, Y, P, bc, tol, max_nodes, max_iter,
                                      max_refinements, deadline, coarse_start)

    def _solve_meshes(self, s, Y, P, bc, tol, max_nodes, max_iter, max_refinements,
                      deadline, coarse_start=False) -> BVPSolution:
        P = np.asarray(P, float)
        s = np.asarray(s, float)
        count = dict(newton_iterations=0, jacobians=0, approximations=0)
        history = []

        def done(success, message, refinements, **kw):
            return BVPSolution(success, message, s, Y, refinements=refinements,
                               history=history, **count, **kw)

        order = self.order
        lineage = None  # (parent interval's error, its number of parts) per interval
        factors = self._kept_factors(s, bc)
        for ref in range(max_refinements + 1):
            F_start = None  # y' at Y's nodes, when evaluated with the blocks below
            if ref and factors is None and self.approximate_start \
                    and self.jacobian_reuse and "approx" in self._base:
                # Y is the last mesh's solution, interpolated: close enough for
                # simplified steps with the interpolated blocks (an exact Jacobian
                # follows if they do not contract)
                blocks, F_start = self.approximate_blocks(s, Y, P, with_rhs=True)
                factors = self.linear().factor(blocks, bc)
                count["approximations"] += factors is not None
            loose = tol if coarse_start and ref == 0 else 0.0
            while True:
                res = self.newton(s, Y, P, bc, max_iter, deadline, factors, F_start,
                                   loose)
                Y, its = res.Y, res.iterations
                count["newton_iterations"] += its
                count["jacobians"] += res.jacobians
                factors = F_start = None
                if not res.ok:
                    return done(False, res.message, ref)
                F, G = self.derivatives(Y, P)
                err = self.errors(s, Y, P, F, G)
                # an interval shorter than 2 H_MIN is not split again: there the
                # estimate measures a corner no mesh resolves (see H_MIN), not the error
                err = np.where(np.diff(s) < 2 * H_MIN, 0.0, err)
                emax = float(np.max(err))
                if not (res.loose and emax <= tol):
                    break
                # the coarse mesh is fine enough after all: converge on it
                factors, loose = res.factors, 0.0
            history.append((len(s), its, emax))
            if emax <= tol:
                self._keep_factors(s, bc, res.factors)
                return done(True, "converged", ref, F=F, G=G, max_error=emax)
            if time.perf_counter() > deadline:
                return done(False, "time limit reached during mesh refinement", ref,
                            max_error=emax)
            if lineage is not None:
                order = observed_order(err, *lineage, default=self.order)
            s_new, parent, split = refine(s, err, tol, order, h_min=H_MIN)
            lineage = (err[parent], split)
            if len(s_new) > max_nodes:
                return done(False, f"the mesh would need more than {max_nodes} nodes "
                            f"(error {emax:.2e} > tol {tol:.1e})", ref, max_error=emax)
            Y = interpolate(s, Y, F, G if self.quintic else None, s_new, parent)
            s = s_new
        return done(False, f"error {emax:.2e} above tol {tol:.1e} after "
                    f"{max_refinements} mesh refinements", max_refinements, max_error=emax)
