"""LU factorisation of the collocation Newton matrix by its almost-block-diagonal structure.

With the left boundary conditions first, the interval rows next and the right conditions
last, the Newton matrix of a mono-implicit scheme on N intervals is

    [ A_l                      ]                 A_l: n_l x m   (y_0)
    [ A_0  B_0                 ]                 A_k, B_k: m x m  (y_k, y_{k+1})
    [      A_1  B_1            ]
    [            ...   ...     ]
    [              A_N-1 B_N-1 ]
    [                    A_r   ]                 A_r: n_r x m   (y_N), n_l + n_r = m

Alternate column and row elimination (Varah 1976; the COLROW algorithm of Diaz, Fairweather
and Keast 1983) factors it block by block without fill-in.  At block k, the n_l rows
carried from the previous block, C (n_l x m, on y_k only), are reduced by column
elimination with column pivoting,

    C P_0 E_0 ... P_{n_l-1} E_{n_l-1} = [L_C  0],     y_k = P_0 E_0 ... z,

(E_i = I - e_i u_i^T unit upper triangular, L_C lower triangular), which leaves the interval
rows as A' z + B_k y_{k+1} with A' = [A_1 A_2]; the first n_l unknowns z_1 follow from
L_C z_1 = c alone.  Then Gaussian elimination with partial (row) pivoting of the
m - n_l remaining columns of [A_2 B_k] eliminates z_2 from all but m - n_l rows, and the
other n_l rows, now on y_{k+1} only, are carried to the next block.  The last carried rows
and A_r form an m x m matrix, factored by partial pivoting.  Each elimination pivots on
the largest candidate (column pivoting is partial pivoting of the transpose), which is
what makes alternate elimination as stable as Gaussian elimination with partial pivoting
of the whole matrix, without its fill-in.  Its cost per interval is

    sum_{i < n_l} 2 (m-i-1)(n_l+m-i-1)  +  sum_{i < m-n_l} 2 (m-i-1)(2m-n_l-i-1)

flops, 19.4k for m = 22, n_l = 11, against about 46k for the banded LU (``dgbtrf``, whose
updates span the whole lower bandwidth m - 1 + n_l) of the same matrix, and it reads the
Jacobian blocks where ``colloc`` left them instead of assembling a band.

The kernel is C (written for this module), compiled once with the system's C compiler
and cached like the CasADi functions (``codegen.c_library``); ``library()`` is None
without a compiler, and the solver then uses the banded LU.  It is compiled for this
CPU (``-march=native``, keyed by ``codegen.cpu_key``; one crane Newton system's factor
and solve 1.4-1.6 ms against 1.8-2.7 ms, bench/README.md), or without that flag where
the compiler refuses it.  ``-ffp-contract=off`` keeps every operation the one the
portable build does (no fused multiply-adds): with them, two equal boundary conditions
no longer left the exact zero pivot by which a singular matrix is reported.
"""
from __future__ import annotations

import ctypes
import threading

import numpy as np

from ..native.codegen import NATIVE, address, c_library, cpu_key

FLAGS = ("-O3", "-fPIC", "-shared")

SOURCE = r"""
#include <math.h>
#include <string.h>

/* a . b with four partial sums (the solve's dot products are otherwise one chain of
   dependent additions) */
static inline double dot(const double *a, const double *b, int n)
{
    double s0 = 0.0, s1 = 0.0, s2 = 0.0, s3 = 0.0;
    int j = 0;
    for (; j + 4 <= n; j += 4) {
        s0 += a[j] * b[j]; s1 += a[j + 1] * b[j + 1];
        s2 += a[j + 2] * b[j + 2]; s3 += a[j + 3] * b[j + 3];
    }
    for (; j < n; ++j) s0 += a[j] * b[j];
    return (s0 + s1) + (s2 + s3);
}

/* LU with partial pivoting of the n x n row-major W; the row interchanges are applied to
   the columns right of the pivot only (the multipliers stay where they were computed),
   and the solve applies them in the same order.  Returns 0, or i + 1 if pivot i is 0. */
static int lu_square(double *W, int n, int *piv)
{
    for (int i = 0; i < n; ++i) {
        int p = i;
        double amax = fabs(W[i * n + i]);
        for (int r = i + 1; r < n; ++r) {
            double a = fabs(W[r * n + i]);
            if (a > amax) { amax = a; p = r; }
        }
        piv[i] = p;
        if (amax == 0.0) return i + 1;
        double *wi = W + i * n;
        if (p != i) {
            double *wp = W + p * n;
            for (int c = i; c < n; ++c) { double t = wi[c]; wi[c] = wp[c]; wp[c] = t; }
        }
        double d = 1.0 / wi[i];
        for (int r = i + 1; r < n; ++r) {
            double *wr = W + r * n, l = wr[i] * d;
            wr[i] = l;
            for (int c = i + 1; c < n; ++c) wr[c] -= l * wi[c];
        }
    }
    return 0;
}

/* Block k is T[k], (nl + m) x 2m row-major: rows 0..nl-1 the carried rows (columns of y_k),
   rows nl.. the interval's [A_k B_k], read from J[k] (2m x m, column c of the interval's
   Jacobian at J[k][c*m .. c*m+m-1]).  Returns 0, or (1-based) the failing pivot. */
int abd_factor(int N, int m, int nl, const double *J, const double *Al, const double *Ar,
               double *T, int *cpiv, int *rpiv, double *Fm, int *fpiv)
{
    const int nr = m - nl, nrow = nl + m, nc = 2 * m;
    const long bs = (long)nrow * nc;
    for (int k = 0; k < N; ++k) {
        double *Tk = T + k * bs;
        const double *Jk = J + (long)k * nc * m;
        int *cp = cpiv + (long)k * nl, *rp = rpiv + (long)k * nr;
        for (int r = 0; r < nl; ++r) {
            const double *src = k ? Tk - bs + (m + r) * nc + m : Al + r * m;
            memcpy(Tk + r * nc, src, m * sizeof(double));
        }
        for (int r = 0; r < m; ++r) {
            double *row = Tk + (nl + r) * nc;
            for (int c = 0; c < nc; ++c) row[c] = Jk[c * m + r];
        }
        /* column elimination of the carried rows: pivot i is the largest entry of row i */
        for (int i = 0; i < nl; ++i) {
            double *ri = Tk + i * nc;
            int p = i;
            double amax = fabs(ri[i]);
            for (int c = i + 1; c < m; ++c) {
                double a = fabs(ri[c]);
                if (a > amax) { amax = a; p = c; }
            }
            cp[i] = p;
            if (amax == 0.0) return k * m + i + 1;
            if (p != i)
                for (int r = i; r < nrow; ++r) {
                    double *row = Tk + r * nc, t = row[i];
                    row[i] = row[p]; row[p] = t;
                }
            double d = 1.0 / ri[i];
            for (int c = i + 1; c < m; ++c) ri[c] *= d;       /* u_i */
            for (int r = i + 1; r < nrow; ++r) {
                double *row = Tk + r * nc, t = row[i];
                if (t != 0.0)
                    for (int c = i + 1; c < m; ++c) row[c] -= t * ri[c];
            }
        }
        /* row elimination of the other m - nl columns of y_k in the interval rows */
        for (int i = 0; i < nr; ++i) {
            const int q = nl + i;
            double *ri = Tk + q * nc;
            int p = q;
            double amax = fabs(ri[q]);
            for (int r = q + 1; r < nrow; ++r) {
                double a = fabs(Tk[r * nc + q]);
                if (a > amax) { amax = a; p = r; }
            }
            rp[i] = p - nl;
            if (amax == 0.0) return k * m + q + 1;
            if (p != q) {
                double *rw = Tk + p * nc;
                for (int c = q; c < nc; ++c) { double t = ri[c]; ri[c] = rw[c]; rw[c] = t; }
            }
            double d = 1.0 / ri[q];
            for (int r = q + 1; r < nrow; ++r) {
                double *row = Tk + r * nc, l = row[q] * d;
                row[q] = l;
                if (l != 0.0)
                    for (int c = q + 1; c < nc; ++c) row[c] -= l * ri[c];
            }
        }
    }
    /* the last node: the carried rows (on y_N) and the right boundary conditions */
    for (int r = 0; r < nl; ++r) {
        const double *src = N ? T + (N - 1) * bs + (m + r) * nc + m : Al + r * m;
        memcpy(Fm + r * m, src, m * sizeof(double));
    }
    memcpy(Fm + nl * m, Ar, (size_t)nr * m * sizeof(double));
    int info = lu_square(Fm, m, fpiv);
    return info ? N * m + info : 0;
}

/* Solves with the factors; b in row order (left conditions, intervals, right
   conditions), x by node; w is scratch of 2m doubles. */
void abd_solve(int N, int m, int nl, const double *T, const int *cpiv, const int *rpiv,
               const double *Fm, const int *fpiv, const double *b, double *x, double *w)
{
    const int nr = m - nl, nrow = nl + m, nc = 2 * m;
    const long bs = (long)nrow * nc;
    double *c = w, *t = w + m;   /* the carried right-hand side (nl), the interval's (m) */
    memcpy(c, b, nl * sizeof(double));
    for (int k = 0; k < N; ++k) {
        const double *Tk = T + k * bs;
        const int *rp = rpiv + (long)k * nr;
        double *xk = x + (long)k * m;     /* z_1, then the eliminated right-hand side */
        for (int i = 0; i < nl; ++i) {
            const double *ri = Tk + i * nc;
            xk[i] = (c[i] - dot(ri, xk, i)) / ri[i];
        }
        const double *bk = b + nl + (long)k * m;
        for (int j = 0; j < m; ++j)
            t[j] = bk[j] - dot(Tk + (nl + j) * nc, xk, nl);
        for (int i = 0; i < nr; ++i) {
            int p = rp[i];
            if (p != i) { double s = t[i]; t[i] = t[p]; t[p] = s; }
            double ti = t[i];
            if (ti != 0.0)
                for (int j = i + 1; j < m; ++j) t[j] -= Tk[(nl + j) * nc + nl + i] * ti;
        }
        memcpy(xk + nl, t, nr * sizeof(double));
        memcpy(c, t + nr, nl * sizeof(double));
    }
    memcpy(t, c, nl * sizeof(double));
    memcpy(t + nl, b + nl + (long)N * m, nr * sizeof(double));
    for (int i = 0; i < m; ++i) {
        int p = fpiv[i];
        if (p != i) { double s = t[i]; t[i] = t[p]; t[p] = s; }
        double ti = t[i];
        if (ti != 0.0)
            for (int j = i + 1; j < m; ++j) t[j] -= Fm[j * m + i] * ti;
    }
    double *y = x + (long)N * m;
    for (int i = m - 1; i >= 0; --i)
        y[i] = (t[i] - dot(Fm + i * m + i + 1, y + i + 1, m - i - 1)) / Fm[i * m + i];
    for (int k = N - 1; k >= 0; --k) {
        const double *Tk = T + k * bs;
        const int *cp = cpiv + (long)k * nl;
        double *v = x + (long)k * m;
        const double *y1 = v + m;
        for (int i = nr - 1; i >= 0; --i) {       /* z_2 by back substitution */
            const double *row = Tk + (nl + i) * nc;
            const int q = nl + i;
            v[q] = (v[q] - dot(row + m, y1, m) - dot(row + q + 1, v + q + 1, m - q - 1))
                   / row[q];
        }
        for (int i = nl - 1; i >= 0; --i) {       /* y_k = P_0 E_0 ... P_{nl-1} E_{nl-1} z */
            const double *ri = Tk + i * nc;
            v[i] -= dot(ri + i + 1, v + i + 1, m - i - 1);
            int p = cp[i];
            if (p != i) { double u = v[i]; v[i] = v[p]; v[p] = u; }
        }
    }
}
"""

_lock = threading.Lock()
_library = None
_info: dict = {}


def library():
    """The compiled kernel (ctypes), or None when it cannot be built (see ``info()``)."""
    global _library
    with _lock:
        if _library is None and not _info:
            ptr, c_int = ctypes.c_void_p, ctypes.c_int
            signatures = {"abd_factor": ([c_int] * 3 + [ptr] * 8, c_int),
                          "abd_solve": ([c_int] * 3 + [ptr] * 8, None)}
            _library, info = c_library(SOURCE, "abd_colrow", FLAGS + NATIVE,
                                       ("abd", cpu_key()), signatures)
            if _library is None and "compiler failed" in info.get("reason", ""):
                _library, info = c_library(SOURCE, "abd_colrow", FLAGS, ("abd",),
                                           signatures)
            _info.update(info)
        return _library


def info() -> dict:
    """How the kernel was obtained: compiled now, from the cache, or why not."""
    library()
    return dict(_info)


def _ptr(a):
    return address(a)


class BlockFactors:
    """The factors of one Newton matrix; ``solve(rhs)`` for a right-hand side in row
    order (left conditions, interval residuals, right conditions)."""

    def __init__(self, lib, N, m, nl, T, cpiv, rpiv, Fm, fpiv):
        self._lib, self.N, self.m, self.nl = lib, N, m, nl
        self._arrays = (T, cpiv, rpiv, Fm, fpiv)  # kept alive: their addresses are used
        self._addresses = [_ptr(a) for a in self._arrays]
        self.nbytes = sum(a.nbytes for a in self._arrays)

    def solve(self, rhs):
        N, m = self.N, self.m
        b = np.ascontiguousarray(rhs, dtype=float)
        if b.shape != ((N + 1) * m,):
            raise ValueError(f"right-hand side of shape {b.shape}, expected {((N + 1) * m,)}")
        x = np.empty((N + 1) * m)
        w = np.empty(2 * m)
        self._lib.abd_solve(N, m, self.nl, *self._addresses, _ptr(b), _ptr(x),
                            _ptr(w))
        return x


class BlockLU:
    """Alternate column/row elimination of the almost-block-diagonal Newton matrix."""

    name = "block"

    def __init__(self, m: int):
        self.m = m
        self._lib = library()
        if self._lib is None:
            raise RuntimeError("the block LU kernel is not available: "
                               + _info.get("reason", "unknown reason"))

    def factor(self, J, bc):
        """Factors of the matrix with interval blocks J (N, 2m, m; block k holds
        d r_k / d(y_k, y_{k+1}) transposed, as ``colloc`` returns them) and the
        boundary conditions' matrices; None if it is singular."""
        m = self.m
        (Al, _), (Ar, _) = bc
        J = np.ascontiguousarray(J, dtype=float)
        Al = np.ascontiguousarray(Al, dtype=float).reshape(-1, m)
        Ar = np.ascontiguousarray(Ar, dtype=float).reshape(-1, m)
        N, nl = J.shape[0], Al.shape[0]
        if J.shape != (N, 2 * m, m) or nl + Ar.shape[0] != m:
            raise ValueError(f"blocks of shape {J.shape} and {nl} + {Ar.shape[0]} boundary "
                             f"conditions for m = {m}")
        T = np.empty((N, nl + m, 2 * m))
        cpiv = np.empty(max(N * nl, 1), dtype=np.int32)
        rpiv = np.empty(max(N * (m - nl), 1), dtype=np.int32)
        Fm = np.empty((m, m))
        fpiv = np.empty(m, dtype=np.int32)
        info = self._lib.abd_factor(N, m, nl, _ptr(J), _ptr(Al), _ptr(Ar), _ptr(T),
                                    _ptr(cpiv), _ptr(rpiv), _ptr(Fm), _ptr(fpiv))
        if info != 0:
            return None
        return BlockFactors(self._lib, N, m, nl, T, cpiv, rpiv, Fm, fpiv)
