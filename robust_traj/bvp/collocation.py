"""The collocation schemes: interval residuals, their Jacobian blocks, the error estimate
and the interpolants, for y' = F(y, P) on a mesh s_0 < ... < s_N of [0, 1] (h = s_{i+1} - s_i).

Both schemes are mono-implicit: every stage is explicit in the interval's two end nodes,
so there are no interior unknowns.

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

Error estimate of an interval: the residual S' - F(S) of the scheme's interpolant S
(cubic: O(h^3); quintic: O(h^5), with double zeros at both nodes) at interior points
(the two interior 5-point Lobatto nodes, and for the quintic also the midpoint),
relative to a rate scale per component, maximised over components and points.

``build_functions`` returns the CasADi functions the solver compiles and maps over the
mesh: F and its sparse Jacobian J per node ("node"), each interval's residual and exact
dense Jacobian with respect to (y_i, y_{i+1}) from the node values ("colloc"; SX, so
straight-line code after common-subexpression elimination), the residual alone
("resid"), the error estimate ("error"), F ("rhs") and (F, J F) ("rhs2").

"approx": the Jacobian blocks of the same chain rule with the stage Jacobians taken by
linear interpolation of the nodes' J instead of evaluated at the stages,
J(s_i + c h) ~ (1 - c) J_a + c J_b.  It costs the chain rule's products alone (no J at
the stages, about a quarter of "colloc" for the crane), is exact where J is constant
(a linear plant) and differs from the exact blocks by O(h^3 max|d^2J/ds^2|) elsewhere.
The solver factors it to start Newton on a refined mesh (``solver``), where the
interpolated solution is already close: a Newton matrix that accurate contracts the
simplified steps by about 1e-6 for the crane.
"""
from __future__ import annotations

import math

import casadi as ca
import numpy as np

LOBATTO = (0.5 - 0.5 * math.sqrt(3.0 / 7.0), 0.5 + 0.5 * math.sqrt(3.0 / 7.0))
SCHEMES = ("mirk6", "hermite-simpson")
DEFAULT_SCHEME = "mirk6"
# where the quintic interpolant's residual is checked (it vanishes doubly at both ends)
QUINTIC_ERROR_POINTS = (LOBATTO[0], 0.5, LOBATTO[1])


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


def _mirk6_blocks(Ja, Jb, J3, J4, J5, h, m):
    """MIRK6's Jacobian blocks (d r/d y_a, d r/d y_b) side by side, from J at the nodes
    and at the three stages (see ``_mirk6_interval``)."""
    eye = ca.SX.eye(m)
    blocks = []
    for sign, Jx, c3, d3, c4, d4, c5 in ((-1, Ja, 27 / 32, 9 / 64, 5 / 32, 3 / 64, -5 / 24),
                                         (1, Jb, 5 / 32, -3 / 64, 27 / 32, -9 / 64, 5 / 24)):
        D3 = c3 * eye + (h * d3) * Jx
        D4 = c4 * eye + (h * d4) * Jx
        J3D3, J4D4 = ca.mtimes(J3, D3), ca.mtimes(J4, D4)
        D5 = eye / 2 + h * (c5 * Jx + 2 / 3 * (J3D3 - J4D4))
        blocks.append(sign * eye - h * (7 / 90 * Jx + 16 / 45 * (J3D3 + J4D4)
                                        + 2 / 15 * ca.mtimes(J5, D5)))
    return ca.densify(ca.horzcat(*blocks))


def _mirk6_interval(fj, ya, yb, fa, fb, Ja, Jb, h, P, m):
    """MIRK6 residual and its Jacobian blocks (see the module docstring):
    dy_3/dy_a = 27/32 I + 9h/64 J_a,  dy_3/dy_b = 5/32 I - 3h/64 J_b,
    dy_4/dy_a = 5/32 I + 3h/64 J_a,   dy_4/dy_b = 27/32 I - 9h/64 J_b,
    dy_5/dy_x = dy_5/dy_x|explicit + 2h/3 (J_3 dy_3/dy_x - J_4 dy_4/dy_x),
    dr/dy_x = -+I - h (7/90 J_x + 16/45 (J_3 dy_3/dy_x + J_4 dy_4/dy_x) + 2/15 J_5 dy_5/dy_x)."""
    y3 = 27 / 32 * ya + 5 / 32 * yb + h * (9 / 64 * fa - 3 / 64 * fb)
    y4 = 5 / 32 * ya + 27 / 32 * yb + h * (3 / 64 * fa - 9 / 64 * fb)
    f3, J3 = fj(y3, P)
    f4, J4 = fj(y4, P)
    y5 = (ya + yb) / 2 + h * (-5 / 24 * fa + 5 / 24 * fb + 2 / 3 * f3 - 2 / 3 * f4)
    f5, J5 = fj(y5, P)
    r = yb - ya - h * (7 / 90 * (fa + fb) + 16 / 45 * (f3 + f4) + 2 / 15 * f5)
    return r, _mirk6_blocks(Ja, Jb, J3, J4, J5, h, m)


def _hermite_simpson_blocks(Ja, Jb, Jm, h, m):
    """Hermite-Simpson's Jacobian blocks side by side, from J at the nodes and at the
    midpoint stage: dr/dy_a = -I - h/6 (J_a + 4 J_m (I/2 + h/8 J_a)),
    dr/dy_b = I - h/6 (J_b + 4 J_m (I/2 - h/8 J_b))."""
    eye = ca.SX.eye(m)
    dya = -eye - h / 6 * (Ja + 4 * ca.mtimes(Jm, eye / 2 + h / 8 * Ja))
    dyb = eye - h / 6 * (Jb + 4 * ca.mtimes(Jm, eye / 2 - h / 8 * Jb))
    return ca.densify(ca.horzcat(dya, dyb))


def _mirk6_residual(f, ya, yb, fa, fb, h, P):
    y3 = 27 / 32 * ya + 5 / 32 * yb + h * (9 / 64 * fa - 3 / 64 * fb)
    y4 = 5 / 32 * ya + 27 / 32 * yb + h * (3 / 64 * fa - 9 / 64 * fb)
    f3, f4 = f(y3, P), f(y4, P)
    y5 = (ya + yb) / 2 + h * (-5 / 24 * fa + 5 / 24 * fb + 2 / 3 * f3 - 2 / 3 * f4)
    return yb - ya - h * (7 / 90 * (fa + fb) + 16 / 45 * (f3 + f4) + 2 / 15 * f(y5, P))


def build_functions(rhs: ca.Function, m: int, n_params: int, name: str, scheme: str,
                    extra: dict | None = None):
    """(functions, kinds, J's sparsity) for ``scheme``: the CasADi functions named
    ``{name}_{kind}``; ``extra`` adds further pointwise functions of (y, P)."""
    if scheme not in SCHEMES:
        raise ValueError(f"scheme must be one of {SCHEMES}, got {scheme!r}")
    quintic = scheme == "mirk6"
    y, P = ca.SX.sym("y", m), ca.SX.sym("P", n_params)
    F = rhs(y, P)
    Jx = ca.jacobian(F, y)
    jac_sparsity = Jx.sparsity()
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
    Ja, Jb = ca.SX.sym("Ja", jac_sparsity), ca.SX.sym("Jb", jac_sparsity)
    # the same, as free inputs of the interpolated blocks (its own symbols: CSE of the
    # colloc function must not see them)
    za, zb = ca.SX.sym("za", jac_sparsity), ca.SX.sym("zb", jac_sparsity)
    h = ca.SX.sym("h")
    scale = ca.SX.sym("scale", m)
    errs = []
    if quintic:
        r, jac = _mirk6_interval(fj, ya, yb, fa, fb, Ja, Jb, h, P, m)
        # stage Jacobians interpolated linearly at c = 1/4, 3/4, 1/2
        approx = _mirk6_blocks(za, zb, 0.75 * za + 0.25 * zb, 0.25 * za + 0.75 * zb,
                               (za + zb) / 2, h, m)
        r0 = _mirk6_residual(f, ya, yb, fa, fb, h, P)
        for theta in QUINTIC_ERROR_POINTS:
            wv, wd = quintic_basis(theta)
            data = [ya, h * fa, h**2 * ga, yb, h * fb, h**2 * gb]
            S = sum(float(w) * d for w, d in zip(wv, data))
            dS = sum(float(w) * d for w, d in zip(wd, data)) / h
            errs.append(ca.mmax(ca.fabs(dS - f(S, P)) / scale))
    else:
        # Hermite-Simpson: y_m = (y_a + y_b)/2 + h/8 (F_a - F_b),
        #                  r = y_b - y_a - h/6 (F_a + 4 F(y_m) + F_b)
        ym = (ya + yb) / 2 + h / 8 * (fa - fb)
        fm, Jm = fj(ym, P)
        r = yb - ya - h / 6 * (fa + 4 * fm + fb)
        jac = _hermite_simpson_blocks(Ja, Jb, Jm, h, m)
        approx = _hermite_simpson_blocks(za, zb, (za + zb) / 2, h, m)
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
        ca.Function(f"{name}_approx", [za, zb, h], ca.cse([approx])),
        ca.Function(f"{name}_error", [ya, yb, fa, fb, ga, gb, h, P, scale],
                    ca.cse([emax])),
        ca.Function(f"{name}_rhs", [y, P], ca.cse([F])),
        # y' and y'' = J F along a solution (for the quintic interpolant), J F as
        # a forward directional derivative (a few times F's cost, not J's)
        ca.Function(f"{name}_rhs2", [y, P],
                    ca.cse([ca.densify(F), ca.densify(ca.jtimes(F, y, F))])),
    ]
    kinds = ["node", "colloc", "resid", "approx", "error", "rhs", "rhs2"]
    for key, fun in (extra or {}).items():  # further pointwise functions of (y, P)
        base.append(ca.Function(f"{name}_{key}", [y, P], ca.cse([fun(y, P)])))
        kinds.append(key)
    return base, kinds, jac_sparsity
