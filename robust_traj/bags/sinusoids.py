"""A sum of damped sinusoids fitted to a free vibration: the frequencies and damping ratios
of the modes in a residual window, with their standard errors.  numpy and scipy only.

The model of the samples ``y_i`` at times ``t_i`` (``tau_i = t_i - t_0``):

    y(t) = sum_k exp(-s_k tau) (a_k cos(w_k tau) + b_k sin(w_k tau)) + c

with ``s_k`` the decay rate and ``w_k`` the damped frequency of mode k, and ``c`` an offset
(a sensor's zero; ``offset=False`` leaves it out).  The natural frequency and damping ratio
are ``omega_k = sqrt(w_k^2 + s_k^2)`` and ``zeta_k = s_k / omega_k``.

1. Start: the matrix pencil (Hua & Sarkar 1990) on the samples resampled to a uniform
   grid: the Hankel matrix of the samples, pencil parameter ``L = N / 3``, truncated to the
   model order ``2 K + 1`` (or ``2 K``) by its SVD; its generalised eigenvalues ``z`` give
   the poles ``ln(z) / dt``.  The ``K`` complex pairs of largest amplitude start the fit;
   where the pencil finds fewer, the given guesses (the model's modes) fill in.
2. Refinement: nonlinear least squares over ``(s_k, w_k, a_k, b_k, c)`` on the samples as
   recorded (``scipy.optimize.least_squares``, trust region, the analytic Jacobian).
3. Uncertainty: the covariance ``s^2 (J^T J)^-1`` at the solution, ``s^2 = RSS / (N - P)``
   (``P`` parameters): the errors are taken as white, with the scatter of the residuals;
   ``omega`` and ``zeta`` get theirs by the delta method from ``(s_k, w_k)``.
"""
from __future__ import annotations

import math
from dataclasses import dataclass

import numpy as np
from scipy.optimize import least_squares


@dataclass(frozen=True)
class Mode:
    """One fitted mode: natural frequency ``omega`` (rad/s) and damping ratio ``zeta``, with
    standard errors, the damped frequency and decay rate, and the amplitude at ``t_0``."""

    omega: float
    omega_sigma: float
    zeta: float
    zeta_sigma: float
    damped_omega: float
    decay: float
    amplitude: float

    def as_dict(self) -> dict:
        return {"omega_rad_s": self.omega, "omega_sigma_rad_s": self.omega_sigma,
                "frequency_hz": self.omega / (2 * math.pi), "zeta": self.zeta,
                "zeta_sigma": self.zeta_sigma, "damped_omega_rad_s": self.damped_omega,
                "decay_1_s": self.decay, "amplitude": self.amplitude}


@dataclass(frozen=True)
class Fit:
    """The modes (ascending in ``omega``), the offset, the residuals' RMS and the fit's
    relative residual ``rms / rms(y)``."""

    modes: tuple
    offset: float
    rms: float
    relative_rms: float
    samples: int
    success: bool
    message: str


def _uniform(t, y):
    """The samples on a uniform grid of the median spacing (linear interpolation)."""
    dt = float(np.median(np.diff(t)))
    n = int(math.floor((t[-1] - t[0]) / dt + 1e-9)) + 1
    tu = t[0] + dt * np.arange(n)
    return dt, np.interp(tu, t, y)


def matrix_pencil(t, y, order: int):
    """The poles ``s`` (1/s, complex) of a sum of ``order`` exponentials fitted to
    ``(t, y)`` by the matrix pencil, with each pole's amplitude (least squares)."""
    dt, yu = _uniform(np.asarray(t, float), np.asarray(y, float))
    n = len(yu)
    L = max(order + 1, n // 3)
    if n - L < order + 1:
        return np.zeros(0, complex), np.zeros(0)
    H = np.lib.stride_tricks.sliding_window_view(yu, L + 1)  # (n - L, L + 1)
    _, _, vh = np.linalg.svd(H, full_matrices=False)
    V = vh[:order].conj().T  # (L + 1, order)
    z = np.linalg.eigvals(np.linalg.pinv(V[:-1]) @ V[1:])
    z = z[np.abs(z) > 1e-12]
    s = np.log(z) / dt
    Z = np.exp(np.outer(dt * np.arange(n), s))
    amp = np.abs(np.linalg.lstsq(Z, yu.astype(complex), rcond=None)[0])
    return s, amp


def _starts(t, y, n_modes, offset, guesses):
    """(decay, damped frequency) pairs to start the refinement from."""
    s, amp = matrix_pencil(t, y, 2 * n_modes + (1 if offset else 0))
    pairs = [(float(-p.real), float(p.imag), float(a)) for p, a in zip(s, amp)
             if p.imag > 1e-6]
    pairs.sort(key=lambda q: -q[2])
    chosen = [(max(d, 0.0), w) for d, w, _ in pairs[:n_modes]]
    for g in guesses or ():
        if len(chosen) >= n_modes:
            break
        if all(abs(g - w) > 0.05 * g for _, w in chosen):
            chosen.append((0.0, float(g)))
    if len(chosen) < n_modes:
        return None
    return sorted(chosen, key=lambda q: q[1])


def _design(tau, nl, n_modes, offset):
    cols = []
    for k in range(n_modes):
        e = np.exp(-nl[k] * tau)
        w = nl[n_modes + k]
        cols += [e * np.cos(w * tau), e * np.sin(w * tau)]
    if offset:
        cols.append(np.ones_like(tau))
    return np.column_stack(cols)


def _model(theta, tau, n_modes, offset):
    nl, lin = theta[:2 * n_modes], theta[2 * n_modes:]
    return _design(tau, nl, n_modes, offset) @ lin


def _jacobian(theta, tau, n_modes, offset):
    K = n_modes
    J = np.empty((len(tau), len(theta)))
    for k in range(K):
        s, w = theta[k], theta[K + k]
        a, b = theta[2 * K + 2 * k], theta[2 * K + 2 * k + 1]
        e = np.exp(-s * tau)
        c, sn = np.cos(w * tau), np.sin(w * tau)
        J[:, k] = -tau * e * (a * c + b * sn)
        J[:, K + k] = tau * e * (-a * sn + b * c)
        J[:, 2 * K + 2 * k] = e * c
        J[:, 2 * K + 2 * k + 1] = e * sn
    if offset:
        J[:, -1] = 1.0
    return J


def fit_damped_sinusoids(t, y, n_modes: int, offset: bool = True, guesses=None) -> Fit | None:
    """The ``n_modes`` damped sinusoids (and offset) fitted to the samples ``(t, y)`` (see
    the module docstring); ``guesses``: damped frequencies (rad/s) to start from where the
    matrix pencil finds fewer modes.  None when no start is found or the fit degenerates
    (two modes at one frequency, a singular Jacobian)."""
    t, y = np.asarray(t, float), np.asarray(y, float)
    n_par = 4 * n_modes + (1 if offset else 0)
    if len(t) < 2 * n_par or not np.all(np.diff(t) > 0):
        return None
    starts = _starts(t, y, n_modes, offset, guesses)
    if starts is None:
        return None
    tau = t - t[0]
    nl = np.array([d for d, _ in starts] + [w for _, w in starts])
    lin = np.linalg.lstsq(_design(tau, nl, n_modes, offset), y, rcond=None)[0]
    theta0 = np.concatenate([nl, lin])
    res = least_squares(lambda th: _model(th, tau, n_modes, offset) - y, theta0,
                        jac=lambda th: _jacobian(th, tau, n_modes, offset), method="trf",
                        x_scale="jac", xtol=1e-14, ftol=1e-14, gtol=1e-14, max_nfev=2000)
    theta = res.x
    r = res.fun
    dof = len(y) - n_par
    s2 = float(r @ r) / dof
    J = res.jac
    try:
        cov = s2 * np.linalg.inv(J.T @ J)
    except np.linalg.LinAlgError:
        return None
    if not np.all(np.isfinite(cov)):
        return None
    modes = []
    for k in range(n_modes):
        s, w = theta[k], theta[n_modes + k]
        if not w > 0:
            return None
        C = cov[np.ix_([k, n_modes + k], [k, n_modes + k])]
        om = math.hypot(w, s)
        g_om = np.array([s / om, w / om])
        g_z = np.array([w * w / om**3, -s * w / om**3])
        amp = math.hypot(theta[2 * n_modes + 2 * k], theta[2 * n_modes + 2 * k + 1])
        modes.append(Mode(om, math.sqrt(max(g_om @ C @ g_om, 0.0)), float(s / om),
                          math.sqrt(max(g_z @ C @ g_z, 0.0)), float(w), float(s), amp))
    modes.sort(key=lambda m: m.omega)
    if any(b.omega - a.omega < 3 * (a.omega_sigma + b.omega_sigma)
           for a, b in zip(modes, modes[1:])):
        return None  # two fitted modes at one frequency: the data hold fewer modes
    rms = math.sqrt(float(r @ r) / len(y))
    yr = math.sqrt(float(np.mean((y - np.mean(y)) ** 2))) or 1.0
    return Fit(tuple(modes), float(theta[-1]) if offset else 0.0, rms, rms / yr, len(y),
               bool(res.success), str(res.message))
