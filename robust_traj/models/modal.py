"""Modal truncation with a static correction, for linear structural models
``M(p) u'' + K(p) u = -c(p) a`` (the beam on a cart).

The basis ``T = [phi_1 .. phi_k, r]`` is fixed, computed once at the nominal parameters
``p0``: the k lowest clamped modes (generalised eigenproblem ``K phi = w^2 M phi``,
mass-normalised) and one static-correction (residual-flexibility) vector, the static
deflection under the nominal load ``K^-1 c`` with its part along the kept modes removed
(M-orthogonally) and normalised to unit modal mass.  With ``u = T q`` the reduced model
is the Galerkin projection

    (T^T M(p) T) q'' + (T^T K(p) T) q = -(T^T c(p)) a,

evaluated on the full CasADi expressions, so it stays an exact function of every
parameter: the sensitivities ``S = dx/dmu`` the robust planner needs are those of the
reduced model itself, not of a basis frozen with its frequencies.  At ``p0`` the kept
modes are exact (the correction vector is M- and K-orthogonal to them), and the static
response ``T K_r^-1 c_r`` equals ``K^-1 c`` exactly (the load's static deflection is in
the span); away from ``p0`` both are Rayleigh-Ritz approximations (the beam, m_p at
+-20 %: frequencies within 6e-5, static tip compliance within 2e-4).  The correction
vector adds one generalised coordinate whose frequency (its Rayleigh quotient) lies
just above the first truncated mode's, so the reduced model's highest frequency is that
of mode k + 1, not the n-element mesh's.
"""
from __future__ import annotations

import numpy as np


def clamped_modes(M: np.ndarray, K: np.ndarray):
    """(omega rad/s ascending, mass-normalised mode shapes as columns) of
    ``K phi = omega^2 M phi`` (M symmetric positive definite, K symmetric)."""
    Lc = np.linalg.cholesky(M)
    Li = np.linalg.inv(Lc)
    A = Li @ K @ Li.T
    w2, V = np.linalg.eigh(0.5 * (A + A.T))
    return np.sqrt(np.clip(w2, 0.0, None)), Li.T @ V


def reduction_basis(M: np.ndarray, K: np.ndarray, c: np.ndarray, modes: int) -> np.ndarray:
    """The basis ``[phi_1 .. phi_modes, r]`` (columns; module docstring).  The static
    vector is left out when the kept modes already span the static deflection
    (its M-orthogonal remainder below 1e-9 of it)."""
    nd = M.shape[0]
    if not 1 <= modes < nd:
        raise ValueError(f"modes must be in 1..{nd - 1}, got {modes}")
    _, Phi = clamped_modes(M, K)
    T = Phi[:, :modes]
    u = np.linalg.solve(K, c)
    r = u - T @ (T.T @ (M @ u))
    norm = float(np.sqrt(r @ M @ r))
    if norm <= 1e-9 * float(np.sqrt(u @ M @ u)):
        return T
    r = r / norm
    r = r - T @ (T.T @ (M @ r))  # one re-orthogonalisation pass against round-off
    return np.column_stack([T, r / np.sqrt(r @ M @ r)])


def project(T, M, K, c, lib=np):
    """``(T^T M T, T^T K T, T^T c)`` for numeric (numpy) or symbolic (``lib`` casadi)
    matrices; a symbolic ``T`` (an SX, e.g. scaled by a parameter) is used as it is."""
    if lib is np:
        return T.T @ M @ T, T.T @ K @ T, T.T @ c
    Td = T if isinstance(T, lib.SX) else lib.DM(T)
    return (lib.mtimes([Td.T, M, Td]), lib.mtimes([Td.T, K, Td]), lib.mtimes(Td.T, c))
