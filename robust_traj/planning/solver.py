"""A collocation solver for two-point boundary value problems y' = F(y, P), s in [0, 1].

Two discretisations on a mesh s_0 < ... < s_N, both mono-implicit (every stage explicit in
the two end nodes of its interval, so no interior unknowns and no condensation), chosen
with ``scheme``:

``"mirk6"`` (default): the 6th-order, 5-stage MIRK scheme (Cash & Singhal; the MIRK6 of
MIRKDC), c = (0, 1, 1/4, 3/4, 1/2), with F_a = F(y_i), F_b = F(y_{i+1}):

    y_3 = 27/32 y_i +  5/32 y_{i+1} + h (9/64 F_a - 3/64 F_b)          (s_i + h/4)
    y_4 =  5/32 y_i + 27/32 y_{i+1} + h (3/64 F_a - 9/64 F_b)          (s_i + 3h/4)
    y_5 = (y_i + y_{i+1})/2 + h (-5/24 F_a + 5/24 F_b + 2/3 F_3 - 2/3 F_4)   (s_i + h/2)
    r_i = y_{i+1} - y_i - h (7/90 (F_a + F_b) + 16/45 (F_3 + F_4) + 2/15 F_5) = 0

(F_k = F(y_k); the weights are Boole's rule).  Its Jacobian blocks follow by the chain
rule from J = dF/dy at the nodes and the three stages (``_mirk6_interval``).  The
solution's interpolant is the C^2 quintic Hermite spline through y, y' = F and
y'' = J F at the nodes (O(h^6), like the nodal values).

``"hermite-simpson"``: 3-stage Lobatto IIIA (Hermite-Simpson), 4th order:

    y_m = (y_i + y_{i+1})/2 + h/8 (F_i - F_{i+1})
    r_i = y_{i+1} - y_i - h/6 (F_i + 4 F(y_m) + F_{i+1}) = 0

with the C^1 cubic Hermite interpolant through y and F.

plus linear boundary conditions A_l y(0) = b_l and A_r y(1) = b_r (A_l, A_r with m
columns and n_l + n_r = m rows in all).  F and its sparse Jacobian J = dF/dy are
evaluated once per node (one mapped CasADi function); each interval's residual and its
exact dense Jacobian with respect to (y_i, y_{i+1}) are a second one (SX, so straight-line
code after common-subexpression elimination) that takes the node values as inputs; both
are compiled to C where possible and mapped over the mesh.  With the left conditions
first, the interval rows next and the right conditions last, the Newton matrix is banded
(lower and upper bandwidth m - 1 + n_left and 2m - 1 - n_left); it is factored with
LAPACK's banded LU (dgbtrf), whose factors are reused for the damped-Newton monotonicity
test (Deuflhard's simplified step).

Error control: the residual y' - F of the scheme's interpolant (cubic: O(h^3); quintic:
O(h^5), with double zeros at both nodes) at interior points of each interval (the two
interior 5-point Lobatto nodes, and for the quintic also the midpoint), relative to
1 + max_t |F_j| per component (the component's own rate scale, so that a stiff lag
state in quasi-equilibrium does not dominate), is the error estimate.  Intervals above
``tol`` are split (into more parts the larger the error, aiming at a third of ``tol``
so that one refinement usually suffices) and the problem is solved again, until every
interval passes, the mesh would exceed ``max_nodes``, or the time limit is reached.
For MIRK6 the estimate is multiplied by ``MIRK6_ERROR_FACTOR`` = 10, calibrated so that a
given tol yields about the accuracy Hermite-Simpson reaches at that tol.
"""
from __future__ import annotations

import math
import threading
import time
from dataclasses import dataclass, field

import casadi as ca
import numpy as np
from scipy.interpolate import CubicHermiteSpline, PPoly

from .codegen import compile_functions
from .newton import DEFAULT_LINEAR_SOLVER, linear_solver, newton, single_threaded_blas

LOBATTO = (0.5 - 0.5 * math.sqrt(3.0 / 7.0), 0.5 + 0.5 * math.sqrt(3.0 / 7.0))
SCHEMES = ("mirk6", "hermite-simpson")
DEFAULT_SCHEME = "mirk6"
# where the quintic interpolant's residual is checked (it vanishes doubly at both ends)
QUINTIC_ERROR_POINTS = (LOBATTO[0], 0.5, LOBATTO[1])
MIRK6_ERROR_FACTOR = 10.0  # see CollocationSolver.__init__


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


def _hermite_basis(theta):
    t = theta
    h00, h10 = 2 * t**3 - 3 * t**2 + 1, t**3 - 2 * t**2 + t
    h01, h11 = -2 * t**3 + 3 * t**2, t**3 - t**2
    d00, d10 = 6 * t**2 - 6 * t, 3 * t**2 - 4 * t + 1
    d01, d11 = -6 * t**2 + 6 * t, 3 * t**2 - 2 * t
    return (h00, h10, h01, h11), (d00, d10, d01, d11)


def _quintic_matrix():
    """Coefficients (increasing powers of theta in [0, 1]) of the quintic with value,
    first and second derivative d0 = (p(0), p'(0), p''(0), p(1), p'(1), p''(1)):
    coefficients = Q @ d0."""
    A = np.zeros((6, 6))
    k = np.arange(6)
    for row, (t, d) in enumerate([(0, 0), (0, 1), (0, 2), (1, 0), (1, 1), (1, 2)]):
        fac = np.array([math.factorial(j) / math.factorial(j - d) if j >= d else 0.0
                        for j in k])
        A[row] = fac * (float(t) ** np.maximum(k - d, 0)) * (k >= d)
    return np.linalg.inv(A)


QUINTIC = _quintic_matrix()


def quintic_basis(theta):
    """Weights of (y_a, h F_a, h^2 G_a, y_b, h F_b, h^2 G_b) in the quintic Hermite
    interpolant at theta (value) and in h times its derivative."""
    k = np.arange(6)
    val = theta ** k @ QUINTIC
    der = np.where(k > 0, k * theta ** np.maximum(k - 1, 0), 0.0) @ QUINTIC
    return val, der


def hermite_ppoly(x, Y, D1, D2=None):
    """Piecewise-polynomial interpolant (scipy PPoly, axis 0 along x) through Y with
    derivative D1 (cubic Hermite) and, when given, second derivative D2 (quintic)."""
    if D2 is None:
        return CubicHermiteSpline(x, Y, D1, axis=0)
    h = np.diff(x)[:, None]
    data = np.stack([Y[:-1], h * D1[:-1], h**2 * D2[:-1],
                     Y[1:], h * D1[1:], h**2 * D2[1:]])      # (6, N, m)
    a = np.einsum("kj,jnm->knm", QUINTIC, data)             # theta powers 0..5
    c = a / h[None] ** np.arange(6)[:, None, None]
    return PPoly(c[::-1].copy(), x)


def _mirk6_interval(fj, ya, yb, fa, fb, Ja, Jb, h, P, m):
    """MIRK6 residual and its Jacobian blocks (see the module docstring):
    dy_3/dy_a = 27/32 I + 9h/64 J_a,  dy_3/dy_b = 5/32 I - 3h/64 J_b,
    dy_4/dy_a = 5/32 I + 3h/64 J_a,   dy_4/dy_b = 27/32 I - 9h/64 J_b,
    dy_5/dy_x = dy_5/dy_x|explicit + 2h/3 (J_3 dy_3/dy_x - J_4 dy_4/dy_x),
    dr/dy_x = -+I - h (7/90 J_x + 16/45 (J_3 dy_3/dy_x + J_4 dy_4/dy_x) + 2/15 J_5 dy_5/dy_x)."""
    eye = ca.SX.eye(m)
    y3 = 27 / 32 * ya + 5 / 32 * yb + h * (9 / 64 * fa - 3 / 64 * fb)
    y4 = 5 / 32 * ya + 27 / 32 * yb + h * (3 / 64 * fa - 9 / 64 * fb)
    f3, J3 = fj(y3, P)
    f4, J4 = fj(y4, P)
    y5 = (ya + yb) / 2 + h * (-5 / 24 * fa + 5 / 24 * fb + 2 / 3 * f3 - 2 / 3 * f4)
    f5, J5 = fj(y5, P)
    r = yb - ya - h * (7 / 90 * (fa + fb) + 16 / 45 * (f3 + f4) + 2 / 15 * f5)
    blocks = []
    for sign, Jx, c3, d3, c4, d4, c5 in ((-1, Ja, 27 / 32, 9 / 64, 5 / 32, 3 / 64, -5 / 24),
                                         (1, Jb, 5 / 32, -3 / 64, 27 / 32, -9 / 64, 5 / 24)):
        D3 = c3 * eye + (h * d3) * Jx
        D4 = c4 * eye + (h * d4) * Jx
        J3D3, J4D4 = ca.mtimes(J3, D3), ca.mtimes(J4, D4)
        D5 = eye / 2 + h * (c5 * Jx + 2 / 3 * (J3D3 - J4D4))
        blocks.append(sign * eye - h * (7 / 90 * Jx + 16 / 45 * (J3D3 + J4D4)
                                        + 2 / 15 * ca.mtimes(J5, D5)))
    return r, ca.densify(ca.horzcat(*blocks))


def _mirk6_residual(f, ya, yb, fa, fb, h, P):
    y3 = 27 / 32 * ya + 5 / 32 * yb + h * (9 / 64 * fa - 3 / 64 * fb)
    y4 = 5 / 32 * ya + 27 / 32 * yb + h * (3 / 64 * fa - 9 / 64 * fb)
    f3, f4 = f(y3, P), f(y4, P)
    y5 = (ya + yb) / 2 + h * (-5 / 24 * fa + 5 / 24 * fb + 2 / 3 * f3 - 2 / 3 * f4)
    return yb - ya - h * (7 / 90 * (fa + fb) + 16 / 45 * (f3 + f4) + 2 / 15 * f(y5, P))


class CollocationSolver:
    """Solver for y' = rhs(y, P) with ``m`` components; functions built (and compiled)
    once, then any mesh size, parameter vector and boundary values are runtime inputs.
    ``scheme``: "mirk6" (6th order, quintic interpolant) or "hermite-simpson" (4th
    order, cubic interpolant)."""

    def __init__(self, rhs: ca.Function, m: int, n_params: int, name: str, compile=True,
                 extra: dict | None = None, scheme: str = DEFAULT_SCHEME,
                 linear_solver: str = DEFAULT_LINEAR_SOLVER, jacobian_reuse: bool = True):
        if scheme not in SCHEMES:
            raise ValueError(f"scheme must be one of {SCHEMES}, got {scheme!r}")
        self.linear_solver = linear_solver
        self.jacobian_reuse = jacobian_reuse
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
        y, P = ca.SX.sym("y", m), ca.SX.sym("P", n_params)
        F = rhs(y, P)
        Jx = ca.jacobian(F, y)
        self.jac_sparsity = Jx.sparsity()
        # The right-hand side alone and with its sparse Jacobian (J = dF/dy, only its
        # structural non-zeros), common subexpressions eliminated.  F and J are
        # evaluated once per mesh node ("node") and shared by the two intervals that
        # meet there; the interval function gets them as inputs.
        f = ca.Function(f"{name}_f", [y, P], ca.cse([F]))
        fj = ca.Function(f"{name}_fj", [y, P], ca.cse([F, Jx]))
        # The interval functions are SX (straight-line scalar code after CSE: about
        # twice as fast as MX calls of fj with sparse matrix products).
        ya, yb = ca.SX.sym("ya", m), ca.SX.sym("yb", m)
        fa, fb = ca.SX.sym("fa", m), ca.SX.sym("fb", m)
        ga, gb = ca.SX.sym("ga", m), ca.SX.sym("gb", m)
        Ja, Jb = ca.SX.sym("Ja", self.jac_sparsity), ca.SX.sym("Jb", self.jac_sparsity)
        h = ca.SX.sym("h")
        scale = ca.SX.sym("scale", m)
        errs = []
        if self.quintic:
            r, jac = _mirk6_interval(fj, ya, yb, fa, fb, Ja, Jb, h, P, m)
            r0 = _mirk6_residual(f, ya, yb, fa, fb, h, P)
            for theta in QUINTIC_ERROR_POINTS:
                wv, wd = quintic_basis(theta)
                data = [ya, h * fa, h**2 * ga, yb, h * fb, h**2 * gb]
                S = sum(float(w) * d for w, d in zip(wv, data))
                dS = sum(float(w) * d for w, d in zip(wd, data)) / h
                errs.append(ca.mmax(ca.fabs(dS - f(S, P)) / scale))
        else:
            # Hermite-Simpson: y_m = (y_a + y_b)/2 + h/8 (F_a - F_b),
            #                  r = y_b - y_a - h/6 (F_a + 4 F(y_m) + F_b),
            # dr/dy_a = -I - h/6 (J_a + 4 J_m (I/2 + h/8 J_a)),
            # dr/dy_b =  I - h/6 (J_b + 4 J_m (I/2 - h/8 J_b)).
            ym = (ya + yb) / 2 + h / 8 * (fa - fb)
            fm, Jm = fj(ym, P)
            r = yb - ya - h / 6 * (fa + 4 * fm + fb)
            eye = ca.SX.eye(m)
            dya = -eye - h / 6 * (Ja + 4 * ca.mtimes(Jm, eye / 2 + h / 8 * Ja))
            dyb = eye - h / 6 * (Jb + 4 * ca.mtimes(Jm, eye / 2 - h / 8 * Jb))
            jac = ca.densify(ca.horzcat(dya, dyb))
            r0 = yb - ya - h / 6 * (fa + 4 * f(ym, P) + fb)
            for theta in LOBATTO:
                (h00, h10, h01, h11), (d00, d10, d01, d11) = _hermite_basis(theta)
                S = h00 * ya + h10 * h * fa + h01 * yb + h11 * h * fb
                dS = (d00 * ya + d10 * h * fa + d01 * yb + d11 * h * fb) / h
                errs.append(ca.mmax(ca.fabs(dS - f(S, P)) / scale))
        emax = errs[0]
        for e in errs[1:]:
            emax = ca.fmax(emax, e)
        base = [
            ca.Function(f"{name}_node", [y, P], ca.cse([F, Jx])),
            ca.Function(f"{name}_colloc", [ya, yb, fa, fb, Ja, Jb, h, P], ca.cse([r, jac])),
            ca.Function(f"{name}_resid", [ya, yb, fa, fb, h, P], ca.cse([r0])),
            ca.Function(f"{name}_error", [ya, yb, fa, fb, ga, gb, h, P, scale],
                        ca.cse([emax])),
            ca.Function(f"{name}_rhs", [y, P], ca.cse([F])),
            # y' and y'' = J F along a solution (for the quintic interpolant), J F as
            # a forward directional derivative (a few times F's cost, not J's)
            ca.Function(f"{name}_rhs2", [y, P],
                        ca.cse([ca.densify(F), ca.densify(ca.jtimes(F, y, F))])),
        ]
        kinds = ["node", "colloc", "resid", "error", "rhs", "rhs2"]
        for key, fun in (extra or {}).items():  # further pointwise functions of (y, P)
            base.append(ca.Function(f"{name}_{key}", [y, P], ca.cse([fun(y, P)])))
            kinds.append(key)
        funcs, self.codegen = compile_functions(base, f"{name}_{scheme.replace('-', '')}",
                                                enabled=compile)
        self._base = dict(zip(kinds, funcs))
        # inputs that are the same at every point (not mapped): P and the error scale
        self._first_shared = {"colloc": 7, "resid": 5, "error": 7}
        self._local = threading.local()

    # ------------------------------------------------------------------ evaluation
    def _mapped(self, kind: str, n: int):
        """(buffer, eval) of ``kind`` mapped over n points; per thread (buffers hold
        pointers to the caller's arrays, so threads must not share them)."""
        maps = getattr(self._local, "maps", None)
        if maps is None:
            maps = self._local.maps = {}
        key = (kind, n)
        entry = maps.get(key)
        if entry is None:
            if len(maps) > 64:
                maps.clear()
            base = self._base[kind]
            # P (and the error scale) are the same for every point: not mapped
            first_shared = self._first_shared.get(kind, 1)
            shared = list(range(first_shared, base.n_in()))
            fun = base.map(f"{kind}_{n}", "serial", n, shared, [])
            entry = maps[key] = (fun, *fun.buffer())
        return entry

    def _call(self, kind, n, args, out_shapes):
        """Evaluate with numpy arrays in place: CasADi's column-major m x n matrices are
        C-ordered (n, m) arrays here."""
        _, buf, run = self._mapped(kind, n)
        args = [np.ascontiguousarray(a, dtype=float) for a in args]
        outs = [np.empty(shape) for shape in out_shapes]
        for k, a in enumerate(args):
            buf.set_arg(k, memoryview(a))
        for k, o in enumerate(outs):
            buf.set_res(k, memoryview(o))
        run()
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

    def _full_residual(self, s, Y, P, bc):
        left, right = self._bc_residual(Y, bc)
        return np.concatenate([left, self.residuals(s, Y, P).ravel(), right])

    def newton(self, s, Y, P, bc, max_iter=30, deadline=math.inf, factors=None):
        """Damped Newton on one mesh (``newton.newton``).  Returns (ok, Y, iterations,
        message)."""
        res = self._newton(s, Y, P, bc, max_iter, deadline, factors)
        return res.ok, res.Y, res.iterations, res.message

    def _newton(self, s, Y, P, bc, max_iter=30, deadline=math.inf, factors=None):
        def evaluate(Yk):
            r, Jb = self.colloc(s, Yk, P)
            left, right = self._bc_residual(Yk, bc)
            return np.concatenate([left, r.ravel(), right]), Jb

        return newton(evaluate, lambda Yk: self._full_residual(s, Yk, P, bc), self.linear(),
                      Y, bc, max_iter=max_iter, deadline=deadline, factors=factors,
                      reuse=self.jacobian_reuse)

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
        kept = self._local.__dict__.setdefault("kept", {})
        if fac is None or not self.jacobian_reuse:
            kept.pop(self.linear_solver, None)
            return
        (Al, _), (Ar, _) = bc
        kept[self.linear_solver] = (s.copy(), np.array(Al, float), np.array(Ar, float), fac)

    # ------------------------------------------------------------------ driver
    def solve(self, s, Y, P, bc, tol=1e-6, max_nodes=20000, max_iter=30,
              max_refinements=12, deadline=math.inf) -> BVPSolution:
        with single_threaded_blas():
            return self._solve_meshes(s, Y, P, bc, tol, max_nodes, max_iter,
                                      max_refinements, deadline)

    def _solve_meshes(self, s, Y, P, bc, tol, max_nodes, max_iter, max_refinements,
                      deadline) -> BVPSolution:
        P = np.asarray(P, float)
        s = np.asarray(s, float)
        total_it = total_jac = 0
        history = []
        order = self.order
        lineage = None  # (parent interval's error, its number of parts) per interval
        factors = self._kept_factors(s, bc)
        for ref in range(max_refinements + 1):
            res = self._newton(s, Y, P, bc, max_iter, deadline, factors)
            Y, its = res.Y, res.iterations
            total_it += its
            total_jac += res.jacobians
            factors = None
            if not res.ok:
                return BVPSolution(False, res.message, s, Y, newton_iterations=total_it,
                                   refinements=ref, history=history, jacobians=total_jac)
            F, G = self.derivatives(Y, P)
            err = self.errors(s, Y, P, F, G)
            emax = float(np.max(err))
            history.append((len(s), its, emax))
            if emax <= tol:
                self._keep_factors(s, bc, res.factors)
                return BVPSolution(True, "converged", s, Y, F, emax,
                                   total_it, ref, history, G=G, jacobians=total_jac)
            if time.perf_counter() > deadline:
                return BVPSolution(False, "time limit reached during mesh refinement", s, Y,
                                   max_error=emax, newton_iterations=total_it,
                                   refinements=ref, history=history, jacobians=total_jac)
            if lineage is not None:
                order = observed_order(err, *lineage, default=self.order)
            s_new, parent, split = refine(s, err, tol, order)
            lineage = (err[parent], split)
            if len(s_new) > max_nodes:
                return BVPSolution(False, f"the mesh would need more than {max_nodes} nodes "
                                   f"(error {emax:.2e} > tol {tol:.1e})", s, Y,
                                   max_error=emax, newton_iterations=total_it,
                                   refinements=ref, history=history, jacobians=total_jac)
            Y = self.interpolant(s, Y, F, G)(s_new)
            s = s_new
        return BVPSolution(False, f"error {emax:.2e} above tol {tol:.1e} after "
                           f"{max_refinements} mesh refinements", s, Y, max_error=emax,
                           newton_iterations=total_it, refinements=max_refinements,
                           history=history, jacobians=total_jac)


def refine(s, err, tol, order=3.0, target=1 / 3, max_split=32):
    """Split every interval whose error exceeds tol into k equal parts, k from the
    residual's decay err ~ h^p aimed at ``target * tol`` (a margin, so that one
    refinement usually suffices): k = ceil((err / (target tol))^(1/p)), between 2 and
    ``max_split``.  ``order`` is p, per interval or for all (3 for the cubic
    interpolant's residual where the solution is smooth).

    Returns (s_new, parent, k): for every new interval the index of the old interval it
    came from and that interval's number of parts."""
    k = np.where(err > tol, np.clip(np.ceil((err / (target * tol)) ** (1.0 / order)), 2,
                                    max_split), 1).astype(int)
    parent = np.repeat(np.arange(len(k)), k)
    first = np.cumsum(k) - k                       # index of each parent's first child
    j = np.arange(len(parent)) - first[parent] + 1  # child number 1..k within its parent
    h = np.diff(s)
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


def interpolate(s, Y, F, s_new, G=None):
    """Hermite interpolation of the collocation solution: C^1 cubic through (y, F), or
    C^2 quintic through (y, F, G) when G = y'' is given."""
    return hermite_ppoly(s, Y, F, G)(s_new)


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
